//! Flying a pilot over task spaces for several episodes and summarising what it did (M1-M3 per
//! task space and overall): `terrasweep eval` and the experiments' tables.

use crate::planner::{PilotChoice, fly};
use crate::scenario::Scenario;
use crate::sim::{Env, EpisodeMetrics};
use crate::sim::{Mission, MissionError};
use crate::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// One evaluation episode.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalEpisode {
    pub seed: u64,
    #[serde(flatten)]
    pub metrics: EpisodeMetrics,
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
    pub max_completion_time_s: f64,
    /// Episodes that reached M_th.
    pub completed: usize,
    /// Mean M1.
    pub reward_per_agent: f64,
    pub flyouts: u64,
    pub collisions: u64,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub runs: Vec<EvalEpisode>,
}

impl EvalSummary {
    pub fn of(terrain: String, runs: Vec<EvalEpisode>, end_s: f64) -> EvalSummary {
        let n = runs.len().max(1) as f64;
        let times: Vec<f64> = runs
            .iter()
            .map(|r| r.metrics.completion_or_end_s(end_s))
            .collect();
        EvalSummary {
            terrain,
            episodes: runs.len(),
            coverage: runs.iter().map(|r| r.metrics.coverage).sum::<f64>() / n,
            min_coverage: runs
                .iter()
                .map(|r| r.metrics.coverage)
                .fold(f64::INFINITY, f64::min),
            completion_time_s: times.iter().sum::<f64>() / n,
            max_completion_time_s: times.iter().copied().fold(0.0, f64::max),
            completed: runs
                .iter()
                .filter(|r| r.metrics.completion_time_s.is_some())
                .count(),
            reward_per_agent: runs.iter().map(|r| r.metrics.reward_per_agent).sum::<f64>() / n,
            flyouts: runs.iter().map(|r| r.metrics.flyouts).sum(),
            collisions: runs.iter().map(|r| r.metrics.collisions).sum(),
            runs,
        }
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
            let mut p = pilot.pilot(seed);
            let mut trajectory = record.then(|| Trajectory::starting_at(&env));
            fly(&mut env, p.as_mut(), |env| {
                if let Some(t) = trajectory.as_mut() {
                    t.record(env);
                }
            });
            done(e);
            (
                EvalEpisode {
                    seed,
                    metrics: env.metrics(),
                },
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
    let mut all = Vec::new();
    for terrain in terrains {
        let mission = mission_over(scenario, terrain, Path::new("."))?;
        let runs: Vec<EvalEpisode> =
            fly_episodes(&mission, pilot, episodes, seed, false, &mut |_| {})
                .into_iter()
                .map(|(r, _)| r)
                .collect();
        all.extend(runs.iter().cloned());
        tiles.push(EvalSummary::of(mission.terrain.name.clone(), runs, end_s));
    }
    let mut overall = EvalSummary::of("all".into(), all, end_s);
    overall.runs.clear();
    Ok((tiles, overall))
}
