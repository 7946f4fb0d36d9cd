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
}

pub fn sim(args: SimBenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.envs >= 1, "--envs must be at least 1");
    anyhow::ensure!(args.steps >= 10, "--steps must be at least 10");
    let mission = crate::cli::mission::load_mission(&args.mission, |s| s.fleet.uavs = args.uavs)?;
    let threads = rayon::current_num_threads();

    let bar = super::progress(args.steps + args.steps / 4, "benchmarking");
    let all = run_batch(&mission, args.envs, args.steps, &|done| {
        bar.set_position(done)
    })?;
    let one_pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let one = one_pool.install(|| {
        run_batch(&mission, args.envs, args.steps / 4, &|done| {
            bar.set_position(args.steps + done)
        })
    })?;
    bar.finish_and_clear();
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
    Ok(())
}

/// Steps a batch with random actions redrawn every detection cycle; UAV-steps per second.
fn run_batch(
    mission: &Arc<Mission>,
    envs: usize,
    steps: u64,
    progress: &dyn Fn(u64),
) -> anyhow::Result<f64> {
    let mut batch = EnvBatch::new(mission.clone(), envs, 0);
    let uavs = mission.scenario.fleet.uavs;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut actions = vec![[0.0; 3]; envs * uavs];
    let start = Instant::now();
    for k in 0..steps {
        if k % 10 == 0 {
            for a in &mut actions {
                *a = [0; 3].map(|_| rng.random_range(-1.0..=1.0));
            }
            progress(k);
        }
        batch.step(&actions)?;
        batch.reset_finished();
    }
    Ok((steps * (envs * uavs) as u64) as f64 / start.elapsed().as_secs_f64())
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
