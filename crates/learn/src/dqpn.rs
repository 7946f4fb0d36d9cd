//! Training the detection quality prediction network (DQPN; SPEC 9, paper Sec 5.2, Eq. 36-37,
//! Algorithm 1): a dataset of UAV positions over the training task spaces labelled by the
//! exact evaluation, conv1d and fully connected layers, MSE loss; measured against the exact
//! value on held-out task spaces. The trained model is exported to the simulator's own format
//! (`sim::dqpn::DqpnModel`), which runs it without libtorch.

use crate::nn::{self, Activation, Adam, EnsembleMlp};
use rand::RngExt;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;
use tch::{Device, Tensor};
use terrasweep_core::geometry::Point3;
use terrasweep_core::sim::Mission;
use terrasweep_core::sim::dqpn::{self, DqpnInput, DqpnModel, Layer};

const KERNEL: i64 = 3;

/// A preset's `[dqpn]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DqpnConfig {
    /// `{ kind = "eq36" }`, Eq. 36's eight values, or `{ kind = "grid", side = N }`, the
    /// heights of an N x N grid of cells instead of the corners and centre (beyond the paper).
    #[serde(default)]
    pub input: DqpnInput,
    /// Output channels of each conv1d layer (kernel 3, padding 1).
    pub channels: Vec<usize>,
    /// Widths of the fully connected hidden layers.
    pub hidden: Vec<usize>,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    /// Labelled samples per training task space (and per held-out one).
    pub samples_per_tile: usize,
    /// Share of the samples with the UAV within `centred_radius_m` of the DP's centre, where
    /// UAVs that fly DP to DP detect; the rest anywhere over the DP.
    pub centred_share: f64,
    pub centred_radius_m: f64,
    /// Each training task space also appears with its relief multiplied by these factors
    /// (vertical exaggeration, the samples shared out evenly), so the network sees slopes as
    /// steep as the held-out task spaces'. 1 alone: the task spaces as they are.
    #[serde(default = "unexaggerated")]
    pub relief_factors: Vec<f64>,
    /// Generated terrains (`procedural:SEED:RELIEF_M` and the like) added to the training
    /// task spaces, for terrain of every shape; none of them is held-out terrain.
    #[serde(default)]
    pub extra_terrains: Vec<String>,
    /// Whether the training environments detect with the DQPN (Algorithm 3) instead of the
    /// exact evaluation.
    pub use_in_training: bool,
}

/// Relief factors that leave terrain as it is (the default wherever factors are asked for).
pub fn unexaggerated() -> Vec<f64> {
    vec![1.0]
}

/// Inputs and exact labels; `centred` marks the samples drawn near a DP's centre.
#[derive(Debug, Clone, Default)]
pub struct DqpnData {
    pub input_len: usize,
    pub inputs: Vec<f32>,
    pub labels: Vec<f32>,
    pub centred: Vec<bool>,
}

impl DqpnData {
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
}

/// `per_tile` samples from each mission: a DP, a UAV position over it (near its centre for
/// `centred_share` of them, anywhere over it for the rest) and a height in the flight band,
/// uniform; labelled by the exact evaluation.
pub fn dataset(tasks: &[Arc<Mission>], config: &DqpnConfig, rng: &mut ChaCha8Rng) -> DqpnData {
    let len = config.input.len();
    let mut data = DqpnData {
        input_len: len,
        ..DqpnData::default()
    };
    let mut values = vec![0.0; len];
    let factors = if config.relief_factors.is_empty() {
        unexaggerated()
    } else {
        config.relief_factors.clone()
    };
    let per_terrain = config.samples_per_tile / factors.len();
    for (mission, &factor) in tasks
        .iter()
        .flat_map(|m| factors.iter().map(move |f| (m, f)))
    {
        let s = &mission.scenario;
        let detector = mission.detector;
        let scaled;
        let terrain = if factor == 1.0 {
            &*mission.terrain
        } else {
            scaled = mission.terrain.exaggerated(factor);
            &scaled
        };
        let summaries = dqpn::plot_summaries(&detector, terrain, config.input);
        let plots = detector.plot_grid(terrain.size_m);
        let (n, d) = (plots.per_side(), plots.plot_size_m());
        let f = &s.flight;
        for _ in 0..per_terrain {
            let plot = [rng.random_range(0..n), rng.random_range(0..n)];
            let centred = rng.random_range(0.0..1.0) < config.centred_share;
            let (lo, hi) = if centred {
                let r = (config.centred_radius_m / d).clamp(0.0, 0.5);
                (0.5 - r, 0.5 + r)
            } else {
                (0.0, 1.0)
            };
            let x = (plot[0] as f64 + rng.random_range(lo..=hi)) * d;
            let y = (plot[1] as f64 + rng.random_range(lo..=hi)) * d;
            let h = rng.random_range(f.band_min_m..=f.band_max_m);
            let uav = Point3::new(x, y, terrain.elevation_m(x, y) + h);
            let summary = &summaries[plots.index(plot)];
            dqpn::write_input(&detector, summary, plot, uav, &mut values);
            data.inputs.extend_from_slice(&values);
            data.labels
                .push(detector.quality(terrain, plot, uav) as f32);
            data.centred.push(centred);
        }
    }
    data
}

struct Net {
    input: DqpnInput,
    /// Per conv layer: weight `[out, in, kernel]`, bias `[out]`.
    convs: Vec<(Tensor, Tensor)>,
    fc: EnsembleMlp,
}

impl Net {
    fn new(config: &DqpnConfig, rng: &mut ChaCha8Rng, device: Device) -> Net {
        let mut convs = Vec::new();
        let mut channels = 1;
        for &out in &config.channels {
            let bound = 1.0 / ((channels as i64 * KERNEL) as f64).sqrt();
            let w = nn::uniform(rng, &[out as i64, channels as i64, KERNEL], bound, device);
            let b = nn::uniform(rng, &[out as i64], bound, device);
            convs.push((w.set_requires_grad(true), b.set_requires_grad(true)));
            channels = out;
        }
        let mut sizes = vec![channels * config.input.len()];
        sizes.extend(&config.hidden);
        sizes.push(1);
        let fc = EnsembleMlp::new(1, &sizes, Activation::Identity, rng, device);
        Net {
            input: config.input,
            convs,
            fc,
        }
    }

    /// `[batch, input]` -> predicted quality `[batch]` in (0, 1).
    fn forward(&self, x: &Tensor) -> Tensor {
        let b = x.size()[0];
        let mut h = x.reshape([b, 1, self.input.len() as i64]);
        for (w, bias) in &self.convs {
            h = h.conv1d(w, Some(bias), [1], [1], [1], 1).relu();
        }
        self.fc.forward(&h.reshape([b, -1])).sigmoid().reshape([b])
    }

    fn parameters(&self) -> Vec<Tensor> {
        let mut p: Vec<Tensor> = self
            .convs
            .iter()
            .flat_map(|(w, b)| [w.shallow_clone(), b.shallow_clone()])
            .collect();
        p.extend(self.fc.parameters());
        p
    }

    /// The same network in the simulator's format (weights as PyTorch lays them out).
    fn export(&self) -> Result<DqpnModel, String> {
        let mut layers = Vec::new();
        for (w, b) in &self.convs {
            let s = w.size();
            layers.push(Layer::Conv1d {
                in_channels: s[1] as usize,
                out_channels: s[0] as usize,
                kernel: s[2] as usize,
                padding: 1,
                weight: nn::values(w),
                bias: nn::values(b),
            });
            layers.push(Layer::Relu);
        }
        layers.push(Layer::Flatten);
        let named = self.fc.named("fc");
        for pair in named.chunks(2) {
            let (w, b) = (&pair[0].1, &pair[1].1);
            // [1, in, out] -> [out][in].
            let w = w.get(0);
            let s = w.size();
            layers.push(Layer::Linear {
                inputs: s[0] as usize,
                outputs: s[1] as usize,
                weight: nn::values(&w.transpose(0, 1).contiguous()),
                bias: nn::values(b),
            });
            layers.push(Layer::Relu);
        }
        layers.pop();
        layers.push(Layer::Sigmoid);
        DqpnModel::new(self.input, layers)
    }
}

/// What training measured (Table 6, Figure 10).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DqpnReport {
    /// Mean absolute error against the exact value on the held-out task spaces.
    pub mae: f64,
    pub max_error: f64,
    /// The same over the held-out samples near a DP's centre, and over the others.
    pub mae_centred: f64,
    pub mae_anywhere: f64,
    pub train_mae: f64,
    /// Microseconds per prediction as the simulator makes it (one DP, no libtorch).
    pub predict_us: f64,
    /// Microseconds per exact evaluation of a DP's 10,000 cells.
    pub exact_us: f64,
    pub train_samples: usize,
    pub held_out_samples: usize,
    pub epochs: usize,
    pub wall_s: f64,
    /// Figure 10: per epoch, (training MSE, held-out MSE).
    pub loss: Vec<(f64, f64)>,
}

/// Trains on `train`, measures on `held_out`; `progress` gets (epoch, training MSE).
pub fn pretrain(
    train_tasks: &[Arc<Mission>],
    held_out_tasks: &[Arc<Mission>],
    config: &DqpnConfig,
    seed: u64,
    device: Device,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<(DqpnModel, DqpnReport), String> {
    let start = Instant::now();
    let mut rng = nn::rng(seed, 30);
    let train = dataset(train_tasks, config, &mut rng);
    let as_they_are = DqpnConfig {
        relief_factors: unexaggerated(),
        ..config.clone()
    };
    let held_out = dataset(held_out_tasks, &as_they_are, &mut rng);
    let net = Net::new(config, &mut rng, device);
    let params = net.parameters();
    let mut adam = Adam::new(&params, config.lr);
    config.input.check()?;
    let len = config.input.len();
    let as_tensors = |d: &DqpnData| {
        (
            nn::tensor(&d.inputs, &[d.len() as i64, len as i64], device),
            nn::tensor(&d.labels, &[d.len() as i64], device),
        )
    };
    let (xs, ys) = as_tensors(&train);
    let (hx, hy) = as_tensors(&held_out);
    let mut order: Vec<i64> = (0..train.len() as i64).collect();
    let mut loss_curve = Vec::with_capacity(config.epochs);
    for epoch in 0..config.epochs {
        adam.lr = nn::cosine_lr(config.lr, epoch, config.epochs);
        order.shuffle(&mut rng);
        let (mut sum, mut batches) = (0.0, 0);
        for chunk in order.chunks(config.batch) {
            let idx = Tensor::from_slice(chunk).to_device(device);
            let loss = net
                .forward(&xs.index_select(0, &idx))
                .mse_loss(&ys.index_select(0, &idx), tch::Reduction::Mean);
            Adam::zero_grad(&params);
            loss.backward();
            adam.step(&params);
            sum += nn::scalar(&loss);
            batches += 1;
        }
        let held_out_mse =
            tch::no_grad(|| nn::scalar(&net.forward(&hx).mse_loss(&hy, tch::Reduction::Mean)));
        let mean = sum / batches.max(1) as f64;
        loss_curve.push((mean, held_out_mse));
        progress(epoch + 1, mean);
    }
    let mut model = net.export()?;
    let errors = |d: &DqpnData| -> Vec<f64> {
        d.inputs
            .chunks_exact(len)
            .zip(&d.labels)
            .map(|(x, &y)| (model.predict(x) - y).abs() as f64)
            .collect()
    };
    let held = errors(&held_out);
    let mean = |v: &mut dyn Iterator<Item = f64>| {
        let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
        sum / n.max(1) as f64
    };
    let mae = mean(&mut held.iter().copied());
    let pick = |centred: bool| {
        held.iter()
            .zip(&held_out.centred)
            .filter(move |(_, c)| **c == centred)
            .map(|(e, _)| *e)
    };
    let (mae_centred, mae_anywhere) = (mean(&mut pick(true)), mean(&mut pick(false)));
    let max_error = held.iter().copied().fold(0.0, f64::max);
    let trained = errors(&train);
    let train_mae = trained.iter().sum::<f64>() / trained.len().max(1) as f64;
    model.held_out_mae = Some(mae);
    let (predict_us, exact_us) = timings(&model, held_out_tasks, &mut rng);
    let report = DqpnReport {
        mae,
        max_error,
        mae_centred,
        mae_anywhere,
        train_mae,
        predict_us,
        exact_us,
        train_samples: train.len(),
        held_out_samples: held_out.len(),
        epochs: config.epochs,
        wall_s: start.elapsed().as_secs_f64(),
        loss: loss_curve,
    };
    Ok((model, report))
}

/// Microseconds per DQPN prediction (input and forward pass, as the simulator makes it) and
/// per exact evaluation over the same random positions: the medians of five runs.
pub fn timings(model: &DqpnModel, tasks: &[Arc<Mission>], rng: &mut ChaCha8Rng) -> (f64, f64) {
    const PROBES: usize = 4000;
    let mission = &tasks[0];
    let detector = mission.detector;
    let terrain = &mission.terrain;
    let summaries = dqpn::plot_summaries(&detector, terrain, model.input);
    let plots = detector.plot_grid(terrain.size_m);
    let n = plots.per_side();
    let probes: Vec<([usize; 2], Point3)> = (0..PROBES)
        .map(|_| {
            let plot = [rng.random_range(0..n), rng.random_range(0..n)];
            let x = (plot[0] as f64 + rng.random_range(0.0..1.0)) * detector.plot_size_m();
            let y = (plot[1] as f64 + rng.random_range(0.0..1.0)) * detector.plot_size_m();
            (plot, Point3::new(x, y, terrain.elevation_m(x, y) + 75.0))
        })
        .collect();
    let median_us = |f: &mut dyn FnMut([usize; 2], Point3) -> f64| {
        let mut runs: Vec<f64> = (0..6)
            .map(|_| {
                let start = Instant::now();
                let mut sum = 0.0;
                for (plot, uav) in &probes {
                    sum += f(*plot, *uav);
                }
                std::hint::black_box(sum);
                start.elapsed().as_secs_f64() * 1e6 / PROBES as f64
            })
            .collect();
        runs.remove(0);
        runs.sort_by(f64::total_cmp);
        runs[2]
    };
    let mut x = vec![0.0; model.input.len()];
    let predict = median_us(&mut |plot, uav| {
        let summary = &summaries[plots.index(plot)];
        dqpn::write_input(&detector, summary, plot, uav, &mut x);
        model.predict(&x) as f64
    });
    let exact = median_us(&mut |plot, uav| detector.quality(terrain, plot, uav));
    (predict, exact)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use terrasweep_core::scenario::Scenario;

    fn mission(source: &str) -> Arc<Mission> {
        let mut s = Scenario::default();
        s.terrain.source = source.into();
        Arc::new(Mission::new(s, Path::new(".")).unwrap())
    }

    #[test]
    fn training_on_small_data_lowers_the_loss_and_the_export_matches_the_network() {
        let config = DqpnConfig {
            input: DqpnInput::Eq36,
            channels: vec![8],
            hidden: vec![16],
            epochs: 8,
            batch: 64,
            lr: 3e-3,
            samples_per_tile: 800,
            centred_share: 0.5,
            centred_radius_m: 20.0,
            relief_factors: vec![1.0, 1.5],
            extra_terrains: vec!["procedural:3:400".into()],
            use_in_training: false,
        };
        let mut epochs = Vec::new();
        let (model, report) = pretrain(
            &[mission("fuji:1")],
            &[mission("fuji:8")],
            &config,
            2,
            Device::Cpu,
            &mut |e, l| epochs.push((e, l)),
        )
        .unwrap();
        assert_eq!(epochs.len(), 8);
        assert!(report.loss[7].0 < report.loss[0].0, "{:?}", report.loss);
        assert!(report.mae < 0.25, "{report:?}");
        assert_eq!(model.held_out_mae, Some(report.mae));

        // The exported model predicts what the tch network does.
        let mut rng = nn::rng(2, 30);
        let net = Net::new(&config, &mut rng, Device::Cpu);
        let exported = net.export().unwrap();
        let x = [0.8f32, 0.4, 0.6, 0.1, 0.2, 0.05, 0.3, 0.15];
        let theirs = nn::values(&net.forward(&nn::tensor(&x, &[1, 8], Device::Cpu)))[0];
        assert!((exported.predict(&x) - theirs).abs() < 1e-5);
    }
}
