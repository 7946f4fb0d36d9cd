//! The simulator's rules as the route planner counts them, in steps: a DP is detected on a
//! detection step with the UAV over its centre; flight at the horizontal limit on the larger
//! component (so a neighbour, diagonal too, is one cycle away), round the no-fly zones' keep-outs;
//! the climb from a pad; a sortie ends when the battery, less the reserve and the way home, is
//! spent, and costs the way to the pad and back, the landing, the swap and the climb; with
//! takeoff sites the mission ends when the last UAV has landed.

use crate::geometry::{Point2, Point3, Vector3};
use crate::sim::Env;
use crate::sim::plots::PlotGrid;
use crate::sim::sortie::{Home, Phase};

/// The share of a battery's usable energy the planner plans a sortie with: the surveying
/// power it counts is a mean, and a return the battery forces comes from wherever the UAV is.
const ENERGY_SHARE: f64 = 0.95;

/// Where one UAV starts the planned part of its mission from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    pub uav: usize,
    /// Where it flies horizontally from.
    pub from_m: Point2,
    /// The step from which it can fly from there, surveying.
    pub ready_step: u64,
    /// The energy it can survey with before its first return, joules (above the reserve).
    pub first_sortie_j: f64,
    pub pad_m: Option<Point2>,
}

/// The counts the planner plans with, for one mission and state.
#[derive(Debug, Clone)]
pub struct Model<'a> {
    pub env: &'a Env,
    pub plots: PlotGrid,
    pub now: u64,
    pub every: u64,
    reach_m: f64,
    /// Power while surveying, W: at the horizontal limit on level ground unless a flight of
    /// this mission measured it ([`Model::with_survey_power_w`]).
    survey_w: f64,
    step_s: f64,
    /// A full battery above the reserve, joules.
    usable_j: f64,
    landing_steps: u64,
    climb_steps: u64,
    swap_steps: u64,
    pub vehicles: Vec<Vehicle>,
}

impl<'a> Model<'a> {
    /// The model of `env` now, for the UAVs of `fleet`.
    pub fn new(env: &'a Env, fleet: &[usize]) -> Model<'a> {
        let s = env.scenario();
        let f = &s.flight;
        let step_s = s.time.step_s;
        let climb_m = f.max_speed_vertical_mps * step_s;
        let steps = |m: f64| (m / climb_m - 1e-9).ceil().max(0.0) as u64;
        let band = f.band();
        let cruise_w = env.energy_model().step_energy_j(
            Vector3::new(f.max_speed_horizontal_mps, 0.0, 0.0),
            Vector3::zeros(),
            1.0,
        );
        let reserve_j = s.fleet.battery_reserve * s.energy.battery_j;
        let usable_j = s.energy.battery_j - reserve_j;
        let landing_steps = steps(band.mid_m());
        let climb_steps = steps(band.mid_m());
        let swap_steps = (s.fleet.swap_s / step_s).round() as u64;
        let now = env.step_index();
        let mission = env.mission();
        let vehicles = fleet
            .iter()
            .map(|&i| {
                let u = &env.uavs()[i];
                let pad_m = mission.pads_m.get(i).copied();
                let home_m = pad_m.unwrap_or(u.position_m.xy());
                let here = u.position_m.xy();
                let spare_j = u.battery_j - reserve_j;
                let (from_m, ready_step, first_sortie_j) = match u.phase {
                    Phase::Surveying => (here, now, spare_j),
                    Phase::Climbing => (here, now + steps(band.mid_m() - u.height_agl_m), spare_j),
                    Phase::Returning | Phase::Landing => {
                        let back =
                            (here - home_m).abs().max() / (f.max_speed_horizontal_mps * step_s);
                        let back = back.ceil() as u64;
                        (
                            home_m,
                            now + back + landing_steps + swap_steps + climb_steps,
                            usable_j,
                        )
                    }
                    Phase::Swapping { until_step } => {
                        (home_m, until_step.max(now) + climb_steps, usable_j)
                    }
                    Phase::Landed => (home_m, u64::MAX / 4, 0.0),
                };
                Vehicle {
                    uav: i,
                    from_m,
                    ready_step,
                    first_sortie_j,
                    pad_m,
                }
            })
            .collect();
        Model {
            env,
            plots: env.plot_grid(),
            now,
            every: env.detection_every().max(1),
            reach_m: f.max_speed_horizontal_mps * step_s,
            survey_w: cruise_w,
            step_s,
            usable_j,
            landing_steps,
            climb_steps,
            swap_steps,
            vehicles,
        }
    }

    /// The same model with the power a UAV draws while surveying as a flight measured it.
    pub fn with_survey_power_w(mut self, watts: f64) -> Model<'a> {
        if watts.is_finite() && watts > 0.0 {
            self.survey_w = watts;
        }
        self
    }

    /// Chebyshev metres from `a` to `b` round the keep-outs.
    pub fn path_m(&self, a: Point2, b: Point2) -> f64 {
        self.env
            .mission()
            .area
            .airspace
            .along_path(a, b, |p, q| (q - p).abs().max())
    }

    /// Steps to fly `m` Chebyshev metres at the horizontal limit.
    pub fn flight_steps(&self, m: f64) -> u64 {
        if !m.is_finite() {
            return u64::MAX / 4;
        }
        (m / self.reach_m - 1e-9).ceil().max(0.0) as u64
    }

    /// Cycles between two DPs' centres (at least one: a DP a cycle).
    pub fn cycles_between(&self, a: [usize; 2], b: [usize; 2]) -> u64 {
        let steps = self.flight_steps(self.path_m(self.plots.centre_m(a), self.plots.centre_m(b)));
        steps.div_ceil(self.every).max(1)
    }

    /// The first detection step at or after `step` (and after now).
    pub fn detection_step_from(&self, step: u64) -> u64 {
        step.max(self.now + 1).div_ceil(self.every) * self.every
    }

    /// The detection step vehicle `v` can be over `plot`'s centre at, first.
    pub fn arrival_step(&self, v: &Vehicle, plot: [usize; 2]) -> u64 {
        let m = self.path_m(v.from_m, self.plots.centre_m(plot));
        self.detection_step_from(v.ready_step.saturating_add(self.flight_steps(m)))
    }

    /// Joules a UAV over `plot`'s centre needs to get to vehicle `v`'s pad and land, as the
    /// simulator counts it when it decides a return is due (with the one more step at full
    /// speed it keeps); 0 without a pad.
    pub fn home_j(&self, v: &Vehicle, plot: [usize; 2]) -> f64 {
        let Some(pad) = v.pad_m else {
            return 0.0;
        };
        let limits = self.env.sortie_limits();
        let energy = self.env.energy_model();
        let home = Home {
            pad,
            airspace: &self.env.mission().area.airspace,
        };
        let centre = self.plots.centre_m(plot);
        let mid_m = limits.band.mid_m();
        home.energy_j(
            energy,
            limits,
            Point3::new(centre.x, centre.y, mid_m),
            mid_m,
        ) + Home::step_kept_j(energy, limits)
    }

    /// When vehicle `v` has flown a route (first arriving over its first DP at `arrive`, then
    /// `route_cycles` cycles to its last) and, with a pad, landed: the step, with the battery
    /// swaps its energy forces on the way. `at(c)` names the route's DP `c` cycles after its
    /// first (in the caller's terms), `pad_steps` the flight between such a DP and the pad,
    /// `home_j` the energy to get home from it ([`Model::home_j`]); `on_cut(c)` hears where
    /// each sortie ends (cycles after the first DP, the DP `at(c)` the last of the sortie).
    /// A sortie's energy is counted at the surveying power from its launch, and it ends at
    /// the latest where what is left (less a twentieth to spare) still takes the UAV home:
    /// the simulator's own return rule, which would otherwise turn it home first, from
    /// wherever it is.
    #[allow(clippy::too_many_arguments)]
    pub fn finish_step<P: Copy>(
        &self,
        v: &Vehicle,
        arrive: u64,
        last: P,
        route_cycles: u64,
        at: impl Fn(u64) -> P,
        pad_steps: impl Fn(P) -> u64,
        home_j: impl Fn(P) -> f64,
        mut on_cut: impl FnMut(u64),
    ) -> u64 {
        let mut finish = arrive.saturating_add(route_cycles * self.every);
        if v.pad_m.is_none() {
            return finish;
        }
        if self.survey_w <= 0.0 {
            return finish.saturating_add(pad_steps(last) + self.landing_steps);
        }
        let step_j = self.survey_w * self.step_s;
        let mut launched = v.ready_step;
        let mut joules = v.first_sortie_j;
        let mut done = 0u64;
        let mut start = arrive;
        for _ in 0..64 {
            // Whether this battery flies the route to cycle `c` (its DP `p`) and still gets
            // home.
            let spent_j = |c: u64| step_j * (start + (c - done) * self.every - launched) as f64;
            let fits = |c: u64, p: P| spent_j(c) + home_j(p) <= ENERGY_SHARE * joules;
            if fits(route_cycles, last) {
                break;
            }
            let upper = ((ENERGY_SHARE * joules / step_j) as u64)
                .saturating_sub(start.saturating_sub(launched))
                / self.every;
            let mut most = upper.min(route_cycles - done);
            // Back off by what is missing: a cycle less saves its surveying energy and
            // changes the way home by about as much.
            while most > 0 {
                let over_j = spent_j(done + most) + home_j(at(done + most)) - ENERGY_SHARE * joules;
                if over_j <= 0.0 {
                    break;
                }
                let back = (over_j / (2.0 * step_j * self.every as f64)).ceil() as u64;
                most = most.saturating_sub(back.max(1));
            }
            if most == 0 {
                return u64::MAX / 4;
            }
            // What a cut at cycle `c` gives: whether this battery gets home from there, whether
            // a full battery flies the rest (the climb, out, the rest and home), and the
            // flight home.
            let cut_at = |c: u64| {
                let p = at(c);
                let pad = pad_steps(p);
                let steps = self.climb_steps + pad + (route_cycles - c) * self.every;
                let rest = step_j * steps as f64 + home_j(last) <= ENERGY_SHARE * self.usable_j;
                Cut {
                    fits: fits(c, p),
                    rest_fits: rest,
                    pad_steps: pad,
                }
            };
            let c = sortie_cut(done, most, cut_at);
            on_cut(c);
            let flight = pad_steps(at(c));
            let leave = start + (c - done) * self.every;
            let relaunch = leave + flight + self.landing_steps + self.swap_steps;
            let resume = self.detection_step_from(relaunch + self.climb_steps + flight);
            finish = resume + (route_cycles - c) * self.every;
            launched = relaunch;
            joules = self.usable_j;
            done = c;
            start = resume;
        }
        finish.saturating_add(pad_steps(last) + self.landing_steps)
    }

    /// The mean of the fleet's pads (they stand in a row, or at their sites); None without.
    pub fn pads_centre_m(&self) -> Option<Point2> {
        let pads: Vec<Point2> = self.vehicles.iter().filter_map(|v| v.pad_m).collect();
        if pads.is_empty() {
            return None;
        }
        let n = pads.len() as f64;
        let (x, y) = pads.iter().fold((0.0, 0.0), |(x, y), p| (x + p.x, y + p.y));
        Some(Point2::new(x / n, y / n))
    }

    /// Flight steps between `plot`'s centre and vehicle `v`'s pad (0 without one).
    pub fn pad_flight_steps(&self, v: &Vehicle, plot: [usize; 2]) -> u64 {
        match v.pad_m {
            Some(pad) => self.flight_steps(self.path_m(self.plots.centre_m(plot), pad)),
            None => 0,
        }
    }
}

/// A sortie's end at one DP of its route, as [`sortie_cut`] weighs it.
struct Cut {
    /// The battery gets the UAV home from there.
    fits: bool,
    /// One more battery flies the rest of the route.
    rest_fits: bool,
    /// The flight home, steps (the way home and back is the sortie's cost).
    pad_steps: u64,
}

/// Where a sortie that has flown its route to cycle `done` and can fly on to `done + most`
/// ends: at the DP nearest the pad among those it fits to and from which one more battery
/// flies the rest; where none is, among the last quarter of what this battery flies (fewer
/// DPs would call for more sorties). Ties go to the later DP.
fn sortie_cut(done: u64, most: u64, cut_at: impl Fn(u64) -> Cut) -> u64 {
    let last = done + most;
    let stride = (most / 16).max(1);
    let scan = |lowest: u64, need_rest: bool| {
        let mut best: Option<(u64, u64)> = None;
        let mut c = last;
        loop {
            let cut = cut_at(c);
            if cut.fits && (!need_rest || cut.rest_fits) {
                let pad = cut.pad_steps;
                if best.is_none_or(|(_, b)| pad < b) {
                    best = Some((c, pad));
                }
            }
            if c < lowest + stride {
                break;
            }
            c -= stride;
        }
        best.map(|(c, _)| c)
    };
    scan(done + 1, true)
        .or_else(|| scan(last - most / 4, false))
        .unwrap_or(last)
}
