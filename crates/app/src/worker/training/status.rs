//! The Bevy side of a training: where it stands as the worker has reported it, for the
//! Training panel, and the mission commands its reports lead to.

use super::{DEFAULT_HAND_OVER_EVERY, TrainingEvent, TrainingProgress};
use crate::mission::{LiveMission, MissionCommand, RewardSettings};
use bevy::prelude::*;
use std::path::PathBuf;
use terrasweep_learn::metrics::EpisodeRow;
use terrasweep_learn::steering::ChangeEvent;

/// Where the training stands, for the UI: what the worker has reported.
#[derive(Resource, Debug, Clone)]
pub struct TrainingStatus {
    pub phase: TrainingPhase,
    /// The folder of the run (set once it has started).
    pub out: Option<PathBuf>,
    /// Every episode's row since the run started in the app.
    pub rows: Vec<EpisodeRow>,
    /// Every change made while it ran.
    pub events: Vec<ChangeEvent>,
    /// The trainer's latest report.
    pub progress: Option<TrainingProgress>,
    pub last_checkpoint: Option<u64>,
    /// The episode of the latest actor handed over.
    pub last_actor: Option<u64>,
    /// The mission flies each actor handed over.
    pub fly_latest: bool,
    pub hand_over_every: u64,
    /// The latest message: a refusal, a failure, how the run ended.
    pub message: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum TrainingPhase {
    Idle,
    Preparing(String),
    Running,
    Paused,
    Ended,
}

impl Default for TrainingStatus {
    fn default() -> Self {
        TrainingStatus {
            phase: TrainingPhase::Idle,
            out: None,
            rows: Vec::new(),
            events: Vec::new(),
            progress: None,
            last_checkpoint: None,
            last_actor: None,
            fly_latest: true,
            hand_over_every: DEFAULT_HAND_OVER_EVERY,
            message: None,
        }
    }
}

impl TrainingStatus {
    pub fn is_active(&self) -> bool {
        matches!(
            self.phase,
            TrainingPhase::Preparing(_) | TrainingPhase::Running | TrainingPhase::Paused
        )
    }

    /// Why the training failed, once it has ended so (the worker reports it as "error: WHY").
    pub fn failure(&self) -> Option<&str> {
        match self.phase {
            TrainingPhase::Ended => self.message.as_deref()?.strip_prefix("error: "),
            _ => None,
        }
    }

    /// Set up and training (paused or not): Pause and Stop apply.
    pub fn is_running(&self) -> bool {
        matches!(self.phase, TrainingPhase::Running | TrainingPhase::Paused)
    }

    /// Takes one report from the worker; returns a command for the mission, if any.
    pub(in crate::worker) fn receive(
        &mut self,
        event: TrainingEvent,
        mission: &LiveMission,
        rewards: &mut RewardSettings,
    ) -> Vec<MissionCommand> {
        let mut commands = Vec::new();
        match event {
            TrainingEvent::Preparing(m) => self.phase = TrainingPhase::Preparing(m),
            TrainingEvent::Started(out) => {
                info!("training in {}", out.display());
                self.phase = TrainingPhase::Running;
                self.out = Some(out);
                self.rows.clear();
                self.events.clear();
                self.progress = None;
                self.message = None;
                self.last_actor = None;
                self.last_checkpoint = None;
            }
            TrainingEvent::Progress(p) => {
                if self.progress.is_none() {
                    // The sliders show the weights the run trains with (a resumed run's own).
                    let weights = rewards.0.with_weights_of(&p.reward);
                    if weights != rewards.0 {
                        rewards.0 = weights;
                    }
                }
                self.events.extend(p.changes.iter().cloned());
                if let Some(r) = p.refused.last() {
                    self.message = Some(r.clone());
                }
                if self.is_active() {
                    self.phase = if p.paused {
                        TrainingPhase::Paused
                    } else {
                        TrainingPhase::Running
                    };
                }
                self.progress = Some(p);
            }
            TrainingEvent::Episode(row) => self.rows.push(row),
            TrainingEvent::Actor { pilot, episode } => {
                self.last_actor = Some(episode);
                if self.fly_latest {
                    commands.push(MissionCommand::SetPilot(pilot));
                    // A finished mission flies the new actor from the start.
                    if mission.is_done() {
                        commands.push(MissionCommand::Restart);
                    }
                }
            }
            TrainingEvent::Checkpoint { episode } => self.last_checkpoint = Some(episode),
            TrainingEvent::Refused(m) => self.message = Some(m),
            TrainingEvent::Ended { why, failed } => {
                self.phase = TrainingPhase::Ended;
                if failed {
                    // The panel shows it; the log keeps it for a run nobody watches.
                    error!("the training stopped: {why}");
                }
                self.message = Some(if failed { format!("error: {why}") } else { why });
            }
        }
        commands
    }
}
