//! `terrasweep bench sim`: simulator throughput and the cost of one exact DP evaluation.

use crate::cli::print_json;
use clap::Args;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;
use terrasweep_core::geometry::Point3;
use terrasweep_core::sim::Env;
use terrasweep_core::sim::Mission;
use terrasweep_core::sim::batch::EnvBatch;

#[derive(Debug, Args)]
pub struct SimBenchArgs {
    /// The mission (the paper's on Fuji task space 0 without one; `--area` for a survey area,
    /// e.g. scenarios/areas/fuji-10km.geojson, 10,000 DPs).
    #[command(flatten)]
    pub mission: crate::cli::MissionArgs,
    /// UAVs per environment.
    #[arg(long, default_value_t = 4)]
    pub uavs: usize,
    /// Environments stepped together.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Steps per environment in the all-threads run (the one-thread run does a quarter).
    #[arg(long, default_value_t = 4000)]
    pub steps: u64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct SimBench {
    pub uav_steps_per_s: f64,
    pub uav_steps_per_s_1thread: f64,
    pub dp_eval_us: f64,
    pub threads: usize,
    pub uavs: usize,
    pub envs: usize,
    pub steps: u64,
    pub terrain: String,
    /// DPs in the task space, and those surveyed (inside the area, outside the zones).
    pub plots: usize,
    pub surveyed_plots: usize,
    /// Where a step's time goes, part by part (`sim::timing`), on one thread with the lap
    /// clock on; the safety stop is the pilots' (`sim::control`), not in this workload of
    /// random actions.
    pub parts: Vec<PartShare>,
    /// The one-thread rate the parts were timed at (the clock's reads cost some).
    pub timed_uav_steps_per_s_1thread: f64,
    /// What the workload met in the timed run, by the episodes' own metrics (issue 37: an
    /// area's bench covers its zones and sorties): the mission's no-fly zones, the UAV-steps
    /// ended inside one, and the sorties begun after a battery swap.
    pub no_fly_zones: usize,
    pub uav_steps_in_zones: u64,
    pub sorties_after_swaps: u64,
}

/// One part of a step: its time per UAV-step and its share of the step.
#[derive(Debug, Serialize)]
pub struct PartShare {
    pub part: terrasweep_core::sim::timing::StepPart,
    pub ns_per_uav_step: f64,
    pub share: f64,
}

pub fn sim(args: SimBenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.envs >= 1, "--envs must be at least 1");
    anyhow::ensure!(args.steps >= 10, "--steps must be at least 10");
    let mission = crate::cli::mission::load_mission(&args.mission, |s| s.fleet.uavs = args.uavs)?;
    let threads = rayon::current_num_threads();

    let bar = super::progress(args.steps + args.steps / 2, "benchmarking");
    let (all, _, _) = run_batch(&mission, args.envs, args.steps, false, &|done| {
        bar.set_position(done)
    })?;
    let one_pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let (one, _, _) = one_pool.install(|| {
        run_batch(&mission, args.envs, args.steps / 4, false, &|done| {
            bar.set_position(args.steps + done)
        })
    })?;
    let (timed, times, met) = one_pool.install(|| {
        run_batch(&mission, args.envs, args.steps / 4, true, &|done| {
            bar.set_position(args.steps + args.steps / 4 + done)
        })
    })?;
    bar.finish_and_clear();
    let uav_steps = (args.steps / 4 * (args.envs * args.uavs) as u64) as f64;
    let total_s = times.total_s().max(f64::MIN_POSITIVE);
    let parts: Vec<PartShare> = terrasweep_core::sim::timing::StepPart::ALL
        .into_iter()
        .map(|part| PartShare {
            part,
            ns_per_uav_step: times.of(part) * 1e9 / uav_steps,
            share: times.of(part) / total_s,
        })
        .collect();
    let dp_eval_us = dp_eval_us(&mission);

    let report = SimBench {
        uav_steps_per_s: all,
        uav_steps_per_s_1thread: one,
        dp_eval_us,
        threads,
        uavs: args.uavs,
        envs: args.envs,
        steps: args.steps,
        terrain: mission.terrain.name.clone(),
        plots: mission.surveyed_plots().len(),
        surveyed_plots: mission.surveyed_count(),
        parts,
        timed_uav_steps_per_s_1thread: timed,
        no_fly_zones: mission.area.no_fly.len(),
        uav_steps_in_zones: met.uav_steps_in_zones,
        sorties_after_swaps: met.sorties_after_swaps,
    };
    if args.json {
        return print_json(&report);
    }
    println!(
        "{} envs x {} UAVs on {} ({} DPs, {} surveyed), random actions, all models on",
        args.envs, args.uavs, report.terrain, report.plots, report.surveyed_plots
    );
    println!(
        "  {threads} threads  {:>12.0} UAV-steps/s",
        report.uav_steps_per_s
    );
    println!(
        "  1 thread   {:>12.0} UAV-steps/s",
        report.uav_steps_per_s_1thread
    );
    println!(
        "  exact DP evaluation ({} cells): {:.2} us",
        100 * 100,
        report.dp_eval_us
    );
    println!(
        "  a step's parts, one thread, timed ({:.0} UAV-steps/s with the clock on):",
        report.timed_uav_steps_per_s_1thread
    );
    for p in &report.parts {
        println!(
            "    {:<20} {:>8.0} ns per UAV-step  {:>5.1} %",
            serde_json::to_value(p.part)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            p.ns_per_uav_step,
            100.0 * p.share
        );
    }
    println!("    (the safety stop is the pilots': not in this workload of random actions)");
    println!(
        "  met in the timed run: {} no-fly zones ({} UAV-steps inside), {} sorties after swaps",
        report.no_fly_zones, report.uav_steps_in_zones, report.sorties_after_swaps
    );
    Ok(())
}

/// What a timed run's workload met (the untimed runs count nothing).
#[derive(Debug, Default)]
struct Met {
    uav_steps_in_zones: u64,
    sorties_after_swaps: u64,
}

/// Steps a batch with random actions redrawn every detection cycle: UAV-steps per second, and
/// the time of each part of the steps and what the workload met when `timed`.
fn run_batch(
    mission: &Arc<Mission>,
    envs: usize,
    steps: u64,
    timed: bool,
    progress: &dyn Fn(u64),
) -> anyhow::Result<(f64, terrasweep_core::sim::timing::PartTimes, Met)> {
    let mut batch = EnvBatch::new(mission.clone(), envs, 0);
    for env in batch.envs_mut() {
        env.time_parts(timed);
    }
    let uavs = mission.scenario.fleet.uavs;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut actions = vec![[0.0; 3]; envs * uavs];
    let mut met = Met::default();
    let step_s = mission.scenario.time.step_s;
    let mut count = |m: &terrasweep_core::sim::metrics::EpisodeMetrics| {
        met.uav_steps_in_zones += (m.nofly_violations_s / step_s).round() as u64;
        met.sorties_after_swaps += m
            .sorties
            .iter()
            .map(|&k| u64::from(k.saturating_sub(1)))
            .sum::<u64>();
    };
    let start = Instant::now();
    for k in 0..steps {
        if k % 10 == 0 {
            for a in &mut actions {
                *a = [0; 3].map(|_| rng.random_range(-1.0..=1.0));
            }
            progress(k);
        }
        batch.step(&actions)?;
        if timed {
            batch.finished().iter().for_each(|f| count(&f.metrics));
        }
        batch.reset_finished();
    }
    let rate = (steps * (envs * uavs) as u64) as f64 / start.elapsed().as_secs_f64();
    let mut times = terrasweep_core::sim::timing::PartTimes::default();
    for env in batch.envs() {
        times.add(&env.part_times());
        if timed {
            count(&env.metrics());
        }
    }
    Ok((rate, times, met))
}

/// Mean time of one exact DP evaluation at random positions over the mission's terrain.
fn dp_eval_us(mission: &Arc<Mission>) -> f64 {
    const EVALUATIONS: usize = 20_000;
    let env = Env::new(mission.clone());
    let size = mission.scenario.terrain.size_m;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let probes: Vec<([usize; 2], Point3)> = (0..EVALUATIONS)
        .map(|_| {
            let (x, y) = (rng.random_range(0.0..size), rng.random_range(0.0..size));
            let h = rng.random_range(50.0..=100.0);
            let plot = env.plot_grid().plot_at(x, y);
            (
                plot,
                Point3::new(x, y, mission.terrain.elevation_m(x, y) + h),
            )
        })
        .collect();
    let mut passed = 0u64;
    let start = Instant::now();
    for (plot, uav) in &probes {
        passed += env
            .detector()
            .evaluate(&mission.terrain, *plot, *uav)
            .passed as u64;
    }
    let elapsed = start.elapsed();
    std::hint::black_box(passed);
    elapsed.as_secs_f64() * 1e6 / EVALUATIONS as f64
}

#[derive(Debug, Args)]
pub struct MavlinkBenchArgs {
    /// The mission flown (the paper's without one).
    #[command(flatten)]
    pub mission: crate::cli::MissionArgs,
    #[arg(long, default_value_t = 15)]
    pub uavs: usize,
    /// Simulated seconds per wall-clock second (the soak's 100).
    #[arg(long, default_value_t = 100.0)]
    pub speed: f64,
    /// Frames per wall-clock second: the app offers the link a frame per frame drawn (it takes
    /// one every 100 ms at most).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Wall-clock seconds measured.
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct MavlinkBench {
    uavs: usize,
    wall_s: f64,
    speed: f64,
    fps: f64,
    /// The link thread's CPU seconds per wall-clock second (1 = a whole core).
    link_thread_core_share: f64,
    /// Recording each step and making and handing over the frames, on the simulator's thread,
    /// per wall second.
    frames_core_share: f64,
    /// Both: what the telemetry costs the app.
    telemetry_core_share: f64,
    messages_per_s: f64,
    /// GLOBAL_POSITION_INT per vehicle per wall-clock second, as the listener counted them.
    position_hz_per_vehicle: f64,
    heartbeat_hz_per_vehicle: f64,
}

/// Flies the mission paced at `--speed`, hands the fleet to a MAVLink link once a frame, and
/// measures the CPU that costs against a listener on loopback that counts what arrives.
pub fn mavlink(args: MavlinkBenchArgs) -> anyhow::Result<()> {
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    use terrasweep_mavlink::fleet::{FleetLink, FleetTracker, thread_cpu_ns};
    let mission = crate::cli::mission::load_mission(&args.mission, |s| s.fleet.uavs = args.uavs)?;
    let sink = std::net::UdpSocket::bind("127.0.0.1:0")?;
    sink.set_read_timeout(Some(std::time::Duration::from_millis(100)))?;
    let address: terrasweep_mavlink::LinkAddress =
        format!("udpout:{}", sink.local_addr()?).parse()?;
    let stop = Arc::new(AtomicBool::new(false));
    let (positions, heartbeats, total) = (
        Arc::new(AtomicU64::new(0)),
        Arc::new(AtomicU64::new(0)),
        Arc::new(AtomicU64::new(0)),
    );
    let listener = {
        let (stop, positions, heartbeats, total) = (
            stop.clone(),
            positions.clone(),
            heartbeats.clone(),
            total.clone(),
        );
        std::thread::spawn(move || {
            let mut buf = [0u8; 512];
            while !stop.load(Ordering::Relaxed) {
                // One MAVLink 2 frame per datagram; its message id is bytes 7-9.
                if let Ok(n) = sink.recv(&mut buf)
                    && n >= 10
                    && buf[0] == 0xFD
                {
                    total.fetch_add(1, Ordering::Relaxed);
                    match u32::from_le_bytes([buf[7], buf[8], buf[9], 0]) {
                        0 => heartbeats.fetch_add(1, Ordering::Relaxed),
                        33 => positions.fetch_add(1, Ordering::Relaxed),
                        _ => 0,
                    };
                }
            }
        })
    };
    let mut env = Env::new(mission.clone());
    let georef = env.terrain().georef_for("MAVLink vehicles")?.clone();
    let mut pilot = terrasweep_core::planner::PlannerKind::Lawnmower.pilot(0);
    pilot.reset(&env);
    let mut tracker = FleetTracker::new(&env, &georef);
    let link = FleetLink::start(&address, 1, env.uav_count())?;
    let counters = link.counters.clone();
    let mut actions = vec![[0.0; 3]; env.uav_count()];
    let mut flown_s = 0.0;
    let started = Instant::now();
    let mut frames_cpu_ns = 0u64;
    let mut next_frame_s = 0.0;
    while started.elapsed().as_secs_f64() < args.seconds {
        let wall_s = started.elapsed().as_secs_f64();
        // The simulator catches up with the pace, as the app's fixed clock does; a finished
        // episode starts again.
        while flown_s + env.time_s() < wall_s * args.speed {
            if env.is_done() {
                flown_s += env.time_s();
                env.reset(env.seed() + 1);
                pilot.reset(&env);
                tracker = FleetTracker::new(&env, &georef);
            }
            terrasweep_core::planner::step(&mut env, pilot.as_mut(), &mut actions)?;
            // As the app does: where the UAVs went after every step, a frame when one is due.
            let t0 = thread_cpu_ns();
            tracker.observe(&env);
            frames_cpu_ns += thread_cpu_ns().saturating_sub(t0);
        }
        let t0 = thread_cpu_ns();
        if link.publish_due() {
            link.publish(tracker.frame(&env, pilot.as_ref()));
        }
        frames_cpu_ns += thread_cpu_ns().saturating_sub(t0);
        next_frame_s += 1.0 / args.fps;
        let ahead = next_frame_s - started.elapsed().as_secs_f64();
        if ahead > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
        }
    }
    drop(link);
    let wall_s = started.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    let _ = listener.join();
    let link_s = counters.thread_cpu_ns.load(Ordering::Relaxed) as f64 * 1e-9;
    let frames_s = frames_cpu_ns as f64 * 1e-9;
    let n = env.uav_count() as f64;
    let report = MavlinkBench {
        uavs: env.uav_count(),
        wall_s,
        speed: args.speed,
        fps: args.fps,
        link_thread_core_share: link_s / wall_s,
        frames_core_share: frames_s / wall_s,
        telemetry_core_share: (link_s + frames_s) / wall_s,
        messages_per_s: total.load(Ordering::Relaxed) as f64 / wall_s,
        position_hz_per_vehicle: positions.load(Ordering::Relaxed) as f64 / wall_s / n,
        heartbeat_hz_per_vehicle: heartbeats.load(Ordering::Relaxed) as f64 / wall_s / n,
    };
    if args.json {
        return print_json(&report);
    }
    println!(
        "{} UAVs at {}x, {:.0} s: telemetry {:.2} % of a core (link thread {:.2} %, frames \
         {:.2} %); {:.0} messages/s, {:.1} Hz positions and {:.1} Hz heartbeats per vehicle",
        report.uavs,
        report.speed,
        report.wall_s,
        100.0 * report.telemetry_core_share,
        100.0 * report.link_thread_core_share,
        100.0 * report.frames_core_share,
        report.messages_per_s,
        report.position_hz_per_vehicle,
        report.heartbeat_hz_per_vehicle
    );
    Ok(())
}
