//! From a learned policy's decisions to the simulator's per-step actions (the scenario's
//! `[control]` section). Every learner and every pilot that flies a learned policy goes through
//! this one mapping, so a policy flies as it was trained.
//!
//! - `decision_steps`: a decision is taken every that many steps and held in between.
//! - `vertical = "velocity"` (the paper): the decision is the action, a_z the vertical velocity.
//! - `vertical = "height"` (beyond the paper): a_z picks a height above ground in the flight
//!   band, and an autopilot holds it: each step it sets the vertical velocity that puts the UAV
//!   at that height over the ground it is moving to, within the vertical speed limit; it keeps
//!   the UAV inside the task space (a geofence), and where the ground rises or falls faster than
//!   the vertical limit allows it slows the horizontal move until the step stays in the band.

use crate::scenario::{ControlSection, VerticalControl};
use crate::sim::Env;

/// Share of the half band kept free at either edge by the height target.
const HEIGHT_TARGET_MARGIN: f64 = 0.1;
/// Times the autopilot halves a horizontal move that the band cannot follow, before it holds
/// its horizontal position for the step.
const SLOWDOWNS: usize = 4;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controller {
    section: ControlSection,
}

impl Controller {
    pub fn new(section: ControlSection) -> Controller {
        Controller { section }
    }

    pub fn section(&self) -> ControlSection {
        self.section
    }

    pub fn decision_steps(&self) -> u64 {
        self.section.decision_steps as u64
    }

    /// Whether a new decision is due before the env's next step.
    pub fn decides_now(&self, env: &Env) -> bool {
        env.step_index().is_multiple_of(self.decision_steps())
    }

    /// The actions for the next step, one per UAV, from the decisions in force.
    pub fn actions(&self, env: &Env, decisions: &[[f64; 3]], out: &mut [[f64; 3]]) {
        for (i, (d, a)) in decisions.iter().zip(out.iter_mut()).enumerate() {
            *a = self.action(env, i, *d);
        }
    }

    pub fn action(&self, env: &Env, uav: usize, decision: [f64; 3]) -> [f64; 3] {
        let d = decision.map(|c| if c.is_nan() { 0.0 } else { c.clamp(-1.0, 1.0) });
        match self.section.vertical {
            VerticalControl::Velocity => d,
            VerticalControl::Height => height_autopilot(env, uav, d),
        }
    }
}

fn height_autopilot(env: &Env, uav: usize, d: [f64; 3]) -> [f64; 3] {
    let s = env.scenario();
    let f = &s.flight;
    let dt = s.time.step_s;
    let size = s.terrain.size_m;
    let p = env.uavs()[uav].position_m;
    let half_band = (f.band_max_m - f.band_min_m) / 2.0;
    let target_agl_m = f.band_min_m + half_band + d[2] * half_band * (1.0 - HEIGHT_TARGET_MARGIN);
    let reach_m = f.max_speed_horizontal_mps * dt;
    let climb_m = f.max_speed_vertical_mps * dt;
    // The geofence: the commanded move, stopped at the task space's edges.
    let wanted = [0, 1].map(|c| (p[c] + d[c] * reach_m).clamp(0.0, size) - p[c]);
    let mut scale = 1.0;
    for attempt in 0..=SLOWDOWNS {
        if attempt == SLOWDOWNS {
            scale = 0.0;
        }
        let (x, y) = (p[0] + wanted[0] * scale, p[1] + wanted[1] * scale);
        let ground = env.terrain().elevation_m(x, y);
        let dz = (ground + target_agl_m - p[2]).clamp(-climb_m, climb_m);
        let agl = p[2] + dz - ground;
        if (f.band_min_m..=f.band_max_m).contains(&agl) || scale == 0.0 {
            return [
                wanted[0] * scale / reach_m,
                wanted[1] * scale / reach_m,
                dz / climb_m,
            ];
        }
        scale /= 2.0;
    }
    unreachable!("the last attempt always returns")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Mission, Scenario};
    use std::path::Path;
    use std::sync::Arc;

    fn env(source: &str, start: [f64; 3]) -> Env {
        let mut s = Scenario::default();
        s.terrain.source = source.into();
        s.fleet.uavs = 1;
        s.fleet.starts = vec![start.to_vec()];
        Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()))
    }

    fn height_control() -> Controller {
        Controller::new(ControlSection {
            decision_steps: 10,
            vertical: VerticalControl::Height,
        })
    }

    #[test]
    fn velocity_control_passes_the_decision_through() {
        let e = env("flat", [500.0, 500.0, 75.0]);
        let c = Controller::new(ControlSection::default());
        assert_eq!(c.action(&e, 0, [0.5, -2.0, 0.3]), [0.5, -1.0, 0.3]);
        assert!(c.decides_now(&e));
    }

    #[test]
    fn the_height_autopilot_climbs_to_its_target_and_holds_it() {
        let mut e = env("flat", [500.0, 500.0, 75.0]);
        let c = height_control();
        // a_z = 1 asks for the band's top less the margin: 75 + 22.5 = 97.5 m.
        for _ in 0..10 {
            let a = c.action(&e, 0, [1.0, 0.0, 1.0]);
            e.step(&[a]).unwrap();
        }
        assert!((e.uavs()[0].height_agl_m - 97.5).abs() < 1e-9);
        assert!((e.uavs()[0].position_m[0] - 600.0).abs() < 1e-9);
        assert_eq!(e.metrics().flyouts, 0);
    }

    #[test]
    fn the_height_autopilot_follows_a_slope_and_geofences_the_edges() {
        // Flying east up a 20 degree slope at 10 m/s needs 3.6 m/s of climb: within the limit.
        let mut e = env("plane:20", [100.0, 1500.0, 75.0]);
        let c = height_control();
        for _ in 0..100 {
            let a = c.action(&e, 0, [1.0, 1.0, 0.0]);
            e.step(&[a]).unwrap();
        }
        let u = e.uavs()[0];
        assert!((u.height_agl_m - 75.0).abs() < 1.0, "{u:?}");
        // North stopped at the edge after 500 m; the rest the geofence refused.
        assert_eq!(u.position_m[1], 2000.0);
        assert_eq!(e.metrics().flyouts, 0);
    }

    #[test]
    fn the_height_autopilot_slows_where_the_ground_is_too_steep() {
        // 40 degrees: 10 m/s along x needs 8.4 m/s of climb; the limit is 5 m/s.
        let mut e = env("plane:40", [100.0, 1000.0, 60.0]);
        let c = height_control();
        for _ in 0..60 {
            let a = c.action(&e, 0, [1.0, 0.0, -1.0]);
            e.step(&[a]).unwrap();
        }
        assert_eq!(e.metrics().flyouts, 0);
        let x = e.uavs()[0].position_m[0];
        assert!(x > 200.0 && x < 100.0 + 600.0 * 0.9, "{x}");
    }
}
