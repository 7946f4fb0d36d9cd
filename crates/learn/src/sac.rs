//! The MASAC baseline (SPEC 9, paper Sec 6.2): one squashed Gaussian actor per UAV, twin
//! centralised critics with target copies (the same [`Critics`] as FA-EIMARL's learner), the
//! soft Bellman target with the agent's own entropy term, and automatic entropy tuning
//! (Haarnoja et al. 2018): alpha learns to hold the policy's entropy near `target_entropy`.
//!
//! An actor maps (o, f) to the mean and log standard deviation of a Gaussian over the
//! pre-squash action; the action is tanh of a draw, and the deterministic action (what a
//! trained policy flies) is tanh of the mean. The noise comes from a seeded Rust generator, so
//! a run is reproducible and resumes exactly.

use crate::actor::{ActorHead, squashed_gaussian_action};
use crate::config::LearnerConfig;
use crate::critic::UpdateStats;
use crate::critic::{self, ActorCritic};
use crate::nn::{self, Adam};
use crate::replay::{ACTION_LEN, Batch, Layout};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use tch::{Device, Kind, Tensor};

/// A preset's `[sac]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    pub alpha_lr: f64,
    pub initial_alpha: f64,
    /// The entropy alpha aims for; -3 (minus the action's dimension, the usual choice) when
    /// absent.
    pub target_entropy: Option<f64>,
}

impl Default for SacConfig {
    fn default() -> SacConfig {
        SacConfig {
            alpha_lr: 3e-4,
            initial_alpha: 0.1,
            target_entropy: None,
        }
    }
}

const LOG_STD_RANGE: (f64, f64) = (-5.0, 2.0);

/// A reparameterised draw from actor outputs `[agents, batch, 6]`: the squashed actions
/// `[agents, batch, 3]` and their log-probabilities `[agents, batch]`.
fn sample(output: &Tensor, noise: &Tensor) -> (Tensor, Tensor) {
    let a = ACTION_LEN as i64;
    let mean = output.narrow(-1, 0, a);
    let log_std = output
        .narrow(-1, a, a)
        .clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1);
    let u = &mean + log_std.exp() * noise;
    let gaussian = (noise.square() * -0.5 - &log_std - 0.5 * (std::f64::consts::TAU).ln())
        .sum_dim_intlist(-1, false, Kind::Float);
    // log(1 - tanh(u)^2), written stably: 2 (log 2 - u - softplus(-2u)).
    let squash = ((-&u * 2.0).softplus() + &u - std::f64::consts::LN_2) * -2.0;
    let log_prob = gaussian - squash.sum_dim_intlist(-1, false, Kind::Float);
    (u.tanh(), log_prob)
}

pub struct Sac {
    pub config: LearnerConfig,
    sac: SacConfig,
    layout: Layout,
    device: Device,
    pub core: ActorCritic,
    log_alpha: Tensor,
    alpha_opt: Adam,
}

impl Sac {
    pub fn new(
        config: LearnerConfig,
        sac: SacConfig,
        layout: Layout,
        seed: u64,
        device: Device,
    ) -> Sac {
        let core = ActorCritic::new(
            ActorHead::SquashedGaussian,
            2,
            &config,
            layout,
            "sac",
            seed,
            device,
        );
        let log_alpha = Tensor::from_slice(&[sac.initial_alpha.ln() as f32])
            .to_device(device)
            .set_requires_grad(true);
        Sac {
            alpha_opt: Adam::new(std::slice::from_ref(&log_alpha), sac.alpha_lr),
            config,
            sac,
            layout,
            device,
            core,
            log_alpha,
        }
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn device(&self) -> Device {
        self.device
    }

    pub fn updates(&self) -> u64 {
        self.core.counters.updates
    }

    pub fn alpha(&self) -> f64 {
        nn::scalar(&self.log_alpha.exp())
    }

    fn target_entropy(&self) -> f64 {
        self.sac.target_entropy.unwrap_or(-(ACTION_LEN as f64))
    }

    /// Deterministic actions, `[agents, batch, obs + feat]` -> `[agents, batch, 3]`.
    pub fn act(&self, input: &Tensor) -> Tensor {
        squashed_gaussian_action(&self.core.actors.forward(input))
    }

    /// Actions drawn from the policy with noise from `rng`, `[agents, batch, 3]`.
    pub fn explore(&self, input: &Tensor, rng: &mut ChaCha8Rng) -> Tensor {
        let output = self.core.actors.forward(input);
        let mut shape = output.size();
        if let Some(last) = shape.last_mut() {
            *last = ACTION_LEN as i64;
        }
        let noise = critic::normal_tensor(rng, &shape, self.device);
        sample(&output, &noise).0
    }

    fn draw(&mut self, input: &Tensor) -> (Tensor, Tensor) {
        let output = self.core.actors.forward(input);
        let mut shape = output.size();
        if let Some(last) = shape.last_mut() {
            *last = ACTION_LEN as i64;
        }
        let noise = critic::normal_tensor(&mut self.core.counters.noise_rng, &shape, self.device);
        sample(&output, &noise)
    }

    /// One update: the critics towards the soft target, the actors, alpha, and the soft target
    /// update. `actor_loss` is the actors' loss (alpha log pi - min Q).
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        let n = self.layout.agents as i64;
        let mask = critic::agent_major(&batch.active);
        let obs_rot = self.core.rotation.rotated(&batch.obs);
        let act_rot = self.core.rotation.rotated(&batch.actions);
        let alpha = self.alpha();

        let target = tch::no_grad(|| {
            let next_in = critic::actor_input(&batch.next_obs, batch.next_feat.as_ref());
            let (next, log_prob) = self.draw(&next_in);
            let x = critic::next_critic_input(&self.core.rotation, batch, &next);
            let soft_q = self.core.critics.target_min(&x) - log_prob.reshape([-1]) * alpha;
            critic::td_target(batch, soft_q, self.config.reward_scale, n)
        });
        let x = critic::critic_input(&obs_rot, &act_rot, batch.feat.as_ref());
        let critic_loss = self.core.critics.regress(&x, &target, &mask);
        self.core.counters.updates += 1;

        let input = critic::actor_input(&batch.obs, batch.feat.as_ref());
        let (own, log_prob) = self.draw(&input);
        let x = critic::critic_input(
            &obs_rot,
            &critic::own_beside_replayed(&own, &act_rot, n),
            batch.feat.as_ref(),
        );
        let log_prob = log_prob.reshape([-1]);
        let actor_loss = critic::masked_mean(
            &(&log_prob * alpha - self.core.critics.online_min(&x)),
            &mask,
        );
        Adam::zero_grad(&self.core.actor_params);
        actor_loss.backward();
        self.core.actor_opt.step(&self.core.actor_params);
        self.core.critics.clear_gradients();

        let entropy_gap = log_prob.detach() + self.target_entropy();
        let alpha_loss = -critic::masked_mean(&(&self.log_alpha * entropy_gap), &mask);
        let alpha_params = [self.log_alpha.shallow_clone()];
        Adam::zero_grad(&alpha_params);
        alpha_loss.backward();
        self.alpha_opt.step(&alpha_params);

        self.core.critics.soft_update(self.config.xi);
        UpdateStats {
            critic_loss,
            actor_loss: Some(nn::scalar(&actor_loss)),
        }
    }

    fn named_state(&self) -> Vec<(String, Tensor)> {
        let mut out = self.core.named_actors();
        out.push(("sac.log_alpha".into(), self.log_alpha.shallow_clone()));
        out.extend(self.alpha_opt.named("alpha_opt"));
        out
    }

    /// Everything an exact resume needs, by name.
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut out = self.named_state();
        out.extend(self.core.named_critics());
        out
    }

    pub fn load(&mut self, from: &HashMap<String, Tensor>) -> Result<(), String> {
        let named = self.named_state();
        let (actor_opt, alpha_opt) = (&mut self.core.actor_opt, &mut self.alpha_opt);
        critic::load_with_optimisers(named, from, |name, steps| {
            if name.starts_with("alpha_opt") {
                alpha_opt.set_steps(steps);
            } else {
                actor_opt.set_steps(steps);
            }
        })?;
        self.core.load_critics(from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::Replay;

    fn config() -> LearnerConfig {
        let mut c = crate::td3::tests::config();
        c.critic_hidden = vec![32];
        c
    }

    #[test]
    fn a_squashed_gaussian_log_probability_matches_the_change_of_variables() {
        // One value, mean 0.3, log std -0.5, noise 0.7: u = 0.3 + e^-0.5 0.7.
        let output = nn::tensor(&[0.3, 0.0, 0.0, -0.5, 0.0, 0.0], &[1, 1, 6], Device::Cpu);
        let noise = nn::tensor(&[0.7, 0.0, 0.0], &[1, 1, 3], Device::Cpu);
        let (a, lp) = sample(&output, &noise);
        let u = 0.3 + (-0.5f64).exp() * 0.7;
        let normal = |z: f64, ls: f64| -0.5 * z * z - ls - 0.5 * std::f64::consts::TAU.ln();
        let expected = normal(0.7, -0.5) + 2.0 * normal(0.0, 0.0) - (1.0 - u.tanh().powi(2)).ln();
        assert!((nn::values(&a)[0] as f64 - u.tanh()).abs() < 1e-6);
        assert!((nn::scalar(&lp.sum(Kind::Float)) - expected).abs() < 1e-4);
    }

    #[test]
    fn updates_lower_the_critic_loss_learn_the_bandit_and_tune_alpha() {
        let layout = Layout {
            agents: 2,
            obs_len: 2,
            feat_len: 0,
        };
        let mut sac = Sac::new(config(), SacConfig::default(), layout, 1, Device::Cpu);
        let mut replay = Replay::new(layout, 1000);
        let mut rng = nn::rng(1, 1);
        // The bandit of the TD3 test: each agent is paid minus its squared distance from the
        // action its observation names.
        crate::td3::tests::bandit(&mut replay, &mut rng, 1000);
        let (mut first, mut last) = (0.0, 0.0);
        for k in 0..1500 {
            let b = replay.sample(&mut rng, 64, Device::Cpu);
            let s = sac.update(&b);
            if k < 20 {
                first += s.critic_loss / 20.0;
            }
            if k >= 1480 {
                last += s.critic_loss / 20.0;
            }
        }
        assert!(last < first * 0.5, "critic loss {first} -> {last}");
        let obs = nn::tensor(&[0.5, -0.5, -0.3, 0.8], &[2, 1, 2], Device::Cpu);
        let a = nn::values(&sac.act(&obs));
        assert!(
            (a[0] - 0.5).abs() < 0.25 && (a[1] + 0.5).abs() < 0.25,
            "{a:?}"
        );
        assert!(
            (a[3] + 0.3).abs() < 0.25 && (a[4] - 0.8).abs() < 0.25,
            "{a:?}"
        );
        // Paid for precision, the policy narrows below the target entropy and alpha falls.
        assert!(sac.alpha() < 0.1, "alpha {}", sac.alpha());
    }
}
