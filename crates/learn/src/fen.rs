//! The feature extraction network (FEN, a point array network; SPEC 9, paper Sec 5.4, Eq.
//! 44-45): n_sample terrain points a UAV has sensed, relative to it, go through a shared
//! per-point MLP and a max-pool over points; with the time step appended, a layer makes the
//! 16-value feature f. It is pretrained to classify the task space and the position cell (a
//! 10 x 8 grid of the task space) from flights over the training task spaces, then frozen.

use crate::nn::{self, Activation, Adam, EnsembleMlp};
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;
use tch::{Device, Kind, Tensor};
use terrasweep_core::planner::{PlannerKind, fly};
use terrasweep_core::sim::Env;
use terrasweep_core::sim::Mission;

/// The position-cell grid of the pretraining head: columns along x, rows along y.
pub const CELL_COLUMNS: usize = 10;
pub const CELL_ROWS: usize = 8;

/// A preset's `[fen]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FenConfig {
    /// Widths of the shared per-point MLP.
    pub point_hidden: Vec<usize>,
    /// Length of f.
    pub features: usize,
    /// Width of the pretraining head's hidden layer.
    pub head_hidden: usize,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    /// Flights per training task space that the dataset is sampled from (half with random
    /// actions, half with the lawnmower), plus one more per task space for held-out samples.
    pub flights_per_tile: usize,
    /// Samples kept per flight (evenly spaced over its detections).
    pub samples_per_flight: usize,
}

pub struct Fen {
    points: usize,
    point_mlp: EnsembleMlp,
    out: EnsembleMlp,
}

impl Fen {
    pub fn new(points: usize, config: &FenConfig, seed: u64, device: Device) -> Fen {
        let mut rng = nn::rng(seed, 20);
        let mut sizes = vec![3];
        sizes.extend(&config.point_hidden);
        let width = *sizes.last().unwrap_or(&3);
        let point_mlp = EnsembleMlp::new(1, &sizes, Activation::Relu, &mut rng, device);
        let out = EnsembleMlp::new(
            1,
            &[width + 1, config.features],
            Activation::Tanh,
            &mut rng,
            device,
        );
        Fen {
            points,
            point_mlp,
            out,
        }
    }

    pub fn points(&self) -> usize {
        self.points
    }

    pub fn features(&self) -> usize {
        self.out.output_len()
    }

    /// `input`: `[batch, points * 3 + 1]` (as `Env::write_fen_input` writes) -> `[batch, f]`.
    /// Any number of points works: the max-pool does not care (Figure 9 varies it).
    pub fn forward(&self, input: &Tensor) -> Tensor {
        let s = input.size();
        let (b, width) = (s[0], s[1]);
        let points = (width - 1) / 3;
        let xyz = input.narrow(1, 0, points * 3).reshape([b * points, 3]);
        let time = input.narrow(1, points * 3, 1);
        let h = self.point_mlp.forward(&xyz);
        let pooled = h.reshape([b, points, -1]).amax(1, false);
        self.out.forward(&Tensor::cat(&[pooled, time], 1))
    }

    /// A copy that shares nothing with this one (a policy handed to another thread).
    pub fn detached_copy(&self) -> Fen {
        Fen {
            points: self.points,
            point_mlp: self.point_mlp.detached_copy(),
            out: self.out.detached_copy(),
        }
    }

    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut v = self.point_mlp.named("fen.point");
        v.extend(self.out.named("fen.out"));
        v
    }

    fn parameters(&self) -> Vec<Tensor> {
        let mut p = self.point_mlp.parameters();
        p.extend(self.out.parameters());
        p
    }
}

/// Pretraining samples: FEN inputs with their task-space and position-cell labels.
#[derive(Debug, Clone, Default)]
pub struct FenData {
    pub input_len: usize,
    pub inputs: Vec<f32>,
    pub tiles: Vec<i64>,
    pub cells: Vec<i64>,
}

impl FenData {
    pub fn len(&self) -> usize {
        self.tiles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tiles.is_empty()
    }

    fn push(&mut self, input: &[f32], tile: usize, cell: usize) {
        self.inputs.extend_from_slice(input);
        self.tiles.push(tile as i64);
        self.cells.push(cell as i64);
    }
}

/// The position cell of (x, y) in a task space of side `size_m`.
pub fn cell_of(x: f64, y: f64, size_m: f64) -> usize {
    let c = ((x / size_m * CELL_COLUMNS as f64) as usize).min(CELL_COLUMNS - 1);
    let r = ((y / size_m * CELL_ROWS as f64) as usize).min(CELL_ROWS - 1);
    r * CELL_COLUMNS + c
}

/// Flies `flights_per_tile + 1` missions over each task space and keeps samples at detection
/// steps: the first flights' go to training, the last one's are held out.
pub fn dataset(tasks: &[Arc<Mission>], config: &FenConfig, seed: u64) -> (FenData, FenData) {
    let mut train = FenData::default();
    let mut held_out = FenData::default();
    for (tile, mission) in tasks.iter().enumerate() {
        for flight in 0..=config.flights_per_tile {
            let flight_seed = seed
                .wrapping_mul(1_000_003)
                .wrapping_add((tile * 1000 + flight) as u64);
            let mut env = Env::with_seed(mission.clone(), flight_seed);
            let planner = if flight % 2 == 0 {
                PlannerKind::Random
            } else {
                PlannerKind::Lawnmower
            };
            let mut pilot = planner.pilot(flight_seed);
            let len = env.fen_input_len();
            let size = env.scenario().terrain.size_m;
            let mut flown = FenData {
                input_len: len,
                ..FenData::default()
            };
            let mut input = vec![0.0; len];
            fly(&mut env, pilot.as_mut(), |e| {
                if !e.step_index().is_multiple_of(e.detection_every()) {
                    return;
                }
                for i in 0..e.uav_count() {
                    e.write_fen_input(i, &mut input);
                    let p = e.uavs()[i].position_m;
                    flown.push(&input, tile, cell_of(p[0], p[1], size));
                }
            });
            let into = if flight == config.flights_per_tile {
                &mut held_out
            } else {
                &mut train
            };
            into.input_len = len;
            let keep = config.samples_per_flight.min(flown.len()).max(1);
            for j in 0..keep {
                let k = j * flown.len() / keep;
                into.push(
                    &flown.inputs[k * len..(k + 1) * len],
                    flown.tiles[k] as usize,
                    flown.cells[k] as usize,
                );
            }
        }
    }
    (train, held_out)
}

/// What pretraining measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FenReport {
    pub task_accuracy: f64,
    pub cell_accuracy: f64,
    pub train_task_accuracy: f64,
    pub train_cell_accuracy: f64,
    pub train_samples: usize,
    pub held_out_samples: usize,
    pub epochs: usize,
    pub tasks: Vec<String>,
    pub wall_s: f64,
    /// Per epoch: mean training loss.
    pub loss: Vec<f64>,
    /// Figure 9: (points, microseconds per forward pass for 4 UAVs).
    pub cost_us_by_points: Vec<(usize, f64)>,
}

/// The pretraining head: f -> task space and position cell logits.
struct Head {
    mlp: EnsembleMlp,
    tasks: i64,
}

impl Head {
    fn logits(&self, f: &Tensor) -> (Tensor, Tensor) {
        let z = self.mlp.forward(&f.relu());
        (
            z.narrow(1, 0, self.tasks),
            z.narrow(1, self.tasks, (CELL_COLUMNS * CELL_ROWS) as i64),
        )
    }
}

/// Pretrains a FEN on `tasks` (labels are their indices) and reports its accuracy on held-out
/// flights. `progress` gets (epoch, loss).
pub fn pretrain(
    tasks: &[Arc<Mission>],
    task_names: Vec<String>,
    config: &FenConfig,
    seed: u64,
    device: Device,
    progress: &mut dyn FnMut(usize, f64),
) -> (Fen, FenReport) {
    let start = Instant::now();
    let (train, held_out) = dataset(tasks, config, seed);
    let points = tasks[0].scenario.observation.terrain_points;
    let fen = Fen::new(points, config, seed, device);
    let mut rng = nn::rng(seed, 21);
    let head = Head {
        mlp: EnsembleMlp::new(
            1,
            &[
                config.features,
                config.head_hidden,
                tasks.len() + CELL_COLUMNS * CELL_ROWS,
            ],
            Activation::Identity,
            &mut rng,
            device,
        ),
        tasks: tasks.len() as i64,
    };
    let mut params = fen.parameters();
    params.extend(head.mlp.parameters());
    let mut adam = Adam::new(&params, config.lr);
    let len = train.input_len;
    let all_inputs = nn::tensor(&train.inputs, &[train.len() as i64, len as i64], device);
    let all_tiles = Tensor::from_slice(&train.tiles).to_device(device);
    let all_cells = Tensor::from_slice(&train.cells).to_device(device);
    let mut order: Vec<i64> = (0..train.len() as i64).collect();
    let mut losses = Vec::with_capacity(config.epochs);
    for epoch in 0..config.epochs {
        adam.lr = nn::cosine_lr(config.lr, epoch, config.epochs);
        order.shuffle(&mut rng);
        let mut sum = 0.0;
        let mut batches = 0;
        for chunk in order.chunks(config.batch) {
            let idx = Tensor::from_slice(chunk).to_device(device);
            let f = fen.forward(&all_inputs.index_select(0, &idx));
            let (task_logits, cell_logits) = head.logits(&f);
            let loss = task_logits.cross_entropy_for_logits(&all_tiles.index_select(0, &idx))
                + cell_logits.cross_entropy_for_logits(&all_cells.index_select(0, &idx));
            Adam::zero_grad(&params);
            loss.backward();
            adam.step(&params);
            sum += nn::scalar(&loss);
            batches += 1;
        }
        let mean = sum / batches.max(1) as f64;
        losses.push(mean);
        progress(epoch + 1, mean);
    }
    let accuracy = |data: &FenData| {
        tch::no_grad(|| {
            let x = nn::tensor(&data.inputs, &[data.len() as i64, len as i64], device);
            let (t, c) = head.logits(&fen.forward(&x));
            let tiles = Tensor::from_slice(&data.tiles).to_device(device);
            let cells = Tensor::from_slice(&data.cells).to_device(device);
            (
                nn::scalar(&t.accuracy_for_logits(&tiles)),
                nn::scalar(&c.accuracy_for_logits(&cells)),
            )
        })
    };
    let (task_accuracy, cell_accuracy) = accuracy(&held_out);
    let (train_task_accuracy, train_cell_accuracy) = accuracy(&train);
    let report = FenReport {
        task_accuracy,
        cell_accuracy,
        train_task_accuracy,
        train_cell_accuracy,
        train_samples: train.len(),
        held_out_samples: held_out.len(),
        epochs: config.epochs,
        tasks: task_names,
        wall_s: start.elapsed().as_secs_f64(),
        loss: losses,
        cost_us_by_points: cost_by_points(&fen, device),
    };
    (fen, report)
}

/// Figure 9: microseconds per FEN forward pass for 4 UAVs against the number of points.
pub fn cost_by_points(fen: &Fen, device: Device) -> Vec<(usize, f64)> {
    const CALLS: usize = 200;
    let mut rng = nn::rng(0, 22);
    [16usize, 32, 64, 128, 256, 512]
        .iter()
        .map(|&points| {
            let x = nn::uniform(&mut rng, &[4, (points * 3 + 1) as i64], 1.0, device);
            let run = || {
                tch::no_grad(|| {
                    let start = Instant::now();
                    for _ in 0..CALLS {
                        let f = fen.forward(&x);
                        std::hint::black_box(nn::values(&f));
                    }
                    start.elapsed().as_secs_f64() * 1e6 / CALLS as f64
                })
            };
            run();
            let mut times: Vec<f64> = (0..5).map(|_| run()).collect();
            times.sort_by(f64::total_cmp);
            (points, times[2])
        })
        .collect()
}

/// Checks a loaded FEN's tensors against this one's shapes and takes their values.
pub fn load_into(
    fen: &Fen,
    from: &std::collections::HashMap<String, Tensor>,
) -> Result<(), String> {
    nn::load_named(&fen.named(), from)
}

/// `[batch, len]` FEN inputs as a tensor.
pub fn inputs_tensor(values: &[f32], len: usize, device: Device) -> Tensor {
    nn::tensor(values, &[(values.len() / len) as i64, len as i64], device).to_kind(Kind::Float)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use terrasweep_core::scenario::Scenario;

    fn config() -> FenConfig {
        FenConfig {
            point_hidden: vec![16, 16],
            features: 16,
            head_hidden: 32,
            epochs: 30,
            batch: 64,
            lr: 3e-3,
            flights_per_tile: 2,
            samples_per_flight: 120,
        }
    }

    #[test]
    fn shapes_and_a_pooled_feature_that_ignores_repeated_points() {
        let fen = Fen::new(64, &config(), 0, Device::Cpu);
        let mut rng = nn::rng(0, 0);
        let x = nn::uniform(&mut rng, &[5, 64 * 3 + 1], 1.0, Device::Cpu);
        assert_eq!(fen.forward(&x).size(), vec![5, 16]);
        // The same 8 points repeated 8 times, or given once: max-pooling sees the same set.
        let few = nn::uniform(&mut rng, &[1, 8 * 3], 1.0, Device::Cpu);
        let t = Tensor::from_slice(&[0.25f32]).view([1, 1]);
        let once = Tensor::cat(&[&few, &t], 1);
        let repeated = Tensor::cat(&[few.repeat([1, 8]), t], 1);
        let d = (fen.forward(&once) - fen.forward(&repeated)).abs().max();
        assert!(nn::scalar(&d) < 1e-6);
    }

    #[test]
    fn pretraining_on_small_data_learns_the_task_spaces() {
        let tasks: Vec<_> = ["fuji:0", "fuji:9"]
            .iter()
            .map(|t| {
                let mut s = Scenario::default();
                s.terrain.source = (*t).into();
                s.time.end_s = 400.0;
                Arc::new(Mission::new(s, Path::new(".")).unwrap())
            })
            .collect();
        let mut losses = Vec::new();
        let (_, report) = pretrain(
            &tasks,
            vec!["fuji:0".into(), "fuji:9".into()],
            &config(),
            1,
            Device::Cpu,
            &mut |_, l| losses.push(l),
        );
        assert_eq!(losses.len(), 30);
        assert!(losses[29] < losses[0] * 0.8, "{losses:?}");
        // Two task spaces of 168 m and 550 m relief: far better than the 50 % of a guess.
        assert!(report.task_accuracy > 0.8, "{report:?}");
        assert!(report.cost_us_by_points.len() == 6);
    }
}
