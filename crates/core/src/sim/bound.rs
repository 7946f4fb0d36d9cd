//! A lower bound on a mission's completion time that no pilot can beat (issue 34): what the
//! simulator's own rules allow at best, from the state an episode starts in.
//!
//! Why it is a bound, rule by rule of `Env::step`:
//! - Coverage M_V is the sum of M(DP) over the N surveyed DPs over N; the mission needs
//!   `M_th * N` of it. A detection raises the sum by at most 1 (a quality is a fraction of the
//!   DP's cells), so at least `K = ceil(M_th * N)` detections are needed.
//! - A UAV detects only at detection steps (every `t_d / t_step` steps), only while it is
//!   active and surveying, and only over a surveyed DP: at most one detection per UAV per
//!   cycle.
//! - Its first detection cannot come before it is over a surveyed DP: the Chebyshev distance
//!   from its start (or its pad) to the nearest surveyed DP at the horizontal speed limit
//!   (each component is limited on its own), after the climb from its pad at the vertical
//!   limit.
//! - A UAV lost at `t` detects nothing from the step it is lost in.
//! - A battery holds `B`; every step draws at least `(P_cmp + P_comm) t_step` (flight power is
//!   floored at 0), so a UAV flies at most `B / (P_cmp + P_comm)` seconds without takeoff
//!   sites, and with them surveys at most `B (1 - reserve) / (P_cmp + P_comm)` seconds per
//!   sortie; between two sorties it flies at least to its pad and back, lands, waits `swap_s`
//!   and climbs.
//! - With takeoff sites the mission completes when the last UAV has landed: after the
//!   detection that reaches M_th, at least one UAV (the one that made it) flies from over a
//!   surveyed DP to its pad and comes down from the band's floor at the vertical limit.
//!
//! The bound is the first detection step at which the fleet's detection steps can add up to
//! `K`, plus that return. It is loose where batteries bind: a UAV's real draw is about three
//! times `P_cmp + P_comm`, but nothing in the models keeps a pilot from flying slower,
//! descending or hovering, so no larger floor is provable this cheaply.

use crate::geometry::Point2;
use crate::sim::Env;
use crate::sim::sortie::Phase;
use serde::Serialize;

/// Slack for floating-point rounding, kept on the bound's side (it only lowers the bound).
const EPS: f64 = 1e-6;

/// What the bound found for one episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompletionBound {
    /// The completion time no pilot can beat; None when the mission cannot be completed
    /// before `time.end_s` whatever the pilot does.
    pub bound_s: Option<f64>,
    /// Detections the coverage threshold needs at least.
    pub detections_needed: u64,
    /// Detections the fleet can make at most before `time.end_s` (every UAV at every cycle it
    /// can be over a surveyed DP).
    pub detections_possible: u64,
}

impl CompletionBound {
    /// completion / bound - 1: how far a flown completion time is above the bound.
    pub fn gap(&self, completion_s: f64) -> Option<f64> {
        self.bound_s
            .filter(|&b| b > 0.0)
            .map(|b| completion_s / b - 1.0)
    }

    /// Why the mission is impossible, in one line; None when it is possible.
    pub fn shortfall(&self, end_s: f64) -> Option<String> {
        self.bound_s.is_none().then(|| {
            format!(
                "the coverage threshold needs at least {} detections, and the fleet can make at \
                 most {} before time.end_s = {end_s} s (one per UAV per detection cycle over a \
                 surveyed DP, after the climb and the flight into the area, with the losses and \
                 battery swaps); raise time.end_s or the fleet, or lower the threshold",
                self.detections_needed, self.detections_possible
            )
        })
    }
}

/// Chebyshev distance from `p` to the closed square of DP `plot`.
fn chebyshev_to_plot_m(p: Point2, corner: Point2, side_m: f64) -> f64 {
    let dx = (corner.x - p.x).max(p.x - (corner.x + side_m)).max(0.0);
    let dy = (corner.y - p.y).max(p.y - (corner.y + side_m)).max(0.0);
    dx.max(dy)
}

/// The bound for the episode `env` is in, from its current step (an episode's start, or any
/// state a pilot flies on from: what is already covered counts).
pub fn completion_bound(env: &Env) -> CompletionBound {
    let mission = env.mission();
    let s = &mission.scenario;
    let plots = env.plot_grid();
    let side_m = plots.plot_size_m();
    let step_s = s.time.step_s;
    let every = env.detection_every().max(1);
    let end_step = env.end_step();
    let now = env.step_index();
    let surveyed = mission.surveyed_plots();
    let corners: Vec<Point2> = plots
        .plots()
        .filter(|&p| surveyed[plots.index(p)])
        .map(|p| plots.corner_m(p))
        .collect();
    let nearest_m = |p: Point2| {
        corners
            .iter()
            .map(|&c| chebyshev_to_plot_m(p, c, side_m))
            .fold(f64::INFINITY, f64::min)
    };
    let n = mission.surveyed_count() as f64;
    let covered = env.coverage() * n;
    let wanted = s.detection.coverage_threshold * n - covered;
    let needed = (wanted - 1e-3).ceil().max(0.0) as u64;
    let reach_m = s.flight.max_speed_horizontal_mps * step_s;
    let climb_m = s.flight.max_speed_vertical_mps * step_s;
    let steps_to = |m: f64, per_step: f64| {
        if m <= 0.0 || per_step <= 0.0 {
            0
        } else {
            ((m / per_step) - EPS).ceil().max(0.0) as u64
        }
    };
    let floor_w = env.energy_model().computation_w + env.energy_model().communication_w;
    let max_steps_on = |joules: f64| -> u64 {
        if floor_w <= 0.0 {
            u64::MAX / 4
        } else {
            (joules / (floor_w * step_s) + EPS).floor().max(0.0) as u64
        }
    };
    let band = s.flight.band();
    let landing_steps = steps_to(band.min_m, climb_m);
    let swap_steps = (s.fleet.swap_s / step_s).round() as u64;
    // Per UAV: the windows of steps in which it can detect, as [first, last] step ranges.
    let mut windows: Vec<Vec<(u64, u64)>> = Vec::new();
    let mut returns: Vec<u64> = Vec::new();
    for (i, u) in env.uavs().iter().enumerate() {
        if !u.active {
            continue;
        }
        let lost_step = s
            .fleet
            .failures
            .iter()
            .filter(|f| f.uav == i)
            .map(|f| ((f.at_s - 1e-9) / step_s).ceil().max(0.0) as u64)
            .min();
        // The last step it may detect in: before it is lost, and by the end.
        let last = lost_step
            .map_or(end_step, |l| l.saturating_sub(1))
            .min(end_step);
        let pad = mission.pads_m.get(i).copied();
        let to_area = steps_to(nearest_m(u.position_m.xy()), reach_m);
        let mut list = Vec::new();
        match pad {
            None => {
                // No swaps: it flies until its battery is empty.
                let flight_end = now + max_steps_on(u.battery_j);
                list.push((now + to_area, last.min(flight_end)));
            }
            Some(pad) => {
                let pad_to_area = steps_to(nearest_m(pad), reach_m);
                let climb_full = steps_to(band.mid_m(), climb_m);
                // The rest of the current sortie, from the phase it is in.
                let (start, spare_j) = match u.phase {
                    Phase::Climbing => (
                        now + steps_to(band.mid_m() - u.height_agl_m, climb_m) + to_area,
                        u.battery_j,
                    ),
                    Phase::Surveying => (now + to_area, u.battery_j),
                    // Going home: the next sortie starts after its landing and swap.
                    Phase::Returning | Phase::Landing => (
                        now + steps_to((u.position_m.xy() - pad).abs().max(), reach_m)
                            + landing_steps
                            + swap_steps
                            + climb_full
                            + pad_to_area,
                        s.energy.battery_j,
                    ),
                    Phase::Swapping { until_step } => (
                        until_step.max(now) + climb_full + pad_to_area,
                        s.energy.battery_j,
                    ),
                    Phase::Landed => (u64::MAX / 2, 0.0),
                };
                let reserve_j = s.fleet.battery_reserve * s.energy.battery_j;
                let first_len = max_steps_on((spare_j - reserve_j).max(0.0));
                let full_len = max_steps_on(s.energy.battery_j - reserve_j);
                let gap = 2 * pad_to_area + landing_steps + swap_steps + climb_full;
                let mut from = start;
                let mut len = first_len;
                while from <= last {
                    list.push((from, (from + len).min(last)));
                    from = from + len + gap + 1;
                    len = full_len;
                    if full_len == 0 {
                        break;
                    }
                }
                returns.push(pad_to_area + landing_steps);
            }
        }
        windows.push(list);
    }
    // Detection steps (multiples of `every`, after now) in [from, to] and at most `by`.
    let count = |from: u64, to: u64, by: u64| -> u64 {
        let lo = from.max(now + 1).max(every);
        let hi = to.min(by);
        if hi < lo {
            return 0;
        }
        hi / every - (lo - 1) / every
    };
    let capacity = |by: u64| -> u64 {
        windows
            .iter()
            .flatten()
            .map(|&(from, to)| count(from, to, by))
            .sum()
    };
    let back = if mission.pads_m.is_empty() {
        0
    } else {
        returns.iter().copied().min().unwrap_or(0)
    };
    let possible = capacity(end_step.saturating_sub(back));
    if needed == 0 {
        return CompletionBound {
            bound_s: Some(now as f64 * step_s),
            detections_needed: 0,
            detections_possible: possible,
        };
    }
    // The first detection step by which the fleet can have made `needed` detections.
    let mut bound = None;
    let first = (now / every + 1) * every;
    let mut k = first;
    while k + back <= end_step {
        if capacity(k) >= needed {
            bound = Some(k + back);
            break;
        }
        k += every;
    }
    CompletionBound {
        bound_s: bound.map(|b| b as f64 * step_s),
        detections_needed: needed,
        detections_possible: possible,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::{PlannerKind, fly};
    use crate::scenario::Scenario;
    use crate::sim::Mission;
    use std::path::Path;
    use std::sync::Arc;

    fn env_of(s: Scenario, seed: u64) -> Env {
        Env::with_seed(Arc::new(Mission::new(s, Path::new(".")).unwrap()), seed)
    }

    #[test]
    fn the_paper_square_needs_85_cycles_of_4_uavs() {
        // SPEC 12's analytic bound: ceil(0.85 * 400 / 4) = 85 cycles, 850 s, when every UAV
        // starts over the task space.
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        let b = completion_bound(&env_of(s.clone(), 3));
        assert_eq!(b.detections_needed, 340);
        assert_eq!(b.bound_s, Some(850.0));
        s.fleet.uavs = 10;
        assert_eq!(completion_bound(&env_of(s, 3)).bound_s, Some(340.0));
    }

    #[test]
    fn a_lost_uav_and_a_short_end_raise_or_void_the_bound() {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.failures = vec![crate::scenario::Failure {
            uav: 0,
            at_s: 300.0,
        }];
        // UAV 0 detects 29 times (10 ... 290 s); the other three share 311: 104 cycles.
        assert_eq!(
            completion_bound(&env_of(s.clone(), 3)).bound_s,
            Some(1040.0)
        );
        s.fleet.failures.clear();
        s.time.end_s = 800.0;
        let b = completion_bound(&env_of(s, 3));
        assert_eq!(b.bound_s, None);
        assert_eq!(b.detections_possible, 320);
        assert!(
            b.shortfall(800.0)
                .unwrap()
                .contains("at least 340 detections")
        );
    }

    /// Flies `s` from `seed` with `kind`; panics if its completion time is below the bound.
    fn check(s: &Scenario, base: &Path, kind: PlannerKind, seed: u64) {
        let mission = Arc::new(Mission::new(s.clone(), base).unwrap());
        let mut env = Env::with_seed(mission, seed);
        let b = completion_bound(&env);
        fly(&mut env, kind.pilot(seed).as_mut(), |_| {});
        if let Some(t) = env.completion_time_s() {
            let b = b.bound_s.unwrap_or(f64::INFINITY);
            assert!(
                t >= b,
                "{kind} on {} ({} UAVs, seed {seed}): {t} < {b}",
                s.terrain.source,
                s.fleet.uavs
            );
        }
    }

    #[test]
    fn no_pilot_beats_the_bound_on_random_missions() {
        // The rule: every flown completion time is at or above the bound of its episode, over
        // random missions: squares of real terrain with fleets of 1 to 15 and losses, and a
        // survey area with a no-fly zone, takeoff sites and sorties, with fleets and losses.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(34);
        for case in 0..6 {
            let mut s = Scenario::default();
            s.terrain.source = format!("fuji:{}", rng.random_range(0..10));
            s.fleet.uavs = [1, 3, 4, 7, 15][case % 5];
            if case % 2 == 1 {
                s.fleet.failures = vec![crate::scenario::Failure {
                    uav: rng.random_range(0..s.fleet.uavs),
                    at_s: rng.random_range(50.0..600.0),
                }];
            }
            if s.fleet.uavs == 1 {
                s.time.end_s = 5000.0;
            }
            let seed = rng.random_range(0..1000);
            for kind in [
                PlannerKind::Lawnmower,
                PlannerKind::Frontier,
                PlannerKind::Route,
            ] {
                check(&s, Path::new("."), kind, seed);
            }
        }
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let survey = Scenario::load(&dir.join("survey-fuji.toml")).unwrap();
        for (uavs, lost) in [(2, None), (6, Some(400.0))] {
            let mut s = survey.clone();
            s.fleet.uavs = uavs;
            s.time.end_s = 9000.0;
            if let Some(at_s) = lost {
                s.fleet.failures = vec![crate::scenario::Failure { uav: 1, at_s }];
            }
            for kind in [PlannerKind::Lawnmower, PlannerKind::Frontier] {
                check(&s, &dir, kind, 3);
            }
        }
    }
}
