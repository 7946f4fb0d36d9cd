//! `metrics.csv`: one row per training episode, written by the trainer as each episode ends and
//! read back by the experiments' products. Its writer and its reader, in one place.

use anyhow::Context;
use serde::Serialize;
use std::path::Path;

pub const METRICS: &str = "metrics.csv";

/// One row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRow {
    pub episode: u64,
    pub tile: String,
    pub seed: u64,
    /// M1: the episode's reward per agent (raw, as the simulator gives it).
    pub reward: f64,
    pub coverage: f64,
    pub completion_time_s: Option<f64>,
    pub steps: u64,
    pub flyouts: u64,
    pub collisions: u64,
    pub redundant: u64,
    /// Mean losses of the updates made during the episode.
    pub critic_loss: Option<f64>,
    pub actor_loss: Option<f64>,
    pub updates: u64,
    pub decisions: u64,
    pub env_steps: u64,
    pub ei_vartheta: Option<f64>,
    pub ei_delta: Option<f64>,
    /// The elite, when this episode imitated.
    pub ei_elite: Option<usize>,
    /// Wall time of the imitation (its evaluation episode and the copying), seconds.
    pub ei_overhead_s: Option<f64>,
    /// With a `[teacher]`: the imitation term's weight in the round's update, and the share
    /// of the round's decisions flown as the teacher would have (empty once it is 0).
    pub teacher_weight: Option<f64>,
    pub teacher_agreement: Option<f64>,
    pub wall_s: f64,
}

pub const COLUMNS: &str = "episode,tile,seed,reward,coverage,completion_time_s,steps,flyouts,\
                       collisions,redundant,critic_loss,actor_loss,updates,decisions,env_steps,\
                       ei_vartheta,ei_delta,ei_elite,ei_overhead_s,wall_s,teacher_weight,\
                       teacher_agreement";
/// Columns before the teacher's were added: a run resumed from then keeps its rows.
const COLUMNS_BEFORE_THE_TEACHER: usize = 20;

impl EpisodeRow {
    pub fn csv(&self) -> String {
        let opt = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{},{}",
            self.episode,
            self.tile,
            self.seed,
            self.reward,
            self.coverage,
            opt(self.completion_time_s),
            self.steps,
            self.flyouts,
            self.collisions,
            self.redundant,
            opt(self.critic_loss),
            opt(self.actor_loss),
            self.updates,
            self.decisions,
            self.env_steps,
            opt(self.ei_vartheta),
            opt(self.ei_delta),
            self.ei_elite.map(|e| e.to_string()).unwrap_or_default(),
            opt(self.ei_overhead_s),
            self.wall_s,
            opt(self.teacher_weight),
            opt(self.teacher_agreement),
        )
    }
}

/// Opens `metrics.csv` for appending after `episode` rows: a fresh file with its header, or,
/// on resume, the rows up to `episode` (anything after the checkpoint is dropped, so a run
/// resumed after a crash has each episode once).
pub fn open(path: &Path, episode: u64) -> anyhow::Result<std::fs::File> {
    let mut text = format!("{COLUMNS}\n");
    if episode > 0 {
        let old = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {} to resume it", path.display()))?;
        for line in old.lines().skip(1) {
            let Some(Ok(n)) = line.split(',').next().map(str::parse::<u64>) else {
                continue;
            };
            let cells = line.split(',').count();
            if n <= episode && cells == COLUMNS.split(',').count() {
                text.push_str(line);
                text.push('\n');
            } else if n <= episode && cells == COLUMNS_BEFORE_THE_TEACHER {
                text.push_str(line);
                text.push_str(",,\n");
            }
        }
    }
    terrasweep_core::io::write_atomically(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| format!("cannot append to {}", path.display()))
}

/// The columns of `metrics.csv` the products read.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsRow {
    pub episode: u64,
    pub reward: f64,
    pub coverage: f64,
    pub env_steps: u64,
    pub ei_elite: Option<usize>,
    pub ei_overhead_s: Option<f64>,
    pub wall_s: f64,
}

/// A run's `metrics.csv`, by column name.
pub fn read_metrics(dir: &Path) -> anyhow::Result<Vec<MetricsRow>> {
    let path = dir.join(METRICS);
    let text = terrasweep_core::io::read_text(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{} has no column {name}", path.display()))
    };
    let (episode, reward, coverage, env_steps, elite, overhead, wall) = (
        column("episode")?,
        column("reward")?,
        column("coverage")?,
        column("env_steps")?,
        column("ei_elite")?,
        column("ei_overhead_s")?,
        column("wall_s")?,
    );
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        let bad = || anyhow::anyhow!("{} line {}: not a metrics row", path.display(), i + 2);
        let cell = |k: usize| cells.get(k).copied().ok_or_else(bad);
        let number = |k: usize| -> anyhow::Result<f64> { cell(k)?.parse().map_err(|_| bad()) };
        let optional = |k: usize| -> anyhow::Result<Option<f64>> {
            let c = cell(k)?;
            if c.is_empty() {
                Ok(None)
            } else {
                c.parse().map(Some).map_err(|_| bad())
            }
        };
        rows.push(MetricsRow {
            episode: number(episode)? as u64,
            reward: number(reward)?,
            coverage: number(coverage)?,
            env_steps: number(env_steps)? as u64,
            ei_elite: optional(elite)?.map(|e| e as usize),
            ei_overhead_s: optional(overhead)?,
            wall_s: number(wall)?,
        });
    }
    Ok(rows)
}
