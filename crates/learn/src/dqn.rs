//! `map-dqn` (beyond the paper): a value-based learner for the discrete choices. One Q-network
//! shared by every UAV ([`MapNet`] on the `map` observation) with a target copy, the double
//! DQN target (the online network picks the next choice among those the next mask allows, the
//! target values it: van Hasselt et al. 2016), a Huber loss, and epsilon-greedy exploration
//! over the allowed choices. Each agent's transition is its own sample: the replay's joint
//! transitions are flattened agent by agent (inactive agents left out).

use crate::config::LearnerConfig;
use crate::critic::{Counters, UpdateStats, load_with_optimisers};
use crate::map_net::{self, MapNet, MapNetConfig};
use crate::nn::{self, Adam};
use crate::replay::{Batch, Layout};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Reduction, Tensor};
use terrasweep_core::sim::choice::{self, CHOICES};

pub struct Dqn {
    config: LearnerConfig,
    map: MapNetConfig,
    layout: Layout,
    device: Device,
    pub q: MapNet,
    target: MapNet,
    params: Vec<Tensor>,
    opt: Adam,
    counters: Counters,
}

impl Dqn {
    pub fn new(
        config: LearnerConfig,
        map: MapNetConfig,
        layout: Layout,
        seed: u64,
        device: Device,
    ) -> Dqn {
        let side = map_net::side_of(layout.obs_len).unwrap_or(1);
        let q = MapNet::new(&map, side, CHOICES, &mut nn::rng(seed, 20), device);
        let target = q.detached_copy();
        let params = q.parameters();
        let opt = Adam::new(&params, config.critic_lr);
        Dqn {
            config,
            map,
            layout,
            device,
            q,
            target,
            params,
            opt,
            counters: Counters::new("dqn", seed),
        }
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn device(&self) -> Device {
        self.device
    }

    pub fn updates(&self) -> u64 {
        self.counters.updates
    }

    /// The Q-values `[rows, CHOICES]` of `rows` observations.
    fn values(&self, obs: &[f32]) -> Vec<f32> {
        let x = map_net::obs_tensor(obs, self.layout.obs_len, self.device);
        nn::values(&tch::no_grad(|| self.q.forward(&x)))
    }

    /// Every UAV's allowed choices ranked by Q (any number of rows: one network for all).
    pub fn greedy(&self, obs: &[f32], out: &mut [[f64; 3]]) {
        let masks = map_net::masks_of(obs, self.layout.obs_len);
        map_net::ranked_decisions(&self.values(obs), &masks, out);
    }

    /// [`Dqn::greedy`], except that with probability `epsilon` a UAV's first choice is drawn
    /// uniformly among its allowed ones.
    pub fn explore(&self, obs: &[f32], epsilon: f64, rng: &mut ChaCha8Rng, out: &mut [[f64; 3]]) {
        self.greedy(obs, out);
        let masks = map_net::masks_of(obs, self.layout.obs_len);
        for (row, d) in out.iter_mut().enumerate() {
            if rng.random_range(0.0..1.0) >= epsilon {
                continue;
            }
            let allowed: Vec<usize> = (0..CHOICES)
                .filter(|&k| masks[row * CHOICES + k] > 0.5)
                .collect();
            if !allowed.is_empty() {
                let k = allowed[rng.random_range(0..allowed.len())];
                *d = [choice::encode(k), d[0], d[1]];
            }
        }
    }

    /// One update from a sampled batch of joint transitions.
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        let (b, n) = (batch.obs.size()[0], self.layout.agents as i64);
        let rows = b * n;
        let obs_len = self.layout.obs_len as i64;
        let flat = |t: &Tensor| t.reshape([rows, obs_len]);
        let (obs, next_obs) = (flat(&batch.obs), flat(&batch.next_obs));
        let actions = map_net::flown_choices(&batch.actions.reshape([rows, 3]));
        let mut rewards = batch.rewards.shallow_clone();
        if self.map.team_reward {
            let active = &batch.active;
            let mean = (&rewards * active).sum_dim_intlist(1, true, Kind::Float)
                / active.sum_dim_intlist(1, true, Kind::Float).clamp_min(1.0);
            rewards = mean.expand([b, n], false);
        }
        let rewards = rewards.reshape([rows]) * self.config.reward_scale - self.map.cycle_penalty;
        let active = batch.active.reshape([rows]);
        let alive: Tensor = 1.0 - &batch.terminal;
        let bootstrap = (&batch.discount * alive)
            .unsqueeze(1)
            .expand([b, n], false)
            .reshape([rows]);
        let target = tch::no_grad(|| {
            let mask = map_net::choice_mask(&next_obs);
            let next = map_net::masked(&self.q.forward(&next_obs), &mask).argmax(1, true);
            let value = self.target.forward(&next_obs).gather(1, &next, false);
            rewards + bootstrap * value.squeeze_dim(1)
        });
        let q = self
            .q
            .forward(&obs)
            .gather(1, &actions.unsqueeze(1), false)
            .squeeze_dim(1);
        let per_row = q.huber_loss(&target, Reduction::None, 1.0);
        let loss = (per_row * &active).sum(Kind::Float) / active.sum(Kind::Float).clamp_min(1.0);
        Adam::zero_grad(&self.params);
        loss.backward();
        self.opt.step(&self.params);
        self.target.soft_update_from(&self.q, self.config.xi);
        self.counters.updates += 1;
        UpdateStats {
            critic_loss: nn::scalar(&loss),
            actor_loss: None,
        }
    }

    /// Everything an exact resume needs, by name.
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut out = self.q.named("dqn.q");
        out.extend(self.target.named("dqn.target"));
        out.extend(self.opt.named("dqn.opt"));
        out.extend(self.counters.named());
        out
    }

    pub fn load(&mut self, from: &std::collections::HashMap<String, Tensor>) -> Result<(), String> {
        let mut named = self.q.named("dqn.q");
        named.extend(self.target.named("dqn.target"));
        named.extend(self.opt.named("dqn.opt"));
        let opt = &mut self.opt;
        load_with_optimisers(named, from, |_, steps| opt.set_steps(steps))?;
        self.counters.load(from)
    }
}
