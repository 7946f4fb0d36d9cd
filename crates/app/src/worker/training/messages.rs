//! What the app and the training on the worker thread say to each other: the request that
//! starts one, the commands that steer it, and the events it reports.

use bevy::prelude::*;
use std::path::PathBuf;
use terrasweep_core::planner::PilotChoice;
use terrasweep_core::scenario::RewardSection;
use terrasweep_core::scenario::Scenario;
use terrasweep_learn::config::Algorithm;
use terrasweep_learn::elite::EliteSchedule;
use terrasweep_learn::metrics::EpisodeRow;
use terrasweep_learn::preset::Preset;
use terrasweep_learn::steering::{Adjustment, ChangeEvent, Progress};
use terrasweep_learn::teacher::TeacherStatus;
use terrasweep_learn::train::{TrainOptions, run_folder};

/// What the Training panel starts.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingRequest {
    pub algorithm: Algorithm,
    /// best, quick, paper, sweep, map-ppo, map-dqn, or a preset file.
    pub preset: String,
    /// Training task spaces instead of the preset's.
    pub tiles: Option<Vec<usize>>,
    pub seed: u64,
    /// The training's folder; none: a new one under `runs/training` for each run, or with
    /// `resume` the latest there (`learn::train::run_folder`).
    pub out: Option<PathBuf>,
    /// Continue the run saved in `out` from its checkpoint.
    pub resume: bool,
    /// Episodes in all (the preset's number otherwise).
    pub episodes: Option<u64>,
    /// The mission to learn: the app's scenario, its reward as the sliders set it (its terrain
    /// becomes each training task space in turn).
    pub scenario: Scenario,
}

impl TrainingRequest {
    pub(super) fn options(&self) -> anyhow::Result<TrainOptions> {
        let mut preset = Preset::named(&self.preset)?;
        if let Some(tiles) = &self.tiles {
            preset = preset.with_train_tiles(tiles.clone())?;
        }
        let episodes = self.episodes.unwrap_or(preset.episodes);
        anyhow::ensure!(episodes >= 1, "train at least one episode");
        Ok(TrainOptions {
            algorithm: self.algorithm,
            preset,
            scenario: self.scenario.clone(),
            episodes,
            out: run_folder(self.out.as_deref(), self.resume)?,
            seed: self.seed,
            resume: self.resume,
            device: tch::Device::Cpu,
        })
    }
}

/// Requests to the training, from the UI (and from tests, as the UI would send them).
#[derive(Message, Debug, Clone, PartialEq)]
pub enum TrainingCommand {
    Start(Box<TrainingRequest>),
    Pause(bool),
    /// Stop after the decision in progress, writing a checkpoint.
    Stop,
    Adjust(Adjustment),
    /// Hand the mission the latest actor every this many episodes.
    HandOverEvery(u64),
}

/// [`Progress`] without its borrows: where the trainer stands, as it reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingProgress {
    pub episode: u64,
    pub target_episodes: u64,
    pub decision: u64,
    /// The reward in force in the trainer's environments.
    pub reward: RewardSection,
    pub elite: Option<EliteSchedule>,
    /// The teacher's table and its weight now (a `[teacher]` preset only).
    pub teacher: Option<TeacherStatus>,
    pub changes: Vec<ChangeEvent>,
    pub refused: Vec<String>,
    pub paused: bool,
}

impl TrainingProgress {
    pub(super) fn new(p: &Progress, paused: bool) -> TrainingProgress {
        TrainingProgress {
            episode: p.episode,
            target_episodes: p.target_episodes,
            decision: p.decision,
            reward: p.reward,
            elite: p.elite,
            teacher: p.teacher,
            changes: p.changes.to_vec(),
            refused: p.refused.to_vec(),
            paused,
        }
    }
}

/// What the training reports.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainingEvent {
    /// Setting up: pretraining the FEN or the DQPN, resuming.
    Preparing(String),
    /// The trainer is set up in this folder.
    Started(PathBuf),
    Progress(TrainingProgress),
    Episode(EpisodeRow),
    /// The latest actor, for the mission (a policy in memory, sharing nothing with the trainer).
    Actor {
        pilot: PilotChoice,
        episode: u64,
    },
    Checkpoint {
        episode: u64,
    },
    /// A request refused (a training is running already, ...).
    Refused(String),
    Ended {
        why: String,
        failed: bool,
    },
}

pub const DEFAULT_HAND_OVER_EVERY: u64 = 5;

/// Why a second Start is refused (by the panel, and by the worker if one gets through).
pub const ALREADY_TRAINING: &str = "a training is running: stop it first";
