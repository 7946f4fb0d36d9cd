//! The route planner's instance for one episode of the paper's square, as JSON on standard
//! output, for `scripts/vrp-compare` (issue 34: vrp-core measured against the planner's own
//! search): every surveyed DP with the coverage a detection there adds (its best quality), the
//! cycles between DPs and each UAV's first detection step over each, as the planner counts
//! them, and the makespan the planner's search counts for its plain candidate (no margin).
//!
//! `cargo run --release -p terrasweep-core --example route_instance -- TILE SEED`

use std::path::Path;
use std::sync::Arc;
use terrasweep_core::planner::route::model::Model;
use terrasweep_core::planner::route::plan_from;
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::{Env, Mission};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let tile: usize = args.next().unwrap_or_else(|| "8".into()).parse()?;
    let seed: u64 = args.next().unwrap_or_else(|| "1000000".into()).parse()?;
    let mut s = Scenario::default();
    s.terrain.source = format!("fuji:{tile}");
    let mission = Arc::new(Mission::new(s.clone(), Path::new("."))?);
    let env = Env::with_seed(mission.clone(), seed);
    let fleet: Vec<usize> = (0..env.uav_count()).collect();
    let model = Model::new(&env, &fleet);
    let plots = env.plot_grid();
    let dps: Vec<[usize; 2]> = plots
        .plots()
        .filter(|&p| mission.surveyed_plots()[plots.index(p)])
        .collect();
    let gains: Vec<f64> = dps
        .iter()
        .map(|&p| mission.best_qualities()[plots.index(p)])
        .collect();
    let cycles: Vec<Vec<u64>> = dps
        .iter()
        .map(|&a| dps.iter().map(|&b| model.cycles_between(a, b)).collect())
        .collect();
    let arrive_steps: Vec<Vec<u64>> = model
        .vehicles
        .iter()
        .map(|v| dps.iter().map(|&p| model.arrival_step(v, p)).collect())
        .collect();
    let plan = plan_from(&env, false).ok_or("the route planner has no plan for this episode")?;
    let out = serde_json::json!({
        "tile": tile,
        "seed": seed,
        "step_s": s.time.step_s,
        "cycle_steps": env.detection_every(),
        "needed": s.detection.coverage_threshold * mission.surveyed_count() as f64,
        "dps": dps,
        "gains": gains,
        "cycles": cycles,
        "arrive_steps": arrive_steps,
        "route_planned_makespan_s": plan.report.planned_makespan_s,
        "route_evaluations": plan.report.evaluations,
    });
    println!("{out}");
    Ok(())
}
