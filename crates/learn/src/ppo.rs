//! The MAPPO baseline (SPEC 9, paper Sec 6.2; Yu et al. 2022): one Gaussian actor per UAV (a
//! tanh mean and a learned, state-independent log standard deviation), one centralised value
//! function shared by the UAVs on the global state (every agent's observation, the agent's own
//! first, as the critics of the off-policy learners see them), generalised advantage
//! estimation, the clipped surrogate objective, several epochs of minibatches per rollout, and
//! value and advantage normalisation.
//!
//! The rollout storage holds one round of training (an episode in every environment): the
//! decisions as drawn (before the simulator clips them to [-1, 1]), their log-probabilities
//! and values. A round's update runs when its episodes are over, so a checkpoint (written
//! between rounds) never holds a half-filled storage. A decision held for N steps discounts by
//! gamma^N, as in the off-policy learners; lambda applies per decision.

use crate::actor::ActorHead;
use crate::config::LearnerConfig;
use crate::critic::UpdateStats;
use crate::critic::{self, Rotation};
use crate::nn::{self, Activation, Adam, EnsembleMlp};
use crate::replay::{ACTION_LEN, Layout};
use crate::rollout::DecisionRecord;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use tch::{Device, Kind, Tensor};

/// A preset's `[ppo]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Passes over a round's decisions.
    pub epochs: usize,
    /// Minibatches per pass.
    pub minibatches: usize,
    /// epsilon of the clipped objective.
    pub clip: f64,
    pub gae_lambda: f64,
    /// Weight of the policy's entropy in the actors' loss.
    pub entropy_coef: f64,
    pub initial_log_std: f64,
    /// map-ppo: both learning rates fall linearly from the `[learner]` ones to zero over the
    /// preset's episodes (MAPPO's linear decay, Yu et al. 2022), so the last rounds refine
    /// the policy instead of moving it.
    pub lr_decay: bool,
}

impl Default for PpoConfig {
    fn default() -> PpoConfig {
        PpoConfig {
            epochs: 10,
            minibatches: 4,
            clip: 0.2,
            gae_lambda: 0.95,
            entropy_coef: 0.0,
            initial_log_std: -0.5,
            lr_decay: false,
        }
    }
}

/// Running mean and variance of the value targets (the value network predicts them
/// normalised).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RunningNorm {
    pub(crate) mean: f64,
    pub(crate) var: f64,
    pub(crate) count: f64,
}

impl RunningNorm {
    pub(crate) const START: RunningNorm = RunningNorm {
        mean: 0.0,
        var: 1.0,
        count: 0.0,
    };

    pub(crate) fn add(&mut self, values: &[f64]) {
        if values.is_empty() {
            return;
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let total = self.count + n;
        let delta = mean - self.mean;
        let m2 = self.var * self.count + var * n + delta * delta * self.count * n / total;
        self.mean += delta * n / total;
        self.var = (m2 / total).max(1e-8);
        self.count = total;
    }

    pub(crate) fn std(&self) -> f64 {
        self.var.sqrt()
    }
}

/// One decision of one environment, every vector agent by agent.
#[derive(Debug, Clone)]
struct Step {
    obs: Vec<f32>,
    feat: Vec<f32>,
    drawn: Vec<f32>,
    log_prob: Vec<f32>,
    value: Vec<f32>,
    reward: Vec<f32>,
    active: Vec<f32>,
    discount: f32,
    terminal: bool,
}

/// One environment's decisions of the round.
#[derive(Debug, Clone, Default)]
struct Rollout {
    steps: Vec<Step>,
    /// The observation after the last step, to bootstrap from if that step did not end the
    /// episode.
    next_obs: Vec<f32>,
}

/// What the last exploring decision drew, for every UAV of the batch.
#[derive(Debug, Clone, Default)]
struct Drawn {
    actions: Vec<f32>,
    log_prob: Vec<f32>,
    value: Vec<f32>,
}

pub struct Ppo {
    pub config: LearnerConfig,
    ppo: PpoConfig,
    layout: Layout,
    device: Device,
    pub actors: EnsembleMlp,
    log_std: Tensor,
    value: EnsembleMlp,
    actor_opt: Adam,
    value_opt: Adam,
    actor_params: Vec<Tensor>,
    value_params: Vec<Tensor>,
    value_norm: RunningNorm,
    rotation: Rotation,
    updates: u64,
    drawn: Drawn,
    /// Per environment, the round's decisions so far.
    storage: Vec<Rollout>,
}

fn gaussian_log_prob(mean: &Tensor, log_std: &Tensor, x: &Tensor) -> Tensor {
    let z = (x - mean) / log_std.exp();
    (z.square() * -0.5 - log_std - 0.5 * std::f64::consts::TAU.ln()).sum_dim_intlist(
        -1,
        false,
        Kind::Float,
    )
}

impl Ppo {
    pub fn new(
        config: LearnerConfig,
        ppo: PpoConfig,
        layout: Layout,
        seed: u64,
        device: Device,
    ) -> Ppo {
        let mut init = nn::rng(seed, 10);
        let n = layout.agents;
        let actors = ActorHead::Tanh.actors(
            n,
            layout.obs_len + layout.feat_len,
            &config.actor_hidden,
            &mut init,
            device,
        );
        let mut value_sizes = vec![n * layout.obs_len];
        value_sizes.extend(&config.critic_hidden);
        value_sizes.push(1);
        let value = EnsembleMlp::new(1, &value_sizes, Activation::Identity, &mut init, device);
        let log_std = Tensor::full(
            [n as i64, 1, ACTION_LEN as i64],
            ppo.initial_log_std,
            (Kind::Float, device),
        )
        .set_requires_grad(true);
        let mut actor_params = actors.parameters();
        actor_params.push(log_std.shallow_clone());
        let value_params = value.parameters();
        Ppo {
            actor_opt: Adam::new(&actor_params, config.actor_lr),
            value_opt: Adam::new(&value_params, config.critic_lr),
            config,
            ppo,
            layout,
            device,
            actors,
            log_std,
            value,
            actor_params,
            value_params,
            value_norm: RunningNorm::START,
            rotation: Rotation::new(n, device),
            updates: 0,
            drawn: Drawn::default(),
            storage: Vec::new(),
        }
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn device(&self) -> Device {
        self.device
    }

    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Deterministic actions (the means), `[agents, batch, obs + feat]` -> `[agents, batch, 3]`.
    pub fn act(&self, input: &Tensor) -> Tensor {
        self.actors.forward(input)
    }

    /// Normalised values of `obs` (`[batch, agents, obs]`) for every agent: `[agents * batch]`,
    /// agent-major.
    fn values(&self, obs: &Tensor) -> Tensor {
        let x = self.rotation.rotated(obs);
        let s = x.size();
        self.value
            .forward(&x.reshape([s[0] * s[1], s[2]]))
            .squeeze_dim(1)
    }

    fn denormalised(&self, v: &Tensor) -> Vec<f32> {
        let (mean, std) = (self.value_norm.mean, self.value_norm.std());
        nn::values(v)
            .into_iter()
            .map(|x| (x as f64 * std + mean) as f32)
            .collect()
    }

    /// Draws every UAV's decision from its Gaussian (`obs`, `feat`: `[batch, agents, x]`) and
    /// keeps what the update will need; returns the draws `[batch, agents, 3]`.
    pub fn explore(&mut self, obs: &Tensor, feat: Option<&Tensor>, rng: &mut ChaCha8Rng) -> Tensor {
        tch::no_grad(|| {
            let mean = self.actors.forward(&critic::actor_input(obs, feat));
            let noise = critic::normal_tensor(rng, &mean.size(), self.device);
            let drawn = &mean + self.log_std.exp() * noise;
            let log_prob = gaussian_log_prob(&mean, &self.log_std, &drawn);
            // Agent-major values to the batch's UAV order.
            let s = obs.size();
            let values = self.values(obs).reshape([s[1], s[0]]).transpose(0, 1);
            let actions = drawn.transpose(0, 1);
            self.drawn = Drawn {
                actions: nn::values(&actions),
                log_prob: nn::values(&log_prob.transpose(0, 1)),
                value: self.denormalised(&values),
            };
            actions
        })
    }

    /// Stores the decision the last [`Ppo::explore`] drew, with what followed it.
    pub fn observe(&mut self, r: &DecisionRecord) {
        let n = self.layout.agents;
        let (ol, fl) = (self.layout.obs_len, self.layout.feat_len);
        if self.storage.len() != r.decided.len() {
            self.storage = vec![Rollout::default(); r.decided.len()];
        }
        for (e, &decided) in r.decided.iter().enumerate() {
            if !decided {
                continue;
            }
            let u = e * n..(e + 1) * n;
            let rollout = &mut self.storage[e];
            rollout.steps.push(Step {
                obs: r.obs[u.start * ol..u.end * ol].to_vec(),
                feat: r.feat[u.start * fl..u.end * fl].to_vec(),
                drawn: self.drawn.actions[u.start * ACTION_LEN..u.end * ACTION_LEN].to_vec(),
                log_prob: self.drawn.log_prob[u.clone()].to_vec(),
                value: self.drawn.value[u.clone()].to_vec(),
                reward: r.rewards[u.clone()].to_vec(),
                active: r.active[u.clone()].to_vec(),
                discount: r.discounts[e],
                terminal: r.outcomes[e].terminated,
            });
            rollout.next_obs.clear();
            rollout
                .next_obs
                .extend_from_slice(&r.next_obs[u.start * ol..u.end * ol]);
        }
    }

    /// Forgets a round that was given up.
    pub fn abandon_round(&mut self) {
        self.storage.clear();
    }

    /// Advantages and returns (`[steps * agents]` each, step-major) of one environment's
    /// decisions; an episode's end cuts the recursion.
    fn advantages(&self, rollout: &Rollout) -> (Vec<f64>, Vec<f64>) {
        let steps = &rollout.steps;
        let n = self.layout.agents;
        let scale = self.config.reward_scale;
        let lambda = self.ppo.gae_lambda;
        let last_value = match steps.last() {
            Some(last) if !last.terminal => {
                let obs = nn::tensor(
                    &rollout.next_obs,
                    &[1, n as i64, self.layout.obs_len as i64],
                    self.device,
                );
                let v = tch::no_grad(|| self.values(&obs));
                self.denormalised(&v)
            }
            _ => vec![0.0; n],
        };
        let mut advantages = vec![0.0; steps.len() * n];
        let mut returns = vec![0.0; steps.len() * n];
        for i in 0..n {
            let (mut next_value, mut next_advantage) = (last_value[i] as f64, 0.0);
            for (t, step) in steps.iter().enumerate().rev() {
                if step.terminal {
                    (next_value, next_advantage) = (0.0, 0.0);
                }
                let v = step.value[i] as f64;
                let discount = step.discount as f64;
                let delta = step.reward[i] as f64 * scale + discount * next_value - v;
                let a = delta + discount * lambda * next_advantage;
                advantages[t * n + i] = a;
                returns[t * n + i] = a + v;
                (next_value, next_advantage) = (v, a);
            }
        }
        (advantages, returns)
    }

    /// The round's update: GAE, normalisation, then `epochs` passes of `minibatches`
    /// minibatches over its decisions (shuffled with `rng`); the storage is emptied.
    /// `critic_loss` is the value loss, `actor_loss` the clipped surrogate's.
    pub fn finish_round(&mut self, rng: &mut ChaCha8Rng) -> Vec<UpdateStats> {
        let storage = std::mem::take(&mut self.storage);
        let steps: Vec<&Step> = storage.iter().flat_map(|r| &r.steps).collect();
        if steps.is_empty() {
            return Vec::new();
        }
        let n = self.layout.agents;
        let (ol, fl) = (self.layout.obs_len, self.layout.feat_len);
        let (mut advantages, mut returns) = (Vec::new(), Vec::new());
        for env in &storage {
            let (a, r) = self.advantages(env);
            advantages.extend(a);
            returns.extend(r);
        }
        let active: Vec<f32> = steps
            .iter()
            .flat_map(|s| s.active.iter().copied())
            .collect();
        let kept = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .zip(&active)
                .filter(|(_, a)| **a > 0.0)
                .map(|(x, _)| *x)
                .collect()
        };
        self.value_norm.add(&kept(&returns));
        let kept_advantages = kept(&advantages);
        let count = kept_advantages.len().max(1) as f64;
        let a_mean = kept_advantages.iter().sum::<f64>() / count;
        let a_std = (kept_advantages
            .iter()
            .map(|a| (a - a_mean).powi(2))
            .sum::<f64>()
            / count)
            .sqrt()
            .max(1e-8);
        let (r_mean, r_std) = (self.value_norm.mean, self.value_norm.std());

        let rows = steps.len() as i64;
        let d = self.device;
        let flat = |f: &dyn Fn(&Step) -> &[f32]| -> Vec<f32> {
            steps.iter().flat_map(|s| f(s).iter().copied()).collect()
        };
        let obs = nn::tensor(&flat(&|s| &s.obs), &[rows, n as i64, ol as i64], d);
        let feat =
            (fl > 0).then(|| nn::tensor(&flat(&|s| &s.feat), &[rows, n as i64, fl as i64], d));
        let drawn = nn::tensor(
            &flat(&|s| &s.drawn),
            &[rows, n as i64, ACTION_LEN as i64],
            d,
        );
        let old_log_prob = nn::tensor(&flat(&|s| &s.log_prob), &[rows, n as i64], d);
        let to_f32 = |v: &[f64], mean: f64, std: f64| -> Vec<f32> {
            v.iter().map(|x| ((x - mean) / std) as f32).collect()
        };
        let adv = nn::tensor(&to_f32(&advantages, a_mean, a_std), &[rows, n as i64], d);
        let ret = nn::tensor(&to_f32(&returns, r_mean, r_std), &[rows, n as i64], d);
        let active = nn::tensor(&active, &[rows, n as i64], d);

        let mut order: Vec<i64> = (0..rows).collect();
        let size = (rows as usize).div_ceil(self.ppo.minibatches).max(1);
        let clip = self.ppo.clip;
        let mut stats = Vec::new();
        for _ in 0..self.ppo.epochs {
            order.shuffle(rng);
            for chunk in order.chunks(size) {
                let idx = Tensor::from_slice(chunk).to_device(d);
                let pick = |t: &Tensor| t.index_select(0, &idx);
                let mask = critic::agent_major(&pick(&active));
                let input = critic::actor_input(&pick(&obs), feat.as_ref().map(pick).as_ref());
                let mean = self.actors.forward(&input);
                let log_prob =
                    gaussian_log_prob(&mean, &self.log_std, &pick(&drawn).transpose(0, 1));
                let ratio = (log_prob - pick(&old_log_prob).transpose(0, 1)).exp();
                let a = pick(&adv).transpose(0, 1);
                let surrogate =
                    (&ratio * &a).min_other(&(ratio.clamp(1.0 - clip, 1.0 + clip) * &a));
                let entropy = (&self.log_std
                    + 0.5 * (std::f64::consts::TAU * std::f64::consts::E).ln())
                .sum_dim_intlist(-1, false, Kind::Float)
                .mean(Kind::Float);
                let actor_loss = -critic::masked_mean(&surrogate.reshape([-1]), &mask)
                    - entropy * self.ppo.entropy_coef;
                Adam::zero_grad(&self.actor_params);
                actor_loss.backward();
                self.actor_opt.step(&self.actor_params);

                let v = self.values(&pick(&obs));
                let target = critic::agent_major(&pick(&ret));
                let value_loss = critic::masked_mean(&(v - target).square(), &mask);
                Adam::zero_grad(&self.value_params);
                value_loss.backward();
                self.value_opt.step(&self.value_params);
                self.updates += 1;
                stats.push(UpdateStats {
                    critic_loss: nn::scalar(&value_loss),
                    actor_loss: Some(nn::scalar(&actor_loss)),
                });
            }
        }
        stats
    }

    fn named_state(&self) -> Vec<(String, Tensor)> {
        let mut out = self.actors.named("actors");
        out.push(("ppo.log_std".into(), self.log_std.shallow_clone()));
        out.extend(self.actor_opt.named("actor_opt"));
        out.extend(self.value.named("value"));
        out.extend(self.value_opt.named("value_opt"));
        out
    }

    /// Everything an exact resume needs between rounds, by name.
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut out = self.named_state();
        let v = self.value_norm;
        out.push((
            "ppo.value_norm".into(),
            Tensor::from_slice(&[v.mean, v.var, v.count]),
        ));
        out.push((
            "ppo.updates".into(),
            Tensor::from_slice(&[self.updates as i64]),
        ));
        out
    }

    pub fn load(&mut self, from: &HashMap<String, Tensor>) -> Result<(), String> {
        let named = self.named_state();
        let (actor_opt, value_opt) = (&mut self.actor_opt, &mut self.value_opt);
        critic::load_with_optimisers(named, from, |name, steps| {
            if name.starts_with("value_opt") {
                value_opt.set_steps(steps);
            } else {
                actor_opt.set_steps(steps);
            }
        })?;
        let norm = from
            .get("ppo.value_norm")
            .ok_or("it has no tensor ppo.value_norm")?;
        let v: Vec<f64> = Vec::try_from(&norm.to_kind(Kind::Double).flatten(0, -1))
            .map_err(|e| format!("ppo.value_norm: {e}"))?;
        let [mean, var, count] = v[..] else {
            return Err("ppo.value_norm must hold 3 values".into());
        };
        self.value_norm = RunningNorm { mean, var, count };
        self.updates = crate::checkpoint::int(from, "ppo.updates")? as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;
    use terrasweep_core::sim::StepOutcome;

    #[test]
    fn running_normalisation_matches_the_mean_and_variance_of_everything_seen() {
        let mut norm = RunningNorm::START;
        let all: Vec<f64> = (0..50)
            .map(|i| (i as f64 * 0.37).sin() * 10.0 + 3.0)
            .collect();
        norm.add(&all[..20]);
        norm.add(&all[20..]);
        let mean = all.iter().sum::<f64>() / 50.0;
        let var = all.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 50.0;
        assert!((norm.mean - mean).abs() < 1e-9 && (norm.var - var).abs() < 1e-9);
    }

    #[test]
    fn advantages_follow_gae_with_per_decision_discounts() {
        let layout = Layout {
            agents: 1,
            obs_len: 1,
            feat_len: 0,
        };
        let mut config = crate::td3::tests::config();
        config.reward_scale = 1.0;
        let ppo_config = PpoConfig {
            gae_lambda: 0.5,
            ..PpoConfig::default()
        };
        let ppo = Ppo::new(config, ppo_config, layout, 0, Device::Cpu);
        let step = |value: f32, reward: f32, terminal: bool| Step {
            obs: vec![0.0],
            feat: Vec::new(),
            drawn: vec![0.0; 3],
            log_prob: vec![0.0],
            value: vec![value],
            reward: vec![reward],
            active: vec![1.0],
            discount: 0.9,
            terminal,
        };
        let (a, r) = ppo.advantages(&Rollout {
            steps: vec![step(1.0, 2.0, false), step(3.0, 4.0, true)],
            next_obs: vec![0.0],
        });
        // delta_1 = 4 - 3 = 1 (terminal); delta_0 = 2 + 0.9 * 3 - 1 = 3.7;
        // A_0 = 3.7 + 0.9 * 0.5 * 1 = 4.15.
        assert!(
            (a[1] - 1.0).abs() < 1e-6 && (a[0] - 4.15).abs() < 1e-6,
            "{a:?}"
        );
        assert!(
            (r[1] - 4.0).abs() < 1e-6 && (r[0] - 5.15).abs() < 1e-6,
            "{r:?}"
        );
        // An episode that ends inside the rollout takes nothing from the one after it.
        let (a, _) = ppo.advantages(&Rollout {
            steps: vec![step(1.0, 2.0, true), step(3.0, 4.0, true)],
            next_obs: vec![0.0],
        });
        assert!(
            (a[0] - 1.0).abs() < 1e-6 && (a[1] - 1.0).abs() < 1e-6,
            "{a:?}"
        );
    }

    /// Rounds of a one-decision bandit for two agents: each is paid minus its squared distance
    /// from the point its observation names.
    fn bandit_round(ppo: &mut Ppo, rng: &mut ChaCha8Rng, decisions: usize) -> f64 {
        let mut paid = 0.0;
        for _ in 0..decisions {
            let obs: Vec<f32> = (0..4).map(|_| rng.random_range(-0.8..0.8)).collect();
            let o = nn::tensor(&obs, &[1, 2, 2], Device::Cpu);
            let drawn = nn::values(&ppo.explore(&o, None, rng));
            let rewards: Vec<f32> = (0..2)
                .map(|i| {
                    let c = |k: usize| drawn[3 * i + k].clamp(-1.0, 1.0);
                    -((c(0) - obs[2 * i]).powi(2) + (c(1) - obs[2 * i + 1]).powi(2) + c(2).powi(2))
                })
                .collect();
            paid += rewards.iter().sum::<f32>() as f64;
            ppo.observe(&DecisionRecord {
                decided: vec![true],
                obs: obs.clone(),
                feat: Vec::new(),
                active: vec![1.0, 1.0],
                decisions: drawn,
                rewards,
                next_obs: obs,
                next_feat: Vec::new(),
                outcomes: vec![StepOutcome {
                    terminated: true,
                    ..StepOutcome::default()
                }],
                discounts: vec![0.99],
                finished: Vec::new(),
                env_steps: 1,
                teacher: Vec::new(),
            });
        }
        paid / decisions as f64
    }

    #[test]
    fn updates_lower_the_value_loss_and_the_policy_learns_the_bandit() {
        let layout = Layout {
            agents: 2,
            obs_len: 2,
            feat_len: 0,
        };
        let mut config = crate::td3::tests::config();
        config.actor_hidden = vec![32];
        let mut ppo = Ppo::new(config, PpoConfig::default(), layout, 3, Device::Cpu);
        let mut rng = nn::rng(3, 1);
        let before = bandit_round(&mut ppo, &mut rng, 256);
        let first = ppo.finish_round(&mut rng);
        let mut last = Vec::new();
        for _ in 0..60 {
            bandit_round(&mut ppo, &mut rng, 256);
            last = ppo.finish_round(&mut rng);
        }
        let mean =
            |s: &[UpdateStats]| s.iter().map(|u| u.critic_loss).sum::<f64>() / s.len() as f64;
        let after = bandit_round(&mut ppo, &mut rng, 256);
        assert!(
            mean(&last) < mean(&first) * 0.7,
            "value loss {} -> {}",
            mean(&first),
            mean(&last)
        );
        assert!(after > before * 0.5, "mean reward {before} -> {after}");
        let obs = nn::tensor(&[0.5, -0.5, -0.3, 0.6], &[2, 1, 2], Device::Cpu);
        let a = nn::values(&ppo.act(&obs));
        assert!(
            (a[0] - 0.5).abs() < 0.25 && (a[1] + 0.5).abs() < 0.25,
            "{a:?}"
        );
        assert!(
            (a[3] + 0.3).abs() < 0.25 && (a[4] - 0.6).abs() < 0.25,
            "{a:?}"
        );
    }
}
