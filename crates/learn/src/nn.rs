//! Network building blocks on tch: stacks of independent MLPs evaluated together with batched
//! matrix products (one member per agent for the actors, two for twin critics, one for a plain
//! network), an Adam optimiser whose state can be checkpointed, and the parameter arithmetic
//! the learners need (soft target updates, elite imitation).
//!
//! Every random number comes from a seeded ChaCha generator on the Rust side, so a run is
//! reproducible and its generator state fits in a checkpoint.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

/// The activation after a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    Identity,
    Relu,
    Tanh,
}

impl Activation {
    /// In place: the layers' fresh outputs are not needed by their own backward pass.
    fn apply(self, mut x: Tensor) -> Tensor {
        let _ = match self {
            Activation::Identity => return x,
            Activation::Relu => x.relu_(),
            Activation::Tanh => x.tanh_(),
        };
        x
    }
}

/// `members` independent MLPs of the same shape, evaluated together: member m maps
/// `x[m]` (`[m, batch, in]`) to `[m, batch, out]`. Hidden layers use ReLU.
#[derive(Debug)]
pub struct EnsembleMlp {
    members: i64,
    sizes: Vec<usize>,
    /// Per layer: weight `[members, in, out]`, bias `[members, 1, out]`.
    layers: Vec<(Tensor, Tensor)>,
    output: Activation,
}

/// Draws uniform values in [-bound, bound] from `rng` as a tensor of `shape`.
pub fn uniform(rng: &mut ChaCha8Rng, shape: &[i64], bound: f64, device: Device) -> Tensor {
    let count: i64 = shape.iter().product();
    let values: Vec<f32> = (0..count)
        .map(|_| rng.random_range(-bound..=bound) as f32)
        .collect();
    Tensor::from_slice(&values).view(shape).to_device(device)
}

/// A standard normal draw (Box-Muller).
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl EnsembleMlp {
    /// Layers of `sizes` (input first), initialised as PyTorch's `nn.Linear` (uniform in
    /// +-1/sqrt(fan_in)).
    pub fn new(
        members: usize,
        sizes: &[usize],
        output: Activation,
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> EnsembleMlp {
        let m = members as i64;
        let layers = sizes
            .windows(2)
            .map(|w| {
                let (fan_in, fan_out) = (w[0] as i64, w[1] as i64);
                let bound = 1.0 / (w[0] as f64).sqrt();
                let weight = uniform(rng, &[m, fan_in, fan_out], bound, device);
                let bias = uniform(rng, &[m, 1, fan_out], bound, device);
                (weight.set_requires_grad(true), bias.set_requires_grad(true))
            })
            .collect();
        EnsembleMlp {
            members: m,
            sizes: sizes.to_vec(),
            layers,
            output,
        }
    }

    pub fn members(&self) -> usize {
        self.members as usize
    }

    pub fn input_len(&self) -> usize {
        self.sizes[0]
    }

    pub fn output_len(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// `x`: `[members, batch, in]`, or `[batch, in]` for a single member.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let single = x.dim() == 2;
        let mut h = if single {
            x.unsqueeze(0)
        } else {
            x.shallow_clone()
        };
        let last = self.layers.len() - 1;
        for (l, (w, b)) in self.layers.iter().enumerate() {
            h = b.baddbmm(&h, w, 1.0, 1.0);
            h = if l == last {
                self.output.apply(h)
            } else {
                Activation::Relu.apply(h)
            };
        }
        if single { h.squeeze_dim(0) } else { h }
    }

    /// Member `member` alone on `x` (`[batch, in]` -> `[batch, out]`).
    pub fn forward_member(&self, member: usize, x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        let last = self.layers.len() - 1;
        for (l, (w, b)) in self.layers.iter().enumerate() {
            let m = member as i64;
            h = b.get(m).addmm(&h, &w.get(m));
            h = if l == last {
                self.output.apply(h)
            } else {
                Activation::Relu.apply(h)
            };
        }
        h
    }

    pub fn parameters(&self) -> Vec<Tensor> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.shallow_clone(), b.shallow_clone()])
            .collect()
    }

    /// The parameters with names under `prefix`, for checkpoints.
    pub fn named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        self.layers
            .iter()
            .enumerate()
            .flat_map(|(l, (w, b))| {
                [
                    (format!("{prefix}.{l}.weight"), w.shallow_clone()),
                    (format!("{prefix}.{l}.bias"), b.shallow_clone()),
                ]
            })
            .collect()
    }

    /// A copy that shares nothing with this one and takes no gradients (a target network).
    pub fn detached_copy(&self) -> EnsembleMlp {
        EnsembleMlp {
            members: self.members,
            sizes: self.sizes.clone(),
            layers: self
                .layers
                .iter()
                .map(|(w, b)| (w.detach().copy(), b.detach().copy()))
                .collect(),
            output: self.output,
        }
    }

    /// Member `member`'s weights, flattened (for the elite-imitation overhead and tests).
    pub fn member_values(&self, member: usize) -> Vec<f32> {
        let mut out = Vec::new();
        for (w, b) in &self.layers {
            for t in [w, b] {
                let slice = t
                    .get(member as i64)
                    .detach()
                    .to_device(Device::Cpu)
                    .flatten(0, -1);
                out.extend(Vec::<f32>::try_from(&slice).unwrap_or_default());
            }
        }
        out
    }

    /// Parameters per member.
    pub fn member_parameter_count(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// theta_m <- (1 - weight) theta_m + weight theta_from, for every member m in `to`.
    pub fn blend_members(&self, from: usize, to: &[usize], weight: f64) {
        let _guard = tch::no_grad_guard();
        for (w, b) in &self.layers {
            for t in [w, b] {
                let source = t.get(from as i64).copy();
                for &m in to {
                    let _ = t.get(m as i64).lerp_(&source, weight);
                }
            }
        }
    }
}

/// Soft target update (Eq. 43): target <- xi online + (1 - xi) target.
pub fn soft_update(target: &EnsembleMlp, online: &EnsembleMlp, xi: f64) {
    let _guard = tch::no_grad_guard();
    for ((tw, tb), (w, b)) in target.layers.iter().zip(&online.layers) {
        let _ = tw.shallow_clone().lerp_(w, xi);
        let _ = tb.shallow_clone().lerp_(b, xi);
    }
}

/// Adam (Kingma and Ba) over a fixed list of parameters, with its moments kept as tensors so
/// a checkpoint can hold them. tch's own optimiser cannot export its state.
#[derive(Debug)]
pub struct Adam {
    pub lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    steps: i64,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl Adam {
    pub fn new(params: &[Tensor], lr: f64) -> Adam {
        let zeros = || params.iter().map(|p| p.zeros_like()).collect::<Vec<_>>();
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            steps: 0,
            m: zeros(),
            v: zeros(),
        }
    }

    /// Clears the gradients of `params`.
    pub fn zero_grad(params: &[Tensor]) {
        for p in params {
            p.shallow_clone().zero_grad();
        }
    }

    /// One step with the gradients `params` hold (`params` in the order given to `new`).
    pub fn step(&mut self, params: &[Tensor]) {
        let _guard = tch::no_grad_guard();
        self.steps += 1;
        let t = self.steps as f64;
        let step_size = self.lr * (1.0 - self.beta2.powf(t)).sqrt() / (1.0 - self.beta1.powf(t));
        for ((p, m), v) in params.iter().zip(&mut self.m).zip(&mut self.v) {
            let g = p.grad();
            if !g.defined() {
                continue;
            }
            let _ = m.lerp_(&g, 1.0 - self.beta1);
            let _ = v.g_mul_scalar_(self.beta2);
            let _ = v.addcmul_(&(&g * (1.0 - self.beta2)), &g);
            let denom = v.sqrt().g_add_scalar_(self.eps);
            let _ = p.shallow_clone().addcdiv_(&(&*m * -step_size), &denom);
        }
    }

    /// Moments under `prefix`, and the step count.
    pub fn named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out: Vec<(String, Tensor)> = Vec::with_capacity(2 * self.m.len() + 1);
        for (i, (m, v)) in self.m.iter().zip(&self.v).enumerate() {
            out.push((format!("{prefix}.m.{i}"), m.shallow_clone()));
            out.push((format!("{prefix}.v.{i}"), v.shallow_clone()));
        }
        out.push((
            format!("{prefix}.steps"),
            Tensor::from_slice(&[self.steps]).to_device(self.device()),
        ));
        out
    }

    /// Restores the step count (the moments are restored as named tensors).
    pub fn set_steps(&mut self, steps: i64) {
        self.steps = steps;
    }

    fn device(&self) -> Device {
        self.m.first().map_or(Device::Cpu, Tensor::device)
    }
}

/// A cosine learning-rate schedule from `lr` at the first epoch down to `lr / 20` at the last.
pub fn cosine_lr(lr: f64, epoch: usize, epochs: usize) -> f64 {
    let progress = epoch as f64 / (epochs.max(2) - 1) as f64;
    lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos()))
}

/// Copies named tensors into `into` by name, checking shapes. Names missing from `from` are
/// an error naming them.
pub fn load_named(
    into: &[(String, Tensor)],
    from: &std::collections::HashMap<String, Tensor>,
) -> Result<(), String> {
    let _guard = tch::no_grad_guard();
    for (name, t) in into {
        let source = from
            .get(name)
            .ok_or_else(|| format!("it has no tensor {name}"))?;
        if source.size() != t.size() {
            return Err(format!(
                "{name} is {:?}, expected {:?}",
                source.size(),
                t.size()
            ));
        }
        t.shallow_clone()
            .copy_(&source.to_kind(t.kind()).to_device(t.device()));
    }
    Ok(())
}

/// A seeded generator for one purpose of a run (`stream` tells them apart).
pub fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// f32 values to a tensor of `shape` on `device`.
pub fn tensor(values: &[f32], shape: &[i64], device: Device) -> Tensor {
    Tensor::from_slice(values).view(shape).to_device(device)
}

/// A tensor's values as f32, on the CPU.
pub fn values(t: &Tensor) -> Vec<f32> {
    let flat = t
        .detach()
        .to_device(Device::Cpu)
        .to_kind(Kind::Float)
        .flatten(0, -1);
    Vec::<f32>::try_from(&flat).unwrap_or_default()
}

/// A scalar tensor's value.
pub fn scalar(t: &Tensor) -> f64 {
    t.double_value(&[])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ensemble_evaluates_each_member_on_its_own_input() {
        let mut r = rng(1, 0);
        let net = EnsembleMlp::new(3, &[4, 8, 2], Activation::Tanh, &mut r, Device::Cpu);
        let x = uniform(&mut r, &[3, 5, 4], 1.0, Device::Cpu);
        let y = net.forward(&x);
        assert_eq!(y.size(), vec![3, 5, 2]);
        // Member 1 alone gives the same as its slice of the ensemble.
        let single = EnsembleMlp::new(1, &[4, 8, 2], Activation::Tanh, &mut rng(1, 0), Device::Cpu);
        load_named(
            &single.named("n"),
            &net.named("n")
                .into_iter()
                .map(|(k, v)| (k, v.narrow(0, 1, 1)))
                .collect(),
        )
        .unwrap();
        let alone = single.forward(&x.get(1));
        assert!(
            (alone - y.get(1)).abs().max().double_value(&[]) < 1e-6,
            "member 1 differs"
        );
    }

    #[test]
    fn blending_members_follows_eq_39() {
        let net = EnsembleMlp::new(
            3,
            &[2, 3, 1],
            Activation::Identity,
            &mut rng(2, 0),
            Device::Cpu,
        );
        let (elite, other, kept) = (
            net.member_values(0),
            net.member_values(1),
            net.member_values(2),
        );
        net.blend_members(0, &[1], 0.5);
        let mid: Vec<f32> = elite
            .iter()
            .zip(&other)
            .map(|(a, b)| 0.5 * a + 0.5 * b)
            .collect();
        let got = net.member_values(1);
        assert!(got.iter().zip(&mid).all(|(a, b)| (a - b).abs() < 1e-6));
        assert_eq!(
            net.member_values(2),
            kept,
            "members not named are untouched"
        );
        assert_eq!(net.member_values(0), elite, "the elite is untouched");
        net.blend_members(0, &[2], 1.0);
        assert_eq!(net.member_values(2), elite, "vartheta = 1 copies the elite");
    }

    #[test]
    fn adam_lowers_a_quadratic_loss() {
        let net = EnsembleMlp::new(
            1,
            &[3, 16, 1],
            Activation::Identity,
            &mut rng(3, 0),
            Device::Cpu,
        );
        let params = net.parameters();
        let mut adam = Adam::new(&params, 1e-2);
        let mut r = rng(3, 1);
        let x = uniform(&mut r, &[64, 3], 1.0, Device::Cpu);
        let target = x.sum_dim_intlist(1, true, Kind::Float);
        let loss = |net: &EnsembleMlp| net.forward(&x).mse_loss(&target, tch::Reduction::Mean);
        let before = scalar(&loss(&net));
        for _ in 0..200 {
            Adam::zero_grad(&params);
            loss(&net).backward();
            adam.step(&params);
        }
        let after = scalar(&loss(&net));
        assert!(after < before * 0.05, "{before} -> {after}");
    }

    #[test]
    fn a_soft_update_moves_the_target_by_xi() {
        let online = EnsembleMlp::new(
            2,
            &[2, 2],
            Activation::Identity,
            &mut rng(4, 0),
            Device::Cpu,
        );
        let target = EnsembleMlp::new(
            2,
            &[2, 2],
            Activation::Identity,
            &mut rng(5, 0),
            Device::Cpu,
        );
        let (t0, o) = (target.member_values(1), online.member_values(1));
        soft_update(&target, &online, 0.01);
        let t1 = target.member_values(1);
        for ((a, b), c) in t0.iter().zip(&o).zip(&t1) {
            assert!((0.99 * a + 0.01 * b - c).abs() < 1e-6);
        }
    }
}
