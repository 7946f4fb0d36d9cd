//! Many simulators stepped together across threads, each flying one mission of a task set
//! (Algorithm 3 samples a task space per episode). One call steps every environment, each on
//! its own, so results equal stepping them one by one.
//!
//! A finished environment waits: its terminal observation, last rewards, outcome and the
//! episode's metrics stay readable until [`EnvBatch::reset_finished`] starts its next episode
//! on a newly sampled task with the next seed.

use crate::scenario::RewardSection;
use crate::sim::Mission;
use crate::sim::{Env, EpisodeMetrics, SimError, StepOutcome};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::Arc;

/// An episode that ended in the last step.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedEpisode {
    pub env: usize,
    /// Index of its mission in the task set.
    pub task: usize,
    pub seed: u64,
    pub outcome: StepOutcome,
    pub metrics: EpisodeMetrics,
}

/// Where the batch's episode sequence stands: enough to continue it exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchPosition {
    pub episodes_started: u64,
    pub sampler_word_pos: u128,
}

#[derive(Debug, Clone)]
pub struct EnvBatch {
    envs: Vec<Env>,
    tasks: Vec<Arc<Mission>>,
    task_of: Vec<usize>,
    /// Episode n of the batch (counted in the order episodes start) uses seed `base_seed + n`.
    base_seed: u64,
    episodes_started: u64,
    /// Draws each new episode's task.
    sampler: ChaCha8Rng,
    uavs_per_env: usize,
    observations: Vec<f32>,
    rewards: Vec<f64>,
    outcomes: Vec<StepOutcome>,
    finished: Vec<FinishedEpisode>,
    /// Reward weights set on the batch: every episode flies them, whichever task it samples
    /// (a new task brings its own scenario's otherwise).
    reward: Option<RewardSection>,
}

impl EnvBatch {
    /// `count` environments over one mission.
    pub fn new(mission: Arc<Mission>, count: usize, base_seed: u64) -> EnvBatch {
        Self::with_tasks(vec![mission], count, base_seed)
            .unwrap_or_else(|_| unreachable!("a single task always matches itself"))
    }

    /// `count` environments, each episode on a task sampled uniformly from `tasks`; every task
    /// must have the same fleet size, DP grid and observation.
    pub fn with_tasks(
        tasks: Vec<Arc<Mission>>,
        count: usize,
        base_seed: u64,
    ) -> Result<EnvBatch, SimError> {
        let first = tasks
            .first()
            .ok_or_else(|| SimError::Mismatch("a batch needs at least one task".into()))?;
        let mut probe = Env::with_seed(first.clone(), 0);
        for t in &tasks[1..] {
            probe.reset_onto(t.clone(), 0)?;
        }
        let uavs_per_env = probe.uav_count();
        let observation_len = probe.observation_len();
        let mut sampler = ChaCha8Rng::seed_from_u64(base_seed);
        sampler.set_stream(2);
        let mut batch = EnvBatch {
            envs: Vec::with_capacity(count),
            task_of: Vec::with_capacity(count),
            tasks,
            base_seed,
            episodes_started: 0,
            sampler,
            uavs_per_env,
            observations: vec![0.0; count * uavs_per_env * observation_len],
            rewards: vec![0.0; count * uavs_per_env],
            outcomes: vec![StepOutcome::default(); count],
            finished: Vec::new(),
            reward: None,
        };
        for _ in 0..count {
            let (task, seed) = batch.next_episode();
            batch
                .envs
                .push(Env::with_seed(batch.tasks[task].clone(), seed));
            batch.task_of.push(task);
        }
        for e in 0..count {
            batch.gather(e);
        }
        Ok(batch)
    }

    fn next_episode(&mut self) -> (usize, u64) {
        let task = if self.tasks.len() == 1 {
            0
        } else {
            self.sampler.random_range(0..self.tasks.len())
        };
        let seed = self.base_seed.wrapping_add(self.episodes_started);
        self.episodes_started += 1;
        (task, seed)
    }

    pub fn position(&self) -> BatchPosition {
        BatchPosition {
            episodes_started: self.episodes_started,
            sampler_word_pos: self.sampler.get_word_pos(),
        }
    }

    /// Continues the episode sequence from `position` (every environment is reset).
    pub fn restore(&mut self, position: BatchPosition) {
        self.episodes_started = position.episodes_started;
        self.sampler.set_word_pos(position.sampler_word_pos);
    }

    /// Starts a new episode in every environment, each on a newly sampled task.
    pub fn reset_all(&mut self) {
        for e in 0..self.envs.len() {
            self.reset_env(e);
        }
    }

    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// New reward weights for every environment, from its next step, and for every episode
    /// after, on whichever task.
    pub fn set_reward_section(&mut self, reward: RewardSection) {
        self.reward = Some(reward);
        for env in &mut self.envs {
            env.set_reward_section(reward);
        }
    }

    pub fn envs_mut(&mut self) -> &mut [Env] {
        &mut self.envs
    }

    pub fn tasks(&self) -> &[Arc<Mission>] {
        &self.tasks
    }

    /// The task each environment flies now.
    pub fn task_of(&self, env: usize) -> usize {
        self.task_of[env]
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn uavs_per_env(&self) -> usize {
        self.uavs_per_env
    }

    /// Steps every environment with its UAVs' actions (`actions` holds the first environment's
    /// UAVs, then the second's, ...: exactly `len() * uavs_per_env()`). Environments whose
    /// episode is over stay as they are. The episodes that end in this step are listed by
    /// [`EnvBatch::finished`] until the next step.
    pub fn step(&mut self, actions: &[[f64; 3]]) -> Result<(), SimError> {
        let per_env = self.uavs_per_env;
        if actions.len() != self.envs.len() * per_env {
            return Err(SimError::ActionCount {
                expected: self.envs.len() * per_env,
                got: actions.len(),
            });
        }
        let was_done: Vec<bool> = self.outcomes.iter().map(|o| o.is_done()).collect();
        self.envs
            .par_iter_mut()
            .zip(actions.par_chunks_exact(per_env))
            .zip(self.outcomes.par_iter_mut())
            .try_for_each(|((env, actions), outcome)| -> Result<(), SimError> {
                *outcome = env.step(actions)?;
                Ok(())
            })?;
        self.finished.clear();
        for (e, was_done) in was_done.into_iter().enumerate() {
            self.gather(e);
            if self.outcomes[e].is_done() && !was_done {
                self.finished.push(FinishedEpisode {
                    env: e,
                    task: self.task_of[e],
                    seed: self.envs[e].seed(),
                    outcome: self.outcomes[e],
                    metrics: self.envs[e].metrics(),
                });
            }
        }
        Ok(())
    }

    /// Copies an environment's observations and rewards into the batch's buffers.
    fn gather(&mut self, e: usize) {
        let env = &self.envs[e];
        let len = env.observations().len();
        self.observations[e * len..(e + 1) * len].copy_from_slice(env.observations());
        let n = self.uavs_per_env;
        self.rewards[e * n..(e + 1) * n].copy_from_slice(env.rewards());
        self.outcomes[e] = env.outcome();
    }

    fn reset_env(&mut self, e: usize) {
        let (task, seed) = self.next_episode();
        let mission = self.tasks[task].clone();
        if !Arc::ptr_eq(self.envs[e].mission(), &mission) {
            self.envs[e]
                .reset_onto(mission, seed)
                .unwrap_or_else(|_| unreachable!("every task was checked against the first"));
            if let Some(r) = self.reward {
                self.envs[e].set_reward_section(r);
            }
        } else {
            self.envs[e].reset(seed);
        }
        self.task_of[e] = task;
        self.gather(e);
    }

    /// Starts the next episode in every environment whose episode is over. Returns how many.
    pub fn reset_finished(&mut self) -> usize {
        let mut count = 0;
        for e in 0..self.envs.len() {
            if self.outcomes[e].is_done() {
                self.reset_env(e);
                count += 1;
            }
        }
        count
    }

    /// Episodes that ended in the last step, with their metrics.
    pub fn finished(&self) -> &[FinishedEpisode] {
        &self.finished
    }

    /// Every UAV's observation across the batch: environment by environment, UAV by UAV.
    pub fn observations(&self) -> &[f32] {
        &self.observations
    }

    /// Every UAV's reward of the last step, in the same order.
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// Each environment's outcome of its last step.
    pub fn outcomes(&self) -> &[StepOutcome] {
        &self.outcomes
    }

    /// Every UAV's active flag, in the same order as the observations.
    pub fn write_active_mask(&self, out: &mut [bool]) {
        for (env, o) in self
            .envs
            .iter()
            .zip(out.chunks_exact_mut(self.uavs_per_env))
        {
            o.copy_from_slice(env.active_mask());
        }
    }

    /// Every UAV's FEN input, in the same order.
    pub fn write_fen_inputs(&self, out: &mut [f32]) {
        let Some(first) = self.envs.first() else {
            return;
        };
        let len = first.fen_input_len() * self.uavs_per_env;
        for (env, o) in self.envs.iter().zip(out.chunks_exact_mut(len)) {
            env.write_fen_inputs(o);
        }
    }

    /// Each environment's global state, one after the other.
    pub fn write_global_states(&self, out: &mut [f32]) {
        let Some(first) = self.envs.first() else {
            return;
        };
        let len = first.global_state_len();
        for (env, o) in self.envs.iter().zip(out.chunks_exact_mut(len)) {
            env.write_global_state(o);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use std::path::Path;

    fn mission(source: &str, edit: impl FnOnce(&mut Scenario)) -> Arc<Mission> {
        let mut s = Scenario::default();
        s.terrain.source = source.into();
        s.fleet.uavs = 2;
        edit(&mut s);
        Arc::new(Mission::new(s, Path::new(".")).unwrap())
    }

    #[test]
    fn issue_live_reward_reverted_when_an_episode_sampled_another_task() {
        let (a, b) = (mission("flat", |_| {}), mission("plane:10", |_| {}));
        let mut batch = EnvBatch::with_tasks(vec![a, b], 1, 3).unwrap();
        let reward = RewardSection {
            pr: 9.0,
            ..RewardSection::default()
        };
        batch.set_reward_section(reward);
        let mut tasks = std::collections::BTreeSet::new();
        for _ in 0..12 {
            batch.reset_all();
            tasks.insert(batch.task_of[0]);
            assert_eq!(batch.envs()[0].reward_section(), reward);
        }
        assert_eq!(tasks.len(), 2, "both tasks were sampled");
    }

    #[test]
    fn the_terminal_transition_of_an_episode_that_ends_is_kept_until_reset() {
        // Short episodes: 40 s, coverage threshold out of reach, so each ends truncated; one
        // environment holds still and one flies east, both at mid-band.
        let m = mission("flat", |s| {
            s.time.end_s = 40.0;
            s.fleet.starts = vec![vec![50.0, 50.0], vec![50.0, 250.0]];
        });
        let mut batch = EnvBatch::new(m, 2, 7);
        let actions = [[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        for _ in 0..39 {
            batch.step(&actions).unwrap();
            assert!(batch.finished().is_empty());
        }
        batch.step(&actions).unwrap();
        let finished = batch.finished().to_vec();
        assert_eq!(finished.len(), 2);
        assert!(
            finished
                .iter()
                .all(|f| f.outcome.truncated && !f.outcome.terminated)
        );
        assert_eq!(finished[0].seed, 7);
        assert_eq!(finished[1].seed, 8);
        // The last step's reward carries its detection (step 40 detects); the terminal
        // observation shows the time fraction 1 and the fly-east UAVs' new place.
        let terminal = batch.observations().to_vec();
        let len = batch.envs()[0].observation_len();
        let r = batch.rewards();
        assert!(r[0] < 0.0 && r[1] < 0.0, "holding: a redundant look, {r:?}");
        assert!(r[2] > 19.0 && r[3] > 19.0, "flying: a new DP, {r:?}");
        assert_eq!(terminal[len - 1], 1.0);
        assert_eq!(finished[1].metrics.steps, 40);
        assert_eq!(batch.envs()[1].time_s(), 40.0);
        // Stepping a finished batch changes nothing and reports nothing new.
        batch.step(&actions).unwrap();
        assert!(batch.finished().is_empty());
        assert_eq!(batch.observations(), &terminal[..]);

        assert_eq!(batch.reset_finished(), 2);
        assert_eq!(batch.envs()[0].seed(), 9);
        assert_eq!(batch.envs()[1].seed(), 10);
        assert_eq!(batch.envs()[0].step_index(), 0);
        assert_ne!(batch.observations(), &terminal[..]);
    }

    #[test]
    fn seeds_near_the_top_of_u64_wrap_as_the_app_does() {
        // One rule everywhere: episode n flies seed base + n, wrapping.
        let m = mission("flat", |s| {
            s.time.end_s = 2.0;
            s.time.detection_cycle_s = 1.0;
        });
        let mut batch = EnvBatch::new(m, 2, u64::MAX);
        assert_eq!(batch.envs()[0].seed(), u64::MAX);
        assert_eq!(batch.envs()[1].seed(), 0);
        let actions = [[0.0; 3]; 4];
        batch.step(&actions).unwrap();
        batch.step(&actions).unwrap();
        assert_eq!(batch.reset_finished(), 2);
        assert_eq!(batch.envs()[0].seed(), 1);
        assert_eq!(batch.envs()[1].seed(), 2);
    }

    #[test]
    fn an_episode_that_reaches_the_threshold_terminates() {
        let m = mission("flat", |s| {
            s.detection.coverage_threshold = 0.004;
            s.fleet.starts = vec![vec![50.0, 50.0], vec![250.0, 50.0]];
        });
        let mut batch = EnvBatch::new(m, 1, 0);
        for _ in 0..10 {
            batch.step(&[[0.0; 3]; 2]).unwrap();
        }
        let f = &batch.finished()[0];
        assert!(f.outcome.terminated && !f.outcome.truncated);
        assert_eq!(f.metrics.completion_time_s, Some(10.0));
    }

    #[test]
    fn a_wrong_number_of_actions_is_an_error() {
        let mut batch = EnvBatch::new(mission("flat", |_| {}), 2, 0);
        let err = batch.step(&[[0.0; 3]; 3]).unwrap_err();
        assert_eq!(
            err,
            SimError::ActionCount {
                expected: 4,
                got: 3
            }
        );
        let mut env = Env::new(mission("flat", |_| {}));
        assert!(env.step(&[[0.0; 3]]).is_err());
        assert_eq!(env.step_index(), 0);
    }

    #[test]
    fn each_episode_samples_a_task_and_environments_fly_different_tiles() {
        let tasks: Vec<_> = ["fuji:0", "fuji:1", "fuji:2"]
            .iter()
            .map(|t| mission(t, |s| s.time.end_s = 20.0))
            .collect();
        let mut batch = EnvBatch::with_tasks(tasks.clone(), 4, 3).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..6 {
            for e in 0..batch.len() {
                seen.insert(batch.task_of(e));
                let name = &batch.envs()[e].terrain().name;
                assert_eq!(name, &tasks[batch.task_of(e)].terrain.name);
            }
            for _ in 0..20 {
                batch.step(&[[0.0; 3]; 8]).unwrap();
            }
            let tiles: Vec<usize> = batch.finished().iter().map(|f| f.task).collect();
            assert_eq!(tiles.len(), 4);
            batch.reset_finished();
        }
        assert_eq!(seen.len(), 3, "every task flown");

        // The sequence continues exactly from a saved position.
        let position = batch.position();
        let mut again = EnvBatch::with_tasks(tasks.clone(), 4, 3).unwrap();
        again.restore(position);
        batch.reset_all();
        again.reset_all();
        for e in 0..4 {
            assert_eq!(batch.task_of(e), again.task_of(e));
            assert_eq!(batch.envs()[e].seed(), again.envs()[e].seed());
        }

        // A task with another fleet size cannot join.
        let other = mission("fuji:3", |s| s.fleet.uavs = 3);
        assert!(EnvBatch::with_tasks(vec![tasks[0].clone(), other], 1, 0).is_err());
    }

    #[test]
    fn reset_onto_another_mission_flies_its_terrain() {
        let a = mission("flat", |_| {});
        let b = mission("plane:10", |_| {});
        let mut env = Env::with_seed(a, 5);
        env.reset_onto(b.clone(), 5).unwrap();
        let fresh = Env::with_seed(b, 5);
        assert_eq!(env.uavs(), fresh.uavs());
        assert_eq!(env.observations(), fresh.observations());
        assert_eq!(env.terrain().name, "plane:10");
    }

    #[test]
    fn the_global_state_and_fen_inputs_line_up_with_the_uavs() {
        let mut batch = EnvBatch::new(mission("fuji:4", |_| {}), 2, 1);
        for _ in 0..10 {
            batch.step(&[[0.5, 0.0, 0.0]; 4]).unwrap();
        }
        let env = &batch.envs()[1];
        let mut global = vec![0.0; env.global_state_len() * 2];
        batch.write_global_states(&mut global);
        let g = &global[env.global_state_len()..];
        assert_eq!(&g[..400], env.visitation_map());
        let u = env.uavs()[1];
        assert!((g[400 + 5] - (u.position_m[0] / 1000.0 - 1.0) as f32).abs() < 1e-6);
        assert_eq!(g[400 + 9], 1.0, "active");
        assert_eq!(g[410], 0.005, "10 of 2000 steps");

        let len = env.fen_input_len();
        let mut fen = vec![0.0; len * 4];
        batch.write_fen_inputs(&mut fen);
        let mut own = vec![0.0; len];
        env.write_fen_input(1, &mut own);
        assert_eq!(&fen[3 * len..], &own[..]);
        let mut active = vec![false; 4];
        batch.write_active_mask(&mut active);
        assert_eq!(active, vec![true; 4]);
    }
}
