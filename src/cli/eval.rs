//! `terrasweep eval`: any pilot, a classical planner or a learned policy, flown over task spaces
//! for several episodes, and the lawnmower beside it on the same episodes (the same start seeds
//! over the same task spaces) with the paired differences. A classical planner runs in the
//! core binary; a policy in `terrasweep-full`.

use crate::cli::mission::scenario_from;
use crate::cli::{MissionArgs, PilotName, print_json};
use anyhow::Context;
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use terrasweep_core::planner::evaluation::{
    EVAL_SEED, EvalEpisode, EvalSummary, PairedDifference, fly_episodes, mission_over,
};
use terrasweep_core::planner::{PilotChoice, PilotTraining, PlannerKind};
use terrasweep_core::sim::Mission;
use terrasweep_core::terrain::fuji::TILE_COUNT;
use terrasweep_core::trajectory::Trajectory;

#[derive(Debug, Args)]
pub struct EvalArgs {
    #[arg(
        long,
        conflicts_with = "policy",
        required_unless_present = "policy",
        help = crate::cli::pilot::planner_help()
    )]
    pub planner: Option<PilotName>,
    /// The same as `--planner policy:DIR`.
    #[arg(long, value_name = "DIR")]
    pub policy: Option<PathBuf>,
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Fuji task spaces to fly (ignored with --terrain). Without it: the scenario's own
    /// terrain when --scenario names one, else 8 and 9 (the validation task spaces).
    #[arg(long, value_delimiter = ',')]
    pub tiles: Option<Vec<usize>>,
    /// Episodes per task space, each from new start positions. Where the starts are fixed
    /// (takeoff sites, or a start for every UAV) a deterministic planner flies one: every
    /// episode would be the same (it says so).
    #[arg(long, default_value_t = 5)]
    pub episodes: u64,
    /// Seed of the first episode's start positions (then +1 per episode).
    #[arg(long, default_value_t = EVAL_SEED)]
    pub seed: u64,
    /// Fly this many UAVs (the scenario's fleet otherwise). A policy trained with another
    /// fleet uses its actors in turn.
    #[arg(long)]
    pub uavs: Option<usize>,
    /// Fly a learned policy (or the frontier planner) without its autopilot's safety stop
    /// (which holds a step that would end next to another UAV): what the pilot itself does.
    #[arg(long)]
    pub no_safety_stop: bool,
    #[arg(long)]
    pub json: bool,
    /// Writes the pilot's flown trajectories here (one file per episode, `-TERRAIN-K` before
    /// the extension, when there are several).
    #[arg(long, value_name = "OUT.csv")]
    pub trajectory: Option<PathBuf>,
}

impl EvalArgs {
    /// Who flies: `--planner`, or `--policy DIR` as `policy:DIR`.
    pub fn pilot_name(&self) -> PilotName {
        match (&self.planner, &self.policy) {
            (Some(name), _) => name.clone(),
            (None, Some(dir)) => PilotName::policy(dir),
            // clap requires one of them; the lawnmower is what a bare `eval` would mean.
            (None, None) => PilotName::lawnmower(),
        }
    }
}

/// The lawnmower on the same episodes.
#[derive(Debug, Serialize)]
struct Baseline {
    tiles: Vec<EvalSummary>,
    overall: EvalSummary,
}

#[derive(Debug, Serialize)]
struct EvalReport {
    pilot: String,
    /// The policy's folder, for a learned pilot (and its training below).
    #[serde(skip_serializing_if = "Option::is_none")]
    policy: Option<String>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    training: Option<PilotTraining>,
    uavs: usize,
    safety_stop: bool,
    episodes: u64,
    seed: u64,
    tiles: Vec<EvalSummary>,
    overall: EvalSummary,
    #[serde(skip_serializing_if = "Option::is_none")]
    lawnmower: Option<Baseline>,
    /// Pilot minus lawnmower, per task space and then over all of them.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    paired_to_lawnmower: Vec<PairedDifference>,
}

pub fn eval(
    args: EvalArgs,
    pilot_of: &dyn Fn(&PilotName) -> anyhow::Result<PilotChoice>,
) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes >= 1, "--episodes must be at least 1");
    let name = args.pilot_name();
    anyhow::ensure!(
        !args.no_safety_stop || name.has_safety_stop(),
        "--no-safety-stop: {name} has no safety stop (only the autopilot of a learned policy \
         and of the frontier planner has one)"
    );
    let pilot = pilot_of(&name)?;
    let (scenario, base_dir) = scenario_from(&args.mission, |s| {
        if let Some(uavs) = args.uavs {
            s.fleet.uavs = uavs;
        }
        s.control.safety_stop = !args.no_safety_stop;
    })?;
    // None: the scenario's own terrain, as it says (its DEM relative to it, its centre); an
    // area places the task space itself.
    let has_area = !scenario.area.file.trim().is_empty();
    anyhow::ensure!(
        !(has_area && args.tiles.is_some()),
        "--tiles: a survey area places the task space itself; give one or the other"
    );
    let fuji_tiles = match (&args.mission.terrain, &args.tiles, &args.mission.scenario) {
        _ if has_area => None,
        (Some(_), _, _) | (None, None, Some(_)) => None,
        (None, Some(tiles), _) => Some(tiles.clone()),
        (None, None, None) => Some(vec![8, 9]),
    };
    let terrains: Vec<String> = match &fuji_tiles {
        None => vec![scenario.terrain.source.clone()],
        Some(tiles) => {
            for &t in tiles {
                anyhow::ensure!(
                    t < TILE_COUNT,
                    "--tiles {t}: the Fuji task spaces are 0-{}",
                    TILE_COUNT - 1
                );
            }
            tiles.iter().map(|t| format!("fuji:{t}")).collect()
        }
    };
    let lawnmower = PilotChoice::Planner(PlannerKind::Lawnmower);
    let with_baseline = pilot != lawnmower;
    let end_s = scenario.time.end_s;
    // Fixed starts: the seeds change nothing a deterministic planner sees.
    let fixed_starts =
        !scenario.fleet.takeoff.is_empty() || scenario.fleet.starts.len() >= scenario.fleet.uavs;
    let deterministic = matches!(&pilot, PilotChoice::Planner(k) if *k != PlannerKind::Random);
    let episodes = if fixed_starts && deterministic && args.episodes > 1 {
        eprintln!(
            "note: the starts are fixed ({}) and {pilot} is deterministic: 1 distinct episode \
             per terrain, flown once instead of {} (no interval)",
            if scenario.fleet.takeoff.is_empty() {
                "[fleet] starts"
            } else {
                "takeoff sites"
            },
            args.episodes
        );
        1
    } else {
        args.episodes
    };
    let total = terrains.len() as u64 * episodes;
    let bar = crate::cli::progress(total, "evaluating");
    let (mut tiles, mut baseline_tiles, mut paired) = (Vec::new(), Vec::new(), Vec::new());
    let mut k = 0;
    for terrain in &terrains {
        let mission = if fuji_tiles.is_none() {
            Arc::new(Mission::new(scenario.clone(), &base_dir)?)
        } else {
            mission_over(&scenario, terrain, &base_dir)?
        };
        let record = args.trajectory.is_some();
        // The lawnmower flies beside the pilot, on the other core.
        let (flown, baseline) = std::thread::scope(|scope| {
            let baseline = with_baseline.then(|| {
                scope.spawn(|| {
                    fly_episodes(
                        &mission,
                        &lawnmower,
                        episodes,
                        args.seed,
                        false,
                        &mut |_| {},
                    )
                })
            });
            let flown = fly_episodes(&mission, &pilot, episodes, args.seed, record, &mut |_| {
                k += 1;
                bar.set_position(k);
            });
            (flown, baseline.map(|b| b.join()))
        });
        let mut runs = Vec::new();
        for (e, (run, trajectory)) in flown.into_iter().enumerate() {
            if let (Some(path), Some(t)) = (&args.trajectory, trajectory) {
                write_trajectory(path, total, terrain, e as u64, &t)?;
            }
            runs.push(run);
        }
        let summary = EvalSummary::of(mission.terrain.name.clone(), runs, end_s);
        if let Some(baseline) = baseline {
            let runs: Vec<EvalEpisode> = baseline
                .map_err(|_| anyhow::anyhow!("the lawnmower's evaluation thread panicked"))?
                .into_iter()
                .map(|(r, _)| r)
                .collect();
            let b = EvalSummary::of(mission.terrain.name.clone(), runs, end_s);
            // One episode has no interval: no paired difference to print as one.
            if episodes > 1 {
                paired.extend(PairedDifference::of(&summary, &b, "lawnmower", end_s));
            }
            baseline_tiles.push(b);
        }
        tiles.push(summary);
    }
    bar.finish_and_clear();
    let mut overall = EvalSummary::over_tiles(&tiles, end_s);
    let lawnmower = with_baseline.then(|| {
        let mut b = EvalSummary::over_tiles(&baseline_tiles, end_s);
        if overall.runs.len() > 1 {
            paired.extend(PairedDifference::of(&overall, &b, "lawnmower", end_s));
        }
        b.runs.clear();
        Baseline {
            tiles: baseline_tiles,
            overall: b,
        }
    });
    overall.runs.clear();
    let report = EvalReport {
        pilot: pilot.to_string(),
        policy: name.policy_dir().map(|d| d.display().to_string()),
        training: pilot.training(),
        uavs: scenario.fleet.uavs,
        safety_stop: !args.no_safety_stop,
        episodes,
        seed: args.seed,
        tiles,
        overall,
        lawnmower,
        paired_to_lawnmower: paired,
    };
    if args.json {
        return print_json(&report);
    }
    print_report(&report);
    Ok(())
}

fn print_report(report: &EvalReport) {
    let trained = match &report.training {
        Some(t) => format!(
            " ({}, {} episodes trained)",
            t.algorithm, t.episodes_trained
        ),
        None => String::new(),
    };
    let stop = if report.safety_stop {
        ""
    } else {
        ", without the safety stop"
    };
    println!(
        "{}{trained}: {} UAVs{stop}, {} episodes per terrain from seed {}",
        report.pilot, report.uavs, report.episodes, report.seed
    );
    let print_summaries = |tiles: &[EvalSummary], overall: &EvalSummary| {
        for t in tiles.iter().chain(std::iter::once(overall)) {
            let bound = match (t.bound_s, t.gap_to_bound) {
                (Some(b), Some(g)) => format!(" (bound {b:.0} s, {:+.1} %)", 100.0 * g),
                _ => String::new(),
            };
            println!(
                "  {:<14} coverage {:.3} (min {:.3}), completion {:.0} s{bound} (max {:.0} s, {}/{} \
                 reached M_th), {:.1} kJ per UAV, reward {:.1}, {:.1} redundant, {} near \
                 events, {} collisions, {} fly-outs, {:.0} s in no-fly zones",
                t.terrain,
                t.coverage,
                t.min_coverage,
                t.completion_time_s,
                t.max_completion_time_s,
                t.completed,
                t.episodes,
                t.energy_per_uav_j / 1000.0,
                t.reward_per_agent,
                t.redundant_detections,
                t.near_events,
                t.collisions,
                t.flyouts,
                t.nofly_violations_s
            );
        }
    };
    print_summaries(&report.tiles, &report.overall);
    if let Some(b) = &report.lawnmower {
        println!("lawnmower on the same episodes");
        print_summaries(&b.tiles, &b.overall);
        if !report.paired_to_lawnmower.is_empty() {
            println!(
                "{} minus lawnmower, per episode (mean [95 % bootstrap interval])",
                report.pilot
            );
        }
        for d in &report.paired_to_lawnmower {
            println!(
                "  {:<14} completion {:.1} s, energy {:.2} kJ per UAV; episodes only the pilot \
                 completed: {}, only the lawnmower: {}",
                d.terrain,
                d.completion_time_s,
                d.energy_per_uav_j.scaled(1e-3),
                d.only_pilot_completed,
                d.only_baseline_completed
            );
        }
    }
}

fn write_trajectory(
    path: &Path,
    total: u64,
    terrain: &str,
    episode: u64,
    trajectory: &Trajectory,
) -> anyhow::Result<()> {
    let path = if total == 1 {
        path.to_path_buf()
    } else {
        numbered(path, &terrain.replace([':', '/'], ""), episode)
    };
    terrasweep_core::io::write_atomically(&path, trajectory.to_csv().as_bytes())
        .with_context(|| format!("cannot write the trajectory to {}", path.display()))
}

/// `dir/name.csv` -> `dir/name-TAG-K.csv`.
fn numbered(path: &Path, tag: &str, k: u64) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    path.with_file_name(format!("{stem}-{tag}-{k}{ext}"))
}
