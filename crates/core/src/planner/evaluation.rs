//! Flying a pilot over task spaces for several episodes and summarising what it did (M1-M3 per
//! task space and overall): `terrasweep eval` and the experiments' tables.

use crate::planner::{PilotChoice, fly};
use crate::scenario::Scenario;
use crate::sim::bound::{CompletionBound, completion_bound};
use crate::sim::energy::EnergyTerms;
use crate::sim::{Env, EpisodeMetrics};
use crate::sim::{Mission, MissionError};
use crate::stats::Interval;
use crate::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// One evaluation episode.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalEpisode {
    pub seed: u64,
    /// The completion time no pilot can beat from this episode's start (`sim::bound`); None
    /// where no pilot can complete it before T_end.
    #[serde(default)]
    pub bound_s: Option<f64>,
    /// completion / bound - 1 (T_end where M_th was not reached).
    #[serde(default)]
    pub gap_to_bound: Option<f64>,
    #[serde(flatten)]
    pub metrics: EpisodeMetrics,
}

impl EvalEpisode {
    /// The episode flown from `seed`, beside the bound of its start.
    pub fn new(seed: u64, bound: &CompletionBound, metrics: EpisodeMetrics, end_s: f64) -> Self {
        EvalEpisode {
            seed,
            bound_s: bound.bound_s,
            gap_to_bound: bound.gap(metrics.completion_or_end_s(end_s)),
            metrics,
        }
    }
}

/// Per task space and overall.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalSummary {
    pub terrain: String,
    pub episodes: usize,
    /// Mean M2.
    pub coverage: f64,
    pub min_coverage: f64,
    /// Mean M3, with T_end for an episode that did not reach M_th.
    pub completion_time_s: f64,
    /// The mean of the episodes' bounds (`sim::bound`: no pilot completes sooner); None
    /// where an episode has none (or older results without it).
    #[serde(default)]
    pub bound_s: Option<f64>,
    /// Mean M3 / mean bound - 1: how far above what the mission allows.
    #[serde(default)]
    pub gap_to_bound: Option<f64>,
    pub max_completion_time_s: f64,
    /// M3's mean with its 95 % bootstrap interval over the episodes (None for none).
    #[serde(default)]
    pub completion_time_interval_s: Option<Interval>,
    /// Episodes that reached M_th.
    pub completed: usize,
    /// Mean M1.
    pub reward_per_agent: f64,
    /// Mean over the episodes of the energy a UAV used (the fleet's mean).
    #[serde(default)]
    pub energy_per_uav_j: f64,
    /// The same energy term by term (`sim::energy::EnergyTerms`): where it went.
    #[serde(default)]
    pub energy_terms_per_uav_j: EnergyTerms,
    /// Mean per episode: detections of a DP already sensed to Q_th.
    #[serde(default)]
    pub redundant_detections: f64,
    pub flyouts: u64,
    /// Steps a UAV spent within the safety distance of another, all episodes together.
    #[serde(default)]
    pub near_events: u64,
    pub collisions: u64,
    /// Seconds UAVs spent inside no-fly zones, all episodes together.
    #[serde(default)]
    pub nofly_violations_s: f64,
    /// Mean per episode: detection records that reached the base station (directly or
    /// relayed), and those lost.
    #[serde(default)]
    pub records_delivered: f64,
    #[serde(default)]
    pub records_lost: f64,
    /// Mean over the episodes that delivered any record of their mean latency.
    #[serde(default)]
    pub record_latency_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub runs: Vec<EvalEpisode>,
}

impl EvalSummary {
    pub fn of(terrain: String, runs: Vec<EvalEpisode>, end_s: f64) -> EvalSummary {
        let n = runs.len().max(1) as f64;
        let mean = |f: &dyn Fn(&EpisodeMetrics) -> f64| {
            runs.iter().map(|r| f(&r.metrics)).sum::<f64>() / n
        };
        let times: Vec<f64> = runs
            .iter()
            .map(|r| r.metrics.completion_or_end_s(end_s))
            .collect();
        let latencies: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.metrics.record_latency_mean_s)
            .collect();
        let bounds: Option<Vec<f64>> = runs.iter().map(|r| r.bound_s).collect();
        let bound_s = bounds
            .filter(|b| !b.is_empty())
            .map(|b| b.iter().sum::<f64>() / b.len() as f64);
        let completion_time_s = times.iter().sum::<f64>() / n;
        EvalSummary {
            terrain,
            episodes: runs.len(),
            bound_s,
            gap_to_bound: bound_s
                .filter(|&b| b > 0.0)
                .map(|b| completion_time_s / b - 1.0),
            coverage: mean(&|m| m.coverage),
            min_coverage: runs
                .iter()
                .map(|r| r.metrics.coverage)
                .fold(f64::INFINITY, f64::min),
            completion_time_s,
            max_completion_time_s: times.iter().copied().fold(0.0, f64::max),
            // One episode has no interval (a zero-width one would claim a certainty).
            completion_time_interval_s: (times.len() > 1).then(|| Interval::of(&times)).flatten(),
            completed: runs
                .iter()
                .filter(|r| r.metrics.completion_time_s.is_some())
                .count(),
            reward_per_agent: mean(&|m| m.reward_per_agent),
            energy_per_uav_j: mean(&EpisodeMetrics::energy_per_uav_j),
            energy_terms_per_uav_j: {
                let mut terms = EnergyTerms::default();
                for r in &runs {
                    terms.scaled_add(&r.metrics.energy_terms_j, 1.0 / n);
                }
                terms
            },
            redundant_detections: mean(&|m| m.redundant as f64),
            flyouts: runs.iter().map(|r| r.metrics.flyouts).sum(),
            near_events: runs.iter().map(|r| r.metrics.near_events).sum(),
            collisions: runs.iter().map(|r| r.metrics.collisions).sum(),
            nofly_violations_s: runs.iter().map(|r| r.metrics.nofly_violations_s).sum(),
            records_delivered: mean(&|m| {
                (m.comm.records_delivered + m.comm.records_relayed) as f64
            }),
            records_lost: mean(&|m| m.comm.records_lost as f64),
            record_latency_s: (!latencies.is_empty())
                .then(|| latencies.iter().sum::<f64>() / latencies.len() as f64),
            runs,
        }
    }

    /// Over all of `tiles` ("all"), from their episodes, which it keeps.
    pub fn over_tiles(tiles: &[EvalSummary], end_s: f64) -> EvalSummary {
        let runs = tiles.iter().flat_map(|t| t.runs.iter().cloned()).collect();
        EvalSummary::of("all".into(), runs, end_s)
    }
}

/// One pilot against a baseline on the same episodes (the same start seeds over the same task
/// spaces): the mean of the per-episode differences, pilot minus baseline, with their 95 %
/// bootstrap intervals. Below zero over the whole interval: the pilot is faster (or uses less).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PairedDifference {
    pub terrain: String,
    pub baseline: String,
    pub episodes: usize,
    /// M3 (T_end where M_th was not reached).
    pub completion_time_s: Interval,
    pub energy_per_uav_j: Interval,
    /// Episodes the pilot reached M_th in where the baseline did not, and the other way round.
    pub only_pilot_completed: usize,
    pub only_baseline_completed: usize,
}

impl PairedDifference {
    /// Pairs the runs by seed; None unless both flew the same seeds (and at least one).
    pub fn of(
        pilot: &EvalSummary,
        baseline: &EvalSummary,
        baseline_name: &str,
        end_s: f64,
    ) -> Option<PairedDifference> {
        let seeds = |s: &EvalSummary| s.runs.iter().map(|r| r.seed).collect::<Vec<_>>();
        (seeds(pilot) == seeds(baseline)).then_some(())?;
        let of = |s: &EvalSummary, f: &dyn Fn(&EpisodeMetrics) -> f64| {
            s.runs.iter().map(|r| f(&r.metrics)).collect::<Vec<f64>>()
        };
        let time = |m: &EpisodeMetrics| m.completion_or_end_s(end_s);
        let both = pilot.runs.iter().zip(&baseline.runs);
        let done = |r: &EvalEpisode| r.metrics.completion_time_s.is_some();
        Some(PairedDifference {
            terrain: pilot.terrain.clone(),
            baseline: baseline_name.to_string(),
            episodes: pilot.runs.len(),
            completion_time_s: Interval::of_paired(&of(pilot, &time), &of(baseline, &time))?,
            energy_per_uav_j: Interval::of_paired(
                &of(pilot, &EpisodeMetrics::energy_per_uav_j),
                &of(baseline, &EpisodeMetrics::energy_per_uav_j),
            )?,
            only_pilot_completed: both.clone().filter(|(p, b)| done(p) && !done(b)).count(),
            only_baseline_completed: both.filter(|(p, b)| !done(p) && done(b)).count(),
        })
    }
}

/// The start seed of the first held-out episode (then +1 per episode), for `eval` and the
/// experiments alike, so their figures are of the same start positions.
pub const EVAL_SEED: u64 = 1_000_000;

/// The mission of `scenario` over `terrain` (`fuji:N` task spaces keep their own centre).
pub fn mission_over(
    scenario: &Scenario,
    terrain: &str,
    base_dir: &Path,
) -> Result<Arc<Mission>, MissionError> {
    let s = scenario.clone().over_terrain(terrain);
    Ok(Arc::new(Mission::new(s, base_dir)?))
}

/// `episodes` episodes of `pilot` on `mission`, start positions from seeds `seed`, `seed + 1`,
/// ...; with `record`, each episode's trajectory too. `done(k)` after episode k.
pub fn fly_episodes(
    mission: &Arc<Mission>,
    pilot: &PilotChoice,
    episodes: u64,
    seed: u64,
    record: bool,
    done: &mut dyn FnMut(u64),
) -> Vec<(EvalEpisode, Option<Trajectory>)> {
    (0..episodes)
        .map(|e| {
            let seed = seed.wrapping_add(e);
            let mut env = Env::with_seed(mission.clone(), seed);
            let bound = completion_bound(&env);
            let mut p = pilot.pilot(seed);
            let mut trajectory = record.then(|| Trajectory::starting_at(&env));
            fly(&mut env, p.as_mut(), |env| {
                if let Some(t) = trajectory.as_mut() {
                    t.record(env);
                }
            });
            done(e);
            let end_s = mission.scenario.time.end_s;
            (
                EvalEpisode::new(seed, &bound, env.metrics(), end_s),
                trajectory,
            )
        })
        .collect()
}

/// Per task space of `terrains` and overall (without its runs): `episodes` episodes each.
pub fn evaluate(
    scenario: &Scenario,
    terrains: &[String],
    pilot: &PilotChoice,
    episodes: u64,
    seed: u64,
) -> Result<(Vec<EvalSummary>, EvalSummary), MissionError> {
    let end_s = scenario.time.end_s;
    let mut tiles = Vec::new();
    for terrain in terrains {
        let mission = mission_over(scenario, terrain, Path::new("."))?;
        let runs: Vec<EvalEpisode> =
            fly_episodes(&mission, pilot, episodes, seed, false, &mut |_| {})
                .into_iter()
                .map(|(r, _)| r)
                .collect();
        tiles.push(EvalSummary::of(mission.terrain.name.clone(), runs, end_s));
    }
    let mut overall = EvalSummary::over_tiles(&tiles, end_s);
    overall.runs.clear();
    Ok((tiles, overall))
}
