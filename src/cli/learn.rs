//! `terrasweep pretrain`, `train` and `bench policy`: the learners on the command line.

use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum PretrainCommand {
    /// Train the detection quality prediction network and measure it against the exact
    /// evaluation on the held-out task spaces (Table 6, Figure 10).
    Dqpn(PretrainArgs),
    /// Pretrain the feature extraction network to classify the task space and position cell,
    /// and measure its cost against the number of points (Figure 9).
    Fen(PretrainArgs),
}

#[derive(Debug, Args)]
pub struct PretrainArgs {
    /// Folder for the model, its report and its loss curve.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// quick, paper, sweep, map-ppo, map-dqn, best, or a preset file: the network's size,
    /// epochs and data.
    #[arg(long, default_value = "quick")]
    pub preset: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// cpu, cuda or auto.
    #[arg(long, default_value = "cpu")]
    pub device: String,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// fa-eimarl; the ablations eimarl (no FEN) and famarl (no elite imitation); the
    /// baselines matd3, maddpg, masac and mappo; the map learners map-ppo and map-dqn.
    /// Without it: the preset's own algorithm (the map presets name theirs; `best`'s is
    /// maddpg), fa-eimarl for a preset naming none.
    #[arg(long)]
    pub algo: Option<String>,
    /// The mission to learn (its terrain becomes each training task space in turn).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// quick, paper, sweep, map-ppo, map-dqn, or a preset file; without it, `best`: the
    /// design with the best held-out figures measured so far
    /// (results/experiments/sweep/README.md); with --resume and no --algo, the run's own
    /// (its run.json).
    #[arg(long)]
    pub preset: Option<String>,
    /// Train this many episodes in all (the preset's number otherwise).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Folder for metrics.csv, checkpoints, the policy and the pretrained networks.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue the run saved in --out from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// cpu, cuda or auto.
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

#[derive(Debug, Args)]
pub struct PolicyBenchArgs {
    /// Any algorithm `train` knows.
    #[arg(long, default_value = "fa-eimarl")]
    pub algo: String,
    #[arg(long, default_value_t = 4)]
    pub uavs: usize,
    /// quick, paper, sweep, map-ppo, map-dqn, best, or a preset file: the networks' sizes.
    #[arg(long, default_value = "quick")]
    pub preset: String,
    #[arg(long)]
    pub json: bool,
}
