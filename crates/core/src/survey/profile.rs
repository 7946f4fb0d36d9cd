//! Heights along a path: as near a wanted height above the ground as the heights allowed at
//! every point and the vertical speed limit let them be, and the few waypoints that keep them.
//!
//! A path (a survey line, a turn, a transit) is sampled every few metres; at each sample the
//! heights allowed (the tolerance about the target on a line, the flight band elsewhere) form
//! a window. A backward pass finds, at every sample, the heights from which the rest of the
//! path can stay in its windows climbing at most `slope` metres per metre (the vertical
//! speed limit over the horizontal speed); a forward pass then flies as near the target as
//! those allow. Where no height works at the cruise speed (ground rising faster than the
//! window's depth can absorb), that leg is allowed the slope it needs (the UAV slows down
//! there): the speed of every leg is then the cruise speed, or less where the climb needs
//! it, so no leg asks more than the vertical speed limit.
//!
//! Thinning keeps a waypoint only where the straight line from the last one kept would
//! leave a window: a ground station gets tens of waypoints a line, not hundreds.

use crate::geometry::{Point2, Point3};
use crate::terrain::TaskTerrain;

/// The longest horizontal step between samples, metres.
pub const SAMPLE_M: f64 = 5.0;
/// How far inside its window a thinned path keeps (the ground between samples bends a little).
const THIN_SLACK_M: f64 = 0.25;

/// A place along a path and the heights a UAV may fly at over it (elevations, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub xy: Point2,
    /// Horizontal distance from the path's start.
    pub s_m: f64,
    pub ground_m: f64,
    pub lo_m: f64,
    pub hi_m: f64,
    pub target_m: f64,
    /// A corner of the path (or its end): every thinning keeps it.
    pub corner: bool,
}

/// The heights allowed over the ground: `(lo, hi, target)` above it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub min_agl_m: f64,
    pub max_agl_m: f64,
    pub target_agl_m: f64,
}

/// Samples along the polyline `path` at most [`SAMPLE_M`] apart, every vertex among them.
pub fn sample_path(path: &[Point2], terrain: &TaskTerrain, window: Window) -> Vec<Sample> {
    let mut out: Vec<Sample> = Vec::new();
    let mut s_m = 0.0;
    let at = |xy: Point2, s_m: f64, corner: bool| {
        let g = terrain.elevation_m(xy.x, xy.y);
        Sample {
            xy,
            s_m,
            ground_m: g,
            lo_m: g + window.min_agl_m,
            hi_m: g + window.max_agl_m,
            target_m: g + window.target_agl_m,
            corner,
        }
    };
    for (k, leg) in path.windows(2).enumerate() {
        let (a, b) = (leg[0], leg[1]);
        let len = (b - a).norm();
        let steps = (len / SAMPLE_M).ceil().max(1.0) as usize;
        if k == 0 {
            out.push(at(a, 0.0, true));
        }
        for j in 1..=steps {
            let t = j as f64 / steps as f64;
            out.push(at(a + (b - a) * t, s_m + len * t, j == steps));
        }
        s_m += len;
    }
    if out.is_empty()
        && let Some(&p) = path.first()
    {
        out.push(at(p, 0.0, true));
    }
    out
}

/// Heights at every sample within its window, climbing at most `slope` metres per metre
/// where that works and more where it must, from `start_m` and to `end_m` where given.
/// Returns the heights and, per leg, the slope it was allowed.
///
/// Backward, each sample's set of heights from which the rest of the path stays in its
/// windows; where a window cannot reach the next sample's set at `slope`, that one leg is
/// allowed just the slope it needs (it is flown slower). Forward, as near the target as the
/// sets allow. Every height lies in its window.
pub fn heights(
    samples: &[Sample],
    start_m: Option<f64>,
    end_m: Option<f64>,
    slope: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = samples.len();
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    let ds = |i: usize| (samples[i + 1].s_m - samples[i].s_m).max(1e-6);
    let window = |i: usize| {
        let s = &samples[i];
        let fixed = match (i, start_m, end_m) {
            (0, Some(z), _) => Some(z),
            (k, _, Some(z)) if k == n - 1 => Some(z),
            _ => None,
        };
        fixed.map_or((s.lo_m.min(s.hi_m), s.hi_m.max(s.lo_m)), |z| (z, z))
    };
    let mut slopes = vec![slope; n.saturating_sub(1)];
    let mut feasible = vec![(0.0, 0.0); n];
    feasible[n - 1] = window(n - 1);
    for i in (0..n - 1).rev() {
        let (nlo, nhi) = feasible[i + 1];
        let (wlo, whi) = window(i);
        let reach = slopes[i] * ds(i);
        let (lo, hi) = (wlo.max(nlo - reach), whi.min(nhi + reach));
        feasible[i] = if lo <= hi {
            (lo, hi)
        } else if whi < nlo - reach {
            // The ground ahead rises faster than this leg may climb: it climbs more, slower.
            slopes[i] = (nlo - whi) / ds(i);
            (whi, whi)
        } else {
            slopes[i] = (wlo - nhi) / ds(i);
            (wlo, wlo)
        };
    }
    // Forward: as near the target as the rest of the path allows.
    let mut z = vec![0.0; n];
    let (lo0, hi0) = feasible[0];
    z[0] = start_m.unwrap_or(samples[0].target_m).clamp(lo0, hi0);
    for i in 1..n {
        let reach = slopes[i - 1] * ds(i - 1);
        let (flo, fhi) = feasible[i];
        let (lo, hi) = (flo.max(z[i - 1] - reach), fhi.min(z[i - 1] + reach));
        z[i] = if lo <= hi {
            samples[i].target_m.clamp(lo, hi)
        } else {
            // Only by rounding: the nearest height of the set, the leg allowed what it takes.
            let zi = z[i - 1].clamp(flo, fhi);
            slopes[i - 1] = slopes[i - 1].max((zi - z[i - 1]).abs() / ds(i - 1));
            zi
        };
    }
    (z, slopes)
}

/// The samples a straight-line-between-waypoints path must keep so that it stays inside
/// every window (less a quarter metre) and keeps every corner: the first, then each time the
/// farthest sample the straight line from the last one kept still reaches. Indices, in order.
pub fn thin(samples: &[Sample], z: &[f64]) -> Vec<usize> {
    let n = samples.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let fits = |a: usize, b: usize| {
        let (sa, sb) = (samples[a].s_m, samples[b].s_m);
        (a + 1..b).all(|i| {
            let t = if sb > sa {
                (samples[i].s_m - sa) / (sb - sa)
            } else {
                0.0
            };
            let zi = z[a] + t * (z[b] - z[a]);
            let s = &samples[i];
            // A sample whose own height sits near its window's edge keeps only what it has.
            let lo = (s.lo_m + THIN_SLACK_M).min(z[i]);
            let hi = (s.hi_m - THIN_SLACK_M).max(z[i]);
            !s.corner && zi >= lo && zi <= hi
        })
    };
    let mut kept = vec![0];
    let mut a = 0;
    while a < n - 1 {
        let mut b = a + 1;
        while b + 1 < n && fits(a, b + 1) {
            b += 1;
        }
        kept.push(b);
        a = b;
    }
    kept
}

/// The horizontal speed of a leg `len_m` long climbing `dz_m`: the cruise speed, or slower
/// where the climb would ask more than the vertical limit.
pub fn leg_speed_mps(len_m: f64, dz_m: f64, cruise_mps: f64, vertical_mps: f64) -> f64 {
    if dz_m.abs() <= 1e-12 || len_m <= 0.0 {
        return cruise_mps;
    }
    cruise_mps.min(vertical_mps * len_m / dz_m.abs())
}

/// Seconds to fly a leg from `a` to `b` at `cruise_mps` at most horizontally and
/// `vertical_mps` at most vertically.
pub fn leg_time_s(a: Point3, b: Point3, cruise_mps: f64, vertical_mps: f64) -> f64 {
    let len = (b.xy() - a.xy()).norm();
    (len / cruise_mps).max((b.z - a.z).abs() / vertical_mps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::TerrainSpec;
    use std::path::Path;

    fn band() -> Window {
        Window {
            min_agl_m: 84.4,
            max_agl_m: 99.0,
            target_agl_m: 93.8,
        }
    }

    #[test]
    fn on_a_gentle_slope_the_heights_follow_the_ground_at_the_target() {
        // 10 degrees uphill: 0.176 m a metre, under the 0.5 that 5 m/s over 10 m/s allows.
        let t = TaskTerrain::load(
            &TerrainSpec::Plane { slope_deg: 10.0 },
            2000.0,
            Path::new("."),
        )
        .unwrap();
        let path = [Point2::new(100.0, 500.0), Point2::new(1500.0, 500.0)];
        let samples = sample_path(&path, &t, band());
        assert_eq!(samples.len(), 281);
        let (z, slopes) = heights(&samples, None, None, 0.5);
        for (s, z) in samples.iter().zip(&z) {
            assert!((z - s.target_m).abs() < 1e-6);
        }
        assert!(slopes.iter().all(|&k| k == 0.5));
        // A straight line follows a plane: the first and last are all the waypoints needed.
        assert_eq!(thin(&samples, &z), vec![0, 280]);
    }

    #[test]
    fn on_a_steep_slope_every_leg_keeps_the_vertical_limit_and_its_window() {
        // The rule: at 35 degrees (0.70 m a metre) the UAV must slow to keep 5 m/s vertical;
        // every height stays in its window and no leg climbs faster than the limit.
        let t = TaskTerrain::load(
            &TerrainSpec::Plane { slope_deg: 35.0 },
            2000.0,
            Path::new("."),
        )
        .unwrap();
        let path = [Point2::new(100.0, 500.0), Point2::new(900.0, 500.0)];
        let samples = sample_path(&path, &t, band());
        let (z, _) = heights(&samples, None, None, 0.5);
        let kept = thin(&samples, &z);
        let mut slowest: f64 = 10.0;
        for w in kept.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = samples[b].s_m - samples[a].s_m;
            let v = leg_speed_mps(len, z[b] - z[a], 10.0, 5.0);
            assert!((z[b] - z[a]).abs() / (len / v) <= 5.0 + 1e-9);
            slowest = slowest.min(v);
        }
        // 0.70 m a metre at 5 m/s vertical is 7.14 m/s along; the window lets a leg climb a
        // little less steeply than the ground for a while, not for 800 m.
        assert!(slowest < 7.5, "{slowest}");
        for (i, s) in samples.iter().enumerate() {
            assert!(z[i] >= s.lo_m - 1e-9 && z[i] <= s.hi_m + 1e-9, "{i}");
        }
    }

    #[test]
    fn a_step_in_the_ground_is_taken_early_within_the_window_or_slowly() {
        // A 60 m cliff: the window is 14.6 m deep, so at 0.5 m a metre the climb starts
        // before the cliff; the legs next to it are allowed steeper slopes, never elsewhere.
        let hf_terrain =
            TaskTerrain::synthetic(
                "cliff".into(),
                2000.0,
                |x, _| {
                    if x > 1000.0 { 60.0 } else { 0.0 }
                },
            );
        let path = [Point2::new(600.0, 500.0), Point2::new(1400.0, 500.0)];
        let samples = sample_path(&path, &hf_terrain, band());
        let (z, slopes) = heights(&samples, None, None, 0.5);
        for (i, s) in samples.iter().enumerate() {
            assert!(
                z[i] >= s.lo_m - 1e-6 && z[i] <= s.hi_m + 1e-6,
                "{i}: {} {s:?}",
                z[i]
            );
        }
        let steep: Vec<usize> = (0..slopes.len()).filter(|&i| slopes[i] > 0.5).collect();
        assert!(!steep.is_empty());
        assert!(
            steep
                .iter()
                .all(|&i| (samples[i].xy.x - 1000.0).abs() < 60.0),
            "{steep:?}"
        );
        // Thinned: a handful of waypoints for 800 m.
        let kept = thin(&samples, &z);
        assert!(kept.len() < 12, "{}", kept.len());
    }

    #[test]
    fn every_height_lies_in_its_window_and_every_leg_keeps_its_slope() {
        // The rule, on random rough ground with fixed ends or free: each height inside its
        // sample's window (the fixed ones exact), each leg climbing at most its slope times
        // its length, and no slope below the one asked for.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for case in 0..300 {
            let n = 2 + case % 80;
            let mut ground = 0.0;
            let samples: Vec<Sample> = (0..n)
                .map(|i| {
                    ground += rng.random_range(-30.0..30.0);
                    Sample {
                        xy: Point2::new(5.0 * i as f64, 0.0),
                        s_m: 5.0 * i as f64,
                        ground_m: ground,
                        lo_m: ground + 50.0,
                        hi_m: ground + 60.0,
                        target_m: ground + 55.0,
                        corner: false,
                    }
                })
                .collect();
            let start = (case % 3 == 0).then(|| samples[0].lo_m + 3.0);
            let end = (case % 4 == 0).then(|| samples[n - 1].hi_m - 1.0);
            let (z, slopes) = heights(&samples, start, end, 0.5);
            for (i, s) in samples.iter().enumerate() {
                assert!(z[i] >= s.lo_m - 1e-9 && z[i] <= s.hi_m + 1e-9, "{case} {i}");
            }
            for i in 0..n - 1 {
                assert!(slopes[i] >= 0.5);
                assert!(
                    (z[i + 1] - z[i]).abs() <= slopes[i] * 5.0 + 1e-9,
                    "{case} {i}"
                );
            }
            if let Some(a) = start {
                assert_eq!(z[0], a);
            }
            if let Some(b) = end {
                assert_eq!(z[n - 1], b);
            }
        }
    }

    #[test]
    fn fixed_ends_are_kept() {
        let t = TaskTerrain::load(&TerrainSpec::Flat, 2000.0, Path::new(".")).unwrap();
        let path = [Point2::new(0.0, 0.0), Point2::new(200.0, 0.0)];
        let flight_band = Window {
            min_agl_m: 51.0,
            max_agl_m: 99.0,
            target_agl_m: 75.0,
        };
        let samples = sample_path(&path, &t, flight_band);
        let (z, _) = heights(&samples, Some(60.0), Some(95.0), 0.5);
        assert_eq!((z[0], z[z.len() - 1]), (60.0, 95.0));
        assert!(
            z.windows(2)
                .all(|w| (w[1] - w[0]).abs() <= 0.5 * SAMPLE_M + 1e-9)
        );
    }
}
