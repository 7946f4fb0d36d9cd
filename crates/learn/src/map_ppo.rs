//! `map-ppo` (beyond the paper): MAPPO with shared parameters (Yu et al. 2022) on the
//! discrete choices. One categorical actor shared by every UAV ([`MapNet`] giving the ten
//! choices' logits, masked), one value network shared by every UAV on the same `map`
//! observation (the agent-specific global state of Yu et al.: its coarse scale spans the whole
//! task space, with the others it heard), GAE, the clipped surrogate with an entropy bonus of
//! the masked distribution, several epochs of minibatches per round, and value and advantage
//! normalisation, as `ppo` does for the continuous actors.
//!
//! A decision's log-probability is that of the choice flown (the claims may overrule the one
//! drawn), computed when the decision is stored; a UAV whose mask allowed nothing held, and
//! its step does not train the actor.

use crate::config::LearnerConfig;
use crate::critic::{self, UpdateStats, load_with_optimisers};
use crate::map_net::{self, MapNet, MapNetConfig};
use crate::nn::{self, Adam};
use crate::ppo::{PpoConfig, RunningNorm};
use crate::replay::Layout;
use crate::rollout::DecisionRecord;
use rand::RngExt;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use tch::{Device, Kind, Tensor};
use terrasweep_core::sim::choice::{self, CHOICES};

/// One decision of one environment, every vector agent by agent.
#[derive(Debug, Clone)]
struct Step {
    obs: Vec<f32>,
    choice: Vec<i64>,
    log_prob: Vec<f32>,
    value: Vec<f32>,
    reward: Vec<f32>,
    active: Vec<f32>,
    /// 1 where the UAV had a choice (its actor learns from the step).
    chose: Vec<f32>,
    /// The teacher's choice from the same state (-1: none, or no teacher asked).
    teacher: Vec<i64>,
    discount: f32,
    terminal: bool,
}

#[derive(Debug, Clone, Default)]
struct EnvSteps {
    steps: Vec<Step>,
    next_obs: Vec<f32>,
}

pub struct MapPpo {
    config: LearnerConfig,
    ppo: PpoConfig,
    map: MapNetConfig,
    layout: Layout,
    device: Device,
    pub actor: MapNet,
    critic: MapNet,
    actor_opt: Adam,
    critic_opt: Adam,
    actor_params: Vec<Tensor>,
    critic_params: Vec<Tensor>,
    value_norm: RunningNorm,
    updates: u64,
    storage: Vec<EnvSteps>,
    /// The imitation term's weight for the round being collected (0: no teacher term).
    teacher_weight: f64,
    /// This round's decisions the teacher answered, and those of them the student flew as
    /// the teacher would have.
    teacher_answered: u64,
    teacher_agreed: u64,
}

/// How the student and its teacher agreed over a round.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeacherRound {
    /// The weight the round's update used.
    pub weight: f64,
    /// The share of the answered decisions flown as the teacher would have.
    pub agreement: f64,
}

/// Log-probabilities `[rows, CHOICES]` of the masked categorical of `logits`.
fn masked_log_probs(logits: &Tensor, mask: &Tensor) -> Tensor {
    map_net::masked(logits, mask).log_softmax(1, Kind::Float)
}

impl MapPpo {
    pub fn new(
        config: LearnerConfig,
        ppo: PpoConfig,
        map: MapNetConfig,
        layout: Layout,
        seed: u64,
        device: Device,
    ) -> MapPpo {
        let side = map_net::side_of(layout.obs_len).unwrap_or(1);
        let mut init = nn::rng(seed, 10);
        let actor = MapNet::new(&map, side, CHOICES, &mut init, device);
        let critic = MapNet::new(&map, side, 1, &mut init, device);
        let (actor_params, critic_params) = (actor.parameters(), critic.parameters());
        MapPpo {
            actor_opt: Adam::new(&actor_params, config.actor_lr),
            critic_opt: Adam::new(&critic_params, config.critic_lr),
            config,
            ppo,
            map,
            layout,
            device,
            actor,
            critic,
            actor_params,
            critic_params,
            value_norm: RunningNorm::START,
            updates: 0,
            storage: Vec::new(),
            teacher_weight: 0.0,
            teacher_answered: 0,
            teacher_agreed: 0,
        }
    }

    /// The imitation term's weight for the round now collected (the schedule's, set by the
    /// trainer before each round).
    pub fn set_teacher_weight(&mut self, weight: f64) {
        self.teacher_weight = weight.max(0.0);
    }

    /// How the round just updated agreed with its teacher; None when none answered.
    pub fn take_teacher_round(&mut self) -> Option<TeacherRound> {
        let answered = std::mem::take(&mut self.teacher_answered);
        let agreed = std::mem::take(&mut self.teacher_agreed);
        (answered > 0).then(|| TeacherRound {
            weight: self.teacher_weight,
            agreement: agreed as f64 / answered as f64,
        })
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

    fn logits(&self, obs: &[f32]) -> Vec<f32> {
        let x = map_net::obs_tensor(obs, self.layout.obs_len, self.device);
        nn::values(&tch::no_grad(|| self.actor.forward(&x)))
    }

    /// Every UAV's allowed choices ranked by their logits (any number of rows).
    pub fn greedy(&self, obs: &[f32], out: &mut [[f64; 3]]) {
        let masks = map_net::masks_of(obs, self.layout.obs_len);
        map_net::ranked_decisions(&self.logits(obs), &masks, out);
    }

    /// Every UAV's first choice drawn from its masked categorical (the rest ranked by the
    /// logits, for the claims).
    pub fn explore(&self, obs: &[f32], rng: &mut ChaCha8Rng, out: &mut [[f64; 3]]) {
        let logits = self.logits(obs);
        let masks = map_net::masks_of(obs, self.layout.obs_len);
        map_net::ranked_decisions(&logits, &masks, out);
        for (row, d) in out.iter_mut().enumerate() {
            let l = &logits[row * CHOICES..(row + 1) * CHOICES];
            let m = &masks[row * CHOICES..(row + 1) * CHOICES];
            let top = (0..CHOICES)
                .filter(|&k| m[k] > 0.5)
                .map(|k| l[k])
                .fold(f32::NEG_INFINITY, f32::max);
            let weights: Vec<f64> = (0..CHOICES)
                .map(|k| {
                    if m[k] > 0.5 {
                        ((l[k] - top) as f64).exp()
                    } else {
                        0.0
                    }
                })
                .collect();
            let total: f64 = weights.iter().sum();
            if total <= 0.0 {
                continue;
            }
            let mut u = rng.random_range(0.0..total);
            let drawn = weights
                .iter()
                .position(|&w| {
                    u -= w;
                    u < 0.0
                })
                .unwrap_or(CHOICES - 1);
            *d = [choice::encode(drawn), d[0], d[1]];
        }
    }

    /// Stores a decision and what followed it, with the log-probability of each choice flown
    /// and the value, from the networks as they were when it was taken (they change only
    /// when the round is over).
    pub fn observe(&mut self, r: &DecisionRecord) {
        let n = self.layout.agents;
        let ol = self.layout.obs_len;
        if self.storage.len() != r.decided.len() {
            self.storage = vec![EnvSteps::default(); r.decided.len()];
        }
        let decided: Vec<usize> = (0..r.decided.len()).filter(|&e| r.decided[e]).collect();
        if decided.is_empty() {
            return;
        }
        // One network call for every deciding environment's UAVs (issue 37): the rows of the
        // record's one buffer where every environment decided, else theirs gathered.
        let rows_of = |e: usize| e * n * ol..(e + 1) * n * ol;
        let gathered: Vec<f32>;
        let batch_obs: &[f32] = if decided.len() == r.decided.len() {
            &r.obs
        } else {
            gathered = decided
                .iter()
                .flat_map(|&e| r.obs[rows_of(e)].iter().copied())
                .collect();
            &gathered
        };
        let batch_choices: Vec<i64> = decided
            .iter()
            .flat_map(|&e| e * n..(e + 1) * n)
            .map(|i| choice::decode(r.decisions[i * 3] as f64).unwrap_or(0) as i64)
            .collect();
        let (batch_log_prob, batch_value) = self.log_probs_and_values(batch_obs, &batch_choices);
        for (k, &e) in decided.iter().enumerate() {
            let u = e * n..(e + 1) * n;
            let obs = &r.obs[u.start * ol..u.end * ol];
            let choices = batch_choices[k * n..(k + 1) * n].to_vec();
            let log_prob = batch_log_prob[k * n..(k + 1) * n].to_vec();
            let value = batch_value[k * n..(k + 1) * n].to_vec();
            let mask_values = map_net::masks_of(obs, ol);
            let chose: Vec<f32> = (0..n)
                .map(|i| {
                    let any = mask_values[i * CHOICES..(i + 1) * CHOICES]
                        .iter()
                        .any(|&m| m > 0.5);
                    (any && r.active[u.start + i] > 0.0) as u8 as f32
                })
                .collect();
            let mut reward = r.rewards[u.clone()].to_vec();
            // Potential-based shaping, in the environment's units (scaled with the reward).
            if self.map.hole_penalty != 0.0 {
                let side = self.actor.side();
                let scale = self.config.reward_scale.max(f64::MIN_POSITIVE);
                let next = &r.next_obs[u.start * ol..u.end * ol];
                for (i, rew) in reward.iter_mut().enumerate() {
                    let before = map_net::holes(&obs[i * ol..(i + 1) * ol], side) as f64;
                    let after = if r.outcomes[e].terminated {
                        0.0
                    } else {
                        map_net::holes(&next[i * ol..(i + 1) * ol], side) as f64
                    };
                    let potential = |h: f64| -self.map.hole_penalty * h / scale;
                    *rew += (r.discounts[e] as f64 * potential(after) - potential(before)) as f32;
                }
            }
            if self.map.team_reward {
                let active = &r.active[u.clone()];
                let count = active.iter().sum::<f32>().max(1.0);
                let mean = reward.iter().zip(active).map(|(r, a)| r * a).sum::<f32>() / count;
                reward.fill(mean);
            }
            // An answer the observation's mask refuses (it cannot be: both read the same
            // claims) would be an infinite loss: dropped.
            let teacher: Vec<i64> = (0..n)
                .map(|i| match r.teacher.get(u.start + i) {
                    Some(&t) if t >= 0 && mask_values[i * CHOICES + t as usize] > 0.5 => t,
                    _ => -1,
                })
                .collect();
            for i in 0..n {
                if teacher[i] >= 0 && chose[i] > 0.0 {
                    self.teacher_answered += 1;
                    self.teacher_agreed += u64::from(teacher[i] == choices[i]);
                }
            }
            let env = &mut self.storage[e];
            env.steps.push(Step {
                obs: obs.to_vec(),
                teacher,
                choice: choices,
                log_prob,
                value,
                reward,
                active: r.active[u.clone()].to_vec(),
                chose,
                discount: r.discounts[e],
                terminal: r.outcomes[e].terminated,
            });
            env.next_obs.clear();
            env.next_obs
                .extend_from_slice(&r.next_obs[u.start * ol..u.end * ol]);
        }
    }

    /// Each row's log-probability of `choices` under the masked actor and its value
    /// (denormalised), from one call of each network for every row.
    fn log_probs_and_values(&self, obs: &[f32], choices: &[i64]) -> (Vec<f32>, Vec<f32>) {
        let x = map_net::obs_tensor(obs, self.layout.obs_len, self.device);
        tch::no_grad(|| {
            let mask = map_net::choice_mask(&x);
            let lp = masked_log_probs(&self.actor.forward(&x), &mask);
            let idx = Tensor::from_slice(choices)
                .to_device(self.device)
                .unsqueeze(1);
            let lp = lp.gather(1, &idx, false).squeeze_dim(1);
            (nn::values(&lp), self.denormalised(&self.critic.forward(&x)))
        })
    }

    fn denormalised(&self, v: &Tensor) -> Vec<f32> {
        let (mean, std) = (self.value_norm.mean, self.value_norm.std());
        nn::values(v)
            .into_iter()
            .map(|x| (x as f64 * std + mean) as f32)
            .collect()
    }

    pub fn abandon_round(&mut self) {
        self.storage.clear();
    }

    /// Advantages and returns (`[steps * agents]`, step-major) of one environment's round.
    fn advantages(&self, env: &EnvSteps) -> (Vec<f64>, Vec<f64>) {
        let n = self.layout.agents;
        let steps = &env.steps;
        let last_value = match steps.last() {
            Some(last) if !last.terminal => {
                let x = map_net::obs_tensor(&env.next_obs, self.layout.obs_len, self.device);
                self.denormalised(&tch::no_grad(|| self.critic.forward(&x)))
            }
            _ => vec![0.0; n],
        };
        let (scale, lambda) = (self.config.reward_scale, self.ppo.gae_lambda);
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
                let reward = step.reward[i] as f64 * scale - self.map.cycle_penalty;
                let delta = reward + discount * next_value - v;
                let a = delta + discount * lambda * next_advantage;
                advantages[t * n + i] = a;
                returns[t * n + i] = a + v;
                (next_value, next_advantage) = (v, a);
            }
        }
        (advantages, returns)
    }

    /// The round's update: GAE, normalisation, then `epochs` passes of `minibatches`
    /// minibatches over its UAV decisions; the storage is emptied. `critic_loss` is the value
    /// loss, `actor_loss` the clipped surrogate's.
    pub fn finish_round(&mut self, rng: &mut ChaCha8Rng, progress: f64) -> Vec<UpdateStats> {
        if self.ppo.lr_decay {
            let left = (1.0 - progress).clamp(0.0, 1.0);
            self.actor_opt.lr = self.config.actor_lr * left;
            self.critic_opt.lr = self.config.critic_lr * left;
        }
        let storage = std::mem::take(&mut self.storage);
        let steps: Vec<&Step> = storage.iter().flat_map(|e| &e.steps).collect();
        if steps.is_empty() {
            return Vec::new();
        }
        let (mut advantages, mut returns) = (Vec::new(), Vec::new());
        for env in &storage {
            let (a, r) = self.advantages(env);
            advantages.extend(a);
            returns.extend(r);
        }
        let flat_f32 = |f: &dyn Fn(&Step) -> &[f32]| -> Vec<f32> {
            steps.iter().flat_map(|s| f(s).iter().copied()).collect()
        };
        let active = flat_f32(&|s| &s.active);
        let chose = flat_f32(&|s| &s.chose);
        let kept = |v: &[f64], by: &[f32]| -> Vec<f64> {
            v.iter()
                .zip(by)
                .filter(|(_, a)| **a > 0.0)
                .map(|(x, _)| *x)
                .collect()
        };
        self.value_norm.add(&kept(&returns, &active));
        let kept_advantages = kept(&advantages, &chose);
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
        let normalised = |v: &[f64], mean: f64, std: f64| -> Vec<f32> {
            v.iter().map(|x| ((x - mean) / std) as f32).collect()
        };

        let rows = active.len() as i64;
        let (d, ol) = (self.device, self.layout.obs_len as i64);
        let obs = nn::tensor(&flat_f32(&|s| &s.obs), &[rows, ol], d);
        let choices: Vec<i64> = steps
            .iter()
            .flat_map(|s| s.choice.iter().copied())
            .collect();
        let choices = Tensor::from_slice(&choices).to_device(d);
        let old_log_prob = nn::tensor(&flat_f32(&|s| &s.log_prob), &[rows], d);
        let adv = nn::tensor(&normalised(&advantages, a_mean, a_std), &[rows], d);
        let ret = nn::tensor(&normalised(&returns, r_mean, r_std), &[rows], d);
        let active = nn::tensor(&active, &[rows], d);
        // Where the teacher answered (and the UAV had a choice), the cross-entropy to its
        // choice joins the actor's loss with the schedule's weight (kickstarting).
        let teacher: Vec<i64> = steps
            .iter()
            .flat_map(|s| s.teacher.iter().copied())
            .collect();
        let taught: Vec<f32> = teacher
            .iter()
            .zip(&chose)
            .map(|(&t, &c)| (t >= 0 && c > 0.0) as u8 as f32)
            .collect();
        let imitating = self.teacher_weight > 0.0 && taught.iter().any(|&w| w > 0.0);
        let teacher =
            Tensor::from_slice(&teacher.iter().map(|&t| t.max(0)).collect::<Vec<_>>()).to_device(d);
        let taught = nn::tensor(&taught, &[rows], d);
        let chose = nn::tensor(&chose, &[rows], d);

        let mut order: Vec<i64> = (0..rows).collect();
        let size = (rows as usize).div_ceil(self.ppo.minibatches).max(1);
        let clip = self.ppo.clip;
        let mut stats = Vec::new();
        for _ in 0..self.ppo.epochs {
            order.shuffle(rng);
            for chunk in order.chunks(size) {
                let idx = Tensor::from_slice(chunk).to_device(d);
                let pick = |t: &Tensor| t.index_select(0, &idx);
                let x = pick(&obs);
                let mask = map_net::choice_mask(&x);
                let log_probs = masked_log_probs(&self.actor.forward(&x), &mask);
                let log_prob = log_probs
                    .gather(1, &pick(&choices).unsqueeze(1), false)
                    .squeeze_dim(1);
                let ratio = (log_prob - pick(&old_log_prob)).exp();
                let a = pick(&adv);
                let surrogate =
                    (&ratio * &a).min_other(&(ratio.clamp(1.0 - clip, 1.0 + clip) * &a));
                let p = log_probs.exp();
                let entropy = -(p * log_probs.masked_fill(&mask.logical_not(), 0.0))
                    .sum_dim_intlist(1, false, Kind::Float);
                let weights = pick(&chose);
                let mut actor_loss = -critic::masked_mean(&surrogate, &weights)
                    - critic::masked_mean(&entropy, &weights) * self.ppo.entropy_coef;
                if imitating {
                    let teacher_log_prob = log_probs
                        .gather(1, &pick(&teacher).unsqueeze(1), false)
                        .squeeze_dim(1);
                    let cross_entropy = -critic::masked_mean(&teacher_log_prob, &pick(&taught));
                    actor_loss += cross_entropy * self.teacher_weight;
                }
                let v = self.critic.forward(&x).squeeze_dim(1);
                let value_loss = critic::masked_mean(&(v - pick(&ret)).square(), &pick(&active));
                // One backward pass for both losses: the networks share no parameter, so each
                // one's gradients are its own loss's, as with a pass each (issue 37: the
                // round's update is most of a training's time).
                Adam::zero_grad(&self.actor_params);
                Adam::zero_grad(&self.critic_params);
                (&actor_loss + &value_loss).backward();
                self.actor_opt.step(&self.actor_params);
                self.critic_opt.step(&self.critic_params);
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
        let mut out = self.actor.named("map_ppo.actor");
        out.extend(self.actor_opt.named("map_ppo.actor_opt"));
        out.extend(self.critic.named("map_ppo.critic"));
        out.extend(self.critic_opt.named("map_ppo.critic_opt"));
        out
    }

    /// Everything an exact resume needs between rounds, by name.
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut out = self.named_state();
        let v = self.value_norm;
        out.push((
            "map_ppo.value_norm".into(),
            Tensor::from_slice(&[v.mean, v.var, v.count]),
        ));
        out.push((
            "map_ppo.updates".into(),
            Tensor::from_slice(&[self.updates as i64]),
        ));
        out
    }

    pub fn load(&mut self, from: &HashMap<String, Tensor>) -> Result<(), String> {
        let named = self.named_state();
        let (actor_opt, critic_opt) = (&mut self.actor_opt, &mut self.critic_opt);
        load_with_optimisers(named, from, |name, steps| {
            if name.starts_with("map_ppo.critic_opt") {
                critic_opt.set_steps(steps);
            } else {
                actor_opt.set_steps(steps);
            }
        })?;
        let norm = from
            .get("map_ppo.value_norm")
            .ok_or("it has no tensor map_ppo.value_norm")?;
        let v: Vec<f64> = Vec::try_from(&norm.to_kind(Kind::Double).flatten(0, -1))
            .map_err(|e| format!("map_ppo.value_norm: {e}"))?;
        let [mean, var, count] = v[..] else {
            return Err("map_ppo.value_norm must hold 3 values".into());
        };
        self.value_norm = RunningNorm { mean, var, count };
        self.updates = crate::checkpoint::int(from, "map_ppo.updates")? as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use terrasweep_core::sim::StepOutcome;
    use terrasweep_core::sim::egocentric::{CHANNELS, MAPS_OFFSET, SCALES};

    fn learner(lr_decay: bool) -> MapPpo {
        let side = 3;
        let layout = Layout {
            agents: 2,
            obs_len: MAPS_OFFSET + SCALES * CHANNELS * side * side,
            feat_len: 0,
        };
        let ppo = PpoConfig {
            lr_decay,
            ..PpoConfig::default()
        };
        let map = MapNetConfig {
            channels: vec![4, 4],
            hidden: vec![8],
            ..MapNetConfig::default()
        };
        MapPpo::new(
            crate::td3::tests::config(),
            ppo,
            map,
            layout,
            0,
            Device::Cpu,
        )
    }

    #[test]
    fn with_lr_decay_both_rates_fall_linearly_to_zero_over_the_presets_episodes() {
        // The rule: `[ppo] lr_decay` sets both rates to the `[learner]` ones times the share of
        // the preset's episodes still to come at each round's update; without it they stay.
        let mut rng = nn::rng(0, 1);
        let mut decaying = learner(true);
        let (actor, critic) = (decaying.config.actor_lr, decaying.config.critic_lr);
        decaying.finish_round(&mut rng, 0.75);
        assert!((decaying.actor_opt.lr - 0.25 * actor).abs() < 1e-15);
        assert!((decaying.critic_opt.lr - 0.25 * critic).abs() < 1e-15);
        decaying.finish_round(&mut rng, 1.5);
        assert_eq!((decaying.actor_opt.lr, decaying.critic_opt.lr), (0.0, 0.0));
        let mut steady = learner(false);
        steady.finish_round(&mut rng, 0.75);
        assert_eq!((steady.actor_opt.lr, steady.critic_opt.lr), (actor, critic));
    }

    /// A record of `envs` environments of the test layout, `decided` saying which decided,
    /// with random maps, masks allowing a few choices, and the first allowed choice flown.
    fn record(l: &MapPpo, decided: &[bool], seed: u64) -> DecisionRecord {
        let (n, ol) = (l.layout.agents, l.layout.obs_len);
        let uavs = decided.len() * n;
        let mut rng = nn::rng(seed, 2);
        let mut obs: Vec<f32> = (0..uavs * ol).map(|_| rng.random_range(0.0..1.0)).collect();
        let mut decisions = vec![0.0f32; uavs * 3];
        for u in 0..uavs {
            let mask = &mut obs[u * ol..u * ol + CHOICES];
            for (k, m) in mask.iter_mut().enumerate() {
                *m = ((k + u) % 3 == 0) as u8 as f32;
            }
            let first = (0..CHOICES).find(|&k| mask[k] > 0.5).unwrap_or(0);
            decisions[u * 3] = choice::encode(first) as f32;
        }
        let next_obs = obs.iter().map(|x| 1.0 - x).collect();
        DecisionRecord {
            decided: decided.to_vec(),
            obs,
            active: vec![1.0; uavs],
            decisions,
            rewards: (0..uavs).map(|u| u as f32).collect(),
            next_obs,
            outcomes: vec![StepOutcome::default(); decided.len()],
            discounts: vec![0.99; decided.len()],
            ..DecisionRecord::default()
        }
    }

    #[test]
    fn observing_every_environment_in_one_call_stores_what_one_environment_at_a_time_does() {
        // The rule (issue 37): one network call for every deciding environment's UAVs stores
        // each decision's log-probability and value as a call per environment does (to 1e-6,
        // the batch may order the float operations differently), and the rest exactly; an
        // environment that did not decide stores nothing.
        let decided = [true, false, true];
        let mut batched = learner(false);
        let mut alone = learner(false);
        for seed in 0..3 {
            let r = record(&batched, &decided, seed);
            batched.observe(&r);
            for e in (0..decided.len()).filter(|&e| decided[e]) {
                let only: Vec<bool> = (0..decided.len()).map(|k| k == e).collect();
                alone.observe(&DecisionRecord {
                    decided: only,
                    ..r.clone()
                });
            }
        }
        assert_eq!(batched.storage.len(), decided.len());
        for (b, a) in batched.storage.iter().zip(&alone.storage) {
            assert_eq!(b.steps.len(), a.steps.len());
            assert_eq!(b.next_obs, a.next_obs);
            for (sb, sa) in b.steps.iter().zip(&a.steps) {
                assert_eq!(
                    (&sb.obs, &sb.choice, &sb.reward, &sb.chose, &sb.teacher),
                    (&sa.obs, &sa.choice, &sa.reward, &sa.chose, &sa.teacher)
                );
                for (x, y) in sb.log_prob.iter().zip(&sa.log_prob) {
                    assert!((x - y).abs() <= 1e-6, "log-probability {x} against {y}");
                }
                for (x, y) in sb.value.iter().zip(&sa.value) {
                    assert!((x - y).abs() <= 1e-6, "value {x} against {y}");
                }
            }
        }
        assert!(batched.storage[1].steps.is_empty());
        assert_eq!(batched.storage[0].steps.len(), 3);
    }
}
