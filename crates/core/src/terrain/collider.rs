//! Line of sight against the terrain, by ray casts on rapier3d's (parry's) heightfield shape.

use crate::geometry::{Point2, Point3, Vector2, Vector3};
use crate::terrain::heightfield::Heightfield;
use rapier3d::parry::math::Vector;
use rapier3d::parry::query::{Ray, RayCast};
use rapier3d::parry::shape::HeightField;
use rapier3d::parry::utils::Array2;

/// The terrain as a parry heightfield over the posts of a [`Heightfield`].
///
/// Parry's heightfield lies in its X-Z plane with Y up and is centred on its origin; local
/// terrain points (x east, y north, z up) map to `(x - centre_x, z, y - centre_y)`. Parry splits
/// each grid cell into two triangles, so between posts its surface differs from the bilinear one
/// the detection model uses by up to a quarter of the cell's twist (|z00 + z11 - z01 - z10| / 4):
/// a ray from near the ground must start above both.
#[derive(Clone)]
pub struct TerrainCollider {
    shape: HeightField,
    centre_m: Point2,
    origin_m: Point2,
    spacing_m: Vector2,
    cells: [usize; 2],
}

impl std::fmt::Debug for TerrainCollider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TerrainCollider")
            .field("centre_m", &self.centre_m)
            .finish_non_exhaustive()
    }
}

impl TerrainCollider {
    pub fn new(hf: &Heightfield) -> TerrainCollider {
        let (rows, cols) = (hf.rows(), hf.cols());
        // Parry's array is column-major with rows along Z (our y) and columns along X (our x).
        let mut data = Vec::with_capacity(rows * cols);
        for col in 0..cols {
            for row in 0..rows {
                data.push(hf.post(col, row));
            }
        }
        let spacing = hf.spacing_m();
        let size = Vector2::new((cols - 1) as f64, (rows - 1) as f64).component_mul(&spacing);
        let origin = hf.origin_m();
        let shape = HeightField::new(
            Array2::new(rows, cols, data),
            Vector::new(size.x as f32, 1.0, size.y as f32),
        );
        TerrainCollider {
            shape,
            centre_m: origin + size / 2.0,
            origin_m: origin,
            spacing_m: spacing,
            cells: [cols - 1, rows - 1],
        }
    }

    /// `a` moved off any post line it lies on, to the side the segment towards `b` goes.
    ///
    /// Parry's heightfield ray cast picks the first cell by rounding the origin down, then looks
    /// for the cell boundary ahead; from a point within rounding of a post line, going towards
    /// lower coordinates, it finds that boundary behind it and walks off along the other axis,
    /// missing whatever stands between a and b (a UAV at x = 1300 on a 20 m grid saw the base
    /// through a 300 m ridge that hid the UAV from the base). A thousandth of a cell sideways
    /// changes no line of sight and starts the walk in the right cell.
    fn off_post_lines(&self, a: Point3, b: Point3) -> Point3 {
        const ON_LINE_CELLS: f64 = 1e-4;
        const SHIFT_CELLS: f64 = 1e-3;
        let mut moved = a;
        for axis in 0..2 {
            let towards = b[axis] - a[axis];
            let cell = (a[axis] - self.origin_m[axis]) / self.spacing_m[axis];
            let line = cell.round();
            if towards != 0.0
                && (cell - line).abs() < ON_LINE_CELLS
                && (0.0..=self.cells[axis] as f64).contains(&line)
            {
                let shifted = line + SHIFT_CELLS * towards.signum();
                moved[axis] = self.origin_m[axis] + shifted * self.spacing_m[axis];
            }
        }
        moved
    }

    /// Parry's frame: centred on the heightfield, Y up.
    fn parry_from_local(&self, p: Point3) -> Vector {
        Vector::new(
            (p.x - self.centre_m.x) as f32,
            p.z as f32,
            (p.y - self.centre_m.y) as f32,
        )
    }

    /// True when the terrain blocks the straight segment from `a` to `b` (local metres).
    pub fn blocks(&self, a: Point3, b: Point3) -> bool {
        let origin = self.parry_from_local(self.off_post_lines(a, b));
        let dir = self.parry_from_local(b) - origin;
        if dir.length_squared() == 0.0 {
            return false;
        }
        // Time of impact is in units of the segment: a hit before 1 lies between a and b.
        const END_SLACK: f32 = 1e-5;
        self.shape
            .cast_local_ray(&Ray::new(origin, dir), 1.0 - END_SLACK, true)
            .is_some()
    }

    /// Where a ray from `origin` along `direction` first meets the terrain, within `max_m` of
    /// the origin (local metres); None when it meets nothing there (it leaves the collider's
    /// posts, or points away from the ground). Where a camera's image corners fall.
    pub fn cast(&self, origin: Point3, direction: Vector3, max_m: f64) -> Option<Point3> {
        let length = direction.norm();
        if length == 0.0 || !length.is_finite() || max_m <= 0.0 {
            return None;
        }
        let end = origin + direction * (max_m / length);
        let from = self.off_post_lines(origin, end);
        let start = self.parry_from_local(from);
        let dir = self.parry_from_local(end) - start;
        let toi = self
            .shape
            .cast_local_ray(&Ray::new(start, dir), 1.0, true)?;
        Some(from + (end - from) * toi as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ridge_blocks_and_open_ground_does_not() {
        // A 100 m high ridge along x = 500 across flat ground.
        let hf = Heightfield::from_fn(
            Point2::origin(),
            Point2::new(1000.0, 1000.0),
            10.0,
            |x, _| {
                if (x - 500.0).abs() < 20.0 { 100.0 } else { 0.0 }
            },
        );
        let c = TerrainCollider::new(&hf);
        assert!(c.blocks(
            Point3::new(100.0, 300.0, 50.0),
            Point3::new(900.0, 700.0, 50.0)
        ));
        assert!(!c.blocks(
            Point3::new(100.0, 300.0, 150.0),
            Point3::new(900.0, 700.0, 150.0)
        ));
        // Parallel to the ridge, on one side of it.
        assert!(!c.blocks(
            Point3::new(100.0, 100.0, 20.0),
            Point3::new(100.0, 900.0, 20.0)
        ));
        // Ending just short of the ridge.
        assert!(!c.blocks(
            Point3::new(100.0, 500.0, 50.0),
            Point3::new(470.0, 500.0, 50.0)
        ));
    }

    #[test]
    fn a_cast_ray_meets_a_sloped_plane_where_the_line_meets_it() {
        // z = 0.5 x; a ray from (100, 200, 300) along (1, 0, -1) meets it where
        // 300 - t = 0.5 (100 + t): t = 500 / 3. A ray pointing up meets nothing.
        let hf = Heightfield::from_fn(
            Point2::origin(),
            Point2::new(1000.0, 1000.0),
            20.0,
            |x, _| 0.5 * x,
        );
        let c = TerrainCollider::new(&hf);
        let origin = Point3::new(100.0, 200.0, 300.0);
        let hit = c
            .cast(origin, Vector3::new(1.0, 0.0, -1.0), 1000.0)
            .unwrap();
        let t = 500.0 / 3.0;
        assert!(
            (hit - Point3::new(100.0 + t, 200.0, 300.0 - t)).norm() < 0.05,
            "{hit}"
        );
        assert!(
            c.cast(origin, Vector3::new(0.0, 0.0, 1.0), 1000.0)
                .is_none()
        );
        // Too short to reach the ground.
        assert!(
            c.cast(origin, Vector3::new(1.0, 0.0, -1.0), 100.0)
                .is_none()
        );
    }

    #[test]
    fn offset_origin_and_unequal_spacing_map_correctly() {
        let hf = Heightfield::new(
            3,
            2,
            Point2::new(-100.0, 200.0),
            Vector2::new(50.0, 80.0),
            vec![0.0, 60.0, 0.0, 0.0, 60.0, 0.0],
        );
        let c = TerrainCollider::new(&hf);
        // The middle column of posts (x = -50) is 60 m high along the whole grid.
        assert!(c.blocks(
            Point3::new(-95.0, 240.0, 30.0),
            Point3::new(-5.0, 240.0, 30.0)
        ));
        assert!(!c.blocks(
            Point3::new(-95.0, 240.0, 70.0),
            Point3::new(-5.0, 240.0, 70.0)
        ));
    }

    #[test]
    fn a_segment_is_blocked_whichever_end_the_ray_starts_from() {
        // Line of sight is symmetric: the terrain blocks a-b exactly when it blocks b-a.
        let hf = Heightfield::from_fn(
            Point2::new(-20.0, -20.0),
            Point2::new(2020.0, 2020.0),
            20.0,
            |x, _| {
                if (x - 1000.0).abs() < 60.0 {
                    300.0
                } else {
                    0.0
                }
            },
        );
        let c = TerrainCollider::new(&hf);
        for x in [1200.0, 1300.0, 1400.0, 1410.0, 1500.0] {
            let (uav, base) = (Point3::new(x, 500.0, 75.0), Point3::new(0.0, 500.0, 10.0));
            assert!(c.blocks(base, uav), "{x}: from the base station");
            assert!(c.blocks(uav, base), "{x}: from the UAV");
        }
    }

    #[test]
    fn line_of_sight_is_symmetric_from_post_lines_on_rough_terrain() {
        // The rule: blocks(a, b) == blocks(b, a). Ends on post lines (where the traversal went
        // wrong), on cell centres and anywhere, 5-150 m above ground on 400 m procedural hills.
        use crate::terrain::procedural::Hills;
        use rand::{RngExt, SeedableRng};
        let hills = Hills::new(7, 2000.0, 400.0);
        let hf = Heightfield::from_fn(
            Point2::origin(),
            Point2::new(2000.0, 2000.0),
            20.0,
            |x, y| hills.elevation_m(x, y),
        );
        let c = TerrainCollider::new(&hf);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut blocked, mut clear) = (0, 0);
        for i in 0..3000 {
            let mut point = |kind: usize| {
                let mut coordinate = |kind: usize| {
                    let cell = rng.random_range(0..100) as f64;
                    match kind % 3 {
                        0 => cell * 20.0,
                        1 => cell * 20.0 + 10.0,
                        _ => rng.random_range(0.0..2000.0),
                    }
                };
                let (x, y) = (coordinate(kind), coordinate(kind + i % 2));
                Point3::new(x, y, hf.elevation_m(x, y) + rng.random_range(5.0..150.0))
            };
            let (a, b) = (point(0), point(i % 3));
            let forward = c.blocks(a, b);
            assert_eq!(forward, c.blocks(b, a), "{a:?} -> {b:?}");
            if forward { blocked += 1 } else { clear += 1 }
        }
        assert!(
            blocked > 300 && clear > 300,
            "blocked {blocked}, clear {clear}"
        );
    }
}
