//! The detection quality prediction network's side of the simulator (SPEC 9, paper Sec 5.2,
//! Eq. 36): the input that describes a UAV over a DP, the per-DP terrain summary it is built
//! from, and a dependency-free forward pass of a trained model, so the simulator can use the
//! prediction instead of the exact evaluation (`detection.use_dqpn`) without libtorch.
//! Training happens in the learning module (`terrasweep pretrain dqpn`), which writes the model
//! file read here.
//!
//! Two inputs: Eq. 36's eight values (the paper's), and, beyond the paper, the heights of a
//! grid of cells across the DP instead of its four corners and centre: eight values cannot
//! tell a DP's terrain apart well enough to predict its quality within 0.02 (see the learning
//! module's report), a grid can.

use crate::geometry::{Point3, Vector2};
use crate::sim::detection::Detector;
use crate::sim::plots::{self, PlotGrid};
use crate::terrain::TaskTerrain;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Heights in the input are divided by this, so a UAV in the flight band is about 1.
pub const HEIGHT_SCALE_M: f64 = 100.0;
/// The model file's `format` value.
pub const FORMAT: &str = "terrasweep-dqpn";
/// Largest activation vector a layer may produce, gaps included (the forward pass runs on
/// the stack).
pub const MAX_ACTIVATIONS: usize = 4096;
/// Largest grid side of the grid input.
pub const MAX_GRID_SIDE: usize = 15;
/// Largest input.
pub const MAX_INPUT_LEN: usize = 3 + MAX_GRID_SIDE * MAX_GRID_SIDE;
/// Zeros in front of the activations and after each conv output channel: room for a conv's
/// zero padding on both sides.
const MARGIN: usize = 8;
const GAP: usize = 8;
const MAX_PADDING: usize = GAP / 2;
const BUFFER: usize = MAX_ACTIVATIONS + MARGIN;

#[derive(Debug, thiserror::Error)]
pub enum DqpnError {
    #[error("cannot read the DQPN model {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a DQPN model: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// What describes the UAV over a DP: its height over the DP's lowest cell and its offset from
/// cell G(0, 0), then heights over the lowest cell of some cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum DqpnInput {
    /// Eq. 36: the corner cells G(0, 0), G(0, n), G(n, 0), G(n, n) and the centre G(n/2, n/2).
    #[default]
    Eq36,
    /// A `side` x `side` lattice of cells from corner to corner, row by row from the south.
    Grid { side: usize },
}

impl DqpnInput {
    /// Values in one input.
    pub fn len(&self) -> usize {
        3 + match self {
            DqpnInput::Eq36 => 5,
            DqpnInput::Grid { side } => side * side,
        }
    }

    pub fn is_empty(&self) -> bool {
        false
    }

    pub fn check(&self) -> Result<(), String> {
        match self {
            DqpnInput::Grid { side } if !(2..=MAX_GRID_SIDE).contains(side) => Err(format!(
                "a grid input needs a side of 2 to {MAX_GRID_SIDE}, not {side}"
            )),
            _ => Ok(()),
        }
    }

    /// The cells (column, row) whose heights go in, for a DP of `grid` x `grid` cells.
    fn cells(&self, grid: usize) -> Vec<[usize; 2]> {
        let last = grid - 1;
        match *self {
            DqpnInput::Eq36 => vec![
                [0, 0],
                [0, last],
                [last, 0],
                [last, last],
                [grid / 2, grid / 2],
            ],
            DqpnInput::Grid { side } => {
                let at = |i: usize| (i * last + (side - 1) / 2) / (side - 1);
                (0..side)
                    .flat_map(|r| (0..side).map(move |c| [at(c), at(r)]))
                    .collect()
            }
        }
    }
}

/// The terrain of one DP as the DQPN sees it: the elevation of the lowest of its cells and of
/// the cells its input names, on the same bilinear surface as the exact model.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotSummary {
    pub lowest_m: f32,
    pub cells_m: Vec<f32>,
}

/// Summaries of every DP of a task space, row-major from the south-west DP.
pub fn plot_summaries(
    detector: &Detector,
    terrain: &TaskTerrain,
    input: DqpnInput,
) -> Vec<PlotSummary> {
    let cells = input.cells(detector.grid());
    detector
        .plot_grid(terrain.size_m)
        .plots()
        .map(|plot| plot_summary(detector, terrain, plot, &cells))
        .collect()
}

fn plot_summary(
    detector: &Detector,
    terrain: &TaskTerrain,
    plot: [usize; 2],
    cells: &[[usize; 2]],
) -> PlotSummary {
    let g = detector.grid();
    let cell_m = detector.plot_size_m() / g as f64;
    let origin = plots::corner_m(plot, detector.plot_size_m());
    let cell = |l: usize, m: usize| {
        terrain.elevation_m(
            origin[0] + (l as f64 + 0.5) * cell_m,
            origin[1] + (m as f64 + 0.5) * cell_m,
        ) as f32
    };
    let mut lowest_m = f32::INFINITY;
    for m in 0..g {
        for l in 0..g {
            lowest_m = lowest_m.min(cell(l, m));
        }
    }
    PlotSummary {
        lowest_m,
        cells_m: cells.iter().map(|&[l, m]| cell(l, m)).collect(),
    }
}

/// The input for a UAV at `uav_m` over `plot`, scaled: heights over the lowest cell divided by
/// [`HEIGHT_SCALE_M`], the offset from G(0, 0)'s centre divided by the DP's side. `out` holds
/// `3 + summary.cells_m.len()` values.
pub fn write_input(
    detector: &Detector,
    summary: &PlotSummary,
    plot: [usize; 2],
    uav_m: Point3,
    out: &mut [f32],
) {
    let half_cell = detector.plot_size_m() / detector.grid() as f64 / 2.0;
    let g00 = plots::corner_m(plot, detector.plot_size_m()) + Vector2::repeat(half_cell);
    let low = summary.lowest_m as f64;
    let over = |z: f64| ((z - low) / HEIGHT_SCALE_M) as f32;
    out[0] = over(uav_m[2]);
    out[1] = ((uav_m[0] - g00[0]) / detector.plot_size_m()) as f32;
    out[2] = ((uav_m[1] - g00[1]) / detector.plot_size_m()) as f32;
    for (o, &z) in out[3..].iter_mut().zip(&summary.cells_m) {
        *o = over(z as f64);
    }
}

/// One layer of a DQPN model. Weights are laid out as PyTorch stores them: a conv1d's as
/// `[out][in][kernel]`, a linear layer's as `[outputs][inputs]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layer {
    Conv1d {
        in_channels: usize,
        out_channels: usize,
        kernel: usize,
        padding: usize,
        weight: Vec<f32>,
        bias: Vec<f32>,
    },
    Linear {
        inputs: usize,
        outputs: usize,
        weight: Vec<f32>,
        bias: Vec<f32>,
    },
    Relu,
    Sigmoid,
    /// Channels x length becomes one channel (channel-major, as `torch.flatten`).
    Flatten,
}

/// A trained DQPN: its layers and what it was measured to do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DqpnModel {
    pub format: String,
    pub version: u32,
    #[serde(default)]
    pub input: DqpnInput,
    pub layers: Vec<Layer>,
    /// Mean absolute error against the exact evaluation on held-out task spaces, when known.
    #[serde(default)]
    pub held_out_mae: Option<f64>,
}

impl DqpnModel {
    pub fn new(input: DqpnInput, layers: Vec<Layer>) -> Result<DqpnModel, String> {
        let model = DqpnModel {
            format: FORMAT.into(),
            version: 1,
            input,
            layers,
            held_out_mae: None,
        };
        model.check()?;
        Ok(model)
    }

    pub fn load(path: &Path) -> Result<DqpnModel, DqpnError> {
        let text = crate::io::read_text(path).map_err(|source| DqpnError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let invalid = |message: String| DqpnError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let model: DqpnModel = serde_json::from_str(&text).map_err(|e| invalid(e.to_string()))?;
        if model.format != FORMAT || model.version != 1 {
            return Err(invalid(format!(
                "format {:?} version {}, expected {FORMAT:?} version 1",
                model.format, model.version
            )));
        }
        model.check().map_err(invalid)?;
        Ok(model)
    }

    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string(self)
    }

    /// Checks every layer's shapes against its input, from one channel of the input's length
    /// to one output, and that every weight is finite.
    fn check(&self) -> Result<(), String> {
        self.input.check()?;
        let (mut channels, mut length) = (1usize, self.input.len());
        for (i, layer) in self.layers.iter().enumerate() {
            let bad = |what: String| Err(format!("layer {i}: {what}"));
            match layer {
                Layer::Conv1d {
                    in_channels,
                    out_channels,
                    kernel,
                    padding,
                    weight,
                    bias,
                } => {
                    if *in_channels != channels {
                        return bad(format!("{in_channels} input channels, got {channels}"));
                    }
                    if *kernel == 0 || length + 2 * padding < *kernel {
                        return bad(format!("kernel {kernel} does not fit length {length}"));
                    }
                    if *padding > MAX_PADDING {
                        return bad(format!("padding {padding} (allowed 0 to {MAX_PADDING})"));
                    }
                    if weight.len() != out_channels * in_channels * kernel
                        || bias.len() != *out_channels
                    {
                        return bad("weight or bias of the wrong size".into());
                    }
                    channels = *out_channels;
                    length = length + 2 * padding + 1 - kernel;
                    if channels * (length + GAP) > MAX_ACTIVATIONS {
                        return bad(format!(
                            "{channels} channels of {length} (at most {MAX_ACTIVATIONS} values \
                             with gaps)"
                        ));
                    }
                }
                Layer::Linear {
                    inputs,
                    outputs,
                    weight,
                    bias,
                } => {
                    if channels != 1 || *inputs != length {
                        return bad(format!(
                            "{inputs} inputs, got {channels} channels of {length}"
                        ));
                    }
                    if weight.len() != inputs * outputs || bias.len() != *outputs {
                        return bad("weight or bias of the wrong size".into());
                    }
                    length = *outputs;
                }
                Layer::Flatten => {
                    length *= channels;
                    channels = 1;
                }
                Layer::Relu | Layer::Sigmoid => {}
            }
            if channels * length > MAX_ACTIVATIONS || channels * length == 0 {
                return bad(format!(
                    "{} activations (allowed 1 to {MAX_ACTIVATIONS})",
                    channels * length
                ));
            }
            if let Layer::Conv1d { weight, bias, .. } | Layer::Linear { weight, bias, .. } = layer
                && !weight.iter().chain(bias).all(|v| v.is_finite())
            {
                return bad("a weight is not finite".into());
            }
        }
        if channels * length != 1 {
            return Err(format!(
                "the last layer gives {} values, expected 1",
                channels * length
            ));
        }
        Ok(())
    }

    /// The predicted Q_overall, clamped to [0, 1]; `input` holds `self.input.len()` values.
    pub fn predict(&self, input: &[f32]) -> f32 {
        // Two activation buffers with a zero margin in front; conv outputs keep GAP zeros
        // after each channel, so the next conv reads its zero padding from the buffer.
        let mut a = [0f32; BUFFER];
        let mut b = [0f32; BUFFER];
        let len = self.input.len();
        a[MARGIN..MARGIN + len].copy_from_slice(&input[..len]);
        let (mut channels, mut length) = (1usize, len);
        // Channel c of a conv layer's input lives at `stride * c + MARGIN`, zero-padded.
        let mut stride = len;
        for layer in &self.layers {
            match layer {
                Layer::Conv1d {
                    in_channels,
                    out_channels,
                    kernel,
                    padding,
                    weight,
                    bias,
                } => {
                    let out_len = length + 2 * padding + 1 - kernel;
                    let out_stride = out_len + GAP;
                    b.fill(0.0);
                    for o in 0..*out_channels {
                        let row = &mut b[MARGIN + o * out_stride..][..out_len];
                        row.fill(bias[o]);
                        for c in 0..*in_channels {
                            let w = &weight[(o * in_channels + c) * kernel..][..*kernel];
                            let start = MARGIN + c * stride - padding;
                            let x = &a[start..start + out_len + kernel - 1];
                            for (k, &wk) in w.iter().enumerate() {
                                for (r, &v) in row.iter_mut().zip(&x[k..k + out_len]) {
                                    *r += wk * v;
                                }
                            }
                        }
                    }
                    channels = *out_channels;
                    length = out_len;
                    stride = out_stride;
                    std::mem::swap(&mut a, &mut b);
                }
                Layer::Linear {
                    inputs,
                    outputs,
                    weight,
                    bias,
                } => {
                    let x = &a[MARGIN..MARGIN + inputs];
                    for (o, row) in weight.chunks_exact(*inputs).enumerate().take(*outputs) {
                        b[MARGIN + o] = bias[o] + dot(row, x);
                    }
                    length = *outputs;
                    stride = length;
                    std::mem::swap(&mut a, &mut b);
                }
                Layer::Relu | Layer::Sigmoid => {
                    for c in 0..channels {
                        for v in &mut a[MARGIN + c * stride..][..length] {
                            *v = if matches!(layer, Layer::Relu) {
                                v.max(0.0)
                            } else {
                                1.0 / (1.0 + (-*v).exp())
                            };
                        }
                    }
                }
                Layer::Flatten => {
                    // Close the gaps between channels: channel-major, as torch.flatten.
                    if stride != length {
                        for c in 1..channels {
                            a.copy_within(
                                MARGIN + c * stride..MARGIN + c * stride + length,
                                MARGIN + c * length,
                            );
                        }
                    }
                    length *= channels;
                    channels = 1;
                    stride = length;
                }
            }
        }
        a[MARGIN].clamp(0.0, 1.0)
    }
}

/// A dot product in eight independent partial sums, which the compiler vectorises.
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut sums = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            sums[i] += x[i] * y[i];
        }
    }
    sums.iter().sum::<f32>() + tail
}

/// What a simulator needs to detect with the DQPN: the model and the task space's summaries.
#[derive(Debug, Clone)]
pub struct DqpnDetector {
    pub model: std::sync::Arc<DqpnModel>,
    /// One per plot of `plots`, row-major.
    pub summaries: Vec<PlotSummary>,
    pub plots: PlotGrid,
}

impl DqpnDetector {
    pub fn new(
        model: std::sync::Arc<DqpnModel>,
        detector: &Detector,
        terrain: &TaskTerrain,
    ) -> Self {
        DqpnDetector {
            summaries: plot_summaries(detector, terrain, model.input),
            plots: detector.plot_grid(terrain.size_m),
            model,
        }
    }

    pub fn quality(&self, detector: &Detector, plot: [usize; 2], uav_m: Point3) -> f64 {
        let summary = &self.summaries[self.plots.index(plot)];
        let mut input = [0f32; MAX_INPUT_LEN];
        let len = self.model.input.len();
        write_input(detector, summary, plot, uav_m, &mut input[..len]);
        self.model.predict(&input[..len]) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::DetectionSection;

    fn flat() -> TaskTerrain {
        TaskTerrain::load(&crate::terrain::TerrainSpec::Flat, 2000.0, Path::new(".")).unwrap()
    }

    #[test]
    fn the_input_of_a_uav_over_flat_ground() {
        let d = Detector::new(&DetectionSection::default());
        let t = flat();
        let s = &plot_summaries(&d, &t, DqpnInput::Eq36)[4 * 20 + 3];
        assert_eq!(s.lowest_m, 0.0);
        assert_eq!(s.cells_m, vec![0.0; 5]);
        // 75 m up over the DP's centre: G(0, 0)'s centre is 0.5 m in from the corner.
        let mut x = [0.0; 8];
        write_input(&d, s, [3, 4], Point3::new(350.0, 450.0, 75.0), &mut x);
        assert_eq!(x, [0.75, 0.495, 0.495, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn a_plane_rising_east_puts_its_lowest_cell_at_the_west_edge() {
        let d = Detector::new(&DetectionSection::default());
        let t = TaskTerrain::load(
            &crate::terrain::TerrainSpec::Plane { slope_deg: 45.0 },
            2000.0,
            Path::new("."),
        )
        .unwrap();
        let s = &plot_summaries(&d, &t, DqpnInput::Eq36)[2];
        assert!((s.lowest_m - 200.5).abs() < 1e-2, "{s:?}");
        // The east corners are 99 m higher than the west ones; the centre cell 50 m.
        let c = &s.cells_m;
        assert!((c[2] - c[0] - 99.0).abs() < 1e-2);
        assert!((c[1] - c[0]).abs() < 1e-2);
        assert!((c[4] - s.lowest_m - 50.0).abs() < 1e-2);
        // A 3 x 3 grid: west, middle and east columns, each row alike.
        let g = &plot_summaries(&d, &t, DqpnInput::Grid { side: 3 })[2];
        assert_eq!(g.cells_m.len(), 9);
        for row in g.cells_m.chunks(3) {
            assert!(
                (row[0] - 200.5).abs() < 1e-2 && (row[2] - 299.5).abs() < 1e-2,
                "{row:?}"
            );
            assert!((row[1] - 250.5).abs() < 1e-2, "{row:?}");
        }
    }

    /// conv1d(1 -> 2, k 3, pad 1), relu, flatten, linear(16 -> 1), sigmoid, with weights that
    /// make the result easy to work out by hand.
    fn tiny() -> DqpnModel {
        DqpnModel::new(
            DqpnInput::Eq36,
            vec![
                Layer::Conv1d {
                    in_channels: 1,
                    out_channels: 2,
                    kernel: 3,
                    padding: 1,
                    // Channel 0 copies its input; channel 1 is minus the sum of three neighbours.
                    weight: vec![0.0, 1.0, 0.0, -1.0, -1.0, -1.0],
                    bias: vec![0.0, 0.0],
                },
                Layer::Relu,
                Layer::Flatten,
                Layer::Linear {
                    inputs: 16,
                    outputs: 1,
                    weight: (0..16).map(|i| if i < 8 { 1.0 } else { 0.5 }).collect(),
                    bias: vec![-1.0],
                },
                Layer::Sigmoid,
            ],
        )
        .unwrap()
    }

    #[test]
    fn the_forward_pass_matches_a_hand_computation() {
        let m = tiny();
        // Positive inputs: channel 0 sums them (1.2), channel 1 is all zeros after the relu.
        let x = [0.1, 0.2, 0.3, 0.0, 0.1, 0.2, 0.1, 0.2];
        let expected = 1.0 / (1.0 + (-(1.2f32 - 1.0)).exp());
        assert!((m.predict(&x) - expected).abs() < 1e-6);
        // Negative inputs: channel 0 vanishes; channel 1 at t sees its neighbours (zero-padded).
        let x = [-1.0; 8];
        let ch1: f32 = (0..8)
            .map(|t| if t == 0 || t == 7 { 2.0 } else { 3.0 })
            .sum();
        let expected = 1.0 / (1.0 + (-(0.5 * ch1 - 1.0)).exp());
        assert!((m.predict(&x) - expected).abs() < 1e-6);
    }

    /// The forward pass done the obvious way, for any layers.
    fn reference(model: &DqpnModel, input: &[f32]) -> f32 {
        let mut x: Vec<Vec<f32>> = vec![input.to_vec()];
        for layer in &model.layers {
            x = match layer {
                Layer::Conv1d {
                    in_channels,
                    out_channels,
                    kernel,
                    padding,
                    weight,
                    bias,
                } => {
                    let len = x[0].len() + 2 * padding + 1 - kernel;
                    (0..*out_channels)
                        .map(|o| {
                            (0..len)
                                .map(|t| {
                                    let mut s = bias[o];
                                    for c in 0..*in_channels {
                                        for k in 0..*kernel {
                                            let at = t as isize + k as isize - *padding as isize;
                                            if at >= 0 && (at as usize) < x[c].len() {
                                                s += weight[(o * in_channels + c) * kernel + k]
                                                    * x[c][at as usize];
                                            }
                                        }
                                    }
                                    s
                                })
                                .collect()
                        })
                        .collect()
                }
                Layer::Linear {
                    inputs,
                    weight,
                    bias,
                    ..
                } => vec![
                    weight
                        .chunks(*inputs)
                        .zip(bias)
                        .map(|(row, b)| b + row.iter().zip(&x[0]).map(|(w, v)| w * v).sum::<f32>())
                        .collect(),
                ],
                Layer::Relu => x
                    .iter()
                    .map(|c| c.iter().map(|v| v.max(0.0)).collect())
                    .collect(),
                Layer::Sigmoid => x
                    .iter()
                    .map(|c| c.iter().map(|v| 1.0 / (1.0 + (-v).exp())).collect())
                    .collect(),
                Layer::Flatten => vec![x.concat()],
            };
        }
        x[0][0].clamp(0.0, 1.0)
    }

    #[test]
    fn the_fast_forward_pass_matches_the_obvious_one() {
        // Random weights, convs with no, one and two cells of padding and kernels 1 to 5.
        let mut state = 12345u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as f32 / (1u64 << 31) as f32) * 2.0 - 1.0
        };
        let mut conv = |i: usize, o: usize, k: usize, p: usize| Layer::Conv1d {
            in_channels: i,
            out_channels: o,
            kernel: k,
            padding: p,
            weight: (0..i * o * k).map(|_| next()).collect(),
            bias: (0..o).map(|_| next()).collect(),
        };
        let layers = vec![
            conv(1, 5, 3, 0),
            Layer::Relu,
            conv(5, 4, 5, 2),
            Layer::Sigmoid,
            conv(4, 3, 1, 0),
            Layer::Flatten,
        ];
        // 8 -> 6 -> 6 -> 6 values per channel; then linear 18 -> 7 -> 1.
        let mut layers = layers;
        let mut lin = |i: usize, o: usize| Layer::Linear {
            inputs: i,
            outputs: o,
            weight: (0..i * o).map(|_| next() * 0.3).collect(),
            bias: (0..o).map(|_| next()).collect(),
        };
        layers.extend([lin(18, 7), Layer::Relu, lin(7, 1), Layer::Sigmoid]);
        let m = DqpnModel::new(DqpnInput::Eq36, layers).unwrap();
        for k in 0..50 {
            let x: [f32; 8] = std::array::from_fn(|i| ((k * 7 + i * 3) % 11) as f32 / 5.0 - 1.0);
            assert!(
                (m.predict(&x) - reference(&m, &x)).abs() < 1e-5,
                "input {x:?}"
            );
        }
    }

    #[test]
    fn a_model_round_trips_through_its_file_and_bad_files_are_named() {
        let dir = std::env::temp_dir().join(format!("terrasweep-dqpn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("dqpn.json");
        let m = tiny();
        std::fs::write(&path, m.to_json().unwrap()).unwrap();
        assert_eq!(DqpnModel::load(&path).unwrap(), m);

        let mut wrong = m.clone();
        if let Layer::Linear { inputs, .. } = &mut wrong.layers[3] {
            *inputs = 15;
        }
        std::fs::write(&path, serde_json::to_string(&wrong).unwrap()).unwrap();
        let err = DqpnModel::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("layer 3") && err.contains("dqpn.json"),
            "{err}"
        );
        std::fs::write(&path, "{").unwrap();
        assert!(DqpnModel::load(&path).is_err());
        assert!(DqpnModel::load(&dir.join("missing.json")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
