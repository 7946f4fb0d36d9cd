//! The replay buffer shared by the off-policy learners: joint transitions of all agents at one
//! decision, stored flat in f32, sampled uniformly, checkpointed whole.

use crate::nn;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use tch::{Device, Tensor};

/// Shapes of one joint transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub agents: usize,
    pub obs_len: usize,
    /// FEN features per agent (0 without a FEN).
    pub feat_len: usize,
}

pub const ACTION_LEN: usize = 3;

impl Layout {
    /// Values per stored transition: observations, features, actions, rewards, next
    /// observations, next features, active flags, terminal flag, discount.
    pub fn row_len(&self) -> usize {
        let n = self.agents;
        2 * n * (self.obs_len + self.feat_len) + n * (ACTION_LEN + 2) + 2
    }
}

/// One joint transition, every slice agent by agent.
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    pub obs: &'a [f32],
    pub feat: &'a [f32],
    pub actions: &'a [f32],
    pub rewards: &'a [f32],
    pub next_obs: &'a [f32],
    pub next_feat: &'a [f32],
    /// 1 for an agent that was flying when the decision was taken.
    pub active: &'a [f32],
    /// The episode reached its end state in this transition: no bootstrap.
    pub terminal: bool,
    /// gamma to the power of the steps the decision was held.
    pub discount: f32,
}

/// A sampled batch, each tensor `[batch, agents, ...]` (terminal and discount `[batch]`).
#[derive(Debug)]
pub struct Batch {
    pub obs: Tensor,
    pub feat: Option<Tensor>,
    pub actions: Tensor,
    pub rewards: Tensor,
    pub next_obs: Tensor,
    pub next_feat: Option<Tensor>,
    pub active: Tensor,
    pub terminal: Tensor,
    pub discount: Tensor,
}

#[derive(Debug, Clone)]
pub struct Replay {
    layout: Layout,
    capacity: usize,
    len: usize,
    next: usize,
    data: Vec<f32>,
    staging: Vec<f32>,
}

impl Replay {
    pub fn new(layout: Layout, capacity: usize) -> Replay {
        Replay {
            layout,
            capacity,
            len: 0,
            next: 0,
            data: Vec::new(),
            staging: Vec::new(),
        }
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Where the next transition goes.
    pub fn position(&self) -> usize {
        self.next
    }

    pub fn push(&mut self, t: &Transition) {
        let l = self.layout;
        let (n, ol, fl) = (l.agents, l.obs_len, l.feat_len);
        debug_assert_eq!(t.obs.len(), n * ol);
        debug_assert_eq!(t.feat.len(), n * fl);
        let row = l.row_len();
        if self.data.len() < self.capacity * row && self.next * row == self.data.len() {
            self.data.resize((self.next + 1) * row, 0.0);
        }
        let out = &mut self.data[self.next * row..(self.next + 1) * row];
        let mut at = 0;
        for part in [
            t.obs,
            t.feat,
            t.actions,
            t.rewards,
            t.next_obs,
            t.next_feat,
            t.active,
        ] {
            out[at..at + part.len()].copy_from_slice(part);
            at += part.len();
        }
        out[at] = t.terminal as u8 as f32;
        out[at + 1] = t.discount;
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// `size` transitions drawn uniformly (with replacement).
    pub fn sample(&mut self, rng: &mut ChaCha8Rng, size: usize, device: Device) -> Batch {
        let row = self.layout.row_len();
        self.staging.clear();
        for _ in 0..size {
            let i = rng.random_range(0..self.len);
            self.staging
                .extend_from_slice(&self.data[i * row..(i + 1) * row]);
        }
        let all = nn::tensor(&self.staging, &[size as i64, row as i64], device);
        self.split(&all)
    }

    fn split(&self, all: &Tensor) -> Batch {
        let l = self.layout;
        let b = all.size()[0];
        let (n, ol, fl) = (l.agents as i64, l.obs_len as i64, l.feat_len as i64);
        let mut at = 0i64;
        let mut take = |width: i64, shape: &[i64]| {
            let t = all.narrow(1, at, width).reshape(shape);
            at += width;
            t
        };
        let obs = take(n * ol, &[b, n, ol]);
        let feat = take(n * fl, &[b, n, fl]);
        let actions = take(n * ACTION_LEN as i64, &[b, n, ACTION_LEN as i64]);
        let rewards = take(n, &[b, n]);
        let next_obs = take(n * ol, &[b, n, ol]);
        let next_feat = take(n * fl, &[b, n, fl]);
        let active = take(n, &[b, n]);
        let terminal = take(1, &[b]);
        let discount = take(1, &[b]);
        Batch {
            obs,
            feat: (fl > 0).then_some(feat),
            actions,
            rewards,
            next_obs,
            next_feat: (fl > 0).then_some(next_feat),
            active,
            terminal,
            discount,
        }
    }

    /// The stored transitions and the positions, for a checkpoint.
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let row = self.layout.row_len() as i64;
        vec![
            (
                "replay.data".into(),
                Tensor::from_slice(&self.data[..self.len * row as usize])
                    .view([self.len as i64, row]),
            ),
            (
                "replay.position".into(),
                Tensor::from_slice(&[self.len as i64, self.next as i64]),
            ),
        ]
    }

    /// Restores what [`Replay::named`] saved.
    pub fn load(&mut self, data: &Tensor, position: &Tensor) -> Result<(), String> {
        let row = self.layout.row_len() as i64;
        let size = data.size();
        let pos = Vec::<i64>::try_from(position).map_err(|e| e.to_string())?;
        let [len, next] = pos[..] else {
            return Err("replay.position must hold two values".into());
        };
        if size.len() != 2 || size[1] != row || size[0] != len {
            return Err(format!(
                "replay.data is {size:?}, expected [{len}, {row}] (another observation size?)"
            ));
        }
        let (len, next) = (len as usize, next as usize);
        if len > self.capacity
            || next >= self.capacity.max(1)
            || (len < self.capacity && next != len)
        {
            return Err(format!(
                "replay.position ({len}, {next}) does not fit a buffer of {}",
                self.capacity
            ));
        }
        self.data = nn::values(data);
        self.len = len;
        self.next = next;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> Layout {
        Layout {
            agents: 2,
            obs_len: 3,
            feat_len: 1,
        }
    }

    fn push(r: &mut Replay, value: f32) {
        let v = |k: usize| vec![value; k];
        r.push(&Transition {
            obs: &v(6),
            feat: &v(2),
            actions: &v(6),
            rewards: &v(2),
            next_obs: &v(6),
            next_feat: &v(2),
            active: &[1.0, 0.0],
            terminal: value > 2.0,
            discount: 0.5,
        });
    }

    #[test]
    fn a_full_buffer_overwrites_its_oldest_transitions() {
        let mut r = Replay::new(layout(), 3);
        for v in 0..5 {
            push(&mut r, v as f32);
        }
        assert_eq!((r.len(), r.position()), (3, 2));
        let mut rng = nn::rng(0, 0);
        let b = r.sample(&mut rng, 64, Device::Cpu);
        let obs = nn::values(&b.obs);
        assert!(obs.iter().all(|&v| (2.0..=4.0).contains(&v)), "{obs:?}");
        assert_eq!(b.obs.size(), vec![64, 2, 3]);
        assert_eq!(b.actions.size(), vec![64, 2, 3]);
        assert_eq!(b.rewards.size(), vec![64, 2]);
        assert_eq!(nn::values(&b.active.get(0)), vec![1.0, 0.0]);
        assert_eq!(nn::values(&b.discount)[0], 0.5);
        // A row's terminal flag goes with its values.
        let (o, t) = (nn::values(&b.obs), nn::values(&b.terminal));
        for (i, term) in t.iter().enumerate() {
            assert_eq!(*term == 1.0, o[i * 6] > 2.0);
        }
    }

    #[test]
    fn a_buffer_round_trips_through_its_tensors() {
        let mut r = Replay::new(layout(), 4);
        for v in 0..6 {
            push(&mut r, v as f32);
        }
        let named = r.named();
        let mut again = Replay::new(layout(), 4);
        again.load(&named[0].1, &named[1].1).unwrap();
        assert_eq!((again.len(), again.position()), (r.len(), r.position()));
        assert_eq!(again.data, r.data);
        let mut other = Replay::new(
            Layout {
                obs_len: 4,
                ..layout()
            },
            4,
        );
        assert!(other.load(&named[0].1, &named[1].1).is_err());
    }
}
