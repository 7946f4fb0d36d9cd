//! Elevation on a regular grid of posts in local metres: bilinear between posts, normals from the
//! gradient of that bilinear surface.

use crate::geometry::{Point2, Vector2, Vector3};

/// A regular grid of elevation posts in a local metric frame (x east, y north, z up).
#[derive(Debug, Clone)]
pub struct Heightfield {
    cols: usize,
    rows: usize,
    /// Local position of post (0, 0), the south-west post.
    origin_m: Point2,
    spacing_m: Vector2,
    /// Row-major from the south: post (col, row) is `heights_m[row * cols + col]`.
    heights_m: Vec<f32>,
}

/// Where a point falls on the grid: the cell's south-west post and the fractions across it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridLocation {
    pub col: usize,
    pub row: usize,
    pub u: f64,
    pub v: f64,
}

impl Heightfield {
    /// `heights_m` must hold `cols * rows >= 4` posts and the spacing must be positive; callers
    /// build it from validated rasters or generators.
    pub fn new(
        cols: usize,
        rows: usize,
        origin_m: Point2,
        spacing_m: Vector2,
        heights_m: Vec<f32>,
    ) -> Heightfield {
        assert!(cols >= 2 && rows >= 2 && heights_m.len() == cols * rows);
        assert!(spacing_m.x > 0.0 && spacing_m.y > 0.0);
        Heightfield {
            cols,
            rows,
            origin_m,
            spacing_m,
            heights_m,
        }
    }

    /// Samples `elevation_m(x, y)` at posts `spacing_m` apart covering `[x0, x1] x [y0, y1]`.
    pub fn from_fn(
        min_m: Point2,
        max_m: Point2,
        spacing_m: f64,
        elevation_m: impl Fn(f64, f64) -> f64,
    ) -> Heightfield {
        let cols = ((max_m[0] - min_m[0]) / spacing_m).ceil() as usize + 1;
        let rows = ((max_m[1] - min_m[1]) / spacing_m).ceil() as usize + 1;
        let mut heights = Vec::with_capacity(cols * rows);
        for r in 0..rows {
            for c in 0..cols {
                let x = min_m[0] + c as f64 * spacing_m;
                let y = min_m[1] + r as f64 * spacing_m;
                heights.push(elevation_m(x, y) as f32);
            }
        }
        Heightfield::new(cols, rows, min_m, Vector2::repeat(spacing_m), heights)
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn origin_m(&self) -> Point2 {
        self.origin_m
    }

    pub fn spacing_m(&self) -> Vector2 {
        self.spacing_m
    }

    pub fn heights_m(&self) -> &[f32] {
        &self.heights_m
    }

    pub fn post(&self, col: usize, row: usize) -> f32 {
        self.heights_m[row * self.cols + col]
    }

    /// Local position of a post.
    pub fn post_xy(&self, col: usize, row: usize) -> Point2 {
        self.origin_m + Vector2::new(col as f64, row as f64).component_mul(&self.spacing_m)
    }

    /// The local extent covered by posts: `[min_x, min_y], [max_x, max_y]`.
    pub fn extent_m(&self) -> (Point2, Point2) {
        (self.origin_m, self.post_xy(self.cols - 1, self.rows - 1))
    }

    /// A hash of the grid, its place and every post (FNV-1a over their bits): the same for the
    /// same terrain on any machine and build, so what was computed on a terrain can say which.
    pub fn fingerprint(&self) -> u64 {
        const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
        const PRIME: u64 = 0x0100_0000_01b3;
        let words = [self.cols as u64, self.rows as u64]
            .into_iter()
            .chain(
                [
                    self.origin_m.x,
                    self.origin_m.y,
                    self.spacing_m.x,
                    self.spacing_m.y,
                ]
                .map(f64::to_bits),
            )
            .chain(self.heights_m.iter().map(|h| h.to_bits() as u64));
        words.fold(OFFSET, |hash, word| {
            word.to_le_bytes()
                .iter()
                .fold(hash, |h, &b| (h ^ b as u64).wrapping_mul(PRIME))
        })
    }

    /// Shifts every elevation by `dz_m`.
    pub fn offset(&mut self, dz_m: f64) {
        for h in &mut self.heights_m {
            *h = (*h as f64 + dz_m) as f32;
        }
    }

    /// Multiplies every elevation by `factor`.
    pub fn scale(&mut self, factor: f64) {
        for h in &mut self.heights_m {
            *h = (*h as f64 * factor) as f32;
        }
    }

    /// The grid cell of (x, y); points beyond the grid take the nearest edge cell.
    pub fn locate(&self, x: f64, y: f64) -> GridLocation {
        let (col, u) = axis(x, self.origin_m[0], self.spacing_m[0], self.cols);
        let (row, v) = axis(y, self.origin_m[1], self.spacing_m[1], self.rows);
        GridLocation { col, row, u, v }
    }

    fn corners(&self, at: GridLocation) -> [f64; 4] {
        let i = at.row * self.cols + at.col;
        [
            self.heights_m[i] as f64,
            self.heights_m[i + 1] as f64,
            self.heights_m[i + self.cols] as f64,
            self.heights_m[i + self.cols + 1] as f64,
        ]
    }

    /// Bilinear elevation at (x, y).
    pub fn elevation_m(&self, x: f64, y: f64) -> f64 {
        let at = self.locate(x, y);
        let [z00, z10, z01, z11] = self.corners(at);
        let south = z00 + at.u * (z10 - z00);
        let north = z01 + at.u * (z11 - z01);
        south + at.v * (north - south)
    }

    /// Gradient (dz/dx, dz/dy) of the bilinear surface at (x, y).
    pub fn gradient(&self, x: f64, y: f64) -> Vector2 {
        let at = self.locate(x, y);
        let [z00, z10, z01, z11] = self.corners(at);
        let dzdx = ((z10 - z00) + at.v * (z11 - z01 - z10 + z00)) / self.spacing_m[0];
        let dzdy = ((z01 - z00) + at.u * (z11 - z10 - z01 + z00)) / self.spacing_m[1];
        Vector2::new(dzdx, dzdy)
    }

    /// Upward unit normal at (x, y).
    pub fn normal(&self, x: f64, y: f64) -> Vector3 {
        let g = self.gradient(x, y);
        let n = (1.0 + g.x * g.x + g.y * g.y).sqrt();
        Vector3::new(-g.x / n, -g.y / n, 1.0 / n)
    }

    /// The posts covering `[min, max]`, with one more post on every side where there is one.
    pub fn window(&self, min_m: Point2, max_m: Point2) -> Heightfield {
        let origin = self.origin_m();
        let spacing = self.spacing_m();
        let range = |axis: usize, count: usize| {
            let lo = ((min_m[axis] - origin[axis]) / spacing[axis]).floor() - 1.0;
            let hi = ((max_m[axis] - origin[axis]) / spacing[axis]).ceil() + 1.0;
            let clamp = |i: f64| i.clamp(0.0, count as f64 - 1.0) as usize;
            (clamp(lo), clamp(hi).max(clamp(lo) + 1))
        };
        let (c0, c1) = range(0, self.cols());
        let (r0, r1) = range(1, self.rows());
        let heights = (r0..=r1)
            .flat_map(|r| (c0..=c1).map(move |c| (c, r)))
            .map(|(c, r)| self.post(c, r))
            .collect();
        Heightfield::new(
            c1 - c0 + 1,
            r1 - r0 + 1,
            self.post_xy(c0, r0),
            spacing,
            heights,
        )
    }

    /// Lowest and highest elevation over the rectangle `[min, max]`. Exact for the bilinear
    /// surface: on each grid cell its extremes lie on the cell's corners, so it is enough to look
    /// at the posts inside and at where grid lines cross the rectangle's edges.
    pub fn range_over(&self, min_m: Point2, max_m: Point2) -> (f64, f64) {
        let lines = |axis: usize, count: usize| {
            let mut v = vec![min_m[axis], max_m[axis]];
            for i in 0..count {
                let p = self.origin_m[axis] + i as f64 * self.spacing_m[axis];
                if p > min_m[axis] && p < max_m[axis] {
                    v.push(p);
                }
            }
            v
        };
        let xs = lines(0, self.cols);
        let ys = lines(1, self.rows);
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for &y in &ys {
            for &x in &xs {
                let z = self.elevation_m(x, y);
                lo = lo.min(z);
                hi = hi.max(z);
            }
        }
        (lo, hi)
    }
}

/// Cell index and fraction along one axis, clamped to the grid.
fn axis(p: f64, origin: f64, spacing: f64, count: usize) -> (usize, f64) {
    let t = (p - origin) / spacing;
    let last_cell = count - 2;
    if t.is_nan() || t <= 0.0 {
        return (0, 0.0);
    }
    let cell = t.floor();
    if cell as usize > last_cell {
        return (last_cell, 1.0);
    }
    (cell as usize, t - cell)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane() -> Heightfield {
        // z = 2 + 0.5 x - 0.25 y sampled at 10 m posts: bilinear reproduces it exactly.
        Heightfield::from_fn(Point2::origin(), Point2::new(100.0, 50.0), 10.0, |x, y| {
            2.0 + 0.5 * x - 0.25 * y
        })
    }

    #[test]
    fn bilinear_reproduces_a_plane_and_its_normal() {
        let hf = plane();
        for &(x, y) in &[(0.0, 0.0), (13.7, 42.1), (99.9, 0.1), (100.0, 50.0)] {
            assert!((hf.elevation_m(x, y) - (2.0 + 0.5 * x - 0.25 * y)).abs() < 1e-4);
            let g = hf.gradient(x, y);
            assert!((g.x - 0.5).abs() < 1e-6 && (g.y + 0.25).abs() < 1e-6);
        }
        let n = hf.normal(50.0, 20.0);
        assert!((n.norm() - 1.0).abs() < 1e-12 && n.z > 0.0 && n.x < 0.0 && n.y > 0.0);
    }

    #[test]
    fn bilinear_between_four_posts() {
        let hf = Heightfield::new(
            2,
            2,
            Point2::origin(),
            Vector2::new(10.0, 10.0),
            vec![0.0, 10.0, 20.0, 40.0],
        );
        // Centre: mean of the corners; the cross term shows off-centre.
        assert!((hf.elevation_m(5.0, 5.0) - 17.5).abs() < 1e-12);
        assert!((hf.elevation_m(10.0, 10.0) - 40.0).abs() < 1e-12);
        let expected = 0.2 * 0.7 * 40.0 + 0.8 * 0.7 * 20.0 + 0.2 * 0.3 * 10.0;
        assert!((hf.elevation_m(2.0, 7.0) - expected).abs() < 1e-9);
        // Beyond the grid the edge value holds.
        assert!((hf.elevation_m(-5.0, -5.0) - 0.0).abs() < 1e-12);
        assert!((hf.elevation_m(50.0, 50.0) - 40.0).abs() < 1e-12);
    }

    #[test]
    fn the_fingerprint_changes_with_any_post_and_only_then() {
        let a = plane();
        assert_eq!(a.fingerprint(), plane().fingerprint());
        // Pinned: the same on every machine and build.
        assert_eq!(a.fingerprint(), 0x7196_4ed1_7779_c2a6);
        let mut b = plane();
        b.heights_m[17] += 0.001;
        assert_ne!(a.fingerprint(), b.fingerprint());
        let mut c = plane();
        c.offset(0.0);
        assert_eq!(a.fingerprint(), c.fingerprint());
        let moved = Heightfield::new(
            a.cols(),
            a.rows(),
            Point2::new(0.5, 0.0),
            a.spacing_m(),
            a.heights_m().to_vec(),
        );
        assert_ne!(a.fingerprint(), moved.fingerprint());
    }

    #[test]
    fn range_over_is_exact_for_the_bilinear_surface() {
        let hf = plane();
        let (lo, hi) = hf.range_over(Point2::new(5.0, 5.0), Point2::new(95.0, 45.0));
        assert!((lo - (2.0 + 2.5 - 11.25)).abs() < 1e-4);
        assert!((hi - (2.0 + 47.5 - 1.25)).abs() < 1e-4);
    }
}
