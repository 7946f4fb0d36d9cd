//! `terrasweep detect` and `terrasweep simulate`.

use crate::cli::{DetectArgs, MissionArgs, SimulateArgs, print_json};
use anyhow::Context;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use terrasweep_core::geometry::Point3;
use terrasweep_core::planner::{PilotChoice, PlannerKind, fly_watched};
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::bound::completion_bound;
use terrasweep_core::sim::{Env, EpisodeMetrics, Mission};
use terrasweep_core::terrain::TerrainSpec;
use terrasweep_core::trajectory::Trajectory;

/// The scenario named on the command line (or the paper's), with the overrides applied, and
/// the folder its relative DEM paths resolve against.
pub fn scenario_from(
    args: &MissionArgs,
    edit: impl FnOnce(&mut Scenario),
) -> anyhow::Result<(Scenario, PathBuf)> {
    let (mut scenario, base_dir) = match &args.scenario {
        Some(path) => (
            Scenario::load(path)?,
            path.parent().map(Path::to_path_buf).unwrap_or_default(),
        ),
        None => (Scenario::default(), PathBuf::from(".")),
    };
    if let Some(spec) = &args.terrain {
        // A DEM named on the command line is relative to the working directory.
        let spec = match spec {
            TerrainSpec::Dem { path, .. } => TerrainSpec::Dem {
                path: std::path::absolute(path).unwrap_or_else(|_| path.clone()),
                centre_lonlat: None,
            },
            other => other.clone(),
        };
        scenario = scenario.over_terrain(&spec.to_string());
    }
    // Area files resolve against the scenario's folder here, once, so a scenario handed on
    // (to a training, a worker) finds them from anywhere; those named on the command line
    // against the working directory.
    let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let area = &mut scenario.area;
    if !area.file.trim().is_empty() {
        area.file = absolute(&base_dir.join(&area.file)).display().to_string();
    }
    for f in &mut area.no_fly {
        *f = absolute(&base_dir.join(&*f)).display().to_string();
    }
    if let Some(file) = &args.area {
        area.file = absolute(file).display().to_string();
    }
    if !args.no_fly.is_empty() {
        area.no_fly = args
            .no_fly
            .iter()
            .map(|f| absolute(f).display().to_string())
            .collect();
    }
    if !args.fail.is_empty() {
        scenario.fleet.failures = args.fail.clone();
    }
    edit(&mut scenario);
    scenario.validate()?;
    Ok((scenario, base_dir))
}

pub fn load_mission(
    args: &MissionArgs,
    edit: impl FnOnce(&mut Scenario),
) -> anyhow::Result<Arc<Mission>> {
    let (scenario, base_dir) = scenario_from(args, edit)?;
    Ok(Arc::new(Mission::new(scenario, &base_dir)?))
}

#[derive(Serialize)]
struct DetectReport {
    quality: f64,
    cells: u32,
    too_far: u32,
    too_oblique: u32,
    occluded: u32,
    plot: [usize; 2],
    uav_m: Point3,
    ground_m: f64,
}

pub fn detect(args: DetectArgs) -> anyhow::Result<()> {
    let mission = load_mission(&args.mission, |_| {})?;
    let size = mission.scenario.terrain.size_m;
    for (name, v) in [("--x", args.x), ("--y", args.y)] {
        anyhow::ensure!(
            v.is_finite() && (0.0..=size).contains(&v),
            "{name} {v} is outside the task space: allowed 0 to {size}"
        );
    }
    anyhow::ensure!(
        args.height.is_finite() && (0.0..=10_000.0).contains(&args.height),
        "--height {} is out of range: allowed 0 to 10000 m above the ground",
        args.height
    );
    let env = Env::new(mission.clone());
    let ground_m = mission.terrain.elevation_m(args.x, args.y);
    let uav_m = Point3::new(args.x, args.y, ground_m + args.height);
    let plot = env.plot_grid().plot_at(args.x, args.y);
    let c = env.detector().evaluate(&mission.terrain, plot, uav_m);
    let report = DetectReport {
        quality: c.quality(),
        cells: c.cells,
        too_far: c.too_far,
        too_oblique: c.too_oblique,
        occluded: c.occluded,
        plot,
        uav_m,
        ground_m,
    };
    if args.json {
        return print_json(&report);
    }
    println!(
        "DP {:?} on {}: quality {:.4} ({} of {} cells; {} too far, {} too oblique, {} occluded)",
        plot,
        mission.terrain.name,
        report.quality,
        c.passed,
        c.cells,
        c.too_far,
        c.too_oblique,
        c.occluded
    );
    Ok(())
}

#[derive(Serialize)]
struct SimulateReport<'a> {
    #[serde(flatten)]
    metrics: &'a EpisodeMetrics,
    terrain: &'a str,
    planner: String,
    uavs: usize,
    seed: u64,
    /// The completion time no pilot can beat from this episode's start (`sim::bound`), and
    /// completion / bound - 1.
    bound_s: Option<f64>,
    gap_to_bound: Option<f64>,
    /// What the planner says of its planning (the route planner's search).
    planner_notes: Vec<String>,
}

/// Flies the mission with `planner` (what `args.planner` names, resolved by the binary).
pub fn simulate(args: SimulateArgs, planner: PilotChoice) -> anyhow::Result<()> {
    let mission = load_mission(&args.mission, |s| {
        if let Some(n) = args.uavs {
            s.fleet.uavs = n;
        }
        if let Some(seed) = args.seed {
            s.fleet.seed = seed;
        }
    })?;
    let mut env = Env::new(mission.clone());
    let bound = completion_bound(&env);
    // The route planner cannot plan a mission no pilot can complete: say why instead.
    if planner == PilotChoice::Planner(PlannerKind::Route)
        && let Some(why) = bound.shortfall(mission.scenario.time.end_s)
    {
        anyhow::bail!("the mission cannot be completed: {why}");
    }
    let mut pilot = planner.pilot(mission.scenario.fleet.seed);
    let mut trajectory = args
        .trajectory
        .as_ref()
        .map(|_| Trajectory::starting_at(&env));
    let mut fleet = super::link::start_fleet(&args.link, &env)?;
    let pace = args.realtime.or(fleet.as_ref().map(|_| 1.0));
    let pacer = pace
        .map(|factor| super::link::Pacer::new(factor, env.time_s()))
        .transpose()?;
    if let Some(f) = fleet.as_mut() {
        f.after_step(&env, pilot.as_ref(), true);
    }
    let bar = super::progress(env.end_step(), "simulating");
    fly_watched(&mut env, pilot.as_mut(), |env, pilot| {
        if let Some(t) = trajectory.as_mut() {
            t.record(env);
        }
        if let Some(p) = &pacer {
            p.wait_for(env.time_s());
        }
        if let Some(f) = fleet.as_mut() {
            f.after_step(env, pilot, env.is_done());
        }
        bar.set_position(env.step_index());
    });
    bar.finish_and_clear();
    if let (Some(path), Some(t)) = (&args.trajectory, trajectory) {
        terrasweep_core::io::write_atomically(path, t.to_csv().as_bytes())
            .with_context(|| format!("cannot write the trajectory to {}", path.display()))?;
    }
    let metrics = env.metrics();
    let gap = bound.gap(metrics.completion_or_end_s(mission.scenario.time.end_s));
    if args.json {
        return print_json(&SimulateReport {
            metrics: &metrics,
            terrain: &mission.terrain.name,
            planner: planner.to_string(),
            uavs: env.uav_count(),
            seed: env.seed(),
            bound_s: bound.bound_s,
            gap_to_bound: gap,
            planner_notes: pilot.notes(),
        });
    }
    print_summary(&env, &planner, &metrics);
    match (bound.bound_s, gap) {
        (Some(b), Some(g)) => println!(
            "  bound             {b:.0} s (completion {:+.1} % above it)",
            100.0 * g
        ),
        _ => {
            println!("  bound             none: no pilot completes this mission before time.end_s")
        }
    }
    for note in pilot.notes() {
        println!("  plan              {note}");
    }
    Ok(())
}

fn print_summary(env: &Env, planner: &PilotChoice, m: &EpisodeMetrics) {
    println!(
        "{} UAVs, {planner} planner, on {} (seed {})",
        env.uav_count(),
        env.terrain().name,
        env.seed()
    );
    let completion = match m.completion_time_s {
        Some(t) => format!("{t:.0} s"),
        None => "not reached".into(),
    };
    println!(
        "  coverage          {:.4} ({} of {} DPs sensed)",
        m.coverage, m.sensed_plots, m.surveyed_plots
    );
    println!("  completion time   {completion} ({} steps)", m.steps);
    println!("  reward per agent  {:.2}", m.reward_per_agent);
    let energy: Vec<String> = m.energy_j.iter().map(|e| format!("{:.0}", e)).collect();
    println!("  energy            {} J", energy.join(", "));
    println!(
        "  detections        {} ({} redundant), {} fly-outs, {} near events, {} collisions",
        m.detections, m.redundant, m.flyouts, m.near_events, m.collisions
    );
    if !env.mission().pads_m.is_empty() {
        let sorties: Vec<String> = m.sorties.iter().map(|n| n.to_string()).collect();
        println!("  sorties per UAV   {}", sorties.join(", "));
    }
    if env.mission().area.has_no_fly_zones() {
        println!(
            "  no-fly zones      {:.0} s inside (margin {} m)",
            m.nofly_violations_s,
            env.mission().area.margin_m
        );
    }
    let c = &m.comm;
    println!(
        "  communication     {} broadcasts sent, {} received; records {} delivered, {} relayed, {} lost",
        c.broadcasts_sent,
        c.broadcasts_received,
        c.records_delivered,
        c.records_relayed,
        c.records_lost
    );
}
