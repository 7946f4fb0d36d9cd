//! Training (Algorithm 3): pretrain the DQPN and the FEN when the run needs them and they are
//! not there yet (`pretrain`), then episode after episode on task spaces sampled from the
//! training set: exploring decisions, transitions into the replay buffer and updates after
//! every decision (the off-policy learners) or into the rollout storage and an update when the
//! round is over (MAPPO), and elite imitation on its schedule. Metrics go to `metrics.csv` (one
//! row per episode; for MAPPO `critic_loss` is its value loss); checkpoints (`resume`) hold
//! everything an exact resume needs and are written atomically.

use crate::config::Algorithm;
use crate::elite::EliteSchedule;
use crate::fen::{self, Fen};
use crate::learner::Learner;
use crate::metrics::{self, EpisodeRow, METRICS};
use crate::nn;
use crate::policy::{Policy, PolicyMeta};
use crate::preset::{Preset, fuji_missions};
use crate::pretrain;
use crate::replay::{Layout, Replay, Transition};
use crate::rollout::{DecisionRecord, Rollout};
use crate::steering::{Adjustment, ChangeEvent, EventLog, Progress, Steer};
use crate::teacher::{TeacherConfig, TeacherStatus};
use anyhow::{Context, bail};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::Device;
use terrasweep_core::lock::FolderLock;
use terrasweep_core::scenario::{RewardSection, Scenario};
use terrasweep_core::sim::batch::FinishedEpisode;

mod folder;
mod resume;
pub use folder::{TRAINING_DIR, latest_run, new_run, run_folder, started_with};

/// The file in a run's folder that says what it trained: algorithm, seed, episodes, preset,
/// scenario, task spaces.
pub const RUN_DESCRIPTION: &str = "run.json";
pub use resume::CHECKPOINT;

/// What a training run is.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    pub algorithm: Algorithm,
    pub preset: Preset,
    /// The mission to learn (its terrain is replaced by each training task space).
    pub scenario: Scenario,
    pub episodes: u64,
    pub out: PathBuf,
    pub seed: u64,
    pub resume: bool,
    pub device: Device,
}

pub struct Trainer {
    options: TrainOptions,
    tile_names: Vec<String>,
    rollout: Rollout,
    /// Flies elite imitation's evaluation episodes (its own seeds).
    evaluation: Rollout,
    learner: Learner,
    fen: Option<Fen>,
    /// The off-policy learners' transitions (MAPPO keeps its own rollouts).
    replay: Option<Replay>,
    elite: Option<EliteSchedule>,
    /// The preset's `[teacher]`, as changed while it runs.
    teacher: Option<TeacherConfig>,
    explore_rng: ChaCha8Rng,
    sample_rng: ChaCha8Rng,
    episode: u64,
    decisions: u64,
    env_steps: u64,
    wall_before_s: f64,
    started: Instant,
    /// `metrics.csv`, open for appending once the run is set up.
    metrics: Option<std::fs::File>,
    /// `events.csv`: the changes made while it ran.
    events: Option<EventLog>,
    /// Changes made and changes refused (with why) since the steering last heard of them.
    unreported: (Vec<ChangeEvent>, Vec<String>),
    obs_len: usize,
    /// The episode the last checkpoint holds: the one resumed from, then each one written
    /// (the app's Training panel shows it).
    last_checkpoint: Option<u64>,
    /// `out` held for this trainer alone.
    _lock: FolderLock,
}

/// A map learner needs the discrete choices and the `map` observation; the others need
/// continuous actions. The error says which preset fits.
pub fn check_algorithm_fits(algorithm: Algorithm, scenario: &Scenario) -> anyhow::Result<()> {
    use terrasweep_core::scenario::{HorizontalControl, ObservationLayout};
    let choices = scenario.control.horizontal == HorizontalControl::Choice;
    let map = scenario.observation.layout == ObservationLayout::Map;
    if algorithm.is_map_based() && !(choices && map) {
        bail!(
            "{algorithm} flies the discrete choices on the map observation ([control] horizontal \
             = \"choice\", [observation] layout = \"map\"): train it with --preset map-dqn"
        );
    }
    if !algorithm.is_map_based() && choices {
        bail!(
            "{algorithm} has continuous actions, which [control] horizontal = \"choice\" cannot \
             fly: train map-dqn on this preset, or choose another"
        );
    }
    Ok(())
}

/// How a round of training ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Round {
    /// Its episodes, as written to `metrics.csv`.
    Finished(Vec<EpisodeRow>),
    /// Given up when asked ([`Steer::Abandon`]): no rows; a checkpoint written now resumes with
    /// the same episodes.
    Abandoned,
}

impl Trainer {
    /// Sets a run up in `options.out`: a fresh one, or with `resume` the one saved there.
    pub fn new(options: TrainOptions, progress: &mut dyn FnMut(&str)) -> anyhow::Result<Trainer> {
        let out = &options.out;
        let checkpoint_path = out.join(CHECKPOINT);
        let no_checkpoint = || {
            anyhow::anyhow!(
                "--resume: {} holds no checkpoint to resume from",
                out.display()
            )
        };
        // A folder that is not there is not made only to be refused.
        if options.resume && !out.is_dir() {
            return Err(no_checkpoint());
        }
        // One writer per folder: taken before anything in it is read or written, held as long
        // as the trainer lives.
        let lock = FolderLock::acquire(out)?;
        if options.resume && !checkpoint_path.is_file() {
            return Err(no_checkpoint());
        }
        if !options.resume && checkpoint_path.exists() {
            bail!(
                "{} already holds a training run: continue it with --resume, or choose another \
                 --out",
                out.display()
            );
        }
        // A run killed while it wrote a checkpoint left its half under a temporary name (never
        // under the final one): it is of no use, and a checkpoint's can be hundreds of MB.
        for sub in [out.to_path_buf(), out.join("fen"), out.join("dqpn")] {
            terrasweep_core::io::remove_stale_temporary_files(&sub);
        }
        let preset = &options.preset;
        let mut scenario = preset.apply(&options.scenario)?;
        check_algorithm_fits(options.algorithm, &scenario)?;

        let networks = pretrain::RunNetworks {
            out: &options.out,
            preset: &options.preset,
            seed: options.seed,
            device: options.device,
        };
        if preset.dqpn.use_in_training {
            let model = networks.dqpn(&scenario, progress)?;
            scenario.detection.use_dqpn = true;
            scenario.detection.dqpn_model = model.to_string_lossy().into_owned();
        }
        let fen = if options.algorithm.uses_fen() {
            Some(networks.fen(&scenario, progress)?)
        } else {
            None
        };
        let feat_len = fen.as_ref().map_or(0, Fen::features);

        let (missions, tile_names) =
            fuji_missions(&scenario, &preset.train_tiles, &preset.train_relief_factors)?;
        let l = &preset.learner;
        let rollout = Rollout::new(
            missions.clone(),
            preset.envs,
            options.seed,
            l.gamma,
            feat_len,
        )?;
        let evaluation = Rollout::new(
            missions,
            1,
            options.seed.wrapping_add(1 << 40),
            l.gamma,
            feat_len,
        )?;
        let obs_len = rollout.obs_len();
        let layout = Layout {
            agents: rollout.uavs_per_env(),
            obs_len,
            feat_len,
        };
        let learner = Learner::new(
            options.algorithm,
            preset,
            layout,
            options.seed,
            options.device,
        );
        let replay = learner
            .is_off_policy()
            .then(|| Replay::new(layout, l.replay));
        let elite = options
            .algorithm
            .uses_elite_imitation()
            .then(|| EliteSchedule::new(&preset.elite));
        let mut rollout = rollout;
        if let Some(t) = &preset.teacher {
            if options.algorithm != Algorithm::MapPpo {
                bail!(
                    "the preset's [teacher] teaches map-ppo only; {} learns without one \
                     (remove [teacher] or train --algo map-ppo)",
                    options.algorithm
                );
            }
            let kind = t
                .kind()
                .map_err(|e| anyhow::anyhow!("preset {}: {e}", preset.name))?;
            rollout
                .set_teacher(kind)
                .map_err(|e| anyhow::anyhow!("preset {}: {e}", preset.name))?;
        }
        let metrics_path = out.join(METRICS);
        let mut trainer = Trainer {
            tile_names,
            rollout,
            evaluation,
            learner,
            fen,
            replay,
            elite,
            teacher: preset.teacher.clone(),
            explore_rng: nn::rng(options.seed, 1),
            sample_rng: nn::rng(options.seed, 2),
            episode: 0,
            decisions: 0,
            env_steps: 0,
            wall_before_s: 0.0,
            started: Instant::now(),
            metrics: None,
            events: None,
            unreported: (Vec::new(), Vec::new()),
            obs_len,
            options,
            last_checkpoint: None,
            _lock: lock,
        };
        if trainer.options.resume {
            trainer.restore(&checkpoint_path)?;
            trainer.last_checkpoint = Some(trainer.episode);
            progress(&format!(
                "resuming {} after episode {}",
                trainer.options.out.display(),
                trainer.episode
            ));
        } else {
            trainer.write_run_description(&scenario)?;
        }
        trainer.metrics = Some(metrics::open(&metrics_path, trainer.episode)?);
        let resumed_at = trainer.options.resume.then_some(trainer.decisions);
        trainer.events = Some(EventLog::open(&trainer.options.out, resumed_at)?);
        trainer.started = Instant::now();
        Ok(trainer)
    }

    pub fn episode(&self) -> u64 {
        self.episode
    }

    /// The episode the last checkpoint holds (resumed from, or written); None before the
    /// first.
    pub fn last_checkpoint(&self) -> Option<u64> {
        self.last_checkpoint
    }

    /// Episodes between checkpoints (the preset's).
    pub fn checkpoint_every(&self) -> u64 {
        self.options.preset.checkpoint_every
    }

    pub fn target_episodes(&self) -> u64 {
        self.options.episodes
    }

    pub fn is_finished(&self) -> bool {
        self.episode >= self.options.episodes
    }

    pub fn wall_s(&self) -> f64 {
        self.wall_before_s + self.started.elapsed().as_secs_f64()
    }

    pub fn elite_schedule(&self) -> Option<&EliteSchedule> {
        self.elite.as_ref()
    }

    /// The teacher's table as it stands (changed while it ran, perhaps).
    pub fn teacher(&self) -> Option<&TeacherConfig> {
        self.teacher.as_ref()
    }

    pub fn elite_schedule_mut(&mut self) -> Option<&mut EliteSchedule> {
        self.elite.as_mut()
    }

    /// The reward in force in the training environments.
    pub fn reward_section(&self) -> RewardSection {
        self.rollout.batch().envs()[0].reward_section()
    }

    /// New reward weights for every training environment, from their next step.
    pub fn set_reward_section(&mut self, reward: RewardSection) {
        self.rollout.batch_mut().set_reward_section(reward);
        self.evaluation.batch_mut().set_reward_section(reward);
    }

    fn features_of(fen: &Option<Fen>, len: usize, device: Device, inputs: &[f32]) -> Vec<f32> {
        match fen {
            Some(f) => {
                tch::no_grad(|| nn::values(&f.forward(&fen::inputs_tensor(inputs, len, device))))
            }
            None => Vec::new(),
        }
    }

    /// One round: an episode in every training environment, learning as it goes, and elite
    /// imitation when it is due. Returns the rows written to `metrics.csv`.
    pub fn run_episode(&mut self) -> anyhow::Result<Vec<EpisodeRow>> {
        match self.run_episode_steered(&mut |_| Vec::new())? {
            Round::Finished(rows) => Ok(rows),
            Round::Abandoned => Ok(Vec::new()),
        }
    }

    /// A round as [`Trainer::run_episode`], asking `steer` before every decision what to change
    /// or whether to give up. `steer` may block (a paused training waits inside it). A change
    /// the trainer refuses (an elite value on a learner without elite imitation, a value out
    /// of range) does not stop the training: the next [`Progress`] says why.
    pub fn run_episode_steered(
        &mut self,
        steer: &mut dyn FnMut(&Progress) -> Vec<Steer>,
    ) -> anyhow::Result<Round> {
        let device = self.options.device;
        let fen_len = self.rollout.fen_input_len();
        let l = self.options.preset.learner.clone();
        let mut stats = Vec::new();
        let updates_before = self.learner.updates();
        let round_start = self.rollout.batch().position();
        // The teacher's weight for this round, by the schedule (0: it is not asked).
        self.apply_teacher_weight();
        {
            let fen = &self.fen;
            let mut features = |inputs: &[f32]| Self::features_of(fen, fen_len, device, inputs);
            self.rollout.begin(&mut features);
        }
        let mut finished: Vec<FinishedEpisode> = Vec::new();
        let (decisions_before, steps_before) = (self.decisions, self.env_steps);
        while !self.rollout.all_done() {
            let asked = steer(&self.progress());
            self.unreported.0.clear();
            self.unreported.1.clear();
            for s in asked {
                match s {
                    Steer::Adjust(a) => {
                        if let Err(e) = self.adjust(&a) {
                            self.unreported.1.push(format!("{e:#}"));
                        }
                    }
                    Steer::Abandon => {
                        self.rollout.batch_mut().restore(round_start);
                        self.learner.abandon_round();
                        return Ok(Round::Abandoned);
                    }
                }
            }
            let fen = &self.fen;
            let mut features = |inputs: &[f32]| Self::features_of(fen, fen_len, device, inputs);
            let explore = &mut self.explore_rng;
            let learner = &mut self.learner;
            // Only off-policy learners warm up on uniform random decisions: an on-policy one
            // must learn from its own policy's.
            let warm = learner.is_off_policy() && self.decisions < l.warmup_decisions;
            // Over the preset's episodes, not `--episodes`: a run resumed with a larger target
            // keeps the schedule it started with.
            let horizon = self.options.preset.episodes.max(1);
            let decay_episodes = horizon as f64 * l.exploration_decay_share.clamp(1e-6, 1.0);
            let progress = (self.episode as f64 / decay_episodes).min(1.0);
            let sigma =
                l.exploration_noise + (l.exploration_noise_final - l.exploration_noise) * progress;
            let mut choose = |obs: &[f32], feat: &[f32], out: &mut [[f64; 3]]| {
                if warm {
                    for d in out.iter_mut() {
                        *d = [0; 3].map(|_| explore.random_range(-1.0..=1.0));
                    }
                    return;
                }
                learner.explore(obs, feat, sigma, explore, out);
            };
            let record = self
                .rollout
                .decide(&mut choose, &mut features, &mut |_| {})?;
            self.learner.observe(&record);
            if let Some(replay) = self.replay.as_mut() {
                store(replay, &record, self.obs_len, self.rollout.feat_len());
            }
            self.decisions += 1;
            self.env_steps += record.env_steps;
            finished.extend(record.finished);
            if let Some(replay) = self.replay.as_mut()
                && self.decisions >= l.warmup_decisions
                && replay.len() >= l.batch
            {
                for _ in 0..l.updates_per_decision {
                    let batch = replay.sample(&mut self.sample_rng, l.batch, device);
                    stats.push(self.learner.update(&batch));
                }
            }
        }
        let progress = self.episode as f64 / self.options.preset.episodes.max(1) as f64;
        stats.extend(self.learner.finish_round(&mut self.sample_rng, progress));
        let teacher_round = self.learner.take_teacher_round();
        let critic_n = stats.len();
        let critic_sum: f64 = stats.iter().map(|s| s.critic_loss).sum();
        let actor: Vec<f64> = stats.iter().filter_map(|s| s.actor_loss).collect();
        let mut rows = Vec::with_capacity(finished.len());
        for f in &finished {
            self.episode += 1;
            rows.push(EpisodeRow {
                episode: self.episode,
                tile: self.tile_names[f.task].clone(),
                seed: f.seed,
                reward: f.metrics.reward_per_agent,
                coverage: f.metrics.coverage,
                completion_time_s: f.metrics.completion_time_s,
                steps: f.metrics.steps,
                flyouts: f.metrics.flyouts,
                collisions: f.metrics.collisions,
                redundant: f.metrics.redundant,
                critic_loss: (critic_n > 0).then(|| critic_sum / critic_n as f64),
                actor_loss: (!actor.is_empty())
                    .then(|| actor.iter().sum::<f64>() / actor.len() as f64),
                updates: self.learner.updates() - updates_before,
                decisions: self.decisions - decisions_before,
                env_steps: self.env_steps - steps_before,
                ei_vartheta: self.elite.map(|e| e.vartheta),
                ei_delta: self.elite.map(|e| e.delta),
                ei_elite: None,
                ei_overhead_s: None,
                teacher_weight: teacher_round.map(|t| t.weight),
                teacher_agreement: teacher_round.map(|t| t.agreement),
                wall_s: 0.0,
            });
        }
        if let Some(schedule) = self.elite
            && schedule.due(self.episode)
        {
            let start = Instant::now();
            let rewards = self.evaluation_rewards()?;
            let imitation = self
                .elite
                .as_mut()
                .zip(self.learner.actors())
                .map(|(s, actors)| s.imitate(actors, &rewards));
            if let (Some(row), Some(i)) = (rows.last_mut(), imitation) {
                row.ei_elite = Some(i.elite);
                row.ei_overhead_s = Some(start.elapsed().as_secs_f64());
                row.ei_vartheta = self.elite.map(|e| e.vartheta);
                row.ei_delta = self.elite.map(|e| e.delta);
            }
        }
        let wall = self.wall_s();
        let path = self.options.out.join(METRICS);
        for row in &mut rows {
            row.wall_s = wall;
            if let Some(file) = self.metrics.as_mut() {
                writeln!(file, "{}", row.csv())
                    .and_then(|()| file.flush())
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
        }
        Ok(Round::Finished(rows))
    }

    /// Where the training stands, with the changes not reported yet (they are reported once:
    /// the next call to `steer`, or [`Trainer::take_progress`], clears them).
    fn progress(&self) -> Progress<'_> {
        Progress {
            episode: self.episode,
            target_episodes: self.options.episodes,
            decision: self.decisions,
            reward: self.reward_section(),
            elite: self.elite,
            teacher: self.teacher.as_ref().and_then(|t| {
                Some(TeacherStatus {
                    pilot: t.kind().ok()?,
                    weight: t.weight,
                    decay_share: t.decay_share,
                    weight_now: self.teacher_weight_now(),
                })
            }),
            changes: &self.unreported.0,
            refused: &self.unreported.1,
        }
    }

    /// [`Progress`] between rounds, as `steer` would see it; clears what it reports.
    pub fn take_progress<T>(&mut self, f: impl FnOnce(&Progress) -> T) -> T {
        let t = f(&self.progress());
        self.unreported.0.clear();
        self.unreported.1.clear();
        t
    }

    /// A steered round, then a checkpoint when the round crossed a multiple of the preset's
    /// `checkpoint_every` or finished the run: the loop of `terrasweep train` and of the app's
    /// training alike. A loop that stops before the run is finished checkpoints itself.
    pub fn train_round(
        &mut self,
        steer: &mut dyn FnMut(&Progress) -> Vec<Steer>,
    ) -> anyhow::Result<Round> {
        let before = self.episode;
        let round = self.run_episode_steered(steer)?;
        let every = self.checkpoint_every().max(1);
        if self.episode / every > before / every || self.is_finished() {
            self.checkpoint()?;
        }
        Ok(round)
    }

    /// Applies a change now and logs it in `events.csv`; returns what it logged.
    pub fn adjust(&mut self, adjustment: &Adjustment) -> anyhow::Result<Vec<ChangeEvent>> {
        let (episode, decision) = (self.episode, self.decisions);
        let event = move |parameter: &str, old: f64, new: f64| ChangeEvent {
            episode,
            decision,
            parameter: parameter.to_string(),
            old,
            new,
        };
        let mut events = Vec::new();
        match adjustment {
            Adjustment::Reward(weight, value) => {
                weight.check(*value)?;
                let mut reward = self.reward_section();
                let old = reward.weight(*weight);
                if old != *value {
                    *reward.weight_mut(*weight) = *value;
                    events.push(event(weight.name(), old, *value));
                    self.set_reward_section(reward);
                }
            }
            Adjustment::Elite(parameter, value) => {
                let Some(schedule) = self.elite.as_mut() else {
                    bail!(
                        "{} has no elite imitation to change",
                        self.options.algorithm
                    );
                };
                let old = schedule.get(*parameter);
                schedule
                    .set(*parameter, *value)
                    .map_err(anyhow::Error::msg)?;
                events.push(event(parameter.name(), old, *value));
            }
            Adjustment::Teacher(parameter, value) => {
                let Some(teacher) = self.teacher.as_ref() else {
                    bail!("this training has no teacher (its preset has no [teacher])");
                };
                let old = teacher.get(*parameter);
                let changed = teacher
                    .with(*parameter, *value)
                    .map_err(anyhow::Error::msg)?;
                self.teacher = Some(changed);
                self.apply_teacher_weight();
                events.push(event(parameter.name(), old, *value));
            }
            Adjustment::ImitateNow => {
                let Some(before) = self.elite else {
                    bail!("{} has no elite imitation", self.options.algorithm);
                };
                if let Some(elite) = self.imitate_now()? {
                    // For imitate_now, old is the vartheta it blended with, new the elite.
                    events.push(event("imitate_now", before.vartheta, elite as f64));
                    if let Some(after) = self.elite {
                        events.push(event("ei_vartheta", before.vartheta, after.vartheta));
                        events.push(event("ei_delta", before.delta, after.delta));
                    }
                }
            }
        }
        if let Some(log) = self.events.as_mut() {
            log.write(&events)?;
        }
        self.unreported.0.extend(events.iter().cloned());
        Ok(events)
    }

    /// The teacher's weight now, by its schedule (0 without a teacher).
    fn teacher_weight_now(&self) -> f64 {
        self.teacher.as_ref().map_or(0.0, |t| {
            t.weight_at(self.episode, self.options.preset.episodes)
        })
    }

    /// The learner and the rollout take the teacher's weight now: from the next decision the
    /// teacher is asked (while it is above 0) and the round's update weighs its term by it.
    fn apply_teacher_weight(&mut self) {
        let w = self.teacher_weight_now();
        self.learner.set_teacher_weight(w);
        self.rollout.ask_teacher = w > 0.0;
    }

    /// Elite imitation's evaluation episode: every actor without noise, each agent's step
    /// rewards.
    fn evaluation_rewards(&mut self) -> anyhow::Result<Vec<Vec<f64>>> {
        let device = self.options.device;
        let fen_len = self.evaluation.fen_input_len();
        let fen = &self.fen;
        let learner = &self.learner;
        let mut features = |inputs: &[f32]| Self::features_of(fen, fen_len, device, inputs);
        let n = self.evaluation.uavs_per_env();
        let mut rewards = vec![Vec::new(); n];
        self.evaluation.begin(&mut features);
        while !self.evaluation.all_done() {
            self.evaluation.decide(
                &mut |obs, feat, out| learner.greedy(obs, feat, out),
                &mut features,
                &mut |batch| {
                    for (i, r) in batch.rewards().iter().enumerate() {
                        rewards[i].push(*r);
                    }
                },
            )?;
        }
        Ok(rewards)
    }

    /// Imitates the elite now, whatever the schedule says (it still advances).
    pub fn imitate_now(&mut self) -> anyhow::Result<Option<usize>> {
        if self.elite.is_none() {
            return Ok(None);
        }
        let rewards = self.evaluation_rewards()?;
        Ok(self
            .elite
            .as_mut()
            .zip(self.learner.actors())
            .map(|(s, actors)| s.imitate(actors, &rewards).elite))
    }

    pub fn save_policy(&self) -> anyhow::Result<()> {
        Policy::save(
            &self.options.out,
            &self.policy_meta(),
            &self.learner.policy_network(),
            self.fen.as_ref(),
        )?;
        Ok(())
    }

    /// The policy as it stands, in memory, sharing nothing with the trainer (what the app
    /// hands its mission while training goes on).
    pub fn policy_snapshot(&self) -> Policy {
        Policy::from_parts(
            self.policy_meta(),
            self.learner.policy_network(),
            self.fen.as_ref().map(Fen::detached_copy),
            self.options.device,
        )
    }

    fn policy_meta(&self) -> PolicyMeta {
        PolicyMeta::new(
            self.options.algorithm,
            &self.options.preset,
            self.rollout.batch().envs()[0].scenario(),
            self.learner.layout(),
            self.fen.is_some(),
            self.episode,
            self.tile_names.clone(),
        )
    }

    fn write_run_description(&self, scenario: &Scenario) -> anyhow::Result<()> {
        let o = &self.options;
        let description = serde_json::json!({
            "algorithm": o.algorithm,
            "seed": o.seed,
            "episodes": o.episodes,
            "device": format!("{:?}", o.device),
            "preset": o.preset,
            "scenario": scenario,
            "train_tiles": self.tile_names,
        });
        let path = o.out.join(RUN_DESCRIPTION);
        terrasweep_core::io::write_atomically(
            &path,
            serde_json::to_string_pretty(&description)?.as_bytes(),
        )
        .with_context(|| format!("cannot write {}", path.display()))
    }

    pub fn out(&self) -> &Path {
        &self.options.out
    }
}

/// Puts the joint transition of every environment that decided into the replay buffer.
fn store(replay: &mut Replay, r: &DecisionRecord, obs_len: usize, feat_len: usize) {
    let n = r.decided.len().max(1);
    let per_env = r.active.len() / n;
    let (ol, fl) = (obs_len, feat_len);
    for (e, &decided) in r.decided.iter().enumerate() {
        if !decided {
            continue;
        }
        let u = e * per_env..(e + 1) * per_env;
        replay.push(&Transition {
            obs: &r.obs[u.start * ol..u.end * ol],
            feat: &r.feat[u.start * fl..u.end * fl],
            actions: &r.decisions[u.start * 3..u.end * 3],
            rewards: &r.rewards[u.clone()],
            next_obs: &r.next_obs[u.start * ol..u.end * ol],
            next_feat: &r.next_feat[u.start * fl..u.end * fl],
            active: &r.active[u],
            terminal: r.outcomes[e].terminated,
            discount: r.discounts[e],
        });
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A preset small enough to train in seconds (the integration tests use it too).
    pub const TINY: &str = include_str!("../../../../tests/data/tiny-preset.toml");

    struct Dir(PathBuf);

    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn dir(name: &str) -> Dir {
        let d =
            std::env::temp_dir().join(format!("terrasweep-train-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        Dir(d)
    }

    /// The tiny preset of the map learners (choices, mask, map observation).
    pub const TINY_MAP: &str = include_str!("../../../../tests/data/tiny-map-preset.toml");

    fn options(out: &Path, algorithm: Algorithm, episodes: u64, resume: bool) -> TrainOptions {
        let preset = if algorithm.is_map_based() {
            Preset::parse("tiny-map", TINY_MAP).unwrap()
        } else {
            Preset::parse("tiny", TINY).unwrap()
        };
        TrainOptions {
            algorithm,
            preset,
            scenario: Scenario::default(),
            episodes,
            out: out.to_path_buf(),
            seed: 3,
            resume,
            device: Device::Cpu,
        }
    }

    fn train(out: &Path, episodes: u64, resume: bool) -> Vec<EpisodeRow> {
        train_with(Algorithm::FaEimarl, out, episodes, resume)
    }

    fn train_with(
        algorithm: Algorithm,
        out: &Path,
        episodes: u64,
        resume: bool,
    ) -> Vec<EpisodeRow> {
        let mut t = Trainer::new(options(out, algorithm, episodes, resume), &mut |_| {}).unwrap();
        // The loop `terrasweep train` runs: it checkpoints when due and at the end.
        let mut rows = Vec::new();
        while !t.is_finished() {
            if let Round::Finished(r) = t.train_round(&mut |_| Vec::new()).unwrap() {
                rows.extend(r);
            }
        }
        rows
    }

    /// metrics.csv without its wall-clock columns.
    fn metrics(out: &Path) -> Vec<String> {
        let text = std::fs::read_to_string(out.join(METRICS)).unwrap();
        let header: Vec<&str> = crate::metrics::COLUMNS.split(',').collect();
        text.lines()
            .map(|l| {
                l.split(',')
                    .zip(&header)
                    .filter(|(_, h)| !matches!(**h, "wall_s" | "ei_overhead_s"))
                    .map(|(v, _)| v)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    }

    #[test]
    fn training_interrupted_and_resumed_equals_one_run_straight_through() {
        let (straight, split) = (dir("straight"), dir("split"));
        let rows = train(&straight.0, 6, false);
        assert_eq!(rows.len(), 6);
        assert!(
            rows.iter().any(|r| r.ei_elite.is_some()),
            "elite imitation ran"
        );
        assert!(rows.iter().any(|r| r.updates > 0), "the learner updated");
        let tiles: std::collections::BTreeSet<_> = rows.iter().map(|r| r.tile.clone()).collect();
        assert_eq!(tiles.len(), 2, "episodes sample both task spaces");

        train(&split.0, 3, false);
        // A run that died after its checkpoint leaves rows the checkpoint does not hold.
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(split.0.join(METRICS))
            .unwrap();
        writeln!(f, "4,fuji:0,123,half a line").unwrap();
        train(&split.0, 6, true);
        assert_eq!(metrics(&straight.0), metrics(&split.0));
        let a = Trainer::load_checkpoint(&straight.0.join(CHECKPOINT)).unwrap();
        let b = Trainer::load_checkpoint(&split.0.join(CHECKPOINT)).unwrap();
        assert_eq!(a.len(), b.len());
        for (name, t) in &a {
            let same = t.size() == b[name].size() && t.equal(&b[name]);
            assert!(same, "{name} differs");
        }
        // The policy flies: it was written beside the checkpoint.
        let policy = crate::policy::LoadedPolicy::load(&straight.0).unwrap();
        assert_eq!(policy.meta().episodes_trained, 6);
    }

    #[test]
    fn every_baseline_trains_interrupted_and_resumed_as_one_run_straight_through() {
        for algorithm in [
            Algorithm::Matd3,
            Algorithm::Maddpg,
            Algorithm::Masac,
            Algorithm::Mappo,
            Algorithm::MapDqn,
            Algorithm::MapPpo,
        ] {
            let (straight, split) = (dir("base-straight"), dir("base-split"));
            let rows = train_with(algorithm, &straight.0, 4, false);
            assert!(rows.iter().any(|r| r.updates > 0), "{algorithm} updated");
            assert!(
                rows.iter()
                    .all(|r| r.ei_elite.is_none() && r.ei_delta.is_none())
            );
            train_with(algorithm, &split.0, 2, false);
            train_with(algorithm, &split.0, 4, true);
            assert_eq!(metrics(&straight.0), metrics(&split.0), "{algorithm}");
            assert!(
                !straight.0.join("fen").exists(),
                "{algorithm} pretrained a FEN it does not use"
            );
        }
    }

    #[test]
    fn the_saved_policy_decides_as_the_trainer_does() {
        for algorithm in [
            Algorithm::FaEimarl,
            Algorithm::Maddpg,
            Algorithm::Masac,
            Algorithm::Mappo,
            Algorithm::MapDqn,
            Algorithm::MapPpo,
        ] {
            let out = dir("policy");
            let mut t = Trainer::new(options(&out.0, algorithm, 2, false), &mut |_| {}).unwrap();
            t.run_episode().unwrap();
            t.run_episode().unwrap();
            t.save_policy().unwrap();
            let policy = crate::policy::Policy::load(&out.0, Device::Cpu).unwrap();
            assert_eq!(policy.meta.algorithm, algorithm);
            // Mid-episode: the UAVs have sensed terrain and moved.
            let env = &t.rollout.batch().envs()[0];
            let (obs, feat) = t.rollout.observations();
            let mut trained = vec![[0.0; 3]; env.uav_count()];
            t.learner.greedy(obs, feat, &mut trained);
            let mut flown = vec![[0.0; 3]; env.uav_count()];
            policy.decide(env, &mut flown);
            for (a, b) in trained.iter().zip(&flown) {
                for c in 0..3 {
                    // A map learner ranks fewer than three allowed choices with NaN after.
                    let same = (a[c] - b[c]).abs() < 1e-5 || (a[c].is_nan() && b[c].is_nan());
                    assert!(same, "{algorithm}: {trained:?} vs {flown:?}");
                }
            }
        }
    }

    #[test]
    fn a_short_map_training_beats_hold_random_and_its_untrained_network() {
        // The rule: 40 episodes of map-dqn on the tiny preset's training task spaces make a
        // pilot that, on a task space it never trained on, earns more reward per agent (new
        // DPs seen, less energy) than hovering, random flight and the same network untrained.
        use terrasweep_core::planner::{PilotChoice, PlannerKind, fly};
        let (untrained, trained) = (dir("map-untrained"), dir("map-trained"));
        let t = Trainer::new(
            options(&untrained.0, Algorithm::MapDqn, 1, false),
            &mut |_| {},
        )
        .unwrap();
        t.save_policy().unwrap();
        train_with(Algorithm::MapDqn, &trained.0, 40, false);
        let preset = Preset::parse("tiny-map", TINY_MAP).unwrap();
        let scenario = preset
            .apply(&Scenario::default())
            .unwrap()
            .over_terrain("fuji:8");
        let mission = std::sync::Arc::new(
            terrasweep_core::sim::Mission::new(scenario, Path::new(".")).unwrap(),
        );
        let reward_of = |pilot: &PilotChoice| -> f64 {
            let seeds = 100..106u64;
            let total: f64 = seeds
                .clone()
                .map(|seed| {
                    let mut env = terrasweep_core::sim::Env::with_seed(mission.clone(), seed);
                    fly(&mut env, pilot.pilot(seed).as_mut(), |_| {});
                    env.metrics().reward_per_agent
                })
                .sum();
            total / seeds.count() as f64
        };
        let learned = reward_of(&crate::policy::load_pilot(&trained.0).unwrap());
        for (name, other) in [
            ("hold", PilotChoice::Planner(PlannerKind::Hold)),
            ("random", PilotChoice::Planner(PlannerKind::Random)),
            (
                "untrained",
                crate::policy::load_pilot(&untrained.0).unwrap(),
            ),
        ] {
            let theirs = reward_of(&other);
            assert!(
                learned > theirs,
                "learned {learned:.1} against {name} {theirs:.1}"
            );
        }
    }

    #[test]
    fn one_map_policy_loads_and_flies_fleets_of_1_to_15() {
        // The rule: one trained map policy (no UAV index in its input) flies any fleet from 1
        // to 15 UAVs with no collision and no fly-out, seeing more of the task space than the
        // same fleet hovering.
        use terrasweep_core::planner::{PilotChoice, PlannerKind, fly};
        let trained = dir("map-fleets");
        train_with(Algorithm::MapDqn, &trained.0, 20, false);
        let policy = crate::policy::load_pilot(&trained.0).unwrap();
        let preset = Preset::parse("tiny-map", TINY_MAP).unwrap();
        for uavs in [1, 2, 4, 8, 15] {
            let mut scenario = preset
                .apply(&Scenario::default())
                .unwrap()
                .over_terrain("fuji:8");
            scenario.fleet.uavs = uavs;
            let mission = std::sync::Arc::new(
                terrasweep_core::sim::Mission::new(scenario, Path::new(".")).unwrap(),
            );
            let flown = |pilot: &PilotChoice| {
                let mut env = terrasweep_core::sim::Env::with_seed(mission.clone(), 7);
                fly(&mut env, pilot.pilot(7).as_mut(), |_| {});
                env.metrics()
            };
            let mine = flown(&policy);
            let hold = flown(&PilotChoice::Planner(PlannerKind::Hold));
            assert_eq!(mine.energy_j.len(), uavs);
            assert_eq!((mine.collisions, mine.flyouts), (0, 0), "{uavs} UAVs");
            assert!(
                mine.sensed_plots > hold.sensed_plots,
                "{uavs} UAVs: {} DPs seen against hovering's {}",
                mine.sensed_plots,
                hold.sensed_plots
            );
        }
    }

    #[test]
    fn changes_while_training_reach_the_trainer_are_logged_and_survive_a_resume() {
        use crate::elite::EliteParameter;
        use crate::steering;
        use terrasweep_core::scenario::RewardWeight;
        let out = dir("steer");
        let mut t =
            Trainer::new(options(&out.0, Algorithm::FaEimarl, 6, false), &mut |_| {}).unwrap();
        let paper = t.reward_section();
        let wanted_pr = paper.pr * 2.0;
        let mut asked = 0;
        let round = t
            .train_round(&mut |_| {
                asked += 1;
                match asked {
                    2 => vec![
                        Steer::Adjust(Adjustment::Reward(RewardWeight::Pr, wanted_pr)),
                        Steer::Adjust(Adjustment::Reward(RewardWeight::A1, 3.0)),
                        // The weight it has already: nothing to log.
                        Steer::Adjust(Adjustment::Reward(RewardWeight::Pn, paper.pn)),
                        Steer::Adjust(Adjustment::Elite(EliteParameter::Delta0, 4.0)),
                    ],
                    3 => vec![Steer::Adjust(Adjustment::ImitateNow)],
                    _ => Vec::new(),
                }
            })
            .unwrap();
        assert!(matches!(round, Round::Finished(ref rows) if rows.len() == 1));
        // Every training environment flies the new weights.
        for env in t.rollout.batch().envs() {
            assert_eq!(
                (env.reward_section().pr, env.reward_section().a1),
                (wanted_pr, 3.0)
            );
        }
        let schedule = t.elite_schedule().copied().unwrap();
        assert_eq!(schedule.imitations, 1, "imitate now ran");
        assert_eq!((schedule.initial_delta(), schedule.delta), (4.0, 8.0));
        let events = steering::read_events(&out.0.join(steering::EVENTS)).unwrap();
        let names: Vec<&str> = events.iter().map(|e| e.parameter.as_str()).collect();
        assert_eq!(
            names,
            [
                "pr",
                "a1",
                "ei_delta0",
                "imitate_now",
                "ei_vartheta",
                "ei_delta"
            ]
        );
        assert_eq!((events[0].old, events[0].new), (paper.pr, wanted_pr));
        assert!(
            events
                .iter()
                .all(|e| e.episode == 0 && (e.decision == 1 || e.decision == 2))
        );

        // Abandoned mid-round, checkpointed, resumed: the changed values carry over and the
        // abandoned round's episode is flown again.
        let mut asked = 0;
        let round = t
            .run_episode_steered(&mut |_| {
                asked += 1;
                if asked == 3 {
                    vec![Steer::Abandon]
                } else {
                    Vec::new()
                }
            })
            .unwrap();
        assert_eq!(round, Round::Abandoned);
        assert_eq!(t.episode(), 1);
        t.checkpoint().unwrap();
        // One writer per folder: the trainer lets go of it before the probe takes it.
        drop(t);
        let next_seed = {
            let mut probe =
                Trainer::new(options(&out.0, Algorithm::FaEimarl, 6, true), &mut |_| {}).unwrap();
            probe.run_episode().unwrap()[0].seed
        };
        let resumed =
            Trainer::new(options(&out.0, Algorithm::FaEimarl, 6, true), &mut |_| {}).unwrap();
        assert_eq!(resumed.reward_section().pr, wanted_pr);
        assert_eq!(resumed.elite_schedule().copied(), Some(schedule));
        assert_eq!(
            steering::read_events(&out.0.join(steering::EVENTS))
                .unwrap()
                .len(),
            events.len()
        );
        let straight = dir("steer-straight");
        let rows = train(&straight.0, 2, false);
        assert_eq!(
            next_seed, rows[1].seed,
            "the abandoned episode is flown again"
        );
    }

    #[test]
    fn issue_21_a_run_killed_between_its_checkpoint_and_its_policy_ends_with_its_last_policy() {
        // The checkpoint is written before the policy: a finished run killed between the two
        // held its previous policy, and resuming it (nothing left to train) kept that one.
        let (straight, killed) = (dir("policy-straight"), dir("policy-killed"));
        train(&straight.0, 3, false);
        train(&killed.0, 2, false);
        let older = std::fs::read(killed.0.join(crate::policy::FILE)).unwrap();
        train(&killed.0, 3, true);
        // Episode 3's checkpoint written, its policy not: put episode 2's back.
        std::fs::write(killed.0.join(crate::policy::FILE), &older).unwrap();
        let resumed = Trainer::new(
            options(&killed.0, Algorithm::FaEimarl, 3, true),
            &mut |_| {},
        )
        .unwrap();
        assert!(resumed.is_finished());
        assert_eq!(
            std::fs::read(killed.0.join(crate::policy::FILE)).unwrap(),
            std::fs::read(straight.0.join(crate::policy::FILE)).unwrap(),
            "the policy is the finished run's"
        );
    }

    #[test]
    fn a_checkpoint_round_trip_is_exact() {
        let out = dir("roundtrip");
        train(&out.0, 3, false);
        let first = Trainer::load_checkpoint(&out.0.join(CHECKPOINT)).unwrap();
        // Resuming loads every tensor; saving again at once writes the same ones.
        let mut t =
            Trainer::new(options(&out.0, Algorithm::FaEimarl, 3, true), &mut |_| {}).unwrap();
        assert_eq!(t.episode(), 3);
        t.checkpoint().unwrap();
        let again = Trainer::load_checkpoint(&out.0.join(CHECKPOINT)).unwrap();
        for (name, v) in &first {
            assert!(v.equal(&again[name]), "{name} changed in the round trip");
        }
    }

    #[test]
    fn runs_refuse_what_would_lose_work_or_mix_runs() {
        let out = dir("refuse");
        let err = |o: TrainOptions| Trainer::new(o, &mut |_| {}).err().unwrap().to_string();
        let e = err(options(&out.0, Algorithm::FaEimarl, 3, true));
        assert!(e.contains("holds no checkpoint"), "{e}");
        train(&out.0, 2, false);
        let e = err(options(&out.0, Algorithm::FaEimarl, 3, false));
        assert!(e.contains("--resume"), "{e}");
        // One writer per folder: while a trainer holds it, a second is refused, resuming or
        // not, naming the holder.
        let holder =
            Trainer::new(options(&out.0, Algorithm::FaEimarl, 3, true), &mut |_| {}).unwrap();
        for resume in [true, false] {
            let e = err(options(&out.0, Algorithm::FaEimarl, 3, resume));
            assert!(
                e.contains("is in use") && e.contains(&format!("process {}", std::process::id())),
                "{e}"
            );
        }
        drop(holder);
        let e = err(options(&out.0, Algorithm::Eimarl, 3, true));
        assert!(e.contains("algorithm"), "{e}");
        std::fs::write(out.0.join(CHECKPOINT), b"garbage").unwrap();
        let e = err(options(&out.0, Algorithm::FaEimarl, 3, true));
        assert!(e.contains("checkpoint"), "{e}");
    }
}
