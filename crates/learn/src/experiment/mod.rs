//! `terrasweep experiment`: the paper's tables and figures (Sec 6), each from one command.
//!
//! An experiment is a plan of training runs (an algorithm, a seed, a fleet size; each a
//! `terrasweep train` folder under `OUT/runs/`) and the products it builds from them (CSV,
//! PNG and a markdown table with the paper's figure beside ours, in `OUT/`). Complete runs
//! are reused, unfinished ones resume from their checkpoints (with `--resume`), so a long plan
//! can be stopped and continued; the same plan can be handed to Slurm ([`slurm`]) and
//! collected afterwards ([`collect`]).
//!
//! - `plot`: the PNGs; `collect`: every product; `slurm`: the job array and its collection.

pub mod collect;
pub mod eval_cache;
pub mod made_from;
pub mod paper;
pub mod plot;
pub mod slurm;
pub mod stats;

use crate::config::Algorithm;
use crate::policy::Policy;
use crate::preset::Preset;
use crate::train::{Round, TrainOptions, Trainer};
use anyhow::{Context, bail};
use std::collections::VecDeque;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use tch::Device;
use terrasweep_core::scenario::Scenario;

/// One table or figure of the paper, or all of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Experiment {
    Table3,
    Fig7,
    Fig8,
    Fig11,
    Table4,
    Table5,
    Table6,
    Table7,
    Table8,
    Fig9,
    Fig10,
    Fig12,
    Fig13,
    All,
}

impl Experiment {
    /// Every product, in the order `all` builds them.
    pub const PRODUCTS: [Experiment; 13] = [
        Experiment::Table3,
        Experiment::Fig7,
        Experiment::Fig8,
        Experiment::Fig11,
        Experiment::Table4,
        Experiment::Table5,
        Experiment::Table6,
        Experiment::Table7,
        Experiment::Table8,
        Experiment::Fig9,
        Experiment::Fig10,
        Experiment::Fig12,
        Experiment::Fig13,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Experiment::Table3 => "table3",
            Experiment::Fig7 => "fig7",
            Experiment::Fig8 => "fig8",
            Experiment::Fig11 => "fig11",
            Experiment::Table4 => "table4",
            Experiment::Table5 => "table5",
            Experiment::Table6 => "table6",
            Experiment::Table7 => "table7",
            Experiment::Table8 => "table8",
            Experiment::Fig9 => "fig9",
            Experiment::Fig10 => "fig10",
            Experiment::Fig12 => "fig12",
            Experiment::Fig13 => "fig13",
            Experiment::All => "all",
        }
    }

    /// The products this experiment builds.
    pub fn products(self) -> Vec<Experiment> {
        match self {
            Experiment::All => Self::PRODUCTS.to_vec(),
            one => vec![one],
        }
    }

    /// The algorithms whose training runs the product needs.
    pub fn algorithms(self) -> &'static [Algorithm] {
        match self {
            Experiment::Table3 | Experiment::Fig7 | Experiment::Fig8 | Experiment::Table8 => {
                &COMPARISON
            }
            Experiment::Fig11 => &ABLATION,
            Experiment::Table5 | Experiment::Table7 | Experiment::Fig12 | Experiment::Fig13 => {
                &[Algorithm::FaEimarl]
            }
            _ => &[],
        }
    }

    /// Whether the product needs trained policies (Table 8 and 4 time untrained networks of
    /// the trained shapes: the cost does not depend on the weights).
    fn trains(self) -> bool {
        !matches!(
            self,
            Experiment::Table4
                | Experiment::Table6
                | Experiment::Table8
                | Experiment::Fig9
                | Experiment::Fig10
        )
    }
}

impl fmt::Display for Experiment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Experiment {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::PRODUCTS
            .into_iter()
            .chain([Experiment::All])
            .find(|e| e.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::PRODUCTS.iter().map(|e| e.name()).collect();
                format!(
                    "unknown experiment {s:?}: expected {} or all",
                    names.join(", ")
                )
            })
    }
}

/// Table 3 and Figures 7-8: FA-EIMARL and the four baselines (Sec 6.2).
pub const COMPARISON: [Algorithm; 5] = [
    Algorithm::FaEimarl,
    Algorithm::Matd3,
    Algorithm::Maddpg,
    Algorithm::Masac,
    Algorithm::Mappo,
];

/// Figure 11: the ablation (Sec 6.4).
pub const ABLATION: [Algorithm; 4] = [
    Algorithm::FaEimarl,
    Algorithm::Eimarl,
    Algorithm::Famarl,
    Algorithm::Matd3,
];

/// Tables 4 and 5: the fleet sizes (M6).
pub const FLEETS: [usize; 5] = [4, 6, 10, 12, 15];

/// Table 5's fleets: the paper's and issue 18's (2, 4, 6, 8, 15), flown by one training.
pub const TABLE5_FLEETS: [usize; 7] = [2, 4, 6, 8, 10, 12, 15];

/// How an experiment runs.
#[derive(Debug, Clone)]
pub struct ExperimentOptions {
    /// `--preset` as given (what the Slurm scripts pass on).
    pub preset_arg: String,
    pub preset: Preset,
    pub out: PathBuf,
    /// Seeds 0..seeds of every run.
    pub seeds: u64,
    /// Only these algorithms' runs are trained (the products use every complete run there is).
    pub only: Option<Vec<Algorithm>>,
    /// Episodes per run (the preset's otherwise): the budget every algorithm gets.
    pub episodes: u64,
    pub resume: bool,
    /// Runs trained side by side.
    pub jobs: usize,
    pub device: Device,
    /// `--device` as given (what the Slurm scripts pass on).
    pub device_arg: String,
}

impl ExperimentOptions {
    /// The fleet the preset flies.
    pub fn preset_fleet(&self) -> anyhow::Result<usize> {
        Ok(self.preset.apply(&Scenario::default())?.fleet.uavs)
    }

    /// The scenario a run of `uavs` UAVs learns (before the preset's changes).
    pub fn scenario_for(&self, uavs: usize) -> Scenario {
        let mut s = Scenario::default();
        s.fleet.uavs = uavs;
        s
    }
}

/// One training run of a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct RunSpec {
    pub algorithm: Algorithm,
    pub uavs: usize,
    pub seed: u64,
    /// Whether `uavs` is the preset's own fleet (its runs live under the algorithm's name).
    pub preset_fleet: bool,
}

impl RunSpec {
    /// `OUT/runs/ALGO/seed-S`, or `OUT/runs/ALGO-NuavS/seed-S` for another fleet size.
    pub fn dir(&self, out: &Path) -> PathBuf {
        let group = if self.preset_fleet {
            self.algorithm.name().to_string()
        } else {
            format!("{}-{}uavs", self.algorithm.name(), self.uavs)
        };
        out.join("runs")
            .join(group)
            .join(format!("seed-{}", self.seed))
    }

    pub fn label(&self) -> String {
        format!("{} {} UAVs seed {}", self.algorithm, self.uavs, self.seed)
    }

    /// The seeds of this run's group (same algorithm and fleet) that have a folder under `out`,
    /// in ascending order; none if the group's folder does not exist.
    pub fn seeds_present(&self, out: &Path) -> Vec<u64> {
        let group = self.dir(out);
        let Some(Ok(entries)) = group.parent().map(std::fs::read_dir) else {
            return Vec::new();
        };
        let mut seeds: Vec<u64> = entries
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                e.file_name()
                    .to_str()
                    .and_then(|n| n.strip_prefix("seed-"))
                    .and_then(|s| s.parse().ok())
            })
            .collect();
        seeds.sort_unstable();
        seeds
    }
}

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    New,
    /// Checkpointed after this many episodes.
    Partial(u64),
    Complete,
}

/// How far the run in `dir` got: its policy (written with every checkpoint) says.
pub fn run_state(dir: &Path, episodes: u64) -> RunState {
    let checkpoint = dir.join(crate::train::CHECKPOINT);
    match Policy::read_meta(dir) {
        Some(meta) if meta.episodes_trained >= episodes => RunState::Complete,
        Some(meta) if checkpoint.is_file() => RunState::Partial(meta.episodes_trained),
        _ if checkpoint.is_file() => RunState::Partial(0),
        _ => RunState::New,
    }
}

/// What an experiment trains and builds.
#[derive(Debug, Clone)]
pub struct Plan {
    pub experiment: Experiment,
    pub runs: Vec<RunSpec>,
    pub products: Vec<Experiment>,
}

impl Plan {
    pub fn new(experiment: Experiment, options: &ExperimentOptions) -> anyhow::Result<Plan> {
        let fleet = options.preset_fleet()?;
        let products = experiment.products();
        let mut runs = Vec::new();
        for product in products.iter().filter(|p| p.trains()) {
            for &algorithm in product.algorithms() {
                if options
                    .only
                    .as_ref()
                    .is_some_and(|only| !only.contains(&algorithm))
                {
                    continue;
                }
                // Every product trains the preset's fleet alone: Table 5 flies those policies
                // with every fleet (one training, where the paper trained each).
                for seed in 0..options.seeds {
                    runs.push(RunSpec {
                        algorithm,
                        uavs: fleet,
                        seed,
                        preset_fleet: true,
                    });
                }
            }
        }
        // Every algorithm's first seed before any second one: a plan stopped halfway has a
        // whole comparison to show.
        runs.sort_by_key(|r| (r.seed, r.uavs, r.algorithm));
        runs.dedup();
        Ok(Plan {
            experiment,
            runs,
            products,
        })
    }

    /// The runs still to train (or finish), with where each stands.
    pub fn pending(&self, options: &ExperimentOptions) -> Vec<(RunSpec, RunState)> {
        self.runs
            .iter()
            .map(|r| (*r, run_state(&r.dir(&options.out), options.episodes)))
            .filter(|(_, s)| *s != RunState::Complete)
            .collect()
    }
}

/// Measured or estimated seconds per training episode of each algorithm and fleet.
#[derive(Debug, Clone)]
pub struct Estimate {
    pub per_run: Vec<(RunSpec, RunState, f64)>,
    /// How the figures were found, for the user.
    pub sources: Vec<String>,
}

impl Estimate {
    pub fn total_s(&self) -> f64 {
        self.per_run.iter().map(|r| r.2).sum()
    }

    /// Wall time with `jobs` runs side by side (longest first onto the least loaded worker).
    pub fn wall_s(&self, jobs: usize) -> f64 {
        let mut times: Vec<f64> = self.per_run.iter().map(|r| r.2).collect();
        times.sort_by(|a, b| b.total_cmp(a));
        let mut load = vec![0.0f64; jobs.max(1)];
        for t in times {
            if let Some(least) = load.iter_mut().min_by(|a, b| a.total_cmp(b)) {
                *least += t;
            }
        }
        load.into_iter().fold(0.0, f64::max)
    }
}

/// Seconds per episode of `run`: from runs of its kind already in `out`, or from a calibration
/// (`bench policy`'s update rate times the updates an episode makes at most).
fn seconds_per_episode(
    run: &RunSpec,
    options: &ExperimentOptions,
    calibrated: &mut Vec<((Algorithm, usize), f64)>,
) -> anyhow::Result<(f64, String)> {
    for seed in run.seeds_present(&options.out) {
        let dir = RunSpec { seed, ..*run }.dir(&options.out);
        if let Ok(rows) = crate::metrics::read_metrics(&dir)
            && let Some(last) = rows.last()
            && last.episode >= 20
        {
            return Ok((
                last.wall_s / last.episode as f64,
                format!(
                    "{} {} UAVs: {:.2} s per episode, measured over {} episodes of {}",
                    run.algorithm,
                    run.uavs,
                    last.wall_s / last.episode as f64,
                    last.episode,
                    dir.display()
                ),
            ));
        }
    }
    let key = (run.algorithm, run.uavs);
    if let Some((_, s)) = calibrated.iter().find(|(k, _)| *k == key) {
        return Ok((*s, String::new()));
    }
    let mut scenario = options.preset.apply(&options.scenario_for(run.uavs))?;
    scenario.fleet.uavs = run.uavs;
    let cost = crate::bench::policy(
        run.algorithm,
        &options.preset,
        scenario.clone(),
        options.device,
    )?;
    let decisions = (scenario.time.end_s
        / (scenario.time.step_s * scenario.control.decision_steps as f64))
        .ceil();
    let l = &options.preset.learner;
    let updates = match run.algorithm.learner() {
        crate::config::LearnerKind::Ppo | crate::config::LearnerKind::MapPpo => {
            (options.preset.ppo.epochs * options.preset.ppo.minibatches) as f64
        }
        _ => decisions * l.updates_per_decision as f64,
    };
    // Deciding and simulating cost about as much again as the inference for each decision.
    let s = updates / cost.updates_per_s + decisions * 2.0 * cost.inference_ms / 1e3;
    calibrated.push((key, s));
    Ok((
        s,
        format!(
            "{} {} UAVs: {s:.2} s per episode at most, calibrated ({:.0} updates/s, {} updates \
             per episode at most)",
            run.algorithm, run.uavs, cost.updates_per_s, updates
        ),
    ))
}

/// How long the `pending` runs (from [`Plan::pending`]) will take to train.
pub fn estimate(
    pending: &[(RunSpec, RunState)],
    options: &ExperimentOptions,
) -> anyhow::Result<Estimate> {
    let mut calibrated = Vec::new();
    let mut per_run = Vec::new();
    let mut sources = Vec::new();
    for &(run, state) in pending {
        let (s, source) = seconds_per_episode(&run, options, &mut calibrated)?;
        if !source.is_empty() && !sources.contains(&source) {
            sources.push(source);
        }
        let done = match state {
            RunState::Partial(e) => e,
            _ => 0,
        };
        per_run.push((run, state, s * options.episodes.saturating_sub(done) as f64));
    }
    Ok(Estimate { per_run, sources })
}

/// What the training loop reports.
pub trait TrainingProgress: Sync {
    /// A round finished: `episodes` more episodes of `run`.
    fn episodes(&self, run: &RunSpec, episodes: u64);
    fn message(&self, text: &str);
}

/// Refuses to start over runs that hold work, unless told to resume them.
fn check_resumable(
    pending: &[(RunSpec, RunState)],
    options: &ExperimentOptions,
) -> anyhow::Result<()> {
    let partial: Vec<String> = pending
        .iter()
        .filter(|(_, s)| matches!(s, RunState::Partial(_)))
        .map(|(r, _)| r.dir(&options.out).display().to_string())
        .collect();
    if !partial.is_empty() && !options.resume {
        bail!(
            "{} unfinished run(s) of this plan are in {} ({}): continue them with --resume",
            partial.len(),
            options.out.display(),
            partial.join(", ")
        );
    }
    Ok(())
}

/// Trains the `pending` runs (from [`Plan::pending`]), `options.jobs` at a time, each resuming
/// from its checkpoint; `stop` ends them after their current round, each checkpointed.
pub fn train(
    pending: &[(RunSpec, RunState)],
    options: &ExperimentOptions,
    stop: &AtomicBool,
    progress: &dyn TrainingProgress,
) -> anyhow::Result<()> {
    check_resumable(pending, options)?;
    let queue: Mutex<VecDeque<(RunSpec, RunState)>> = Mutex::new(pending.iter().copied().collect());
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..options.jobs.max(1) {
            scope.spawn(|| {
                loop {
                    if stop.load(Ordering::SeqCst) {
                        return;
                    }
                    let next = queue.lock().unwrap_or_else(|e| e.into_inner()).pop_front();
                    let Some((run, state)) = next else { return };
                    if let Err(e) = train_run(&run, state, options, stop, progress) {
                        stop.store(true, Ordering::SeqCst);
                        failures
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push(format!("{}: {e:#}", run.label()));
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    if !failures.is_empty() {
        bail!("training failed: {}", failures.join("; "));
    }
    Ok(())
}

fn train_run(
    run: &RunSpec,
    state: RunState,
    options: &ExperimentOptions,
    stop: &AtomicBool,
    progress: &dyn TrainingProgress,
) -> anyhow::Result<()> {
    let out = run.dir(&options.out);
    let train_options = TrainOptions {
        algorithm: run.algorithm,
        preset: options.preset.clone(),
        scenario: options.scenario_for(run.uavs),
        episodes: options.episodes,
        out: out.clone(),
        seed: run.seed,
        resume: state != RunState::New,
        device: options.device,
    };
    let mut trainer = Trainer::new(train_options, &mut |m: &str| {
        progress.message(&format!("{}: {m}", run.label()))
    })
    .with_context(|| format!("cannot start {}", out.display()))?;
    progress.message(&format!("training {}", run.label()));
    while !trainer.is_finished() {
        if stop.load(Ordering::SeqCst) {
            trainer.checkpoint()?;
            return Ok(());
        }
        if let Round::Finished(rows) = trainer.train_round(&mut |_| Vec::new())? {
            progress.episodes(run, rows.len() as u64);
        }
    }
    Ok(())
}

/// The products' context: the options, the command that made them, the machine.
#[derive(Debug, Clone)]
pub struct Provenance {
    pub command: String,
    pub date_utc: String,
    pub machine: String,
}

impl Provenance {
    pub fn now(command: String) -> Provenance {
        Provenance {
            command,
            date_utc: utc_now(),
            machine: machine(),
        }
    }
}

/// `YYYY-MM-DD HH:MM UTC` from the system clock.
fn utc_now() -> String {
    let t = crate::clock::UtcTime::now();
    format!("{} {:02}:{:02} UTC", t.date(), t.hour, t.minute)
}

/// The CPU model, its logical cores and the memory, from /proc (Linux).
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let memory_gb = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemTotal"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb / 1024.0 / 1024.0)
    });
    match memory_gb {
        Some(gb) => {
            format!("{cpu}, {cores} cores, {gb:.0} GB, CPU only (one libtorch thread per run)")
        }
        None => format!("{cpu}, {cores} cores, CPU only (one libtorch thread per run)"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(out: &Path) -> ExperimentOptions {
        let preset = Preset::parse("tiny", crate::train::tests::TINY).unwrap();
        ExperimentOptions {
            preset_arg: concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../tests/data/tiny-preset.toml"
            )
            .into(),
            episodes: 2,
            preset,
            out: out.to_path_buf(),
            seeds: 2,
            only: None,
            resume: false,
            jobs: 1,
            device: Device::Cpu,
            device_arg: "cpu".into(),
        }
    }

    #[test]
    fn plans_train_what_their_products_need_once() {
        let o = options(Path::new("/nonexistent"));
        let table3 = Plan::new(Experiment::Table3, &o).unwrap();
        assert_eq!(table3.runs.len(), 5 * 2);
        assert!(table3.runs.iter().all(|r| r.uavs == 4 && r.preset_fleet));
        // The cheap products train nothing.
        for e in [
            Experiment::Table4,
            Experiment::Table6,
            Experiment::Table8,
            Experiment::Fig9,
            Experiment::Fig10,
        ] {
            assert!(Plan::new(e, &o).unwrap().runs.is_empty(), "{e}");
        }
        // all: the comparison and the two ablations, each seed once, all with the preset's
        // fleet (Table 5 flies those policies with the other fleets).
        let all = Plan::new(Experiment::All, &o).unwrap();
        assert_eq!(all.runs.len(), (5 + 2) * 2);
        assert!(all.runs.iter().all(|r| r.uavs == 4 && r.preset_fleet));
        assert_eq!(all.products.len(), 13);
        let dirs: std::collections::BTreeSet<_> = all.runs.iter().map(|r| r.dir(&o.out)).collect();
        assert_eq!(dirs.len(), all.runs.len(), "every run has its own folder");
        let mut only = o.clone();
        only.only = Some(vec![Algorithm::Mappo]);
        let p = Plan::new(Experiment::Table3, &only).unwrap();
        assert!(p.runs.iter().all(|r| r.algorithm == Algorithm::Mappo) && p.runs.len() == 2);
    }

    #[test]
    fn experiment_names_round_trip_and_bad_ones_list_the_good() {
        for e in Experiment::PRODUCTS.into_iter().chain([Experiment::All]) {
            assert_eq!(e.name().parse::<Experiment>(), Ok(e));
        }
        let err = "table9".parse::<Experiment>().unwrap_err();
        assert!(err.contains("table3") && err.contains("fig13"), "{err}");
    }

    #[test]
    fn the_longest_runs_spread_over_the_jobs() {
        let run = RunSpec {
            algorithm: Algorithm::FaEimarl,
            uavs: 4,
            seed: 0,
            preset_fleet: true,
        };
        let e = Estimate {
            per_run: [5.0, 3.0, 3.0, 1.0]
                .into_iter()
                .map(|s| (run, RunState::New, s))
                .collect(),
            sources: Vec::new(),
        };
        assert_eq!(e.total_s(), 12.0);
        assert_eq!(e.wall_s(1), 12.0);
        assert_eq!(e.wall_s(2), 6.0);
    }

    #[test]
    fn the_date_is_civil() {
        let d = utc_now();
        assert!(
            d.len() == 20 && d.ends_with(" UTC") && d.starts_with("20"),
            "{d}"
        );
    }
}
