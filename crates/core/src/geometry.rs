//! The geometry's types, on nalgebra, in the task space's local frame unless a name says
//! otherwise: x east, y north, z up, metres, with the origin at the task space's south-west
//! corner on the vertical datum (z is elevation above mean sea level, not above the ground).
//!
//! Points are where something is (`Point3`: a UAV, the base station, a detection plot's centre);
//! vectors are differences and rates (`Vector3`: a velocity, an acceleration, a normal, a ray's
//! direction). Horizontal positions and offsets are `Point2` and `Vector2`. Frames other than
//! the local one (a DEM's CRS, longitude and latitude) are reached through `terrain::Georef`.

pub use nalgebra::distance;

pub type Point3 = nalgebra::Point3<f64>;
pub type Vector3 = nalgebra::Vector3<f64>;
pub type Point2 = nalgebra::Point2<f64>;
pub type Vector2 = nalgebra::Vector2<f64>;

/// Points along the four sides of a square of side `side`, as offsets from its south-west
/// corner: each side cut into `per_side` equal steps, both ends included (corners appear
/// twice). For probing where a square lies when a map bends its edges.
pub fn square_outline(side: f64, per_side: usize) -> impl Iterator<Item = Vector2> {
    (0..=per_side).flat_map(move |k| {
        let t = k as f64 / per_side as f64 * side;
        [(t, 0.0), (t, side), (0.0, t), (side, t)].map(|(x, y)| Vector2::new(x, y))
    })
}

/// The distance from `p` to the rectangle `[lo, hi]` (0 inside it): to a DP's square, a DEM
/// cell's.
pub fn distance_to_rect_m(p: Point2, lo: Point2, hi: Point2) -> f64 {
    let dx = (lo.x - p.x).max(p.x - hi.x).max(0.0);
    let dy = (lo.y - p.y).max(p.y - hi.y).max(0.0);
    dx.hypot(dy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_points_distance_to_a_rectangle_is_to_its_nearest_edge_or_corner() {
        let (lo, hi) = (Point2::new(0.0, 0.0), Point2::new(10.0, 20.0));
        assert_eq!(distance_to_rect_m(Point2::new(5.0, 5.0), lo, hi), 0.0);
        assert_eq!(distance_to_rect_m(Point2::new(13.0, 5.0), lo, hi), 3.0);
        assert_eq!(distance_to_rect_m(Point2::new(5.0, -4.0), lo, hi), 4.0);
        assert_eq!(distance_to_rect_m(Point2::new(13.0, 24.0), lo, hi), 5.0);
    }

    #[test]
    fn a_square_outline_walks_every_side_and_reaches_every_corner() {
        let points: Vec<Vector2> = square_outline(10.0, 4).collect();
        assert_eq!(points.len(), 20);
        for p in &points {
            let on_side = [p.x, p.y].iter().any(|&c| c == 0.0 || c == 10.0);
            assert!(on_side && (0.0..=10.0).contains(&p.x) && (0.0..=10.0).contains(&p.y));
        }
        for corner in [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0), (10.0, 10.0)] {
            assert!(
                points.contains(&Vector2::new(corner.0, corner.1)),
                "{corner:?}"
            );
        }
        assert!(points.contains(&Vector2::new(2.5, 10.0)));
    }
}
