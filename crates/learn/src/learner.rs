//! Every learner behind one face, for the trainer, the benchmarks and the policies: the
//! off-policy ones (TD3 and DDPG in [`Td3`], SAC in [`Sac`], the map learner's double DQN in
//! [`Dqn`]) learn from the replay buffer after every decision, MAPPO ([`Ppo`]) from its
//! rollout storage when a round is over.

use crate::config::{Algorithm, LearnerKind};
use crate::critic::UpdateStats;
use crate::dqn::Dqn;
use crate::map_ppo::MapPpo;
use crate::nn::{self, EnsembleMlp};
use crate::policy::PolicyNetwork;
use crate::ppo::Ppo;
use crate::preset::Preset;
use crate::replay::{ACTION_LEN, Batch, Layout};
use crate::rollout::DecisionRecord;
use crate::sac::Sac;
use crate::td3::Td3;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use tch::{Device, Tensor};

pub enum Learner {
    Td3(Td3),
    Sac(Sac),
    Ppo(Ppo),
    Dqn(Dqn),
    MapPpo(MapPpo),
}

/// Decisions of a batch of environments: `obs` `[rows * agents * obs_len]` and `feat`
/// `[rows * agents * feat_len]` to `[rows, agents, x]` tensors.
pub fn decision_tensors(
    layout: Layout,
    obs: &[f32],
    feat: &[f32],
    device: Device,
) -> (Tensor, Option<Tensor>) {
    let rows = obs.len() / (layout.obs_len * layout.agents).max(1);
    let shape = |w: usize| [rows as i64, layout.agents as i64, w as i64];
    let o = nn::tensor(obs, &shape(layout.obs_len), device);
    let f = (layout.feat_len > 0).then(|| nn::tensor(feat, &shape(layout.feat_len), device));
    (o, f)
}

/// `[rows, agents, 3]` actions into one decision per UAV.
fn write_actions(actions: &Tensor, out: &mut [[f64; 3]]) {
    let v = nn::values(actions);
    for (i, d) in out.iter_mut().enumerate() {
        *d = [0, 1, 2].map(|c| v[i * ACTION_LEN + c] as f64);
    }
}

impl Learner {
    pub fn new(
        algorithm: Algorithm,
        preset: &Preset,
        layout: Layout,
        seed: u64,
        device: Device,
    ) -> Learner {
        let config = preset.learner.clone();
        match algorithm.learner() {
            LearnerKind::Td3(variant) => {
                Learner::Td3(Td3::new(config, variant, layout, seed, device))
            }
            LearnerKind::Sac => {
                Learner::Sac(Sac::new(config, preset.sac.clone(), layout, seed, device))
            }
            LearnerKind::Ppo => {
                Learner::Ppo(Ppo::new(config, preset.ppo.clone(), layout, seed, device))
            }
            LearnerKind::Dqn => {
                Learner::Dqn(Dqn::new(config, preset.map.clone(), layout, seed, device))
            }
            LearnerKind::MapPpo => Learner::MapPpo(MapPpo::new(
                config,
                preset.ppo.clone(),
                preset.map.clone(),
                layout,
                seed,
                device,
            )),
        }
    }

    /// The actors, one per UAV (None for a map learner: one network acts for every UAV).
    pub fn actors(&self) -> Option<&EnsembleMlp> {
        match self {
            Learner::Td3(l) => Some(&l.core.actors),
            Learner::Sac(l) => Some(&l.core.actors),
            Learner::Ppo(l) => Some(&l.actors),
            Learner::Dqn(_) | Learner::MapPpo(_) => None,
        }
    }

    /// What acts, as a policy would hold it: a copy sharing nothing with the learner.
    pub fn policy_network(&self) -> PolicyNetwork {
        match self {
            Learner::Td3(l) => PolicyNetwork::Actors(l.core.actors.detached_copy()),
            Learner::Sac(l) => PolicyNetwork::Actors(l.core.actors.detached_copy()),
            Learner::Ppo(l) => PolicyNetwork::Actors(l.actors.detached_copy()),
            Learner::Dqn(l) => PolicyNetwork::Shared(l.q.detached_copy()),
            Learner::MapPpo(l) => PolicyNetwork::Shared(l.actor.detached_copy()),
        }
    }

    pub fn layout(&self) -> Layout {
        match self {
            Learner::Td3(l) => l.layout(),
            Learner::Sac(l) => l.layout(),
            Learner::Ppo(l) => l.layout(),
            Learner::Dqn(l) => l.layout(),
            Learner::MapPpo(l) => l.layout(),
        }
    }

    pub fn updates(&self) -> u64 {
        match self {
            Learner::Td3(l) => l.updates(),
            Learner::Sac(l) => l.updates(),
            Learner::Ppo(l) => l.updates(),
            Learner::Dqn(l) => l.updates(),
            Learner::MapPpo(l) => l.updates(),
        }
    }

    /// Learns from the replay buffer after every decision (otherwise from its own rollouts,
    /// once a round is over).
    pub fn is_off_policy(&self) -> bool {
        !matches!(self, Learner::Ppo(_) | Learner::MapPpo(_))
    }

    /// Deterministic decisions for every UAV of a batch (`obs`, `feat` as the rollout gives
    /// them).
    pub fn greedy(&self, obs: &[f32], feat: &[f32], out: &mut [[f64; 3]]) {
        match self {
            Learner::Dqn(l) => return l.greedy(obs, out),
            Learner::MapPpo(l) => return l.greedy(obs, out),
            _ => {}
        }
        let layout = self.layout();
        let device = self.device();
        let (o, f) = decision_tensors(layout, obs, feat, device);
        let input = crate::critic::actor_input(&o, f.as_ref());
        let a = tch::no_grad(|| match self {
            Learner::Td3(l) => l.act(&input),
            Learner::Sac(l) => l.act(&input),
            Learner::Ppo(l) => l.act(&input),
            Learner::Dqn(_) | Learner::MapPpo(_) => unreachable!("a map learner decides above"),
        });
        write_actions(&a.transpose(0, 1), out);
    }

    /// Exploring decisions: the deterministic ones plus Gaussian noise of `sigma` for TD3 and
    /// DDPG, draws from the policy for SAC and PPO, epsilon-greedy with epsilon `sigma` for
    /// the map DQN; every random number from `rng`.
    pub fn explore(
        &mut self,
        obs: &[f32],
        feat: &[f32],
        sigma: f64,
        rng: &mut ChaCha8Rng,
        out: &mut [[f64; 3]],
    ) {
        let (layout, device) = (self.layout(), self.device());
        match self {
            Learner::Td3(_) => {
                self.greedy(obs, feat, out);
                for d in out.iter_mut() {
                    for c in d.iter_mut() {
                        *c = (*c + sigma * nn::normal(rng)).clamp(-1.0, 1.0);
                    }
                }
            }
            Learner::Sac(l) => {
                let (o, f) = decision_tensors(layout, obs, feat, device);
                let input = crate::critic::actor_input(&o, f.as_ref());
                let a = tch::no_grad(|| l.explore(&input, rng));
                write_actions(&a.transpose(0, 1), out);
            }
            Learner::Ppo(l) => {
                let (o, f) = decision_tensors(layout, obs, feat, device);
                write_actions(&l.explore(&o, f.as_ref(), rng), out);
            }
            Learner::Dqn(l) => l.explore(obs, sigma, rng, out),
            Learner::MapPpo(l) => l.explore(obs, rng, out),
        }
    }

    fn device(&self) -> Device {
        match self {
            Learner::Td3(l) => l.device(),
            Learner::Sac(l) => l.device(),
            Learner::Ppo(l) => l.device(),
            Learner::Dqn(l) => l.device(),
            Learner::MapPpo(l) => l.device(),
        }
    }

    /// What followed an exploring decision (MAPPO stores it; the trainer keeps the
    /// off-policy learners' transitions in the replay buffer).
    pub fn observe(&mut self, record: &DecisionRecord) {
        match self {
            Learner::Ppo(l) => l.observe(record),
            Learner::MapPpo(l) => l.observe(record),
            _ => {}
        }
    }

    /// One off-policy update from a sampled batch.
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        match self {
            Learner::Td3(l) => l.update(batch),
            Learner::Sac(l) => l.update(batch),
            Learner::Dqn(l) => l.update(batch),
            Learner::Ppo(_) | Learner::MapPpo(_) => UpdateStats::default(),
        }
    }

    /// The end of a round: MAPPO's update over it, `progress` (0 to 1) through the preset's
    /// episodes.
    pub fn finish_round(&mut self, rng: &mut ChaCha8Rng, progress: f64) -> Vec<UpdateStats> {
        match self {
            Learner::Ppo(l) => l.finish_round(rng),
            Learner::MapPpo(l) => l.finish_round(rng, progress),
            _ => Vec::new(),
        }
    }

    /// The imitation term's weight for the round now collected (only `map-ppo` learns from a
    /// teacher; the others ignore it).
    pub fn set_teacher_weight(&mut self, weight: f64) {
        if let Learner::MapPpo(l) = self {
            l.set_teacher_weight(weight);
        }
    }

    /// How the round just updated agreed with its teacher.
    pub fn take_teacher_round(&mut self) -> Option<crate::map_ppo::TeacherRound> {
        match self {
            Learner::MapPpo(l) => l.take_teacher_round(),
            _ => None,
        }
    }

    pub fn abandon_round(&mut self) {
        match self {
            Learner::Ppo(l) => l.abandon_round(),
            Learner::MapPpo(l) => l.abandon_round(),
            _ => {}
        }
    }

    pub fn named(&self) -> Vec<(String, Tensor)> {
        match self {
            Learner::Td3(l) => l.named(),
            Learner::Sac(l) => l.named(),
            Learner::Ppo(l) => l.named(),
            Learner::Dqn(l) => l.named(),
            Learner::MapPpo(l) => l.named(),
        }
    }

    pub fn load(&mut self, from: &HashMap<String, Tensor>) -> Result<(), String> {
        match self {
            Learner::Td3(l) => l.load(from),
            Learner::Sac(l) => l.load(from),
            Learner::Ppo(l) => l.load(from),
            Learner::Dqn(l) => l.load(from),
            Learner::MapPpo(l) => l.load(from),
        }
    }
}
