//! The FA-EIMARL learner (SPEC 9, paper Sec 5.4, Eq. 40-43): one actor per UAV on (o, f), twin
//! centralised critics with target copies, the clipped double-Q target, target policy
//! smoothing, delayed actor updates and soft target updates, as in TD3.
//!
//! Actors: one per UAV, kept distinct because elite imitation copies between them; evaluated
//! together as one ensemble. Critics: one twin pair shared by all UAVs (a deviation the issue
//! allows: every update learns from every UAV's transitions). A critic sees all agents'
//! observations and actions plus its agent's own feature, rotated so that agent comes first:
//! (o_i, o_i+1, ..., a_i, a_i+1, ..., f_i). As in the paper, only the critics have target
//! copies; the target action is the current actors' with clipped noise.

use crate::learn::nn::{self, Activation, Adam, EnsembleMlp};
use crate::learn::replay::{ACTION_LEN, Batch, Layout};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

/// The learner's hyperparameters (a preset's `[learner]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Td3Config {
    /// gamma per 1 s step; a decision held for N steps discounts by gamma^N.
    pub gamma: f64,
    pub actor_lr: f64,
    pub critic_lr: f64,
    /// Joint transitions per update; the critics learn from every agent's view of each.
    pub batch: usize,
    pub replay: usize,
    pub actor_hidden: Vec<usize>,
    pub critic_hidden: Vec<usize>,
    /// Standard deviation of the Gaussian exploration noise on actions, at the start of
    /// training and at its last episode (linear in between).
    pub exploration_noise: f64,
    pub exploration_noise_final: f64,
    /// Target policy smoothing: noise standard deviation and clip.
    pub policy_noise: f64,
    pub noise_clip: f64,
    /// Critic updates per actor update.
    pub policy_delay: u64,
    /// xi, the soft target update rate.
    pub xi: f64,
    /// Rewards are multiplied by this inside the learner (the metrics keep the raw ones).
    pub reward_scale: f64,
    pub updates_per_decision: usize,
    /// Decisions with uniform random actions before learning starts.
    pub warmup_decisions: u64,
}

/// What one update measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub actor_loss: Option<f64>,
}

pub struct Td3 {
    pub config: Td3Config,
    layout: Layout,
    device: Device,
    pub actors: EnsembleMlp,
    critics: EnsembleMlp,
    target_critics: EnsembleMlp,
    actor_opt: Adam,
    critic_opt: Adam,
    actor_params: Vec<Tensor>,
    critic_params: Vec<Tensor>,
    updates: u64,
    /// Row i: the agents in agent i's critic input order (i, i+1, ...).
    rotation: Tensor,
    noise_rng: ChaCha8Rng,
}

impl Td3 {
    pub fn new(config: Td3Config, layout: Layout, seed: u64, device: Device) -> Td3 {
        let mut init = nn::rng(seed, 10);
        let n = layout.agents;
        let actor_in = layout.obs_len + layout.feat_len;
        let mut actor_sizes = vec![actor_in];
        actor_sizes.extend(&config.actor_hidden);
        actor_sizes.push(ACTION_LEN);
        let actors = EnsembleMlp::new(n, &actor_sizes, Activation::Tanh, &mut init, device);
        let critic_in = n * (layout.obs_len + ACTION_LEN) + layout.feat_len;
        let mut critic_sizes = vec![critic_in];
        critic_sizes.extend(&config.critic_hidden);
        critic_sizes.push(1);
        let critics = EnsembleMlp::new(2, &critic_sizes, Activation::Identity, &mut init, device);
        let target_critics = critics.detached_copy();
        let actor_params = actors.parameters();
        let critic_params = critics.parameters();
        let rotation: Vec<i64> = (0..n)
            .flat_map(|i| (0..n).map(move |k| ((i + k) % n) as i64))
            .collect();
        Td3 {
            actor_opt: Adam::new(&actor_params, config.actor_lr),
            critic_opt: Adam::new(&critic_params, config.critic_lr),
            config,
            layout,
            device,
            actors,
            critics,
            target_critics,
            actor_params,
            critic_params,
            updates: 0,
            rotation: Tensor::from_slice(&rotation).to_device(device),
            noise_rng: nn::rng(seed, 11),
        }
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Deterministic actions. `input`: `[agents, batch, obs + feat]` -> `[agents, batch, 3]`.
    pub fn act(&self, input: &Tensor) -> Tensor {
        self.actors.forward(input)
    }

    /// `[batch, agents, x]` tensors to the actors' `[agents, batch, obs + feat]` input.
    fn actor_input(obs: &Tensor, feat: Option<&Tensor>) -> Tensor {
        let x = match feat {
            Some(f) => Tensor::cat(&[obs, f], 2),
            None => obs.shallow_clone(),
        };
        x.transpose(0, 1)
    }

    /// `[batch, agents, x]` to `[agents, batch, agents * x]`, agent i's row starting with its
    /// own values.
    fn rotated(&self, t: &Tensor) -> Tensor {
        let s = t.size();
        let (b, n, x) = (s[0], s[1], s[2]);
        t.index_select(1, &self.rotation)
            .reshape([b, n, n * x])
            .transpose(0, 1)
    }

    /// Critic inputs `[agents * batch, in]` from rotated observations and actions.
    fn critic_input(&self, obs_rot: &Tensor, act_rot: &Tensor, feat: Option<&Tensor>) -> Tensor {
        let mut parts = vec![obs_rot.shallow_clone(), act_rot.shallow_clone()];
        if let Some(f) = feat {
            parts.push(f.transpose(0, 1));
        }
        let x = Tensor::cat(&parts, 2);
        let s = x.size();
        x.reshape([s[0] * s[1], s[2]])
    }

    fn twin(net: &EnsembleMlp, x: &Tensor) -> Tensor {
        let s = x.size();
        net.forward(&x.unsqueeze(0).expand([2, s[0], s[1]], false))
            .squeeze_dim(2)
    }

    /// Per (agent, sample) weights: 1 where the agent was flying, `[agents * batch]`.
    fn mask(active: &Tensor) -> Tensor {
        active.transpose(0, 1).reshape([-1])
    }

    fn masked_mean(values: &Tensor, mask: &Tensor) -> Tensor {
        (values * mask).sum(Kind::Float) / mask.sum(Kind::Float).clamp_min(1.0)
    }

    /// One update from a sampled batch: the critics always, the actors every `policy_delay`-th
    /// call (followed by the soft target update).
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        let n = self.layout.agents as i64;
        let (reward_scale, policy_delay, xi) = (
            self.config.reward_scale,
            self.config.policy_delay,
            self.config.xi,
        );
        let mask = Self::mask(&batch.active);
        let obs_rot = self.rotated(&batch.obs);
        let act_rot = self.rotated(&batch.actions);

        let target = tch::no_grad(|| {
            let next_in = Self::actor_input(&batch.next_obs, batch.next_feat.as_ref());
            let mean = self.actors.forward(&next_in);
            let noise = self.smoothing_noise(&mean.size());
            let next_actions = (mean + noise).clamp(-1.0, 1.0).transpose(0, 1);
            let x = self.critic_input(
                &self.rotated(&batch.next_obs),
                &self.rotated(&next_actions),
                batch.next_feat.as_ref(),
            );
            let q = Self::twin(&self.target_critics, &x).amin(0, false);
            let rewards = batch.rewards.transpose(0, 1).reshape([-1]) * reward_scale;
            let alive: Tensor = 1.0 - &batch.terminal;
            let bootstrap = (&batch.discount * alive).repeat([n]);
            rewards + bootstrap * q
        });
        let x = self.critic_input(&obs_rot, &act_rot, batch.feat.as_ref());
        let q = Self::twin(&self.critics, &x);
        let error = (q - target.unsqueeze(0))
            .square()
            .sum_dim_intlist(0, false, Kind::Float);
        let critic_loss = Self::masked_mean(&error, &mask);
        Adam::zero_grad(&self.critic_params);
        critic_loss.backward();
        self.critic_opt.step(&self.critic_params);
        self.updates += 1;

        let mut stats = UpdateStats {
            critic_loss: nn::scalar(&critic_loss),
            actor_loss: None,
        };
        if self.updates.is_multiple_of(policy_delay) {
            let own = self
                .actors
                .forward(&Self::actor_input(&batch.obs, batch.feat.as_ref()));
            let others = act_rot.narrow(2, ACTION_LEN as i64, (n - 1) * ACTION_LEN as i64);
            let act_pi = Tensor::cat(&[&own, &others], 2);
            let x = self.critic_input(&obs_rot, &act_pi, batch.feat.as_ref());
            let q1 = self.critics.forward_member(0, &x).squeeze_dim(1);
            let actor_loss = -Self::masked_mean(&q1, &mask);
            Adam::zero_grad(&self.actor_params);
            actor_loss.backward();
            self.actor_opt.step(&self.actor_params);
            // The critics' gradients from this pass are not theirs to use.
            Adam::zero_grad(&self.critic_params);
            nn::soft_update(&self.target_critics, &self.critics, xi);
            stats.actor_loss = Some(nn::scalar(&actor_loss));
        }
        stats
    }

    fn smoothing_noise(&mut self, shape: &[i64]) -> Tensor {
        let count: i64 = shape.iter().product();
        let (sigma, clip) = (self.config.policy_noise, self.config.noise_clip);
        let values: Vec<f32> = (0..count)
            .map(|_| (nn::normal(&mut self.noise_rng) * sigma).clamp(-clip, clip) as f32)
            .collect();
        nn::tensor(&values, shape, self.device)
    }

    /// Everything an exact resume needs, by name.
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut out = self.actors.named("actors");
        out.extend(self.critics.named("critics"));
        out.extend(self.target_critics.named("target_critics"));
        out.extend(self.actor_opt.named("actor_opt"));
        out.extend(self.critic_opt.named("critic_opt"));
        out.push((
            "td3.updates".into(),
            Tensor::from_slice(&[self.updates as i64]),
        ));
        out.push((
            "td3.noise_rng".into(),
            Tensor::from_slice(&crate::learn::checkpoint::u128_words(
                self.noise_rng.get_word_pos(),
            )),
        ));
        out
    }

    pub fn load(&mut self, from: &std::collections::HashMap<String, Tensor>) -> Result<(), String> {
        let mut all = self.actors.named("actors");
        all.extend(self.critics.named("critics"));
        all.extend(self.target_critics.named("target_critics"));
        all.extend(self.actor_opt.named("actor_opt"));
        all.extend(self.critic_opt.named("critic_opt"));
        // The optimisers' step counts are plain numbers, not tensors they hold.
        let (counts, tensors): (Vec<_>, Vec<_>) =
            all.into_iter().partition(|(k, _)| k.ends_with(".steps"));
        nn::load_named(&tensors, from)?;
        for (name, _) in counts {
            let steps = crate::learn::checkpoint::int(from, &name)?;
            if name.starts_with("actor_opt") {
                self.actor_opt.set_steps(steps);
            } else {
                self.critic_opt.set_steps(steps);
            }
        }
        self.updates = crate::learn::checkpoint::int(from, "td3.updates")? as u64;
        self.noise_rng
            .set_word_pos(crate::learn::checkpoint::word_pos(from, "td3.noise_rng")?);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::replay::{Replay, Transition};
    use rand::RngExt;

    pub fn config() -> Td3Config {
        Td3Config {
            gamma: 0.99,
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            batch: 32,
            replay: 1000,
            actor_hidden: vec![16],
            critic_hidden: vec![32],
            exploration_noise: 0.1,
            exploration_noise_final: 0.1,
            policy_noise: 0.2,
            noise_clip: 0.5,
            policy_delay: 2,
            xi: 0.05,
            reward_scale: 1.0,
            updates_per_decision: 1,
            warmup_decisions: 0,
        }
    }

    /// A one-step bandit for two agents: each is paid minus its squared distance from a target
    /// action that its observation names; episodes end at once.
    fn bandit(replay: &mut Replay, rng: &mut ChaCha8Rng, count: usize) {
        for _ in 0..count {
            let obs: Vec<f32> = (0..4).map(|_| rng.random_range(-1.0..1.0)).collect();
            let actions: Vec<f32> = (0..6).map(|_| rng.random_range(-1.0..1.0)).collect();
            let rewards: Vec<f32> = (0..2)
                .map(|i| {
                    let t = [obs[2 * i], obs[2 * i + 1], 0.0];
                    -(0..3)
                        .map(|c| (actions[3 * i + c] - t[c]).powi(2))
                        .sum::<f32>()
                })
                .collect();
            replay.push(&Transition {
                obs: &obs,
                feat: &[],
                actions: &actions,
                rewards: &rewards,
                next_obs: &obs,
                next_feat: &[],
                active: &[1.0, 1.0],
                terminal: true,
                discount: 0.99,
            });
        }
    }

    #[test]
    fn updates_lower_the_critic_loss_and_the_actors_learn_the_bandit() {
        let layout = Layout {
            agents: 2,
            obs_len: 2,
            feat_len: 0,
        };
        let mut td3 = Td3::new(config(), layout, 1, Device::Cpu);
        let mut replay = Replay::new(layout, 1000);
        let mut rng = nn::rng(1, 1);
        bandit(&mut replay, &mut rng, 1000);
        let mut first = None;
        let mut last = 0.0;
        for k in 0..1500 {
            let b = replay.sample(&mut rng, 64, Device::Cpu);
            let s = td3.update(&b);
            if k < 20 {
                first = Some(first.unwrap_or(0.0) + s.critic_loss / 20.0);
            }
            if k >= 1480 {
                last += s.critic_loss / 20.0;
            }
        }
        let first = first.unwrap();
        assert!(last < first * 0.5, "critic loss {first} -> {last}");
        // The actors now point near their targets.
        let obs = nn::tensor(&[0.5, -0.5, -0.3, 0.8], &[2, 1, 2], Device::Cpu);
        let a = nn::values(&td3.act(&obs));
        assert!(
            (a[0] - 0.5).abs() < 0.2 && (a[1] + 0.5).abs() < 0.2,
            "{a:?}"
        );
        assert!(
            (a[3] + 0.3).abs() < 0.2 && (a[4] - 0.8).abs() < 0.2,
            "{a:?}"
        );
    }
}
