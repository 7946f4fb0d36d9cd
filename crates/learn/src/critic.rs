//! What the centralised learners share: the critics' (and MAPPO's value function's) view of
//! all agents, rotated so each agent comes first, and a set of Q critics with their target
//! copies and optimiser.
//!
//! One set of critics serves every UAV (a deviation the learning issue allows: every update
//! learns from every UAV's transitions). A critic sees all agents' observations and actions
//! plus its agent's own feature: (o_i, o_i+1, ..., a_i, a_i+1, ..., f_i).

use crate::actor::ActorHead;
use crate::config::LearnerConfig;
use crate::nn::{self, Activation, Adam, EnsembleMlp};
use crate::replay::{ACTION_LEN, Batch, Layout};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use tch::{Device, Kind, Tensor};

/// Agent i's view of all agents: row i lists them from i on.
#[derive(Debug)]
pub struct Rotation {
    index: Tensor,
}

impl Rotation {
    pub fn new(agents: usize, device: Device) -> Rotation {
        let index: Vec<i64> = (0..agents)
            .flat_map(|i| (0..agents).map(move |k| ((i + k) % agents) as i64))
            .collect();
        Rotation {
            index: Tensor::from_slice(&index).to_device(device),
        }
    }

    /// `[batch, agents, x]` to `[agents, batch, agents * x]`, agent i's row starting with its
    /// own values.
    pub fn rotated(&self, t: &Tensor) -> Tensor {
        let s = t.size();
        let (b, n, x) = (s[0], s[1], s[2]);
        t.index_select(1, &self.index)
            .reshape([b, n, n * x])
            .transpose(0, 1)
    }
}

/// `[batch, agents, x]` observations (and features) to the actors' `[agents, batch, obs + feat]`.
pub fn actor_input(obs: &Tensor, feat: Option<&Tensor>) -> Tensor {
    let x = match feat {
        Some(f) => Tensor::cat(&[obs, f], 2),
        None => obs.shallow_clone(),
    };
    x.transpose(0, 1)
}

/// Critic inputs `[agents * batch, in]` (agent-major) from rotated observations and actions.
pub fn critic_input(obs_rot: &Tensor, act_rot: &Tensor, feat: Option<&Tensor>) -> Tensor {
    let mut parts = vec![obs_rot.shallow_clone(), act_rot.shallow_clone()];
    if let Some(f) = feat {
        parts.push(f.transpose(0, 1));
    }
    let x = Tensor::cat(&parts, 2);
    let s = x.size();
    x.reshape([s[0] * s[1], s[2]])
}

/// `[batch, agents]` values to the critics' agent-major `[agents * batch]`.
pub fn agent_major(t: &Tensor) -> Tensor {
    t.transpose(0, 1).reshape([-1])
}

pub fn masked_mean(values: &Tensor, mask: &Tensor) -> Tensor {
    (values * mask).sum(Kind::Float) / mask.sum(Kind::Float).clamp_min(1.0)
}

/// Q critics (one, or a twin pair), their target copies and their optimiser.
#[derive(Debug)]
pub struct Critics {
    pub online: EnsembleMlp,
    target: EnsembleMlp,
    opt: Adam,
    params: Vec<Tensor>,
}

impl Critics {
    pub fn new(
        members: usize,
        sizes: &[usize],
        lr: f64,
        init: &mut ChaCha8Rng,
        device: Device,
    ) -> Critics {
        let online = EnsembleMlp::new(members, sizes, Activation::Identity, init, device);
        let target = online.detached_copy();
        let params = online.parameters();
        Critics {
            opt: Adam::new(&params, lr),
            online,
            target,
            params,
        }
    }

    /// `members` critics of every agent's observation and action and one agent's feature
    /// (`layout`), hidden layers `hidden`.
    pub fn centralised(
        members: usize,
        layout: Layout,
        hidden: &[usize],
        lr: f64,
        init: &mut ChaCha8Rng,
        device: Device,
    ) -> Critics {
        let mut sizes = vec![layout.agents * (layout.obs_len + ACTION_LEN) + layout.feat_len];
        sizes.extend(hidden);
        sizes.push(1);
        Critics::new(members, &sizes, lr, init, device)
    }

    fn all(net: &EnsembleMlp, x: &Tensor) -> Tensor {
        let s = x.size();
        let k = net.members() as i64;
        net.forward(&x.unsqueeze(0).expand([k, s[0], s[1]], false))
            .squeeze_dim(2)
    }

    /// The smallest target critic's value, `[rows]` (the clipped double-Q target with twins).
    pub fn target_min(&self, x: &Tensor) -> Tensor {
        Self::all(&self.target, x).amin(0, false)
    }

    /// The smallest online critic's value, `[rows]`.
    pub fn online_min(&self, x: &Tensor) -> Tensor {
        Self::all(&self.online, x).amin(0, false)
    }

    /// The first online critic, `[rows]`.
    pub fn first(&self, x: &Tensor) -> Tensor {
        self.online.forward_member(0, x).squeeze_dim(1)
    }

    /// One regression step of every critic towards `target` (`[rows]`, no gradient) on the
    /// rows `mask` keeps; returns the summed squared error.
    pub fn regress(&mut self, x: &Tensor, target: &Tensor, mask: &Tensor) -> f64 {
        let error = (Self::all(&self.online, x) - target.unsqueeze(0))
            .square()
            .sum_dim_intlist(0, false, Kind::Float);
        let loss = masked_mean(&error, mask);
        Adam::zero_grad(&self.params);
        loss.backward();
        self.opt.step(&self.params);
        nn::scalar(&loss)
    }

    /// Forgets the gradients an actor's loss left in the critics.
    pub fn clear_gradients(&self) {
        Adam::zero_grad(&self.params);
    }

    pub fn soft_update(&self, xi: f64) {
        nn::soft_update(&self.target, &self.online, xi);
    }

    /// The tensors of a checkpoint (the names every learner has written since the first).
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut out = self.online.named("critics");
        out.extend(self.target.named("target_critics"));
        out.extend(self.opt.named("critic_opt"));
        out
    }

    pub fn load(&mut self, from: &HashMap<String, Tensor>) -> Result<(), String> {
        load_with_optimisers(self.named(), from, |name, steps| {
            if name.starts_with("critic_opt") {
                self.opt.set_steps(steps);
            }
        })
    }
}

/// Loads named tensors; the optimisers' step counts (`*.steps`, plain numbers rather than
/// tensors they hold) go to `set_steps(name, steps)`.
pub fn load_with_optimisers(
    named: Vec<(String, Tensor)>,
    from: &HashMap<String, Tensor>,
    mut set_steps: impl FnMut(&str, i64),
) -> Result<(), String> {
    let (counts, tensors): (Vec<_>, Vec<_>) =
        named.into_iter().partition(|(k, _)| k.ends_with(".steps"));
    nn::load_named(&tensors, from)?;
    for (name, _) in counts {
        set_steps(&name, crate::checkpoint::int(from, &name)?);
    }
    Ok(())
}

/// Standard normal values from `rng` as a tensor of `shape`.
pub fn normal_tensor(rng: &mut ChaCha8Rng, shape: &[i64], device: Device) -> Tensor {
    let count: i64 = shape.iter().product();
    let values: Vec<f32> = (0..count).map(|_| nn::normal(rng) as f32).collect();
    nn::tensor(&values, shape, device)
}

/// What the off-policy learners (TD3 and DDPG in `td3`, SAC in `sac`) are built of: one actor
/// per agent, evaluated as one ensemble, with its optimiser; centralised Q critics with their
/// targets; the rotation that puts each agent first; the counters a resume restores.
pub struct ActorCritic {
    pub actors: EnsembleMlp,
    pub actor_opt: Adam,
    pub actor_params: Vec<Tensor>,
    pub critics: Critics,
    pub rotation: Rotation,
    pub counters: Counters,
}

impl ActorCritic {
    /// Initialised from `seed` as every fresh learner is: its actors of `head` first, then
    /// `critics` centralised critics; the counters checkpointed under `prefix`.
    pub fn new(
        head: ActorHead,
        critics: usize,
        config: &LearnerConfig,
        layout: Layout,
        prefix: &'static str,
        seed: u64,
        device: Device,
    ) -> ActorCritic {
        let mut init = nn::rng(seed, 10);
        let actors = head.actors(
            layout.agents,
            layout.obs_len + layout.feat_len,
            &config.actor_hidden,
            &mut init,
            device,
        );
        let critics = Critics::centralised(
            critics,
            layout,
            &config.critic_hidden,
            config.critic_lr,
            &mut init,
            device,
        );
        let actor_params = actors.parameters();
        ActorCritic {
            actor_opt: Adam::new(&actor_params, config.actor_lr),
            actors,
            actor_params,
            critics,
            rotation: Rotation::new(layout.agents, device),
            counters: Counters::new(prefix, seed),
        }
    }

    /// The actors and their optimiser, by name.
    pub fn named_actors(&self) -> Vec<(String, Tensor)> {
        let mut out = self.actors.named("actors");
        out.extend(self.actor_opt.named("actor_opt"));
        out
    }

    /// The critics (with their targets and optimisers) and the counters, by name.
    pub fn named_critics(&self) -> Vec<(String, Tensor)> {
        let mut out = self.critics.named();
        out.extend(self.counters.named());
        out
    }

    /// Restores what `named_critics` named.
    pub fn load_critics(&mut self, from: &HashMap<String, Tensor>) -> Result<(), String> {
        self.critics.load(from)?;
        self.counters.load(from)
    }
}

/// An off-policy learner's update count and noise generator, checkpointed under a prefix
/// (`td3.updates`, `td3.noise_rng`).
#[derive(Debug)]
pub struct Counters {
    prefix: &'static str,
    pub updates: u64,
    pub noise_rng: ChaCha8Rng,
}

impl Counters {
    pub fn new(prefix: &'static str, seed: u64) -> Counters {
        Counters {
            prefix,
            updates: 0,
            noise_rng: nn::rng(seed, 11),
        }
    }

    pub fn named(&self) -> Vec<(String, Tensor)> {
        vec![
            (
                format!("{}.updates", self.prefix),
                Tensor::from_slice(&[self.updates as i64]),
            ),
            (
                format!("{}.noise_rng", self.prefix),
                Tensor::from_slice(&crate::checkpoint::u128_words(
                    self.noise_rng.get_word_pos(),
                )),
            ),
        ]
    }

    pub fn load(&mut self, from: &HashMap<String, Tensor>) -> Result<(), String> {
        let p = self.prefix;
        self.updates = crate::checkpoint::int(from, &format!("{p}.updates"))? as u64;
        self.noise_rng.set_word_pos(crate::checkpoint::word_pos(
            from,
            &format!("{p}.noise_rng"),
        )?);
        Ok(())
    }
}

/// The TD target of every agent's view, agent major: the scaled rewards plus, unless the
/// transition ended the episode, the discount (gamma^N for a decision held N steps) times
/// `next_q`, the critics' (soft) value of the next state.
pub fn td_target(batch: &Batch, next_q: Tensor, reward_scale: f64, agents: i64) -> Tensor {
    let rewards = agent_major(&batch.rewards) * reward_scale;
    let alive: Tensor = 1.0 - &batch.terminal;
    let bootstrap = (&batch.discount * alive).repeat([agents]);
    rewards + bootstrap * next_q
}

/// The critics' input for the next state with the agents' `next` actions `[agents, batch, 3]`.
pub fn next_critic_input(rotation: &Rotation, batch: &Batch, next: &Tensor) -> Tensor {
    critic_input(
        &rotation.rotated(&batch.next_obs),
        &rotation.rotated(&next.transpose(0, 1)),
        batch.next_feat.as_ref(),
    )
}

/// Each agent's own action `own` `[agents, batch, 3]` first, beside the others' replayed
/// actions from its rotated view `act_rot`: what an actor's loss asks the critic about.
pub fn own_beside_replayed(own: &Tensor, act_rot: &Tensor, agents: i64) -> Tensor {
    let others = act_rot.narrow(2, ACTION_LEN as i64, (agents - 1) * ACTION_LEN as i64);
    Tensor::cat(&[own, &others], 2)
}

/// What one update measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub actor_loss: Option<f64>,
}
