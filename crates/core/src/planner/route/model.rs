//! The simulator's rules as the route planner counts them, in steps: a DP is detected on a
//! detection step with the UAV over its centre; flight at the horizontal limit on the larger
//! component (so a neighbour, diagonal too, is one cycle away), round the no-fly zones' keep-outs;
//! the climb from a pad; a sortie ends when the battery, less the reserve and the way home, is
//! spent, and costs the way to the pad and back, the landing, the swap and the climb; with
//! takeoff sites the mission ends when the last UAV has landed.

use crate::geometry::{Point2, Vector3};
use crate::sim::Env;
use crate::sim::plots::PlotGrid;
use crate::sim::sortie::Phase;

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

    /// Steps a sortie's energy lasts while surveying, from `joules`, keeping what flying
    /// `home_steps` steps home takes (the simulator turns home with a tenth to spare).
    fn sortie_steps(&self, joules: f64, home_steps: u64) -> u64 {
        if self.survey_w <= 0.0 {
            return u64::MAX / 4;
        }
        let home_j = 1.1 * self.survey_w * self.step_s * home_steps as f64;
        ((joules - home_j) / (self.survey_w * self.step_s))
            .max(0.0)
            .floor() as u64
    }

    /// When vehicle `v` has flown a route (first arriving over its first DP at `arrive`, then
    /// `route_cycles` cycles to its last) and, with a pad, landed: the step, with the battery
    /// swaps its energy forces on the way. `at(c)` names the route's DP `c` cycles after its
    /// first (in the caller's terms), `pad_steps` the flight between such a DP and the pad.
    pub fn finish_step<P: Copy>(
        &self,
        v: &Vehicle,
        arrive: u64,
        last: P,
        route_cycles: u64,
        at: impl Fn(u64) -> P,
        pad_steps: impl Fn(P) -> u64,
    ) -> u64 {
        let mut finish = arrive.saturating_add(route_cycles * self.every);
        if v.pad_m.is_none() {
            return finish;
        }
        // Each sortie lasts what its battery gives; then home, a swap, and back.
        let mut launched = v.ready_step;
        let mut joules = v.first_sortie_j;
        let mut done_cycles = 0u64;
        let mut start = arrive;
        for _ in 0..64 {
            let guess = pad_steps(at(done_cycles)) + self.landing_steps;
            let ends = launched.saturating_add(self.sortie_steps(joules, guess));
            if finish <= ends {
                break;
            }
            // The cycles flown of the route when it turns home.
            let flown = (ends.saturating_sub(start) / self.every).min(route_cycles - done_cycles);
            let c = done_cycles + flown;
            let plot = at(c);
            let flight = pad_steps(plot);
            let leave = start + flown * self.every;
            let relaunch = leave + flight + self.landing_steps + self.swap_steps;
            let resume = self.detection_step_from(relaunch + self.climb_steps + flight);
            finish = resume + (route_cycles - c) * self.every;
            launched = relaunch;
            joules = self.usable_j;
            done_cycles = c;
            start = resume;
            if self.sortie_steps(joules, flight + self.landing_steps) == 0 {
                return u64::MAX / 4;
            }
        }
        finish.saturating_add(pad_steps(last) + self.landing_steps)
    }

    /// Flight steps between `plot`'s centre and vehicle `v`'s pad (0 without one).
    pub fn pad_flight_steps(&self, v: &Vehicle, plot: [usize; 2]) -> u64 {
        match v.pad_m {
            Some(pad) => self.flight_steps(self.path_m(self.plots.centre_m(plot), pad)),
            None => 0,
        }
    }
}
