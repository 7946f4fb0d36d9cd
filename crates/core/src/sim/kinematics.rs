//! Kinematics and constraints (SPEC 3, Eq. 32b-32h): velocity from the action, the move, and the
//! clamp back into the task space R^3 (the horizontal box and the flight band above the ground).

use crate::geometry::{Point3, Vector3};
use crate::scenario::FlightSection;
use crate::terrain::TaskTerrain;

/// The result of one move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    pub position_m: Point3,
    /// The velocity actually flown: (new - old) / t_step, after clamping.
    pub velocity_mps: Vector3,
    /// The commanded move would have left R^3 and was clamped back (the fly-out penalty).
    pub clamped: bool,
}

/// v = (v_h a_x, v_h a_y, v_v a_z) with each action component clipped to [-1, 1]; a NaN action
/// component counts as 0.
pub fn commanded_velocity(flight: &FlightSection, action: [f64; 3]) -> Vector3 {
    let a = action.map(|c| if c.is_nan() { 0.0 } else { c.clamp(-1.0, 1.0) });
    Vector3::new(
        flight.max_speed_horizontal_mps * a[0],
        flight.max_speed_horizontal_mps * a[1],
        flight.max_speed_vertical_mps * a[2],
    )
}

/// Moves a UAV for one step and clamps the result into R^3.
pub fn advance(
    terrain: &TaskTerrain,
    flight: &FlightSection,
    position_m: Point3,
    action: [f64; 3],
    step_s: f64,
) -> Move {
    let wanted = position_m + commanded_velocity(flight, action) * step_s;
    let size = terrain.size_m;
    let x = wanted.x.clamp(0.0, size);
    let y = wanted.y.clamp(0.0, size);
    let ground = terrain.elevation_m(x, y);
    let (lowest, highest) = flight.band().over(ground);
    let z = wanted.z.clamp(lowest, highest);
    let position = Point3::new(x, y, z);
    Move {
        position_m: position,
        velocity_mps: (position - position_m) / step_s,
        clamped: position != wanted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn flat() -> TaskTerrain {
        TaskTerrain::load(&crate::terrain::TerrainSpec::Flat, 2000.0, Path::new(".")).unwrap()
    }

    #[test]
    fn actions_scale_to_the_velocity_limits() {
        let f = FlightSection::default();
        assert_eq!(
            commanded_velocity(&f, [1.0, -0.5, 1.0]),
            Vector3::new(10.0, -5.0, 5.0)
        );
        assert_eq!(
            commanded_velocity(&f, [3.0, -7.0, f64::NAN]),
            Vector3::new(10.0, -10.0, 0.0)
        );
    }

    #[test]
    fn a_move_inside_r3_is_not_clamped() {
        let m = advance(
            &flat(),
            &FlightSection::default(),
            Point3::new(100.0, 100.0, 75.0),
            [1.0, 0.5, -0.2],
            1.0,
        );
        assert_eq!(m.position_m, Point3::new(110.0, 105.0, 74.0));
        assert_eq!(m.velocity_mps, Vector3::new(10.0, 5.0, -1.0));
        assert!(!m.clamped);
    }

    #[test]
    fn leaving_the_box_or_the_band_is_clamped_and_flagged() {
        let t = flat();
        let f = FlightSection::default();
        let m = advance(
            &t,
            &f,
            Point3::new(5.0, 1995.0, 75.0),
            [-1.0, 1.0, 0.0],
            1.0,
        );
        assert_eq!(m.position_m, Point3::new(0.0, 2000.0, 75.0));
        assert!(m.clamped);
        assert_eq!(m.velocity_mps, Vector3::new(-5.0, 5.0, 0.0));
        let m = advance(
            &t,
            &f,
            Point3::new(500.0, 500.0, 52.0),
            [0.0, 0.0, -1.0],
            1.0,
        );
        assert_eq!(m.position_m[2], 50.0);
        assert!(m.clamped);
        let m = advance(
            &t,
            &f,
            Point3::new(500.0, 500.0, 99.0),
            [0.0, 0.0, 1.0],
            1.0,
        );
        assert_eq!(m.position_m[2], 100.0);
        assert!(m.clamped);
    }

    #[test]
    fn the_band_follows_the_ground_at_the_new_position() {
        let t = TaskTerrain::load(
            &crate::terrain::TerrainSpec::Plane { slope_deg: 45.0 },
            2000.0,
            Path::new("."),
        )
        .unwrap();
        // Flying level 10 m up a 45 degree slope loses 10 m of height: 55 -> 45 is below the band.
        let m = advance(
            &t,
            &FlightSection::default(),
            Point3::new(100.0, 0.0, 155.0),
            [1.0, 0.0, 0.0],
            1.0,
        );
        assert!((m.position_m[2] - 160.0).abs() < 1e-3, "{:?}", m.position_m);
        assert!(m.clamped);
    }
}
