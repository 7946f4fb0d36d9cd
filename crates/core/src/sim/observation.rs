//! Observations (SPEC 8): what each UAV's policy sees, every value scaled to about [-1, 1].
//! Knowledge of the others and of the map comes from the UAV's own belief (what it detected
//! and what broadcasts brought it). A UAV not heard from for `comm::STALE_CYCLES` broadcast
//! cycles (out of range, or landed with an empty battery) drops out of the nearest-UAV values
//! (`Network::still_heard`).
//!
//! The `extended` layout (beyond the paper, for learners) appends what a 5 x 5 window cannot
//! tell: where in its DP the UAV is (its detection depends on it), the way to the nearest DP it
//! believes unsensed, a coarse egocentric map of the belief over the whole task space, and the
//! UAV's index in the fleet. The index breaks the symmetry of identical actors (elite imitation
//! with vartheta = 1 makes every actor the elite's copy): two UAVs that meet at one point see
//! the same observation otherwise, decide alike and never part.

use crate::geometry::{Vector2, distance};
use crate::scenario::{ObservationLayout, ObservationSection};
use crate::sim::Env;

/// Index of the first value of the belief window.
pub const WINDOW_OFFSET: usize = 7;

/// Values per observation. Layout: own x, y and height offset (3); the nearest UAV's relative
/// x, y, z and distance (4); the belief window, row by row from the south-west; battery
/// fraction, belief coverage and time fraction (3). Extended: then the offset from the DP's
/// centre (2); the nearest believed-unsensed DP's relative x, y and distance (3); the coarse
/// map, row by row from the south-west; the UAV's index, from -1 (the first) to 1 (the last).
pub fn observation_len(o: &ObservationSection) -> usize {
    let paper = WINDOW_OFFSET + o.window_plots * o.window_plots + 3;
    match o.layout {
        ObservationLayout::Paper => paper,
        ObservationLayout::Extended => paper + 5 + o.coarse_window * o.coarse_window + 1,
        ObservationLayout::Map => crate::sim::egocentric::observation_len(o.window_plots),
    }
}

/// Writes every UAV's observation in the layout `o` describes into `out` (`observation_len(o)`
/// values per UAV), sharing what UAVs with the same belief have in common.
pub fn write_all(env: &Env, o: &ObservationSection, out: &mut [f32]) {
    let len = observation_len(o);
    let mut shared = crate::sim::egocentric::SharedMaps::default();
    for (i, obs) in out.chunks_exact_mut(len).enumerate() {
        if o.layout == ObservationLayout::Map {
            crate::sim::egocentric::write_shared(
                &mut shared,
                env,
                i,
                o.window_plots,
                o.coarse_block_plots,
                obs,
            );
        } else {
            write(env, i, o, obs);
        }
    }
}

/// `(value * 2 - 1)` of a distance over the diagonal, capped at 1.
fn scaled_distance(d: f64, diagonal: f64) -> f32 {
    ((d / diagonal).min(1.0) * 2.0 - 1.0) as f32
}

/// Writes UAV `i`'s observation in the layout `o` describes (the env's own, or the one a
/// trained policy needs) into `out` (`observation_len(o)` values).
pub fn write(env: &Env, i: usize, o: &ObservationSection, out: &mut [f32]) {
    if o.layout == ObservationLayout::Map {
        return crate::sim::egocentric::write(env, i, o.window_plots, o.coarse_block_plots, out);
    }
    let s = env.scenario();
    let size = s.terrain.size_m;
    let band = s.flight.band();
    let (mid_band, half_band) = (band.mid_m(), band.half_depth_m());
    let uav = &env.uavs()[i];
    let p = uav.position_m;
    out[0] = (p[0] / size * 2.0 - 1.0) as f32;
    out[1] = (p[1] / size * 2.0 - 1.0) as f32;
    out[2] = ((uav.height_agl_m - mid_band) / half_band) as f32;

    // The nearest other UAV, where this one last heard it was.
    let net = env.network();
    let (now, cycle) = (env.step_index(), env.detection_every());
    let nearest = (0..env.uav_count())
        .filter(|&j| j != i && net.still_heard(i, j, now, cycle))
        .map(|j| net.known_position(i, j))
        .map(|q| (distance(&p, &q), q))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let diagonal = size * std::f64::consts::SQRT_2;
    match nearest {
        Some((d, q)) => {
            out[3] = ((q[0] - p[0]) / size) as f32;
            out[4] = ((q[1] - p[1]) / size) as f32;
            // Heights differ by hundreds of metres at most: a quarter of the side scales them.
            out[5] = ((q[2] - p[2]) / (size / 4.0)).clamp(-1.0, 1.0) as f32;
            out[6] = scaled_distance(d, diagonal);
        }
        None => {
            out[3..6].fill(0.0);
            out[6] = 1.0;
        }
    }

    let plots = env.plot_grid();
    let plot = plots.plot_at(p.x, p.y);
    let belief = net.belief_map(i);
    let window = o.window_plots;
    let half = (window / 2) as i64;
    for dr in -half..=half {
        for dc in -half..=half {
            let k = WINDOW_OFFSET + ((dr + half) as usize) * window + (dc + half) as usize;
            out[k] = plots
                .neighbour(plot, dc, dr)
                .map_or(-1.0, |q| belief[plots.index(q)]);
        }
    }
    let tail = WINDOW_OFFSET + window * window;
    out[tail] = (uav.battery_j / s.energy.battery_j) as f32;
    out[tail + 1] = net.belief_coverage(i) as f32;
    out[tail + 2] = env.time_fraction();
    if o.layout == ObservationLayout::Paper {
        return;
    }

    let extra = tail + 3;
    let half_plot_m = plots.plot_size_m() / 2.0;
    let from_centre = (p.xy() - plots.centre_m(plot)) / half_plot_m;
    out[extra] = from_centre.x as f32;
    out[extra + 1] = from_centre.y as f32;

    let q_th = s.detection.quality_threshold as f32;
    let mut unsensed: Option<(f64, Vector2)> = None;
    for (index, &m) in belief.iter().enumerate() {
        if m >= q_th {
            continue;
        }
        let offset = plots.centre_m(plots.plot(index)) - p.xy();
        let d2 = offset.norm_squared();
        if unsensed.is_none_or(|(best, _)| d2 < best) {
            unsensed = Some((d2, offset));
        }
    }
    match unsensed {
        Some((d2, offset)) => {
            out[extra + 2] = (offset.x / size) as f32;
            out[extra + 3] = (offset.y / size) as f32;
            out[extra + 4] = scaled_distance(d2.sqrt(), diagonal);
        }
        None => {
            out[extra + 2..extra + 4].fill(0.0);
            out[extra + 4] = 1.0;
        }
    }

    // Block (bc, br) of the coarse map holds the mean belief of its DPs inside the task space,
    // -1 where it lies wholly outside.
    let (cw, b) = (o.coarse_window as i64, o.coarse_block_plots as i64);
    let coarse = extra + 5;
    let n = plots.per_side() as i64;
    let (col, row) = (plot[0] as i64, plot[1] as i64);
    for br in 0..cw {
        for bc in 0..cw {
            let c0 = col + (bc - cw / 2) * b - b / 2;
            let r0 = row + (br - cw / 2) * b - b / 2;
            let (mut sum, mut count) = (0.0f32, 0u32);
            for r in r0.max(0)..(r0 + b).min(n) {
                for c in c0.max(0)..(c0 + b).min(n) {
                    sum += belief[plots.index([c as usize, r as usize])];
                    count += 1;
                }
            }
            out[coarse + (br * cw + bc) as usize] =
                if count == 0 { -1.0 } else { sum / count as f32 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::sim::Mission;
    use std::path::Path;
    use std::sync::Arc;

    #[test]
    fn the_paper_layout_has_35_values_in_their_places() {
        // SPEC 8: own place (3), the nearest UAV (4), the 5 x 5 belief window with -1 outside
        // the task space (25), battery, belief coverage and time (3).
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.uavs = 2;
        s.fleet.starts = vec![vec![50.0, 50.0], vec![250.0, 50.0]];
        let mut env = crate::sim::Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()));
        let o = env.observation(0).to_vec();
        assert_eq!(o.len(), 35);
        assert_eq!(o.len(), observation_len(&env.scenario().observation));
        assert_eq!(
            &o[..3],
            &[-0.95, -0.95, 0.0],
            "own x, y, height from mid-band"
        );
        assert!(
            (o[3] - 0.1).abs() < 1e-6 && o[4] == 0.0 && o[5] == 0.0,
            "{:?}",
            &o[3..7]
        );
        assert!((o[6] - ((200.0 / (2000.0 * 2f64.sqrt())) * 2.0 - 1.0) as f32).abs() < 1e-6);
        // Over DP (0, 0): the window's two southern rows and two western columns are outside.
        let window = &o[WINDOW_OFFSET..WINDOW_OFFSET + 25];
        for (k, &v) in window.iter().enumerate() {
            let (row, col) = (k / 5, k % 5);
            let expected = if row < 2 || col < 2 { -1.0 } else { 0.0 };
            assert_eq!(v, expected, "window ({col}, {row})");
        }
        assert_eq!(
            &o[32..],
            &[1.0, 0.0, 0.0],
            "full battery, nothing believed, time 0"
        );

        for _ in 0..10 {
            env.step(&[[0.0; 3], [0.0; 3]]).unwrap();
        }
        let o = env.observation(0).to_vec();
        // Its own detection enters its belief at the window's centre; the other UAV's DP, two
        // to the east, arrives by broadcast.
        let centre = WINDOW_OFFSET + 2 * 5 + 2;
        assert!(o[centre] > 0.8, "{}", o[centre]);
        assert!(o[centre + 2] > 0.8, "{}", o[centre + 2]);
        assert!(o[32] > 0.0 && o[32] < 1.0, "battery {}", o[32]);
        let believed: f32 = env.network().belief_map(0).iter().sum();
        assert!((o[33] - believed / 400.0).abs() < 1e-6);
        assert_eq!(o[34], 10.0 / 2000.0);
    }

    #[test]
    fn the_extended_layout_shows_the_dp_offset_the_way_to_unsensed_and_a_coarse_map() {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.uavs = 1;
        s.fleet.starts = vec![vec![150.0, 250.0]];
        s.observation.layout = ObservationLayout::Extended;
        let mut env = crate::sim::Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()));
        let o = env.observation(0).to_vec();
        assert_eq!(o.len(), observation_len(&env.scenario().observation));
        assert_eq!(o.len(), 35 + 5 + 25 + 1);
        assert_eq!(o[65], 0.0, "the only UAV");
        // Over DP (1, 2)'s centre; nothing sensed yet, so its own DP is the nearest unsensed.
        assert_eq!(&o[35..40], &[0.0, 0.0, 0.0, 0.0, -1.0]);
        // Coarse blocks of 7 x 7 DPs: the two southern rows and western columns lie outside.
        let coarse = &o[40..65];
        assert!(coarse[..10].iter().all(|&v| v == -1.0));
        assert_eq!(&coarse[10..15], &[-1.0, -1.0, 0.0, 0.0, 0.0]);

        for _ in 0..10 {
            env.step(&[[0.0; 3]]).unwrap();
        }
        let o = env.observation(0).to_vec();
        // Sensed: the nearest unsensed DP is now the first neighbour in map order, (1, 1).
        assert_eq!(o[37], 0.0);
        assert!((o[38] + 0.05).abs() < 1e-6, "{:?}", &o[35..40]);
        // Block (2, 2) holds DP columns 0-4 and rows 0-5 of the map: 30 DPs, one seen whole.
        assert!((o[40 + 12] - 1.0 / 30.0).abs() < 1e-6);
    }
}
