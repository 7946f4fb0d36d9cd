//! The MAVLink commands and options: `upload`, and `simulate --mavlink --realtime`.

use crate::cli::{FleetLinkArgs, UploadArgs};
use anyhow::Context;
use std::time::{Duration, Instant};
use terrasweep_core::planner::Pilot;
use terrasweep_core::sim::Env;
use terrasweep_mavlink::fleet::{FleetLink, FleetTracker};
use terrasweep_mavlink::upload::{
    UploadSettings, VehiclePlan, read_plan_file, report_line, upload_all,
};

/// `terrasweep upload PLAN.plan... --to URL`.
pub fn upload(args: UploadArgs) -> anyhow::Result<()> {
    if !(args.timeout.is_finite() && (0.05..=60.0).contains(&args.timeout)) {
        anyhow::bail!("--timeout {} is not 0.05-60 seconds", args.timeout);
    }
    let sysids: Vec<u8> = if args.sysids.is_empty() {
        (1..=args.plans.len())
            .map(|k| u8::try_from(k).context("more than 255 plans: give each its --sysid"))
            .collect::<anyhow::Result<_>>()?
    } else if args.sysids.len() == args.plans.len() {
        args.sysids.clone()
    } else {
        anyhow::bail!(
            "{} plans and {} --sysid: give one system id per plan, or none (1, 2, ...)",
            args.plans.len(),
            args.sysids.len()
        );
    };
    let settings = UploadSettings {
        answer_timeout: Duration::from_secs_f64(args.timeout),
        tries: args.tries,
        read_back: !args.no_read_back,
        ..UploadSettings::default()
    };
    // Every plan is read before the link opens: a bad file sends nothing.
    let plans: Vec<VehiclePlan> = args
        .plans
        .iter()
        .zip(sysids)
        .map(|(path, sysid)| {
            read_plan_file(path).map(|lists| VehiclePlan {
                name: path.display().to_string(),
                sysid,
                lists,
            })
        })
        .collect::<Result<_, _>>()
        .map_err(anyhow::Error::msg)?;
    let link = args.to.open()?;
    let started = Instant::now();
    upload_all(&link, &plans, settings, &mut |plan, report| {
        println!("{}", report_line(plan, report));
    })
    .map_err(anyhow::Error::msg)?;
    eprintln!(
        "{} plans uploaded over {} in {:.1} s",
        plans.len(),
        args.to,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The simulated fleet on its link, with what it needs to describe each UAV.
pub struct SimulatedFleet {
    pub link: FleetLink,
    pub tracker: FleetTracker,
}

impl SimulatedFleet {
    /// After a step: where the UAVs went, and the fleet to the link when it wants a frame
    /// (or when `force`d: the first and the last).
    pub fn after_step(&mut self, env: &Env, pilot: &dyn Pilot, force: bool) {
        if force || self.link.publish_due() {
            self.link.publish(self.tracker.frame(env, pilot));
        } else {
            self.tracker.observe(env);
        }
    }
}

/// Opens `--mavlink` for the fleet `env` flies, if it was given.
pub fn start_fleet(args: &FleetLinkArgs, env: &Env) -> anyhow::Result<Option<SimulatedFleet>> {
    let Some(address) = &args.mavlink else {
        return Ok(None);
    };
    let georef = env.terrain().georef_for("MAVLink vehicles")?;
    let link = FleetLink::start(address, args.mavlink_sysid_base, env.uav_count())?;
    eprintln!("MAVLink: {link}");
    Ok(Some(SimulatedFleet {
        tracker: FleetTracker::new(env, georef),
        link,
    }))
}

/// Keeps a loop at `factor` simulated seconds per wall-clock second.
pub struct Pacer {
    factor: f64,
    started: Instant,
    sim_start_s: f64,
}

impl Pacer {
    pub fn new(factor: f64, sim_start_s: f64) -> anyhow::Result<Pacer> {
        if !(factor.is_finite() && (0.1..=1000.0).contains(&factor)) {
            anyhow::bail!("--realtime {factor} is not 0.1-1000 simulated seconds a second");
        }
        Ok(Pacer {
            factor,
            started: Instant::now(),
            sim_start_s,
        })
    }

    /// Sleeps until wall time has caught up with simulated time `sim_s`.
    pub fn wait_for(&self, sim_s: f64) {
        let due = Duration::from_secs_f64(((sim_s - self.sim_start_s) / self.factor).max(0.0));
        let elapsed = self.started.elapsed();
        if due > elapsed {
            std::thread::sleep(due - elapsed);
        }
    }
}
