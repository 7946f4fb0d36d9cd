//! The network of the map learners (`map-dqn`, `map-ppo`): one network shared by every UAV,
//! on the `map` observation (`terrasweep_core::sim::egocentric`), as uavSim and Jonnarth et
//! al. fly coverage. The stacked maps (both scales' channels, `side` x `side`) go through
//! small 3 x 3 convolutions (the last with stride 2), the mask and the scalars join the
//! flattened features, and fully connected layers give one value per choice (Q-values or
//! logits) or a single value (a critic).

use crate::nn::{self, uniform};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};
use terrasweep_core::sim::choice::{CHOICES, FIXED_ORDER};
use terrasweep_core::sim::egocentric::{CHANNELS, MAPS_OFFSET, SCALES};

/// The map learners' network and how they read the reward (a preset's `[map]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapNetConfig {
    /// Output channels of each 3 x 3 convolution (the last has stride 2).
    pub channels: Vec<usize>,
    /// Widths of the fully connected layers after them.
    pub hidden: Vec<usize>,
    /// Train every UAV on the fleet's mean reward (true) or on its own (false).
    #[serde(default)]
    pub team_reward: bool,
    /// Taken from every UAV's reward at every decision, in the learner's units (after
    /// `reward_scale`: a new DP is about 1): what a cycle costs, so that the return counts the
    /// cycles to the mission's end and a cycle flown to no new DP is a loss, not a zero.
    #[serde(default)]
    pub cycle_penalty: f64,
    /// Potential-based shaping (Ng et al. 1999), in the learner's units: each UAV's potential
    /// is minus this times the holes in its fine map (unseen DPs with no unseen neighbour,
    /// each a cycle of its own to reach later), so a decision that leaves one costs at once
    /// what it costs at the end. 0: none.
    #[serde(default)]
    pub hole_penalty: f64,
}

impl Default for MapNetConfig {
    fn default() -> MapNetConfig {
        MapNetConfig {
            channels: vec![32, 32],
            hidden: vec![128],
            team_reward: false,
            cycle_penalty: 0.0,
            hole_penalty: 0.0,
        }
    }
}

/// The side of the maps in an observation of `obs_len` values, if it is a `map` one.
pub fn side_of(obs_len: usize) -> Option<usize> {
    let cells = obs_len.checked_sub(MAPS_OFFSET)? / (SCALES * CHANNELS);
    let side = (cells as f64).sqrt().round() as usize;
    (MAPS_OFFSET + SCALES * CHANNELS * side * side == obs_len && side >= 1).then_some(side)
}

#[derive(Debug)]
pub struct MapNet {
    config: MapNetConfig,
    side: usize,
    outputs: usize,
    /// Weight `[out, in, 3, 3]`, bias `[out]`.
    convs: Vec<(Tensor, Tensor)>,
    /// Weight `[in, out]`, bias `[out]`.
    dense: Vec<(Tensor, Tensor)>,
}

impl MapNet {
    /// A network on `map` observations with `side`-cell maps, giving `outputs` values,
    /// initialised as PyTorch's layers are (uniform in +-1/sqrt(fan_in)).
    pub fn new(
        config: &MapNetConfig,
        side: usize,
        outputs: usize,
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> MapNet {
        let mut convs = Vec::new();
        let mut in_channels = SCALES * CHANNELS;
        for &out in &config.channels {
            let fan_in = (in_channels * 9) as f64;
            let shape = [out as i64, in_channels as i64, 3, 3];
            let w = uniform(rng, &shape, 1.0 / fan_in.sqrt(), device);
            let b = uniform(rng, &[out as i64], 1.0 / fan_in.sqrt(), device);
            convs.push((w.set_requires_grad(true), b.set_requires_grad(true)));
            in_channels = out;
        }
        let reduced = if config.channels.is_empty() {
            side
        } else {
            (side - 1) / 2 + 1
        };
        let mut width = in_channels * reduced * reduced + MAPS_OFFSET;
        let mut dense = Vec::new();
        for &out in config.hidden.iter().chain(std::iter::once(&outputs)) {
            let bound = 1.0 / (width as f64).sqrt();
            let w = uniform(rng, &[width as i64, out as i64], bound, device);
            let b = uniform(rng, &[out as i64], bound, device);
            dense.push((w.set_requires_grad(true), b.set_requires_grad(true)));
            width = out;
        }
        MapNet {
            config: config.clone(),
            side,
            outputs,
            convs,
            dense,
        }
    }

    pub fn config(&self) -> &MapNetConfig {
        &self.config
    }

    pub fn side(&self) -> usize {
        self.side
    }

    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Values in the observation it reads.
    pub fn obs_len(&self) -> usize {
        MAPS_OFFSET + SCALES * CHANNELS * self.side * self.side
    }

    /// `obs` `[rows, obs_len]` to `[rows, outputs]`.
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        let rows = obs.size()[0];
        let s = self.side as i64;
        let flat = obs.narrow(1, 0, MAPS_OFFSET as i64);
        let mut h = obs
            .narrow(1, MAPS_OFFSET as i64, (SCALES * CHANNELS) as i64 * s * s)
            .reshape([rows, (SCALES * CHANNELS) as i64, s, s]);
        let last_conv = self.convs.len().saturating_sub(1);
        for (l, (w, b)) in self.convs.iter().enumerate() {
            let stride = if l == last_conv { 2 } else { 1 };
            h = h
                .conv2d(w, Some(b), [stride, stride], [1, 1], [1, 1], 1)
                .relu();
        }
        let mut x = Tensor::cat(&[h.flatten(1, -1), flat], 1);
        let last = self.dense.len() - 1;
        for (l, (w, b)) in self.dense.iter().enumerate() {
            x = x.matmul(w) + b;
            if l < last {
                x = x.relu();
            }
        }
        x
    }

    pub fn parameters(&self) -> Vec<Tensor> {
        self.convs
            .iter()
            .chain(&self.dense)
            .flat_map(|(w, b)| [w.shallow_clone(), b.shallow_clone()])
            .collect()
    }

    /// The parameters with names under `prefix`, for checkpoints and policy files.
    pub fn named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (kind, layers) in [("conv", &self.convs), ("dense", &self.dense)] {
            for (l, (w, b)) in layers.iter().enumerate() {
                out.push((format!("{prefix}.{kind}.{l}.weight"), w.shallow_clone()));
                out.push((format!("{prefix}.{kind}.{l}.bias"), b.shallow_clone()));
            }
        }
        out
    }

    /// A copy that shares nothing with this one and takes no gradients (a target network, a
    /// policy snapshot).
    pub fn detached_copy(&self) -> MapNet {
        let copy = |layers: &[(Tensor, Tensor)]| {
            layers
                .iter()
                .map(|(w, b)| (w.detach().copy(), b.detach().copy()))
                .collect()
        };
        MapNet {
            config: self.config.clone(),
            side: self.side,
            outputs: self.outputs,
            convs: copy(&self.convs),
            dense: copy(&self.dense),
        }
    }

    /// target <- xi online + (1 - xi) target.
    pub fn soft_update_from(&self, online: &MapNet, xi: f64) {
        let _guard = tch::no_grad_guard();
        for (t, o) in self.parameters().iter().zip(online.parameters()) {
            let _ = t.shallow_clone().lerp_(&o, xi);
        }
    }
}

/// A map network's weights copied out of libtorch, for flying: the same layers evaluated in
/// plain Rust, one UAV's observation at a time, with no call into libtorch (whose per-call
/// overhead dwarfs a network this small). Outputs are computed eight at a time (the weights
/// are stored in blocks of eight outputs, zero-padded), so each step of a sum is one vector
/// instruction. Its sums run in another order than libtorch's, so its values agree to float
/// rounding (a test holds them within 1e-4), and a choice between two values closer than that
/// may go the other way.
#[derive(Debug, Clone)]
pub struct FrozenMapNet {
    side: usize,
    convs: Vec<FrozenLayer>,
    dense: Vec<FrozenLayer>,
}

/// Outputs a block holds.
const LANES: usize = 8;

/// One layer's weights, `[block][tap][input][LANES]`: a convolution has nine taps (3 x 3,
/// row by row), a dense layer one.
#[derive(Debug, Clone)]
struct FrozenLayer {
    inputs: usize,
    outputs: usize,
    stride: usize,
    weight: Vec<f32>,
    /// `[block][LANES]`.
    bias: Vec<f32>,
}

impl FrozenLayer {
    fn blocks(&self) -> usize {
        self.outputs.div_ceil(LANES)
    }

    /// `weight_of(tap, input, output)`, as libtorch holds it, into blocks.
    fn new(
        inputs: usize,
        outputs: usize,
        taps: usize,
        stride: usize,
        weight_of: impl Fn(usize, usize, usize) -> f32,
        bias: &[f32],
    ) -> FrozenLayer {
        let blocks = outputs.div_ceil(LANES);
        let mut weight = vec![0.0; blocks * taps * inputs * LANES];
        let mut padded_bias = vec![0.0; blocks * LANES];
        for o in 0..outputs {
            let (block, lane) = (o / LANES, o % LANES);
            padded_bias[o] = bias[o];
            for t in 0..taps {
                for i in 0..inputs {
                    weight[((block * taps + t) * inputs + i) * LANES + lane] = weight_of(t, i, o);
                }
            }
        }
        FrozenLayer {
            inputs,
            outputs,
            stride,
            weight,
            bias: padded_bias,
        }
    }
}

impl FrozenMapNet {
    pub fn of(net: &MapNet) -> FrozenMapNet {
        let last = net.convs.len().saturating_sub(1);
        let convs = net
            .convs
            .iter()
            .enumerate()
            .map(|(l, (w, b))| {
                let size = w.size();
                let (outputs, inputs) = (size[0] as usize, size[1] as usize);
                // libtorch: [out, in, ky, kx].
                let v = nn::values(w);
                FrozenLayer::new(
                    inputs,
                    outputs,
                    9,
                    if l == last { 2 } else { 1 },
                    |t, i, o| v[(o * inputs + i) * 9 + t],
                    &nn::values(b),
                )
            })
            .collect();
        let dense = net
            .dense
            .iter()
            .map(|(w, b)| {
                let size = w.size();
                let (inputs, outputs) = (size[0] as usize, size[1] as usize);
                // libtorch: [in, out].
                let v = nn::values(w);
                FrozenLayer::new(
                    inputs,
                    outputs,
                    1,
                    1,
                    |_, i, o| v[i * outputs + o],
                    &nn::values(b),
                )
            })
            .collect();
        FrozenMapNet {
            side: net.side,
            convs,
            dense,
        }
    }

    /// The network's values for one observation (with AVX2 and fused multiply-adds where the
    /// CPU has them).
    pub fn forward(&self, obs: &[f32]) -> Vec<f32> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports AVX2 and FMA, checked just above.
                return unsafe { self.forward_avx2(obs) };
            }
        }
        self.forward_with::<false>(obs)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn forward_avx2(&self, obs: &[f32]) -> Vec<f32> {
        self.forward_with::<true>(obs)
    }

    #[inline(always)]
    fn forward_with<const FMA: bool>(&self, obs: &[f32]) -> Vec<f32> {
        let s = self.side;
        let channels = SCALES * CHANNELS;
        // The maps, channel-major in the observation, into a zero-padded [y][x][channel] grid.
        let mut side = s;
        let mut grid = vec![0.0f32; (s + 2) * (s + 2) * channels];
        for c in 0..channels {
            for y in 0..s {
                for x in 0..s {
                    grid[((y + 1) * (s + 2) + x + 1) * channels + c] =
                        obs[MAPS_OFFSET + (c * s + y) * s + x];
                }
            }
        }
        let mut width = channels;
        for conv in &self.convs {
            let out_side = (side - 1) / conv.stride + 1;
            let mut out = vec![0.0f32; (out_side + 2) * (out_side + 2) * conv.outputs];
            let per_block = 9 * conv.inputs * LANES;
            for oy in 0..out_side {
                for ox in 0..out_side {
                    let at = ((oy + 1) * (out_side + 2) + ox + 1) * conv.outputs;
                    for block in 0..conv.blocks() {
                        let mut acc = [0.0f32; LANES];
                        acc.copy_from_slice(&conv.bias[block * LANES..(block + 1) * LANES]);
                        let w = &conv.weight[block * per_block..(block + 1) * per_block];
                        // The three taps of a kernel row lie side by side in the grid and in
                        // the weights: one sum each.
                        for ky in 0..3 {
                            let (iy, ix) = (oy * conv.stride + ky, ox * conv.stride);
                            let input = &grid[(iy * (side + 2) + ix) * width..][..3 * width];
                            let wt = &w[ky * 3 * width * LANES..(ky + 1) * 3 * width * LANES];
                            accumulate::<FMA>(&mut acc, input, wt);
                        }
                        let lanes = LANES.min(conv.outputs - block * LANES);
                        for (o, a) in out[at + block * LANES..][..lanes].iter_mut().zip(acc) {
                            *o = a.max(0.0);
                        }
                    }
                }
            }
            grid = out;
            side = out_side;
            width = conv.outputs;
        }
        // Flattened as libtorch flattens [channel, y, x], then the mask and the scalars.
        let mut x = Vec::with_capacity(width * side * side + MAPS_OFFSET);
        if self.convs.is_empty() {
            x.extend_from_slice(&obs[MAPS_OFFSET..]);
        } else {
            for c in 0..width {
                for y in 0..side {
                    for xx in 0..side {
                        x.push(grid[((y + 1) * (side + 2) + xx + 1) * width + c]);
                    }
                }
            }
        }
        x.extend_from_slice(&obs[..MAPS_OFFSET]);
        let last = self.dense.len() - 1;
        for (l, layer) in self.dense.iter().enumerate() {
            let mut y = vec![0.0f32; layer.outputs];
            let per_block = layer.inputs * LANES;
            for block in 0..layer.blocks() {
                let mut acc = [0.0f32; LANES];
                acc.copy_from_slice(&layer.bias[block * LANES..(block + 1) * LANES]);
                let w = &layer.weight[block * per_block..(block + 1) * per_block];
                accumulate::<FMA>(&mut acc, &x[..layer.inputs], w);
                let lanes = LANES.min(layer.outputs - block * LANES);
                for (o, a) in y[block * LANES..][..lanes].iter_mut().zip(acc) {
                    *o = if l < last { a.max(0.0) } else { a };
                }
            }
            x = y;
        }
        x
    }
}

/// Holes in an observation's fine map (`side` cells a side): unseen cells away from its edge
/// none of whose eight neighbours is unseen.
pub fn holes(obs: &[f32], side: usize) -> usize {
    let unseen = |r: usize, c: usize| obs[MAPS_OFFSET + r * side + c] > 0.5;
    let mut count = 0;
    for r in 1..side.saturating_sub(1) {
        for c in 1..side - 1 {
            let alone = unseen(r, c)
                && !(r - 1..=r + 1)
                    .flat_map(|rr| (c - 1..=c + 1).map(move |cc| (rr, cc)))
                    .any(|(rr, cc)| (rr, cc) != (r, c) && unseen(rr, cc));
            count += alone as usize;
        }
    }
    count
}

/// `acc[lane] += sum over i of input[i] * w[i][lane]`, fused where `FMA` says the CPU can:
/// eight lanes a step in one vector register, in four partial sums so that consecutive steps
/// do not wait for each other.
#[inline(always)]
fn accumulate<const FMA: bool>(acc: &mut [f32; LANES], input: &[f32], w: &[f32]) {
    let step = |sum: &mut [f32; LANES], v: f32, wi: &[f32]| {
        for lane in 0..LANES {
            sum[lane] = if FMA {
                v.mul_add(wi[lane], sum[lane])
            } else {
                sum[lane] + v * wi[lane]
            };
        }
    };
    let mut partial = [[0.0f32; LANES]; 4];
    let mut inputs = input.chunks_exact(4);
    let mut weights = w.chunks_exact(4 * LANES);
    for (v4, w4) in (&mut inputs).zip(&mut weights) {
        for (k, sum) in partial.iter_mut().enumerate() {
            step(sum, v4[k], &w4[k * LANES..(k + 1) * LANES]);
        }
    }
    for (&v, wi) in inputs
        .remainder()
        .iter()
        .zip(weights.remainder().chunks_exact(LANES))
    {
        step(&mut partial[0], v, wi);
    }
    for lane in 0..LANES {
        acc[lane] += (partial[0][lane] + partial[1][lane]) + (partial[2][lane] + partial[3][lane]);
    }
}

/// Per row of `obs` `[rows, obs_len]`, the mask of its choices (its first `CHOICES` values) as
/// booleans; a row with none allowed allows all (it holds whatever it picks: the values of
/// its choices still say something).
pub fn choice_mask(obs: &Tensor) -> Tensor {
    let mask = obs.narrow(1, 0, CHOICES as i64).gt(0.5);
    let none = mask.any_dim(1, true).logical_not();
    mask.logical_or(&none)
}

/// `values` `[rows, CHOICES]` with the masked-out choices at -inf.
pub fn masked(values: &Tensor, mask: &Tensor) -> Tensor {
    values.masked_fill(&mask.logical_not(), f64::NEG_INFINITY)
}

/// Each row's choices ranked by `scores` (masked-out ones never), as decisions: up to three
/// encoded choices, NaN where fewer are allowed (no preference: the fixed order decides).
pub fn ranked_decisions(scores: &[f32], mask: &[f32], out: &mut [[f64; 3]]) {
    for (row, d) in out.iter_mut().enumerate() {
        let s = &scores[row * CHOICES..(row + 1) * CHOICES];
        let m = &mask[row * CHOICES..(row + 1) * CHOICES];
        let mut order: Vec<usize> = FIXED_ORDER.into_iter().filter(|&k| m[k] > 0.5).collect();
        // Highest first; equal scores in the fixed order (the sort is stable).
        order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
        *d = [0, 1, 2].map(|r| {
            order
                .get(r)
                .map_or(f64::NAN, |&k| terrasweep_core::sim::choice::encode(k))
        });
    }
}

/// The masks (first `CHOICES` values) of `rows` observations of `obs_len` values each.
pub fn masks_of(obs: &[f32], obs_len: usize) -> Vec<f32> {
    obs.chunks_exact(obs_len)
        .flat_map(|o| o[..CHOICES].iter().copied())
        .collect()
}

/// The choice indices `[rows]` (int64) that decisions `[rows, 3]` flew: their first value.
pub fn flown_choices(decisions: &Tensor) -> Tensor {
    ((decisions.select(-1, 0) + 1.0) * ((CHOICES - 1) as f64 / 2.0))
        .round()
        .clamp(0.0, (CHOICES - 1) as f64)
        .to_kind(Kind::Int64)
}

/// f32 observations `[rows * obs_len]` as a `[rows, obs_len]` tensor.
pub fn obs_tensor(obs: &[f32], obs_len: usize, device: Device) -> Tensor {
    let rows = obs.len() / obs_len.max(1);
    nn::tensor(obs, &[rows as i64, obs_len as i64], device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use terrasweep_core::sim::egocentric::observation_len;

    #[test]
    fn a_map_net_gives_one_value_per_choice_for_any_number_of_rows() {
        let mut rng = nn::rng(0, 0);
        let net = MapNet::new(&MapNetConfig::default(), 9, CHOICES, &mut rng, Device::Cpu);
        assert_eq!(side_of(observation_len(9)), Some(9));
        assert_eq!(side_of(observation_len(9) + 1), None);
        for rows in [1, 4, 15] {
            let obs = uniform(
                &mut rng,
                &[rows, observation_len(9) as i64],
                1.0,
                Device::Cpu,
            );
            assert_eq!(net.forward(&obs).size(), vec![rows, CHOICES as i64]);
        }
        let copy = net.detached_copy();
        let obs = uniform(&mut rng, &[2, observation_len(9) as i64], 1.0, Device::Cpu);
        let diff = (net.forward(&obs) - copy.forward(&obs)).abs().max();
        assert_eq!(nn::scalar(&diff), 0.0);
    }

    #[test]
    fn the_frozen_network_gives_libtorch_s_values() {
        // The rule: flown in plain Rust, a map network gives the values libtorch gives, to
        // float rounding, whatever its shape.
        let mut rng = nn::rng(4, 0);
        for (config, side) in [
            (MapNetConfig::default(), 9),
            (
                MapNetConfig {
                    channels: vec![8, 16, 4],
                    hidden: vec![16, 8],
                    team_reward: false,
                    cycle_penalty: 0.0,
                    hole_penalty: 0.0,
                },
                7,
            ),
        ] {
            let net = MapNet::new(&config, side, CHOICES, &mut rng, Device::Cpu);
            let frozen = FrozenMapNet::of(&net);
            let len = observation_len(side) as i64;
            // Maps in [0, 1] with zeros among them, as observations have.
            let obs = uniform(&mut rng, &[3, len], 1.0, Device::Cpu).relu();
            let expected = nn::values(&tch::no_grad(|| net.forward(&obs)));
            let values = nn::values(&obs);
            for row in 0..3 {
                let got = frozen.forward(&values[row * len as usize..(row + 1) * len as usize]);
                for (k, g) in got.iter().enumerate() {
                    let e = expected[row * CHOICES + k];
                    assert!(
                        (g - e).abs() < 1e-4,
                        "{config:?} row {row} value {k}: {g} vs {e}"
                    );
                }
            }
        }
    }

    #[test]
    fn ranking_never_names_a_masked_choice() {
        let scores = [9.0, 1.0, 8.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 0.0];
        let mut mask = [1.0f32; CHOICES];
        mask[0] = 0.0;
        let mut out = [[0.0; 3]];
        ranked_decisions(&scores, &mask, &mut out);
        let decoded = out[0].map(terrasweep_core::sim::choice::decode);
        assert_eq!(decoded, [Some(2), Some(8), Some(7)]);
        let mut only = [0.0f32; CHOICES];
        only[5] = 1.0;
        ranked_decisions(&scores, &only, &mut out);
        assert_eq!(terrasweep_core::sim::choice::decode(out[0][0]), Some(5));
        assert!(out[0][1].is_nan() && out[0][2].is_nan());
    }
}
