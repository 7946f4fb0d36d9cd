//! A DEM as read from a file: one band of elevations on a regular grid in its own CRS.

use crate::geometry::{Point2, Vector2};
use crate::terrain::TerrainError;
use crate::terrain::crs::Crs;
use serde::Serialize;

/// Largest raster accepted, in posts: 64 Mi posts is 256 MiB of f32 (about 8000 x 8000),
/// far beyond any task space, and keeps a hostile header from asking for gigabytes.
pub const MAX_POSTS: u64 = 64 * 1024 * 1024;

/// The affine map from post indices to CRS coordinates of the post's centre:
/// `x = origin[0] + col * step[0]`, `y = origin[1] + row * step[1]`. Row 0 is the first stored row
/// (north for a north-up raster, where `step[1] < 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostTransform {
    pub origin: Point2,
    pub step: Vector2,
}

impl PostTransform {
    pub fn xy(&self, col: f64, row: f64) -> Point2 {
        self.origin + Vector2::new(col, row).component_mul(&self.step)
    }

    /// Fractional (col, row) of a CRS point.
    pub fn col_row(&self, xy: Point2) -> Point2 {
        Point2::from((xy - self.origin).component_div(&self.step))
    }
}

/// Elevations in metres on a regular grid; voids are NaN.
#[derive(Debug, Clone)]
pub struct Raster {
    pub width: usize,
    pub height: usize,
    /// Row-major, `height` rows of `width` posts, in file order.
    pub elevations_m: Vec<f32>,
    pub crs: Crs,
    pub transform: PostTransform,
}

/// What `terrasweep terrain info` reports.
#[derive(Debug, Clone, Serialize)]
pub struct RasterInfo {
    pub width: usize,
    pub height: usize,
    /// Its name: `EPSG:n (title)` or `user-defined (PROJ string)`.
    pub crs: String,
    pub epsg: Option<u32>,
    /// The PROJ string it is computed with.
    pub proj_string: String,
    /// The datum shift to WGS84 and its accuracy, where the CRS needs one of limited or
    /// unknown accuracy (NAD27, ED50, Tokyo, ...).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub accuracy_note: Option<String>,
    /// `[min_lon, min_lat, max_lon, max_lat]` of the raster's extent (post cells' outer edges).
    pub bounds_lonlat: [f64; 4],
    /// The extent's corners, lon/lat: upper left, upper right, lower right, lower left (first
    /// and last row and column as stored), as `gdalinfo` lists them.
    pub corners_lonlat: [[f64; 2]; 4],
    /// Post spacing in metres along x and y (at the raster's centre for a geographic CRS).
    pub resolution_m: [f64; 2],
    pub min_m: f64,
    pub max_m: f64,
    /// Where the highest post is.
    pub max_lonlat: [f64; 2],
    pub voids: usize,
}

impl Raster {
    /// Checks the dimensions before anything is allocated for them.
    pub fn check_dimensions(width: u64, height: u64) -> Result<(), TerrainError> {
        if width < 2 || height < 2 {
            return Err(TerrainError::Invalid(format!(
                "a DEM needs at least 2 x 2 posts, this one has {width} x {height}"
            )));
        }
        if width.saturating_mul(height) > MAX_POSTS {
            return Err(TerrainError::Invalid(format!(
                "{width} x {height} posts is more than the {MAX_POSTS} a DEM may have"
            )));
        }
        Ok(())
    }

    pub fn new(
        width: usize,
        height: usize,
        elevations_m: Vec<f32>,
        crs: Crs,
        transform: PostTransform,
    ) -> Result<Raster, TerrainError> {
        Self::check_dimensions(width as u64, height as u64)?;
        if elevations_m.len() != width * height {
            return Err(TerrainError::Invalid(format!(
                "expected {} samples for {width} x {height} posts, found {}",
                width * height,
                elevations_m.len()
            )));
        }
        // Columns must run east; rows may run either way.
        let finite_step = transform.step[0] > 0.0
            && transform.step.iter().all(|s| s.is_finite() && *s != 0.0)
            && transform.origin.iter().all(|o| o.is_finite());
        if !finite_step {
            return Err(TerrainError::Invalid(format!(
                "the geo-referencing is degenerate (post step {:?})",
                transform.step
            )));
        }
        // On a datum PROJ shifts by region, the shift it uses for the data's area (its centre).
        let centre = transform.xy((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
        Ok(Raster {
            width,
            height,
            elevations_m,
            crs: crs.placed_at(centre),
            transform,
        })
    }

    pub fn at(&self, col: usize, row: usize) -> f32 {
        self.elevations_m[row * self.width + col]
    }

    pub fn void_count(&self) -> usize {
        self.elevations_m.iter().filter(|e| e.is_nan()).count()
    }

    /// Fills every void with the mean of its valid 8-neighbours, growing inwards from the edges
    /// of each void, so a void of any shape is filled from the terrain around it.
    pub fn fill_voids(&mut self) -> Result<(), TerrainError> {
        let (w, h) = (self.width, self.height);
        let valid = self.elevations_m.iter().filter(|e| !e.is_nan()).count();
        if valid == 0 {
            return Err(TerrainError::Invalid(
                "every post is a void: there is no elevation to fill from".into(),
            ));
        }
        let neighbours = |i: usize| {
            let (c, r) = ((i % w) as i64, (i / w) as i64);
            (-1i64..=1)
                .flat_map(move |dr| (-1i64..=1).map(move |dc| (c + dc, r + dr)))
                .filter(move |&(nc, nr)| {
                    (nc, nr) != (c, r) && nc >= 0 && nr >= 0 && nc < w as i64 && nr < h as i64
                })
                .map(move |(nc, nr)| nr as usize * w + nc as usize)
        };
        let mut frontier: Vec<usize> = (0..w * h)
            .filter(|&i| {
                self.elevations_m[i].is_nan()
                    && neighbours(i).any(|n| !self.elevations_m[n].is_nan())
            })
            .collect();
        let mut queued = vec![false; w * h];
        for &i in &frontier {
            queued[i] = true;
        }
        while !frontier.is_empty() {
            // Values of one ring are computed from the previous rings only, so the result does
            // not depend on the order in which the ring is visited.
            let fills: Vec<(usize, f32)> = frontier
                .iter()
                .map(|&i| {
                    let (sum, n) = neighbours(i)
                        .map(|n| self.elevations_m[n])
                        .filter(|e| !e.is_nan())
                        .fold((0.0f64, 0u32), |(s, n), e| (s + e as f64, n + 1));
                    (i, (sum / n as f64) as f32)
                })
                .collect();
            for &(i, e) in &fills {
                self.elevations_m[i] = e;
            }
            let mut next = Vec::new();
            for &(i, _) in &fills {
                for n in neighbours(i) {
                    if self.elevations_m[n].is_nan() && !queued[n] {
                        queued[n] = true;
                        next.push(n);
                    }
                }
            }
            frontier = next;
        }
        Ok(())
    }

    /// Whether a fractional (col, row) lies within the posts, where they can be interpolated
    /// (false for NaN).
    pub fn within_posts(&self, col_row: Point2) -> bool {
        (0.0..=(self.width - 1) as f64).contains(&col_row.x)
            && (0.0..=(self.height - 1) as f64).contains(&col_row.y)
    }

    /// Bilinear elevation at a point in the raster's CRS; None outside the posts or next to a
    /// void.
    pub fn sample(&self, xy: Point2) -> Option<f64> {
        let col_row = self.transform.col_row(xy);
        if !self.within_posts(col_row) {
            return None;
        }
        let (c, r) = (col_row.x, col_row.y);
        let (c0, r0) = (
            (c as usize).min(self.width - 2),
            (r as usize).min(self.height - 2),
        );
        let (u, v) = (c - c0 as f64, r - r0 as f64);
        let z = |dc: usize, dr: usize| self.at(c0 + dc, r0 + dr) as f64;
        let top = z(0, 0) + u * (z(1, 0) - z(0, 0));
        let bottom = z(0, 1) + u * (z(1, 1) - z(0, 1));
        let e = top + v * (bottom - top);
        e.is_finite().then_some(e)
    }

    /// Longitude/latitude of a fractional post position.
    pub fn lonlat(&self, col: f64, row: f64) -> Result<Point2, TerrainError> {
        self.crs.lonlat_from_xy(self.transform.xy(col, row))
    }

    pub fn info(&self) -> Result<RasterInfo, TerrainError> {
        let mut min_m = f64::INFINITY;
        let mut max_m = f64::NEG_INFINITY;
        let mut max_at = 0usize;
        for (i, &e) in self.elevations_m.iter().enumerate() {
            if e.is_nan() {
                continue;
            }
            min_m = min_m.min(e as f64);
            if e as f64 > max_m {
                max_m = e as f64;
                max_at = i;
            }
        }
        // The extent is the posts' cells, half a step beyond the outer posts. A projected
        // raster's edges are curved in lon/lat, so the bounds follow points along each edge.
        let (w, h) = (self.width as f64, self.height as f64);
        let mut bounds = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        const EDGE_SAMPLES: usize = 32;
        for k in 0..=EDGE_SAMPLES {
            let t = k as f64 / EDGE_SAMPLES as f64;
            let (c, r) = (-0.5 + t * w, -0.5 + t * h);
            for (col, row) in [(c, -0.5), (c, h - 0.5), (-0.5, r), (w - 0.5, r)] {
                let ll = self.lonlat(col, row)?;
                bounds[0] = bounds[0].min(ll.x);
                bounds[1] = bounds[1].min(ll.y);
                bounds[2] = bounds[2].max(ll.x);
                bounds[3] = bounds[3].max(ll.y);
            }
        }
        let centre = self.transform.xy((w - 1.0) / 2.0, (h - 1.0) / 2.0);
        let scale = self.crs.metres_per_unit(centre)?;
        let (max_m, min_m, max_lonlat) = if max_m.is_finite() {
            let (col, row) = (max_at % self.width, max_at / self.width);
            (max_m, min_m, self.lonlat(col as f64, row as f64)?)
        } else {
            (f64::NAN, f64::NAN, Point2::new(f64::NAN, f64::NAN))
        };
        let corner = |col: f64, row: f64| self.lonlat(col, row).map(<[f64; 2]>::from);
        let corners_lonlat = [
            corner(-0.5, -0.5)?,
            corner(w - 0.5, -0.5)?,
            corner(w - 0.5, h - 0.5)?,
            corner(-0.5, h - 0.5)?,
        ];
        Ok(RasterInfo {
            width: self.width,
            height: self.height,
            crs: self.crs.name(),
            epsg: self.crs.epsg(),
            proj_string: self.crs.proj_string().to_string(),
            accuracy_note: self.crs.accuracy_note().map(str::to_string),
            bounds_lonlat: bounds,
            corners_lonlat,
            resolution_m: [
                (self.transform.step[0] * scale[0]).abs(),
                (self.transform.step[1] * scale[1]).abs(),
            ],
            min_m,
            max_m,
            max_lonlat: max_lonlat.into(),
            voids: self.void_count(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(w: usize, h: usize, values: Vec<f32>) -> Raster {
        Raster::new(
            w,
            h,
            values,
            Crs::wgs84(),
            PostTransform {
                origin: Point2::new(138.0, 35.0),
                step: Vector2::new(0.001, -0.001),
            },
        )
        .unwrap()
    }

    #[test]
    fn voids_are_filled_from_their_neighbours() {
        let n = f32::NAN;
        let mut r = grid(4, 3, vec![1., 1., 3., 3., 1., n, n, 3., 1., 1., 3., 3.]);
        assert_eq!(r.void_count(), 2);
        r.fill_voids().unwrap();
        assert_eq!(r.void_count(), 0);
        // (1,1) sees 1,1,3 above, 1 left, 1,1,3 below: 11/7. Symmetric for (2,1).
        assert!((r.at(1, 1) - 11.0 / 7.0).abs() < 1e-6);
        assert!((r.at(2, 1) - 17.0 / 7.0).abs() < 1e-6);
    }

    #[test]
    fn a_large_void_fills_inwards() {
        let mut v = vec![f32::NAN; 100];
        v[0] = 10.0;
        let mut r = grid(10, 10, v);
        r.fill_voids().unwrap();
        assert!(r.elevations_m.iter().all(|&e| e == 10.0));
    }

    #[test]
    fn all_voids_is_an_error() {
        let mut r = grid(2, 2, vec![f32::NAN; 4]);
        assert!(r.fill_voids().is_err());
    }

    #[test]
    fn sample_is_bilinear_inside_and_none_outside() {
        let r = grid(2, 2, vec![0.0, 10.0, 20.0, 30.0]);
        assert_eq!(r.sample(Point2::new(138.0, 35.0)), Some(0.0));
        assert!((r.sample(Point2::new(138.0005, 35.0)).unwrap() - 5.0).abs() < 1e-6);
        assert!((r.sample(Point2::new(138.0005, 34.9995)).unwrap() - 15.0).abs() < 1e-9);
        assert_eq!(r.sample(Point2::new(137.9, 35.0)), None);
        let holed = grid(2, 2, vec![0.0, 10.0, 20.0, f32::NAN]);
        assert_eq!(holed.sample(Point2::new(138.0005, 34.9995)), None);
    }

    #[test]
    fn absurd_dimensions_are_refused_before_allocating() {
        assert!(Raster::check_dimensions(1_000_000, 1_000_000).is_err());
        assert!(Raster::check_dimensions(1, 10).is_err());
        assert!(Raster::check_dimensions(100, 100).is_ok());
    }

    #[test]
    fn info_reports_extent_and_highest_post() {
        let r = grid(3, 2, vec![1., 2., 3., 4., 9., 6.]);
        let info = r.info().unwrap();
        assert_eq!(info.max_m, 9.0);
        assert_eq!(info.min_m, 1.0);
        assert!((info.max_lonlat[0] - 138.001).abs() < 1e-9);
        assert!((info.max_lonlat[1] - 34.999).abs() < 1e-9);
        assert!((info.bounds_lonlat[0] - 137.9995).abs() < 1e-9);
        assert!((info.bounds_lonlat[3] - 35.0005).abs() < 1e-9);
        assert_eq!(info.crs, "EPSG:4326 (WGS 84)");
        assert_eq!(info.corners_lonlat[2], [138.0025, 34.9985]);
    }
}
