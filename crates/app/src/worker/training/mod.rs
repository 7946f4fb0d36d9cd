//! Training in the background: the worker thread runs the trainer `terrasweep train` runs
//! (`learn::train::Trainer::train_round`, no second implementation), steered between two
//! decisions by the app: the reward sliders, the elite-imitation sliders and "imitate now",
//! pause and stop. It streams every episode's row and every change to the Training panel, and
//! every N episodes hands the mission its latest actor. Stopping, closing the app and a failed
//! round each write a checkpoint first.

mod cpu;
mod messages;
mod status;

pub use cpu::FramePacing;
pub(super) use cpu::pace_frames_while_training;
pub use messages::{
    ALREADY_TRAINING, DEFAULT_HAND_OVER_EVERY, TrainingCommand, TrainingEvent, TrainingProgress,
    TrainingRequest,
};
pub use status::{TrainingPhase, TrainingStatus};

use super::{Worker, WorkerCommand, WorkerEvent};
use cpu::put_trainer_first;
use std::sync::atomic::Ordering;
use std::sync::mpsc::TryRecvError;
use std::sync::{Arc, Mutex};
use terrasweep_core::scenario::RewardWeight;
use terrasweep_learn::policy::LoadedPolicy;
use terrasweep_learn::steering::{Adjustment, Progress, Steer};
use terrasweep_learn::train::{Round, Trainer};

/// Why a training stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stop {
    Asked,
    /// The app is closing: the worker exits after the checkpoint.
    Closing,
}

/// The steering's state on the worker thread.
struct Control {
    paused: bool,
    stop: Option<Stop>,
    hand_over_every: u64,
}

impl Worker {
    /// Runs a training to its end: finished, stopped, failed, or the app closing. False when
    /// the worker should exit.
    pub(super) fn train(&mut self, request: TrainingRequest) -> bool {
        let send = |events: &std::sync::mpsc::Sender<WorkerEvent>, e| {
            let _ = events.send(WorkerEvent::Training(e));
        };
        // One intra-op thread: the other core renders (see learn/mod.rs).
        tch::set_num_threads(1);
        put_trainer_first();
        self.phase.store(super::PHASE_PREPARING, Ordering::SeqCst);
        let events = self.events.clone();
        let trainer = request.options().and_then(|options| {
            Trainer::new(options, &mut |m| {
                send(&events, TrainingEvent::Preparing(m.to_string()))
            })
        });
        let mut trainer = match trainer {
            Ok(t) => t,
            Err(e) => {
                self.phase.store(super::PHASE_IDLE, Ordering::SeqCst);
                send(
                    &self.events,
                    TrainingEvent::Ended {
                        why: format!("{e:#}"),
                        failed: true,
                    },
                );
                return true;
            }
        };
        self.phase.store(super::PHASE_TRAINING, Ordering::SeqCst);
        send(
            &self.events,
            TrainingEvent::Started(trainer.out().to_path_buf()),
        );
        let mut control = Control {
            paused: false,
            stop: None,
            hand_over_every: self.hand_over_every,
        };
        trainer.take_progress(|p| {
            send(
                &self.events,
                TrainingEvent::Progress(TrainingProgress::new(p, false)),
            )
        });
        self.hand_over(&trainer);
        let mut since_hand_over = 0;
        let mut failure = None;
        let mut reported_checkpoint = None;
        self.report_checkpoint(&trainer, &mut reported_checkpoint);
        while !trainer.is_finished() && control.stop.is_none() {
            match trainer.train_round(&mut |p| self.steer(p, &mut control)) {
                Ok(Round::Finished(rows)) => {
                    since_hand_over += rows.len() as u64;
                    for row in rows {
                        send(&self.events, TrainingEvent::Episode(row));
                    }
                    self.report_checkpoint(&trainer, &mut reported_checkpoint);
                    if since_hand_over >= control.hand_over_every {
                        self.hand_over(&trainer);
                        since_hand_over = 0;
                    }
                }
                Ok(Round::Abandoned) => {}
                Err(e) => {
                    failure = Some(format!("{e:#}"));
                    break;
                }
            }
            let paused = control.paused;
            trainer.take_progress(|p| {
                send(
                    &self.events,
                    TrainingEvent::Progress(TrainingProgress::new(p, paused)),
                )
            });
        }
        self.hand_over_every = control.hand_over_every;
        // Whatever ended it, the work so far is kept (a finished run's last round saved it).
        let saved = if failure.is_none() && trainer.is_finished() {
            Ok(())
        } else {
            trainer.checkpoint()
        };
        self.phase.store(super::PHASE_IDLE, Ordering::SeqCst);
        let episode = trainer.episode();
        self.report_checkpoint(&trainer, &mut reported_checkpoint);
        self.hand_over(&trainer);
        // What a failure leaves: the checkpoint just written, or the last one before it.
        let kept = match (&saved, trainer.last_checkpoint()) {
            (Ok(()), _) => format!("checkpoint after episode {episode}"),
            (Err(_), Some(last)) => format!("the checkpoint of episode {last} kept"),
            (Err(_), None) => "no checkpoint written".to_string(),
        };
        let (why, failed) = match (failure, saved) {
            (Some(e), _) => (format!("{e} ({kept})"), true),
            (None, Err(e)) => (format!("the checkpoint failed: {e:#} ({kept})"), true),
            (None, Ok(())) => match control.stop {
                Some(Stop::Asked) => (format!("stopped after episode {episode}"), false),
                Some(Stop::Closing) => (format!("closed after episode {episode}"), false),
                None => (format!("finished its {episode} episodes"), false),
            },
        };
        // The folder is free (its lock dropped with the trainer) once the end is reported.
        drop(trainer);
        send(&self.events, TrainingEvent::Ended { why, failed });
        control.stop != Some(Stop::Closing)
    }

    /// Tells the Training panel of a checkpoint written since the one it last heard of.
    fn report_checkpoint(&self, trainer: &Trainer, reported: &mut Option<u64>) {
        if trainer.last_checkpoint() != *reported {
            *reported = trainer.last_checkpoint();
            if let Some(episode) = *reported {
                let _ = self
                    .events
                    .send(WorkerEvent::Training(TrainingEvent::Checkpoint { episode }));
            }
        }
    }

    /// Sends the mission the trainer's actor as it stands.
    fn hand_over(&self, trainer: &Trainer) {
        let pilot = LoadedPolicy {
            dir: trainer.out().to_path_buf(),
            policy: Arc::new(Mutex::new(trainer.policy_snapshot())),
        }
        .into_choice();
        let _ = self
            .events
            .send(WorkerEvent::Training(TrainingEvent::Actor {
                pilot,
                episode: trainer.episode(),
            }));
    }

    /// Between two decisions: reports what changed, takes every command that has come (waits
    /// for one while paused) and says what the trainer should do.
    fn steer(&mut self, progress: &Progress, control: &mut Control) -> Vec<Steer> {
        if !progress.changes.is_empty() || !progress.refused.is_empty() {
            self.report(progress, control.paused);
        }
        let mut out = Vec::new();
        let mut in_force = progress.reward;
        while control.stop.is_none() {
            let command = if control.paused && out.is_empty() {
                match self.commands.recv() {
                    Ok(c) => c,
                    Err(_) => WorkerCommand::Shutdown,
                }
            } else {
                match self.commands.try_recv() {
                    Ok(c) => c,
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => WorkerCommand::Shutdown,
                }
            };
            match command {
                WorkerCommand::Training(TrainingCommand::Pause(p)) => {
                    control.paused = p;
                    self.report(progress, p);
                }
                WorkerCommand::Training(TrainingCommand::Stop) => control.stop = Some(Stop::Asked),
                WorkerCommand::Training(TrainingCommand::Adjust(a)) => out.push(Steer::Adjust(a)),
                WorkerCommand::Training(TrainingCommand::HandOverEvery(n)) => {
                    control.hand_over_every = n.max(1);
                }
                WorkerCommand::Training(TrainingCommand::Start(_)) => {
                    let _ = self
                        .events
                        .send(WorkerEvent::Training(TrainingEvent::Refused(
                            ALREADY_TRAINING.into(),
                        )));
                }
                // The reward sliders steer the training (each weight that differs from the one
                // in force, so the run's own weights shown on the sliders are no change) and
                // the worker's own episodes.
                WorkerCommand::SetReward(r) => {
                    for w in RewardWeight::ALL {
                        if r.weight(w) != in_force.weight(w) {
                            out.push(Steer::Adjust(Adjustment::Reward(w, r.weight(w))));
                            *in_force.weight_mut(w) = r.weight(w);
                        }
                    }
                    self.apply(WorkerCommand::SetReward(r));
                }
                other => {
                    if !self.apply(other) {
                        control.stop = Some(Stop::Closing);
                    }
                }
            }
        }
        if control.stop.is_some() {
            out.push(Steer::Abandon);
        }
        out
    }

    fn report(&self, progress: &Progress, paused: bool) {
        let _ = self
            .events
            .send(WorkerEvent::Training(TrainingEvent::Progress(
                TrainingProgress::new(progress, paused),
            )));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::{LiveMission, MissionCommand, MissionPlugin, RewardSettings};
    use crate::worker::WorkerPlugin;
    use bevy::prelude::*;
    use bevy::time::TimeUpdateStrategy;
    use std::path::Path;
    use std::path::PathBuf;
    use std::time::{Duration, Instant};
    use terrasweep_core::planner::PlannerKind;
    use terrasweep_core::scenario::Scenario;
    use terrasweep_core::sim::Mission;
    use terrasweep_learn::config::Algorithm;
    use terrasweep_learn::elite::EliteParameter;
    use terrasweep_learn::steering::{EVENTS, read_events};
    use terrasweep_learn::teacher::TeacherParameter;

    struct Dir(PathBuf);

    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
            let _ = std::fs::remove_file(&self.0);
        }
    }

    fn dir(name: &str) -> Dir {
        let d = std::env::temp_dir().join(format!("terrasweep-app-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let _ = std::fs::remove_file(&d);
        Dir(d)
    }

    /// The app's mission and worker on MinimalPlugins, time stepped by hand.
    fn app() -> App {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        let spec = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        let mut app = App::new();
        app.add_plugins(MinimalPlugins)
            .add_plugins(MissionPlugin::new(spec, PlannerKind::Hold.into()))
            .add_plugins(WorkerPlugin)
            .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
                500,
            )));
        app.update();
        app
    }

    /// A training of the tiny test preset, as the panel's Start sends it.
    fn tiny(out: &Path, episodes: u64, resume: bool) -> TrainingRequest {
        TrainingRequest {
            algorithm: Algorithm::FaEimarl,
            preset: concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../tests/data/tiny-preset.toml"
            )
            .into(),
            tiles: None,
            seed: 5,
            out: Some(out.to_path_buf()),
            resume,
            episodes: Some(episodes),
            scenario: Scenario::default(),
        }
    }

    fn start(app: &mut App, out: &Path, episodes: u64) {
        let request = tiny(out, episodes, false);
        app.world_mut()
            .write_message(TrainingCommand::Start(Box::new(request)));
    }

    /// The run in `out`, resumed outside the app.
    fn resume(out: &Path) -> Trainer {
        Trainer::new(tiny(out, 100_000, true).options().unwrap(), &mut |_| {}).unwrap()
    }

    /// Frames until `done` holds (the worker thread takes its time; nothing here is timed).
    fn update_until(app: &mut App, what: &str, mut done: impl FnMut(&mut App) -> bool) {
        let deadline = Instant::now() + Duration::from_secs(300);
        while !done(app) {
            assert!(Instant::now() < deadline, "never saw: {what}");
            app.update();
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn status(app: &App) -> &TrainingStatus {
        app.world().resource::<TrainingStatus>()
    }

    #[test]
    fn training_episodes_reach_the_plots_and_the_handed_over_actor_flies_the_mission() {
        let out = dir("stream");
        let mut app = app();
        // As a window has it: frames are paced while the training runs, not after.
        app.insert_resource(FramePacing::new(0.05));
        let paced = |a: &App| a.world().resource::<FramePacing>().paced_frames;
        start(&mut app, &out.0, 4);
        app.world_mut()
            .write_message(TrainingCommand::HandOverEvery(2));
        update_until(&mut app, "the training ends", |a| {
            status(a).phase == TrainingPhase::Ended
        });
        let while_training = paced(&app);
        assert!(while_training > 0, "frames are paced while training");
        for _ in 0..3 {
            app.update();
        }
        assert_eq!(paced(&app), while_training, "and not after");
        let s = status(&app);
        assert_eq!(s.message.as_deref(), Some("finished its 4 episodes"));
        let episodes: Vec<u64> = s.rows.iter().map(|r| r.episode).collect();
        assert_eq!(episodes, [1, 2, 3, 4], "every episode reached the plots");
        assert_eq!((s.last_actor, s.last_checkpoint), (Some(4), Some(4)));
        // The rows are the ones metrics.csv holds.
        let csv = std::fs::read_to_string(out.0.join("metrics.csv")).unwrap();
        assert_eq!(csv.lines().count(), 5);

        let mission = app.world().resource::<LiveMission>();
        assert_eq!(
            mission.planner.to_string(),
            format!("policy:{}", out.0.display()),
            "the mission flies the trained actor"
        );
        let saved = LoadedPolicy::load(&out.0).unwrap();
        assert_eq!(saved.meta().episodes_trained, 4);
        // Flown from the start, the mission moves as the saved policy (the last actor handed
        // over) flies the same mission on its own.
        app.world_mut().write_message(MissionCommand::Restart);
        for _ in 0..6 {
            app.update();
        }
        let mission = app.world().resource::<LiveMission>();
        let steps = mission.env.step_index();
        assert!(steps >= 10, "{steps} steps");
        let saved = saved.into_choice();
        let mut env = terrasweep_core::sim::Env::new(mission.env.mission().clone());
        let seed = env.scenario().fleet.seed;
        env.reset(seed);
        let mut pilot = saved.pilot(seed);
        pilot.reset(&env);
        let mut actions = vec![[0.0; 3]; env.uav_count()];
        for _ in 0..steps {
            pilot.act(&env, &mut actions);
            env.step(&actions).unwrap();
        }
        for (flown, alone) in mission.env.uavs().iter().zip(env.uavs()) {
            assert!((flown.position_m - alone.position_m).norm() < 1e-9);
        }
        // Restarting keeps the weights.
        app.world_mut().write_message(MissionCommand::Restart);
        app.update();
        assert!(app.world().resource::<LiveMission>().planner.is_learned());
    }

    #[test]
    fn slider_changes_and_imitate_now_reach_the_running_trainer() {
        let out = dir("steer");
        let mut app = app();
        start(&mut app, &out.0, 100_000);
        update_until(&mut app, "the first episode", |a| {
            !status(a).rows.is_empty()
        });
        // What the reward sliders and the elite-imitation sliders write.
        let mut weights = app.world().resource::<RewardSettings>().0;
        weights.pr = 9.0;
        weights.a1 = 2.5;
        app.world_mut().resource_mut::<RewardSettings>().0 = weights;
        app.world_mut()
            .write_message(TrainingCommand::Adjust(Adjustment::Elite(
                EliteParameter::Delta0,
                300.0,
            )));
        app.world_mut()
            .write_message(TrainingCommand::Adjust(Adjustment::ImitateNow));
        // The trainer reports its own weights and schedule: they are what changed.
        update_until(&mut app, "the trainer's new weights and schedule", |a| {
            let s = status(a);
            s.progress.as_ref().is_some_and(|p| {
                p.reward.pr == 9.0
                    && p.reward.a1 == 2.5
                    && p.elite.is_some_and(|e| e.initial_delta() == 300.0)
            }) && s.events.iter().any(|e| e.parameter == "imitate_now")
        });
        app.world_mut().write_message(TrainingCommand::Stop);
        update_until(&mut app, "the stop", |a| {
            status(a).phase == TrainingPhase::Ended
        });
        let logged: Vec<String> = read_events(&out.0.join(EVENTS))
            .unwrap()
            .into_iter()
            .map(|e| e.parameter)
            .collect();
        for p in ["pr", "a1", "ei_delta0", "imitate_now"] {
            assert!(logged.iter().any(|l| l == p), "{p} is not in {logged:?}");
        }
        // The resumed run carries the changed values.
        let resumed = resume(&out.0);
        assert_eq!(resumed.reward_section().pr, 9.0);
        assert_eq!(
            resumed.elite_schedule().map(|e| e.initial_delta()),
            Some(300.0)
        );
    }

    #[test]
    fn a_teachers_weight_changed_in_the_panel_reaches_the_trainer_before_its_next_decision() {
        // Issue 35: a map-ppo training with a [teacher] reports the teacher's schedule and
        // the weight in force; a slider's new initial weight is the trainer's from the next
        // decision (the progress it reports before that decision shows it), is logged, and a
        // resumed run goes on with it.
        let out = dir("teacher");
        let mut app = app();
        let request = TrainingRequest {
            algorithm: Algorithm::MapPpo,
            preset: concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../tests/data/tiny-teach-preset.toml"
            )
            .into(),
            ..tiny(&out.0, 100_000, false)
        };
        app.world_mut()
            .write_message(TrainingCommand::Start(Box::new(request.clone())));
        update_until(&mut app, "the teacher's schedule", |a| {
            status(a)
                .progress
                .as_ref()
                .is_some_and(|p| p.teacher.is_some_and(|t| t.weight == 20.0))
        });
        app.world_mut()
            .write_message(TrainingCommand::Adjust(Adjustment::Teacher(
                TeacherParameter::Weight,
                7.0,
            )));
        update_until(&mut app, "the trainer's new weight", |a| {
            status(a).progress.as_ref().is_some_and(|p| {
                p.teacher
                    .is_some_and(|t| t.weight == 7.0 && t.weight_now <= 7.0 && t.weight_now > 0.0)
            })
        });
        app.world_mut().write_message(TrainingCommand::Stop);
        update_until(&mut app, "the stop", |a| {
            status(a).phase == TrainingPhase::Ended
        });
        let logged = read_events(&out.0.join(EVENTS)).unwrap();
        assert!(
            logged
                .iter()
                .any(|e| e.parameter == "teacher_weight" && e.old == 20.0 && e.new == 7.0),
            "{logged:?}"
        );
        let resumed = Trainer::new(
            TrainingRequest {
                resume: true,
                ..request
            }
            .options()
            .unwrap(),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(resumed.teacher().map(|t| t.weight), Some(7.0));
    }

    #[test]
    fn a_training_that_can_no_longer_write_shows_one_error_and_the_mission_flies_on() {
        // A run folder that stops taking writes mid-training (here it is moved away and a
        // file put in its place, which any user can do; a full disk takes the same path
        // through the trainer's writes) ends the training with the error in the Training
        // panel, while the app and its mission go on; the last checkpoint is kept whole.
        let out = dir("unwritable");
        let moved = dir("unwritable-moved");
        let mut app = app();
        start(&mut app, &out.0, 100_000);
        update_until(&mut app, "the first checkpoint", |a| {
            status(a).last_checkpoint.is_some()
        });
        std::fs::rename(&out.0, &moved.0).unwrap();
        std::fs::write(&out.0, b"not a folder").unwrap();
        update_until(&mut app, "the training's end", |a| {
            status(a).phase == TrainingPhase::Ended
        });
        let s = status(&app);
        let message = s.message.clone().unwrap_or_default();
        let checkpointed = s.last_checkpoint.unwrap();
        assert!(message.starts_with("error: "), "{message}");
        assert!(
            message.contains(&out.0.display().to_string()),
            "the error names the path: {message}"
        );
        assert_eq!(s.failure(), message.strip_prefix("error: "));
        assert!(
            message.ends_with(&format!("(the checkpoint of episode {checkpointed} kept)")),
            "the error says what is kept: {message}"
        );
        // The app flies on (from the start: the mission may have ended meanwhile).
        app.world_mut().write_message(MissionCommand::Restart);
        app.update();
        let before = app.world().resource::<LiveMission>().env.step_index();
        for _ in 0..4 {
            app.update();
        }
        let after = app.world().resource::<LiveMission>().env.step_index();
        assert!(
            after > before,
            "the mission stood still: {before} -> {after}"
        );
        // What was saved before is whole and resumes at its episode.
        let resumed = resume(&moved.0);
        assert!(resumed.episode() >= checkpointed);
        let rows = std::fs::read_to_string(moved.0.join("metrics.csv")).unwrap();
        assert_eq!(rows.lines().count() as u64 - 1, resumed.episode());
    }

    #[test]
    fn a_training_whose_folder_another_writer_holds_is_refused_in_the_panel_and_the_mission_flies_on()
     {
        // One writer per folder: a Start into a folder held by another writer (here a lock
        // taken as another process would) ends at once with that refusal in the panel,
        // naming the folder and the holder, writes nothing there, and the app flies on.
        let out = dir("held");
        let held = terrasweep_core::lock::FolderLock::acquire(&out.0).unwrap();
        let mut app = app();
        start(&mut app, &out.0, 4);
        update_until(&mut app, "the refusal", |a| {
            status(a).phase == TrainingPhase::Ended
        });
        let s = status(&app);
        let message = s.message.clone().unwrap_or_default();
        assert!(
            message.starts_with("error: ")
                && message.contains(&out.0.display().to_string())
                && message.contains(&format!("process {}", std::process::id()))
                && message.contains("is in use"),
            "{message}"
        );
        assert!(s.rows.is_empty());
        let files: Vec<String> = std::fs::read_dir(&out.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(files, [terrasweep_core::lock::LOCK_FILE], "nothing written");
        let before = app.world().resource::<LiveMission>().env.step_index();
        for _ in 0..4 {
            app.update();
        }
        let after = app.world().resource::<LiveMission>().env.step_index();
        assert!(after > before, "the mission stood still");
        // Once the holder lets go, the same Start trains.
        drop(held);
        start(&mut app, &out.0, 1);
        update_until(&mut app, "the training ends", |a| {
            status(a).phase == TrainingPhase::Ended && !status(a).rows.is_empty()
        });
        assert_eq!(
            status(&app).message.as_deref(),
            Some("finished its 1 episodes")
        );
    }

    #[test]
    fn closing_the_app_during_training_leaves_a_checkpoint_that_resumes() {
        let out = dir("close");
        let mut app = app();
        start(&mut app, &out.0, 100_000);
        update_until(&mut app, "two episodes", |a| status(a).rows.len() >= 2);
        app.world_mut().write_message(AppExit::Success);
        // The exit stops the worker, which checkpoints before it ends.
        app.update();
        assert!(
            app.world()
                .resource::<super::super::WorkerLink>()
                .is_stopped()
        );
        // Nothing lost: the checkpoint holds every episode metrics.csv has (the tiny preset's
        // own checkpoints come every 3 episodes).
        let written = std::fs::read_to_string(out.0.join("metrics.csv")).unwrap();
        let episodes = written.lines().count() as u64 - 1;
        assert!(episodes >= 2);
        let resumed = resume(&out.0);
        assert_eq!(resumed.episode(), episodes);
    }
}
