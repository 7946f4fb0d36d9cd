//! Observations (SPEC 8): what each UAV's policy sees, every value scaled to about [-1, 1].
//! Knowledge of the others and of the map comes from the UAV's own belief (what it detected
//! and what broadcasts brought it). A UAV not heard from for [`STALE_CYCLES`] broadcast cycles
//! (out of range, or landed with an empty battery) drops out of the nearest-UAV values.

use crate::sim::Env;

/// Index of the first value of the belief window.
pub const WINDOW_OFFSET: usize = 7;

/// Broadcast cycles without news after which another UAV's position is no longer believed.
pub const STALE_CYCLES: u64 = 3;

/// Values per observation for a belief window of `window` x `window` DPs. Layout: own x, y and
/// height offset (3); the nearest UAV's relative x, y, z and distance (4); the window, row by row
/// from the south-west; battery fraction, belief coverage and time fraction (3).
pub fn observation_len(window: usize) -> usize {
    WINDOW_OFFSET + window * window + 3
}

pub fn write(env: &Env, i: usize, out: &mut [f32]) {
    let s = env.scenario();
    let size = s.terrain.size_m;
    let half_band = (s.flight.band_max_m - s.flight.band_min_m) / 2.0;
    let mid_band = s.flight.band_min_m + half_band;
    let uav = &env.uavs()[i];
    let p = uav.position_m;
    out[0] = (p[0] / size * 2.0 - 1.0) as f32;
    out[1] = (p[1] / size * 2.0 - 1.0) as f32;
    out[2] = ((uav.height_agl_m - mid_band) / half_band) as f32;

    // The nearest other UAV, where this one last heard it was.
    let net = env.network();
    let now = env.step_index();
    let stale_after = STALE_CYCLES * env.detection_every();
    let nearest = (0..env.uav_count())
        .filter(|&j| j != i && now.saturating_sub(net.heard_at_step(i, j)) <= stale_after)
        .map(|j| net.known_position(i, j))
        .map(|q| (super::distance(p, q), q))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let diagonal = size * std::f64::consts::SQRT_2;
    match nearest {
        Some((d, q)) => {
            out[3] = ((q[0] - p[0]) / size) as f32;
            out[4] = ((q[1] - p[1]) / size) as f32;
            // Heights differ by hundreds of metres at most: a quarter of the side scales them.
            out[5] = ((q[2] - p[2]) / (size / 4.0)).clamp(-1.0, 1.0) as f32;
            out[6] = ((d / diagonal).min(1.0) * 2.0 - 1.0) as f32;
        }
        None => {
            out[3..6].fill(0.0);
            out[6] = 1.0;
        }
    }

    let n = env.plots_per_side() as i64;
    let [col, row] = env.detector().plot_at(size, p[0], p[1]).map(|c| c as i64);
    let belief = net.belief_map(i);
    let window = s.observation.window_plots;
    let half = (window / 2) as i64;
    for dr in -half..=half {
        for dc in -half..=half {
            let (c, r) = (col + dc, row + dr);
            let k = WINDOW_OFFSET + ((dr + half) as usize) * window + (dc + half) as usize;
            out[k] = if c < 0 || r < 0 || c >= n || r >= n {
                -1.0
            } else {
                belief[(r * n + c) as usize]
            };
        }
    }
    let tail = WINDOW_OFFSET + window * window;
    out[tail] = (uav.battery_j / s.energy.battery_j) as f32;
    out[tail + 1] = net.belief_coverage(i) as f32;
    out[tail + 2] = (env.step_index() as f64 / env.end_step() as f64) as f32;
}
