//! Episodes at the level of decisions, over a batch of environments: every environment decides
//! at once, holds its decisions for the scenario's `decision_steps` through the controller, and
//! the discounted sum of the step rewards becomes the decision's reward. Learners call
//! [`Rollout::decide`] with a function that picks the decisions; the terminal transition of
//! every environment is part of the record, read before the next episode starts.

use std::sync::Arc;
use terrasweep_core::planner::PlannerKind;
use terrasweep_core::planner::teacher::Teacher;
use terrasweep_core::scenario::HorizontalControl;
use terrasweep_core::sim::Mission;
use terrasweep_core::sim::batch::{EnvBatch, FinishedEpisode};
use terrasweep_core::sim::control::Controller;
use terrasweep_core::sim::{SimError, StepOutcome};

/// One decision of every environment that was still flying, and what followed it.
#[derive(Debug, Clone, Default)]
pub struct DecisionRecord {
    /// Per environment: whether it decided (it was flying when the decision was due).
    pub decided: Vec<bool>,
    /// Per UAV, across the batch: observation, FEN feature and active flag at the decision.
    pub obs: Vec<f32>,
    pub feat: Vec<f32>,
    pub active: Vec<f32>,
    pub decisions: Vec<f32>,
    /// Per UAV: sum over the held steps of gamma^j r_j.
    pub rewards: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub next_feat: Vec<f32>,
    /// Per environment: the outcome after the decision, and gamma^(steps held).
    pub outcomes: Vec<StepOutcome>,
    pub discounts: Vec<f32>,
    /// Episodes that ended during the decision.
    pub finished: Vec<FinishedEpisode>,
    /// Physics steps the environments took, summed.
    pub env_steps: u64,
    /// Per UAV, across the batch: the teacher's choice from the state at the decision (-1
    /// where it has none); empty when no teacher was asked.
    pub teacher: Vec<i64>,
}

pub struct Rollout {
    batch: EnvBatch,
    /// One per environment: the decisions in force and their waypoints.
    controllers: Vec<Controller>,
    gamma: f64,
    uavs: usize,
    obs_len: usize,
    feat_len: usize,
    fen_len: usize,
    obs: Vec<f32>,
    feat: Vec<f32>,
    fen_inputs: Vec<f32>,
    active_flags: Vec<bool>,
    held: Vec<[f64; 3]>,
    actions: Vec<[f64; 3]>,
    /// One per environment, when a teacher is to be asked (`set_teacher`).
    teachers: Vec<Teacher>,
    /// Whether the teachers answer this decision (their weight is above 0).
    pub ask_teacher: bool,
}

/// Computes FEN features `[uavs * feat_len]` from FEN inputs `[uavs * fen_input_len]`.
pub type Features<'a> = dyn FnMut(&[f32]) -> Vec<f32> + 'a;

/// Writes every UAV's decision from the observations and FEN features.
pub type Choose<'a> = dyn FnMut(&[f32], &[f32], &mut [[f64; 3]]) + 'a;

impl Rollout {
    /// `envs` environments over `tasks` (each episode samples one); `feat_len` is the FEN
    /// feature length (0 without one).
    pub fn new(
        tasks: Vec<Arc<Mission>>,
        envs: usize,
        seed: u64,
        gamma: f64,
        feat_len: usize,
    ) -> Result<Rollout, SimError> {
        let control = tasks
            .first()
            .map(|m| m.scenario.control)
            .ok_or_else(|| SimError::Mismatch("no task to fly".into()))?;
        let batch = EnvBatch::with_tasks(tasks, envs, seed)?;
        let uavs = batch.uavs_per_env() * batch.len();
        let first = &batch.envs()[0];
        let (obs_len, fen_len) = (first.observation_len(), first.fen_input_len());
        Ok(Rollout {
            controllers: vec![Controller::new(control); batch.len()],
            gamma,
            uavs,
            obs_len,
            feat_len,
            fen_len,
            obs: vec![0.0; uavs * obs_len],
            feat: vec![0.0; uavs * feat_len],
            fen_inputs: vec![0.0; uavs * fen_len],
            active_flags: vec![true; uavs],
            held: vec![[0.0; 3]; uavs],
            actions: vec![[0.0; 3]; uavs],
            teachers: Vec::new(),
            ask_teacher: false,
            batch,
        })
    }

    /// A teacher of `kind` for every environment, asked while `ask_teacher` holds.
    pub fn set_teacher(&mut self, kind: PlannerKind) -> Result<(), String> {
        self.teachers = (0..self.batch.len())
            .map(|_| Teacher::new(kind))
            .collect::<Result<_, _>>()?;
        Ok(())
    }

    pub fn batch(&self) -> &EnvBatch {
        &self.batch
    }

    pub fn batch_mut(&mut self) -> &mut EnvBatch {
        &mut self.batch
    }

    pub fn obs_len(&self) -> usize {
        self.obs_len
    }

    pub fn fen_input_len(&self) -> usize {
        self.fen_len
    }

    /// UAVs across the batch.
    pub fn uavs(&self) -> usize {
        self.uavs
    }

    /// Starts a new episode in every environment, each on a newly sampled task.
    pub fn begin(&mut self, features: &mut Features) {
        self.batch.reset_all();
        for t in &mut self.teachers {
            t.reset();
        }
        self.observe(features);
    }

    fn observe(&mut self, features: &mut Features) {
        self.obs.copy_from_slice(self.batch.observations());
        if self.feat_len > 0 {
            self.batch.write_fen_inputs(&mut self.fen_inputs);
            self.feat = features(&self.fen_inputs);
        }
        self.batch.write_active_mask(&mut self.active_flags);
    }

    pub fn all_done(&self) -> bool {
        self.batch.outcomes().iter().all(|o| o.is_done())
    }

    /// Observations and features for the next decision.
    pub fn observations(&self) -> (&[f32], &[f32]) {
        (&self.obs, &self.feat)
    }

    /// One decision: `choose(obs, feat, out)` writes every UAV's decision (those of finished
    /// environments are ignored); they are held for the decision's steps, with
    /// `each_step(batch)` after every step.
    pub fn decide(
        &mut self,
        choose: &mut Choose,
        features: &mut Features,
        each_step: &mut dyn FnMut(&EnvBatch),
    ) -> Result<DecisionRecord, SimError> {
        let per_env = self.batch.uavs_per_env();
        let envs = self.batch.len();
        let decided: Vec<bool> = self.batch.outcomes().iter().map(|o| !o.is_done()).collect();
        // The teacher's answers from the state the decision is taken in, before anything moves.
        let mut teacher = Vec::new();
        if self.ask_teacher && !self.teachers.is_empty() {
            teacher = vec![-1; self.uavs];
            let mut answers = vec![None; per_env];
            for (e, env) in self.batch.envs().iter().enumerate() {
                if decided[e] {
                    self.teachers[e].choices(env, &mut answers);
                    for (slot, a) in teacher[e * per_env..(e + 1) * per_env]
                        .iter_mut()
                        .zip(&answers)
                    {
                        *slot = a.map_or(-1, |k| k as i64);
                    }
                }
            }
        }
        choose(&self.obs, &self.feat, &mut self.held);
        // With discrete choices NaN is "no preference", and what is recorded is the choice
        // each UAV flew (the mask and the claims may have overruled the first one asked).
        let choices = self.controllers[0].section().horizontal == HorizontalControl::Choice;
        if !choices {
            for d in &mut self.held {
                *d = d.map(|c| if c.is_nan() { 0.0 } else { c.clamp(-1.0, 1.0) });
            }
        }
        for (e, env) in self.batch.envs().iter().enumerate() {
            if decided[e] {
                let range = e * per_env..(e + 1) * per_env;
                self.controllers[e].decide(env, &self.held[range.clone()]);
                if choices {
                    self.held[range].copy_from_slice(self.controllers[e].decisions());
                }
            }
        }
        let mut record = DecisionRecord {
            decided: decided.clone(),
            obs: self.obs.clone(),
            feat: self.feat.clone(),
            active: self.active_flags.iter().map(|&a| a as u8 as f32).collect(),
            decisions: self.held.iter().flat_map(|d| d.map(|c| c as f32)).collect(),
            rewards: vec![0.0; self.uavs],
            discounts: vec![1.0; envs],
            teacher,
            ..DecisionRecord::default()
        };
        let mut discount = vec![1.0f64; envs];
        for _ in 0..self.controllers[0].decision_steps() {
            if self.all_done() {
                break;
            }
            let flying: Vec<bool> = self.batch.outcomes().iter().map(|o| !o.is_done()).collect();
            for (e, env) in self.batch.envs().iter().enumerate() {
                let range = e * per_env..(e + 1) * per_env;
                if flying[e] {
                    self.controllers[e].actions(env, &mut self.actions[range]);
                } else {
                    self.actions[range].fill([0.0; 3]);
                }
            }
            self.batch.step(&self.actions)?;
            let rewards = self.batch.rewards();
            for e in (0..envs).filter(|&e| flying[e]) {
                let range = e * per_env..(e + 1) * per_env;
                for (sum, r) in record.rewards[range.clone()]
                    .iter_mut()
                    .zip(&rewards[range])
                {
                    *sum += (discount[e] * r) as f32;
                }
                discount[e] *= self.gamma;
                record.env_steps += 1;
            }
            record
                .finished
                .extend(self.batch.finished().iter().cloned());
            each_step(&self.batch);
        }
        self.observe(features);
        record.next_obs = self.obs.clone();
        record.next_feat = self.feat.clone();
        record.outcomes = self.batch.outcomes().to_vec();
        record.discounts = discount.iter().map(|&d| d as f32).collect();
        Ok(record)
    }

    pub fn uavs_per_env(&self) -> usize {
        self.batch.uavs_per_env()
    }

    pub fn feat_len(&self) -> usize {
        self.feat_len
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use terrasweep_core::scenario::{ControlSection, Scenario, VerticalControl};

    #[test]
    fn a_decision_is_held_and_its_reward_is_the_discounted_sum_of_its_steps() {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.uavs = 1;
        s.fleet.starts = vec![vec![50.0, 50.0]];
        s.time.end_s = 30.0;
        s.control = ControlSection {
            decision_steps: 10,
            horizontal: HorizontalControl::Velocity,
            vertical: VerticalControl::Height,
            ..ControlSection::default()
        };
        let m = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        let mut r = Rollout::new(vec![m.clone()], 1, 0, 0.9, 0).unwrap();
        let mut none = |_: &[f32]| Vec::new();
        r.begin(&mut none);
        let mut steps = 0;
        let record = r
            .decide(
                &mut |_, _, out| out[0] = [1.0, 0.0, 0.0],
                &mut none,
                &mut |_| steps += 1,
            )
            .unwrap();
        assert_eq!((steps, record.env_steps), (10, 10));
        // Flown east 100 m: the next DP's centre, seen whole at step 10.
        let env = &r.batch().envs()[0];
        assert!((env.uavs()[0].position_m[0] - 150.0).abs() < 1e-9);
        // Nine steps of energy, then the detection (+20) in the tenth, discounted by 0.9^9.
        let mut check = Rollout::new(vec![m], 1, 0, 0.9, 0).unwrap();
        check.begin(&mut none);
        let mut expected = 0.0f64;
        let mut g = 1.0;
        check
            .decide(
                &mut |_, _, out| out[0] = [1.0, 0.0, 0.0],
                &mut none,
                &mut |b| {
                    expected += g * b.rewards()[0];
                    g *= 0.9;
                },
            )
            .unwrap();
        assert!((record.rewards[0] as f64 - expected).abs() < 1e-4);
        assert!(expected > 20.0 * 0.9f64.powi(9) - 1.0);
        assert!((record.discounts[0] - 0.9f32.powi(10)).abs() < 1e-6);
        // Three decisions end the 30 s episode, truncated; the record says so.
        r.decide(
            &mut |_, _, out| out[0] = [1.0, 0.0, 0.0],
            &mut none,
            &mut |_| {},
        )
        .unwrap();
        let last = r
            .decide(
                &mut |_, _, out| out[0] = [1.0, 0.0, 0.0],
                &mut none,
                &mut |_| {},
            )
            .unwrap();
        assert!(last.outcomes[0].truncated);
        assert_eq!(last.finished.len(), 1);
        assert!(r.all_done());
    }
}
