//! What a UAV senses of the terrain for the FEN (SPEC 9): the points it samples inside each DP
//! it detects, kept in a ring, and its FEN input made of them.

use crate::sim::Env;
use crate::terrain::TaskTerrain;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// The terrain points (x, y, elevation, local metres) a UAV has sampled inside the DPs it
/// detected, newest last, at most `capacity` (older ones are overwritten).
#[derive(Debug, Clone)]
pub(super) struct SensedPoints {
    pub(super) points: Vec<[f32; 3]>,
    pub(super) next: usize,
}

impl SensedPoints {
    pub(super) fn reset(&mut self, ground: [f32; 3]) {
        self.points.clear();
        self.points.push(ground);
        self.next = 0;
    }

    /// Samples `count` points, seeded-random, inside plot `plot` (column, row) of side
    /// `plot_m`, keeping at most `capacity`.
    pub(super) fn sample_plot(
        &mut self,
        rng: &mut ChaCha8Rng,
        terrain: &TaskTerrain,
        plot: [usize; 2],
        plot_m: f64,
        count: usize,
        capacity: usize,
    ) {
        for _ in 0..count {
            let x = (plot[0] as f64 + rng.random_range(0.0..1.0)) * plot_m;
            let y = (plot[1] as f64 + rng.random_range(0.0..1.0)) * plot_m;
            let z = terrain.elevation_m(x, y);
            self.push([x as f32, y as f32, z as f32], capacity);
        }
    }

    fn push(&mut self, p: [f32; 3], capacity: usize) {
        if self.points.len() < capacity {
            self.points.push(p);
        } else {
            self.points[self.next] = p;
            self.next = (self.next + 1) % capacity;
        }
    }
}

/// The FEN's input scales: horizontal offsets and heights relative to the UAV are divided by
/// these, so the points of the last few DPs are about [-1, 1].
pub const FEN_HORIZONTAL_SCALE_M: f64 = 500.0;
pub const FEN_VERTICAL_SCALE_M: f64 = 100.0;

/// Values in a FEN input of `points` points.
pub fn fen_input_len(points: usize) -> usize {
    points * 3 + 1
}

impl Env {
    /// Values in one UAV's FEN input: n_sample points (x, y, elevation) relative to the UAV,
    /// then the time fraction k / K_end.
    pub fn fen_input_len(&self) -> usize {
        fen_input_len(self.k.terrain_points)
    }

    /// Writes UAV `uav`'s FEN input (SPEC 9) with the scenario's n_sample points.
    pub fn write_fen_input(&self, uav: usize, out: &mut [f32]) {
        self.write_fen_input_of(uav, self.k.terrain_points, out);
    }

    /// Writes UAV `uav`'s FEN input with `points` points: the terrain points it has sensed,
    /// oldest first, relative to it and scaled by [`FEN_HORIZONTAL_SCALE_M`] and
    /// [`FEN_VERTICAL_SCALE_M`]; with fewer sensed than asked for the sensed ones repeat (the
    /// FEN max-pools over points, so a repeat adds nothing). Last, the time fraction.
    pub fn write_fen_input_of(&self, uav: usize, points: usize, out: &mut [f32]) {
        let p = self.uavs[uav].position_m;
        let sensed = &self.sensed[uav];
        // The ring's write position is its oldest point once it is full.
        let count = sensed.points.len();
        for (j, v) in out[..points * 3].chunks_exact_mut(3).enumerate() {
            let q = sensed.points[(sensed.next + j) % count];
            v[0] = ((q[0] as f64 - p[0]) / FEN_HORIZONTAL_SCALE_M) as f32;
            v[1] = ((q[1] as f64 - p[1]) / FEN_HORIZONTAL_SCALE_M) as f32;
            v[2] = ((q[2] as f64 - p[2]) / FEN_VERTICAL_SCALE_M) as f32;
        }
        out[points * 3] = self.time_fraction();
    }

    /// The FEN inputs of every UAV, one after the other.
    pub fn write_fen_inputs(&self, out: &mut [f32]) {
        let len = self.fen_input_len();
        for (i, o) in out.chunks_exact_mut(len).enumerate() {
            self.write_fen_input(i, o);
        }
    }
}
