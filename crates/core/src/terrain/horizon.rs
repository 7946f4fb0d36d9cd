//! What a fixed point near the ground (the base station) sees over the terrain, as a table: per
//! sector of azimuth and ring of distance around it, the steepest slope (rise over horizontal
//! distance, seen from the point) that any terrain in the sector within that distance can reach.
//!
//! A segment from the point to a UAV is straight from the eye, so it climbs at one slope all the
//! way: it clears the terrain when its slope is above the steepest the terrain could reach along
//! its way. Only where the table cannot show that does the link need the collider's ray cast.
//! The table bounds the collider's surface from above (each of parry's triangles lies within
//! its cell's posts, and changes height no faster than its posts do), with 5 cm to spare, so a
//! segment the table calls clear is clear to the ray cast too: links decide exactly as the ray
//! cast alone decided, at a table look-up's cost where the UAV is in sight (issue 37: the base
//! station's ray casts were 56 % of a UAV-step over the 10 km area).

use crate::geometry::{Point2, Point3, distance_to_rect_m};
use crate::terrain::heightfield::Heightfield;
use std::f64::consts::TAU;

/// Sectors of azimuth round the eye (1.5 mrad each: 11 m across at 7 km).
const SECTORS: usize = 4096;
/// Height kept between the table's bound and the posts, so the ray cast's f32 arithmetic and
/// its nudges off post lines cannot find a hit the table missed.
const CLEARANCE_M: f64 = 0.05;
/// How far each cell is grown before its sectors are found: the ray cast may start a
/// thousandth of a cell off the UAV's position (`TerrainCollider::off_post_lines`).
const CELL_GROWTH_M: f64 = 0.1;

/// The table for one eye.
#[derive(Debug, Clone)]
pub struct Horizon {
    eye_m: Point3,
    ring_m: f64,
    rings: usize,
    /// `[sector * rings + ring]`: the steepest slope any terrain of the sector with a
    /// horizontal distance below `(ring + 1) * ring_m` from the eye can reach.
    steepest: Vec<f32>,
}

impl Horizon {
    /// The table of the eye at `eye_m` (local metres) over the posts of `hf` (the collider's).
    pub fn new(hf: &Heightfield, eye_m: Point3) -> Horizon {
        let spacing = hf.spacing_m();
        let ring_m = spacing.x.min(spacing.y);
        let (lo, hi) = hf.extent_m();
        let farthest_m = [lo.x, hi.x]
            .iter()
            .flat_map(|&x| [lo.y, hi.y].map(|y| (Point2::new(x, y) - eye_m.xy()).norm()))
            .fold(0.0, f64::max);
        let rings = (farthest_m / ring_m).ceil() as usize + 2;
        let mut steepest = vec![f32::NEG_INFINITY; SECTORS * rings];
        let (cols, rows) = (hf.cols(), hf.rows());
        let eye = eye_m.xy();
        // The cell holding the eye and its neighbours: the terrain there rises from below the
        // eye (its cell's highest post) no faster than the block's steepest triangle, so its
        // slope from the eye stays below that gradient.
        let eye_at = hf.locate(eye.x, eye.y);
        let eye_cell = [eye_at.col, eye_at.row];
        let near =
            |c: usize, r: usize| c.abs_diff(eye_cell[0]) <= 1 && r.abs_diff(eye_cell[1]) <= 1;
        let posts = |c: usize, r: usize| {
            [
                hf.post(c, r) as f64,
                hf.post(c + 1, r) as f64,
                hf.post(c, r + 1) as f64,
                hf.post(c + 1, r + 1) as f64,
            ]
        };
        let eye_top_m = posts(eye_cell[0], eye_cell[1])
            .into_iter()
            .fold(f64::NEG_INFINITY, f64::max);
        let mut near_gradient: f64 = 0.0;
        for r in eye_cell[1].saturating_sub(1)..=(eye_cell[1] + 1).min(rows - 2) {
            for c in eye_cell[0].saturating_sub(1)..=(eye_cell[0] + 1).min(cols - 2) {
                let [z00, z10, z01, z11] = posts(c, r);
                let gx = (z10 - z00).abs().max((z11 - z01).abs()) / spacing.x;
                let gy = (z01 - z00).abs().max((z11 - z10).abs()) / spacing.y;
                near_gradient = near_gradient.max(gx.hypot(gy));
            }
        }
        let near_slope = if eye_top_m + CLEARANCE_M < eye_m.z {
            near_gradient
        } else {
            f64::INFINITY
        };
        let sector_width = TAU / SECTORS as f64;
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                let corner = hf.post_xy(c, r);
                let cell_lo = corner - Point2::new(CELL_GROWTH_M, CELL_GROWTH_M).coords;
                let cell_hi = corner + spacing + Point2::new(CELL_GROWTH_M, CELL_GROWTH_M).coords;
                let d_min = distance_to_rect_m(eye, cell_lo, cell_hi);
                let corners = [
                    cell_lo,
                    Point2::new(cell_hi.x, cell_lo.y),
                    Point2::new(cell_lo.x, cell_hi.y),
                    cell_hi,
                ];
                let d_max = corners
                    .iter()
                    .map(|&q| (q - eye).norm())
                    .fold(0.0, f64::max);
                let rise_m = posts(c, r).into_iter().fold(f64::NEG_INFINITY, f64::max)
                    + CLEARANCE_M
                    - eye_m.z;
                let mut slope = if rise_m >= 0.0 {
                    if d_min > 0.0 {
                        rise_m / d_min
                    } else {
                        f64::INFINITY
                    }
                } else {
                    rise_m / d_max
                };
                if near(c, r) {
                    slope = slope.min(near_slope);
                }
                let ring = ((d_min / ring_m) as usize).min(rings - 1);
                // The sectors the grown cell spans: all of them round the eye, else the arc
                // of its corners' azimuths (under half a turn: the cell is convex and leaves
                // the eye outside).
                let (first, count) = if d_min == 0.0 {
                    (0, SECTORS)
                } else {
                    let a0 = (corners[0] - eye).y.atan2((corners[0] - eye).x);
                    let offsets = corners.map(|q| {
                        let a = (q - eye).y.atan2((q - eye).x) - a0;
                        (a + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0
                    });
                    let from = a0 + offsets.iter().copied().fold(f64::INFINITY, f64::min);
                    let to = a0 + offsets.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    let first = (from / sector_width).floor() as i64;
                    let last = (to / sector_width).floor() as i64;
                    (
                        first.rem_euclid(SECTORS as i64) as usize,
                        ((last - first + 1) as usize).min(SECTORS),
                    )
                };
                let slope = slope as f32;
                for k in 0..count {
                    let s = (first + k) % SECTORS;
                    let cell = &mut steepest[s * rings + ring];
                    if slope > *cell {
                        *cell = slope;
                    }
                }
            }
        }
        // Within a distance: everything nearer too.
        for sector in steepest.chunks_mut(rings) {
            for ring in 1..rings {
                sector[ring] = sector[ring].max(sector[ring - 1]);
            }
        }
        Horizon {
            eye_m,
            ring_m,
            rings,
            steepest,
        }
    }

    /// The eye the table was made for.
    pub fn eye_m(&self) -> Point3 {
        self.eye_m
    }

    /// True when the segment from the eye to `p` certainly clears the terrain; false when the
    /// table cannot tell (the ray cast decides).
    pub fn clears(&self, p: Point3) -> bool {
        let v = p.xy() - self.eye_m.xy();
        let d = v.norm();
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let azimuth = v.y.atan2(v.x).rem_euclid(TAU);
        let sector = ((azimuth / TAU * SECTORS as f64) as usize).min(SECTORS - 1);
        let ring = ((d / self.ring_m) as usize).min(self.rings - 1);
        let slope = (p.z - self.eye_m.z) / d;
        slope > self.steepest[sector * self.rings + ring] as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::collider::TerrainCollider;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random UAV positions over `hf`, 50-100 m above its bilinear surface.
    fn uavs(hf: &Heightfield, n: usize, seed: u64) -> Vec<Point3> {
        let (lo, hi) = hf.extent_m();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let x = rng.random_range(lo.x..hi.x);
                let y = rng.random_range(lo.y..hi.y);
                Point3::new(x, y, hf.elevation_m(x, y) + rng.random_range(50.0..100.0))
            })
            .collect()
    }

    #[test]
    fn the_table_never_calls_a_blocked_segment_clear() {
        // The rule: wherever the table says the segment clears the terrain, the collider's ray
        // cast finds nothing either way along it; and it says so for most UAVs in sight, or it
        // would save nothing.
        let ridge = Heightfield::from_fn(
            Point2::new(-20.0, -20.0),
            Point2::new(2020.0, 2020.0),
            20.0,
            |x, y| {
                40.0 * ((x / 150.0).sin() * (y / 230.0).cos())
                    + 0.12 * x
                    + 60.0 * (-((x - 1200.0).powi(2) + (y - 800.0).powi(2)) / 40_000.0).exp()
            },
        );
        for (hf, eye_xy) in [
            (ridge.clone(), Point2::new(1000.0, 1000.0)),
            (ridge, Point2::new(0.0, 2000.0)),
        ] {
            let collider = TerrainCollider::new(&hf);
            let eye = Point3::new(
                eye_xy.x,
                eye_xy.y,
                hf.elevation_m(eye_xy.x, eye_xy.y) + 10.0,
            );
            let table = Horizon::new(&hf, eye);
            let (mut in_sight, mut told) = (0, 0);
            for p in uavs(&hf, 4000, 7) {
                let blocked = collider.blocks(p, eye);
                if table.clears(p) {
                    assert!(!blocked, "{p:?} called clear from {eye:?}");
                    assert!(!collider.blocks(eye, p), "{p:?} called clear from {eye:?}");
                    told += 1;
                }
                in_sight += usize::from(!blocked);
            }
            assert!(in_sight > 400, "{in_sight} in sight");
            assert!(told * 10 > in_sight * 7, "{told} of {in_sight} told");
        }
    }

    #[test]
    fn an_eye_below_its_own_cells_top_post_leaves_every_segment_to_the_ray_cast() {
        // A spike next to the eye rises above it: no slope from the eye is safe near it.
        let hf = Heightfield::from_fn(Point2::origin(), Point2::new(400.0, 400.0), 20.0, |x, y| {
            if (x - 220.0).abs() < 1.0 && (y - 200.0).abs() < 1.0 {
                30.0
            } else {
                0.0
            }
        });
        let table = Horizon::new(&hf, Point3::new(210.0, 205.0, 10.0));
        assert!(!table.clears(Point3::new(10.0, 10.0, 200.0)));
        // Over flat ground with nothing above the eye, a UAV above it is clear.
        let flat =
            Heightfield::from_fn(Point2::origin(), Point2::new(400.0, 400.0), 20.0, |_, _| {
                0.0
            });
        let table = Horizon::new(&flat, Point3::new(210.0, 205.0, 10.0));
        assert!(table.clears(Point3::new(10.0, 10.0, 60.0)));
    }
}
