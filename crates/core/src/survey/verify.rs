//! A plan checked on the ground: every planned photo projected onto the DEM, and for every
//! cell of the area (a grid in the DEM's CRS, or WGS84 where it has no EPSG code, so the
//! cells are coverage.tif's pixels) the photos that see it and the best GSD among them.
//!
//! A photo sees a cell when the cell's ground point falls inside its image, faces the camera,
//! and the terrain does not block the line from the camera to a point `clearance` above it
//! (the detection model's occlusion rule: `TerrainCollider::blocks`). The GSD there is
//! `Pose::gsd_cm`, the ground one pixel covers on that slope from that camera. A cell meets
//! the targets when it is seen by at least `Targets::min_photos` photos and its best GSD is
//! at most 10 % coarser than the target. Where it does not, the report says why, by the
//! first reason that fits: a no-fly zone's shadow (the cell lies within a footprint's
//! half-width of a zone's keep-out), terrain hiding it from photos that had it in frame (a
//! cliff the camera cannot see at that height), ground facing away from the photos, a GSD
//! too coarse (seen often enough, but only from far or obliquely), or too few photos.

use crate::area::SurveyArea;
use crate::area::airspace::Convex;
use crate::geometry::{Point2, Point3, Vector2};
use crate::survey::SurveyError;
use crate::survey::camera::Camera;
use crate::survey::pose::Pose;
use crate::survey::targets::Targets;
use crate::terrain::TaskTerrain;
use crate::terrain::crs::Crs;
use geo::Contains;
use rayon::prelude::*;

/// Side of the buckets photos are indexed in, metres.
const BUCKET_M: f64 = 25.0;

/// The cells a plan is checked on: a raster over the area's bounding box.
#[derive(Debug, Clone)]
pub struct CellGrid {
    pub width: usize,
    pub height: usize,
    /// Its CRS (None: the task space's local metres, for terrain that lies nowhere).
    pub crs: Option<Crs>,
    /// The top-left corner of the top-left cell, in the CRS.
    pub top_left: Point2,
    /// A cell's size in the CRS's units (x, y); rows run south.
    pub step: Vector2,
    pub cell_m: f64,
    /// Each cell's centre in local metres, row-major from the top.
    centres_m: Vec<Point2>,
    surveyed: Vec<bool>,
}

impl CellGrid {
    /// Cells of about `cell_m` over the area: in the DEM's CRS when it has an EPSG code, else
    /// in WGS84 longitude and latitude; in local metres over terrain that lies nowhere. A
    /// cell is surveyed when its centre lies in the area and outside every no-fly zone.
    pub fn new(
        terrain: &TaskTerrain,
        area: &SurveyArea,
        cell_m: f64,
    ) -> Result<CellGrid, SurveyError> {
        let rings = area.area_rings_m();
        let size = terrain.size_m;
        let boundary: Vec<Point2> = if rings.is_empty() {
            vec![Point2::origin(), Point2::new(size, size)]
        } else {
            rings.iter().flatten().copied().collect()
        };
        let georef = terrain.georef.as_ref();
        let crs = georef.map(|g| match g.crs.epsg() {
            Some(_) => g.crs.clone(),
            None => Crs::wgs84(),
        });
        let to_crs = |p: Point2| -> Result<Point2, SurveyError> {
            match (georef, &crs) {
                (Some(g), Some(c)) => Ok(c.xy_from_lonlat(g.lonlat_from_local(p))?),
                _ => Ok(p),
            }
        };
        let from_crs = |q: Point2| -> Result<Point2, SurveyError> {
            match (georef, &crs) {
                (Some(g), Some(c)) => Ok(g.local_from_lonlat(c.lonlat_from_xy(q)?)),
                _ => Ok(q),
            }
        };
        let (mut lo, mut hi) = (
            Point2::new(f64::INFINITY, f64::INFINITY),
            Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for &p in &boundary {
            let q = to_crs(p)?;
            lo = lo.inf(&q);
            hi = hi.sup(&q);
        }
        let centre = Point2::from((lo.coords + hi.coords) / 2.0);
        let per_unit = match &crs {
            Some(c) => c.metres_per_unit(centre)?,
            None => Vector2::new(1.0, 1.0),
        };
        let step = Vector2::new(cell_m / per_unit.x, cell_m / per_unit.y);
        // One cell of margin each side.
        let (lo, hi) = (lo - step, hi + step);
        let width = ((hi.x - lo.x) / step.x).ceil().max(1.0) as usize;
        let height = ((hi.y - lo.y) / step.y).ceil().max(1.0) as usize;
        let top_left = Point2::new(lo.x, hi.y);
        let mut centres_m = Vec::with_capacity(width * height);
        let mut surveyed = Vec::with_capacity(width * height);
        for row in 0..height {
            for col in 0..width {
                let q = Point2::new(
                    top_left.x + (col as f64 + 0.5) * step.x,
                    top_left.y - (row as f64 + 0.5) * step.y,
                );
                let p = from_crs(q)?;
                centres_m.push(p);
                let inside = (0.0..=size).contains(&p.x) && (0.0..=size).contains(&p.y);
                surveyed.push(inside && in_area(area, p) && !area.in_no_fly_zone(p));
            }
        }
        Ok(CellGrid {
            width,
            height,
            crs,
            top_left,
            step,
            cell_m,
            centres_m,
            surveyed,
        })
    }

    pub fn len(&self) -> usize {
        self.centres_m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.centres_m.is_empty()
    }

    pub fn centre_m(&self, cell: usize) -> Point2 {
        self.centres_m[cell]
    }

    pub fn is_surveyed(&self, cell: usize) -> bool {
        self.surveyed[cell]
    }

    pub fn surveyed_count(&self) -> usize {
        self.surveyed.iter().filter(|&&s| s).count()
    }

    /// The cell a local point lies in (None outside the grid), through the grid's CRS: what
    /// draws a verification over the task space.
    pub fn cell_at(&self, georef: Option<&crate::terrain::Georef>, p: Point2) -> Option<usize> {
        let (col, row) = self.col_row(georef, p)?;
        let (col, row) = (col.floor(), row.floor());
        let inside =
            col >= 0.0 && row >= 0.0 && col < self.width as f64 && row < self.height as f64;
        inside.then(|| row as usize * self.width + col as usize)
    }

    /// A local point's column and row in the grid, fractional (through the grid's CRS; None
    /// where the CRS cannot take it).
    fn col_row(&self, georef: Option<&crate::terrain::Georef>, p: Point2) -> Option<(f64, f64)> {
        let q = match (georef, &self.crs) {
            (Some(g), Some(c)) => c.xy_from_lonlat(g.lonlat_from_local(p)).ok()?,
            _ => p,
        };
        Some((
            (q.x - self.top_left.x) / self.step.x,
            (self.top_left.y - q.y) / self.step.y,
        ))
    }

    /// The cells whose centres lie in the local box from `min` to `max`.
    pub fn cells_in_box(
        &self,
        georef: Option<&crate::terrain::Georef>,
        min: Point2,
        max: Point2,
    ) -> Vec<usize> {
        // The box's corners in the grid's columns and rows: through a CRS the box is a
        // quadrilateral, and the span of its corners holds it.
        let (mut c0, mut c1, mut r0, mut r1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in [
            min,
            Point2::new(max.x, min.y),
            max,
            Point2::new(min.x, max.y),
        ] {
            let Some((col, row)) = self.col_row(georef, p) else {
                return Vec::new();
            };
            (c0, c1, r0, r1) = (c0.min(col), c1.max(col), r0.min(row), r1.max(row));
        }
        let span = |lo: f64, hi: f64, n: usize| {
            let lo = (lo.floor() - 1.0).max(0.0) as usize;
            let hi = (hi.ceil() + 1.0).min(n as f64).max(0.0) as usize;
            lo..hi.max(lo)
        };
        let (cols, rows) = (span(c0, c1, self.width), span(r0, r1, self.height));
        rows.flat_map(|row| cols.clone().map(move |col| row * self.width + col))
            .filter(|&cell| {
                let p = self.centres_m[cell];
                (min.x..=max.x).contains(&p.x) && (min.y..=max.y).contains(&p.y)
            })
            .collect()
    }
}

/// Whether `p` lies in the area's polygons (anywhere without one).
fn in_area(area: &SurveyArea, p: Point2) -> bool {
    let polygons = area.area_polygons_m();
    polygons.0.is_empty() || polygons.contains(&geo::Point::new(p.x, p.y))
}

/// Per cell: the photos that see it, and the best GSD (NaN where none does); and, for the
/// reasons of a shortfall, the photos that had it in frame but were blocked by the terrain
/// or looked at ground facing away.
#[derive(Debug, Clone, PartialEq)]
pub struct Coverage {
    pub count: Vec<u32>,
    pub best_gsd_cm: Vec<f32>,
    pub occluded: Vec<u32>,
    pub facing_away: Vec<u32>,
}

/// Photos by the buckets their footprints' boxes touch.
struct PhotoIndex {
    origin: Point2,
    cols: usize,
    rows: usize,
    buckets: Vec<Vec<u32>>,
}

impl PhotoIndex {
    fn new(terrain: &TaskTerrain, camera: &Camera, photos: &[Pose]) -> PhotoIndex {
        let (lo, hi) = terrain.heightfield.extent_m();
        let cols = ((hi.x - lo.x) / BUCKET_M).ceil().max(1.0) as usize;
        let rows = ((hi.y - lo.y) / BUCKET_M).ceil().max(1.0) as usize;
        let mut buckets = vec![Vec::new(); cols * rows];
        for (k, pose) in photos.iter().enumerate() {
            let Some((min, max)) = photo_box_m(terrain, camera, pose) else {
                continue;
            };
            let cell = |q: Point2| {
                (
                    ((q.x - lo.x) / BUCKET_M)
                        .floor()
                        .clamp(0.0, cols as f64 - 1.0) as usize,
                    ((q.y - lo.y) / BUCKET_M)
                        .floor()
                        .clamp(0.0, rows as f64 - 1.0) as usize,
                )
            };
            let ((c0, r0), (c1, r1)) = (cell(min), cell(max));
            for r in r0..=r1 {
                for c in c0..=c1 {
                    buckets[r * cols + c].push(k as u32);
                }
            }
        }
        PhotoIndex {
            origin: lo,
            cols,
            rows,
            buckets,
        }
    }

    fn at(&self, p: Point2) -> &[u32] {
        let c = ((p.x - self.origin.x) / BUCKET_M).floor();
        let r = ((p.y - self.origin.y) / BUCKET_M).floor();
        if c < 0.0 || r < 0.0 || c >= self.cols as f64 || r >= self.rows as f64 {
            return &[];
        }
        &self.buckets[r as usize * self.cols + c as usize]
    }
}

/// What one photo makes of one cell's ground point.
enum Seen {
    OutOfFrame,
    /// In frame, but the ground faces away from the camera.
    FacingAway,
    /// In frame, but the terrain stands between.
    Occluded,
    Counted {
        gsd_cm: f64,
    },
}

/// The one rule of whether `pose` sees `ground` (its normal `normal`; `lifted`, the point the
/// line of sight is checked to, a clearance above it), for the whole plan and photo by photo.
fn photo_sees(
    pose: &Pose,
    camera: &Camera,
    terrain: &TaskTerrain,
    ground: Point3,
    normal: crate::geometry::Vector3,
    lifted: Point3,
) -> Seen {
    let Some(i) = pose.project(camera, ground) else {
        return Seen::OutOfFrame;
    };
    if !i.in_frame() {
        return Seen::OutOfFrame;
    }
    let Some(gsd_cm) = pose.gsd_cm(camera, ground, normal) else {
        return Seen::FacingAway;
    };
    if terrain.collider.blocks(pose.position_m, lifted) {
        return Seen::Occluded;
    }
    Seen::Counted { gsd_cm }
}

/// The ground a photo may see, local metres: its footprint's box, padded where ground
/// between the corners may bulge past it (or ten times its height around it where the
/// footprint does not meet the ground); None for a photo at or below the ground.
fn photo_box_m(terrain: &TaskTerrain, camera: &Camera, pose: &Pose) -> Option<(Point2, Point2)> {
    let p = pose.position_m;
    let below = terrain.elevation_m(p.x, p.y);
    if p.z <= below {
        return None;
    }
    Some(match pose.footprint(camera, terrain) {
        Some(corners) => {
            let mut min = Point2::new(f64::INFINITY, f64::INFINITY);
            let mut max = -min;
            for c in corners {
                min = min.inf(&c.xy());
                max = max.sup(&c.xy());
            }
            let pad = Vector2::repeat(0.1 * (max - min).max());
            (min - pad, max + pad)
        }
        None => {
            let r = Vector2::repeat(5.0 * (p.z - below));
            (p.xy() - r, p.xy() + r)
        }
    })
}

impl Coverage {
    /// No photo yet on `cells` cells.
    pub fn none(cells: usize) -> Coverage {
        Coverage {
            count: vec![0; cells],
            best_gsd_cm: vec![f32::NAN; cells],
            occluded: vec![0; cells],
            facing_away: vec![0; cells],
        }
    }

    /// Adds one photo, as it is taken: a survey's progress. The cells checked are those
    /// whose centres lie in the photo's box padded by one photo bucket, so every cell
    /// [`coverage`] would check this photo for is checked (a few more may be).
    pub fn add_photo(
        &mut self,
        grid: &CellGrid,
        terrain: &TaskTerrain,
        camera: &Camera,
        pose: &Pose,
        clearance_m: f64,
    ) {
        let Some((min, max)) = photo_box_m(terrain, camera, pose) else {
            return;
        };
        let pad = Vector2::repeat(BUCKET_M);
        for cell in grid.cells_in_box(terrain.georef.as_ref(), min - pad, max + pad) {
            if !grid.is_surveyed(cell) {
                continue;
            }
            let c = grid.centre_m(cell);
            let ground = Point3::new(c.x, c.y, terrain.elevation_m(c.x, c.y));
            let normal = terrain.heightfield.normal(c.x, c.y);
            let lifted = ground + crate::geometry::Vector3::z() * clearance_m;
            match photo_sees(pose, camera, terrain, ground, normal, lifted) {
                Seen::Counted { gsd_cm } => {
                    self.count[cell] += 1;
                    let best = &mut self.best_gsd_cm[cell];
                    if best.is_nan() || (gsd_cm as f32) < *best {
                        *best = gsd_cm as f32;
                    }
                }
                Seen::Occluded => self.occluded[cell] += 1,
                Seen::FacingAway => self.facing_away[cell] += 1,
                Seen::OutOfFrame => {}
            }
        }
    }
}

/// Every surveyed cell's photos and best GSD, from `photos` taken with `camera`.
pub fn coverage(
    grid: &CellGrid,
    terrain: &TaskTerrain,
    camera: &Camera,
    photos: &[Pose],
    clearance_m: f64,
) -> Coverage {
    let index = PhotoIndex::new(terrain, camera, photos);
    let per_cell: Vec<(u32, f32, u32, u32)> = (0..grid.len())
        .into_par_iter()
        .map(|cell| {
            if !grid.is_surveyed(cell) {
                return (0, f32::NAN, 0, 0);
            }
            let c = grid.centre_m(cell);
            let ground = Point3::new(c.x, c.y, terrain.elevation_m(c.x, c.y));
            let normal = terrain.heightfield.normal(c.x, c.y);
            let lifted = ground + crate::geometry::Vector3::z() * clearance_m;
            let (mut count, mut best, mut occluded, mut away) = (0u32, f64::INFINITY, 0u32, 0u32);
            for &k in index.at(c) {
                match photo_sees(&photos[k as usize], camera, terrain, ground, normal, lifted) {
                    Seen::Counted { gsd_cm } => {
                        count += 1;
                        best = best.min(gsd_cm);
                    }
                    Seen::Occluded => occluded += 1,
                    Seen::FacingAway => away += 1,
                    Seen::OutOfFrame => {}
                }
            }
            let best = if count > 0 { best as f32 } else { f32::NAN };
            (count, best, occluded, away)
        })
        .collect();
    Coverage {
        count: per_cell.iter().map(|c| c.0).collect(),
        best_gsd_cm: per_cell.iter().map(|c| c.1).collect(),
        occluded: per_cell.iter().map(|c| c.2).collect(),
        facing_away: per_cell.iter().map(|c| c.3).collect(),
    }
}

/// Minimum, 5th percentile, median and maximum (nearest rank).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    pub min: f64,
    pub p5: f64,
    pub p50: f64,
    pub max: f64,
}

impl Summary {
    /// The summary of `values` (NaNs left out); None without any.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Summary> {
        let mut v: Vec<f64> = values.into_iter().filter(|x| !x.is_nan()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Summary {
            min: v[0],
            p5: rank(0.05),
            p50: rank(0.5),
            max: v[v.len() - 1],
        })
    }
}

/// Why cells fall short of the targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    NoFlyZoneShadow,
    HiddenByTerrain,
    FacingAway,
    GsdTooCoarse,
    TooFewPhotos,
}

impl Reason {
    pub fn says(self) -> &'static str {
        match self {
            Reason::NoFlyZoneShadow => "in a no-fly zone's shadow (no line can be flown over it)",
            Reason::HiddenByTerrain => {
                "hidden by the terrain from photos that had it in frame (a cliff or gully the \
                 camera cannot see at that height)"
            }
            Reason::FacingAway => {
                "ground facing away from the photos (too steep for a nadir camera)"
            }
            Reason::GsdTooCoarse => "seen often enough, but only from too far or too obliquely",
            Reason::TooFewPhotos => "seen by too few photos",
        }
    }
}

/// Cells that fall short for one reason: how many, their share of the area, and where.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Shortfall {
    pub reason: Reason,
    pub says: &'static str,
    pub cells: usize,
    pub share: f64,
    /// The mean of their centres, and their bounding box (lon/lat, or local metres).
    pub centre: [f64; 2],
    pub min: [f64; 2],
    pub max: [f64; 2],
}

/// A plan's verification: the cells' figures and what they add up to.
#[derive(Debug, Clone)]
pub struct Verification {
    pub grid: CellGrid,
    pub coverage: Coverage,
    pub cells: usize,
    pub overlap_count: Summary,
    /// Over the cells seen at all.
    pub gsd_cm: Summary,
    pub unseen_cells: usize,
    pub area_meeting_targets: f64,
    pub min_photos: u32,
    pub max_gsd_cm: f64,
    pub shortfalls: Vec<Shortfall>,
}

/// How far a point lies from a convex keep-out (0 inside).
fn distance_to(k: &Convex, p: Point2) -> f64 {
    if k.contains(p) {
        return 0.0;
    }
    let v = k.vertices();
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            let ab = b - a;
            let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
            (p - (a + ab * t)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Checks `photos` against the targets on `grid`.
#[allow(clippy::too_many_arguments)]
pub fn verify(
    grid: CellGrid,
    terrain: &TaskTerrain,
    area: &SurveyArea,
    camera: &Camera,
    targets: &Targets,
    photos: &[Pose],
    clearance_m: f64,
) -> Verification {
    let coverage = coverage(&grid, terrain, camera, photos, clearance_m);
    let min_photos = targets.min_photos();
    let max_gsd_cm = targets.max_gsd_cm();
    let cells: Vec<usize> = (0..grid.len()).filter(|&c| grid.is_surveyed(c)).collect();
    let n = cells.len().max(1);
    let counts = cells.iter().map(|&c| coverage.count[c] as f64);
    let zero = Summary {
        min: 0.0,
        p5: 0.0,
        p50: 0.0,
        max: 0.0,
    };
    let overlap_count = Summary::of(counts).unwrap_or(zero);
    let gsd_cm =
        Summary::of(cells.iter().map(|&c| coverage.best_gsd_cm[c] as f64)).unwrap_or(Summary {
            min: f64::NAN,
            p5: f64::NAN,
            p50: f64::NAN,
            max: f64::NAN,
        });
    let unseen_cells = cells.iter().filter(|&&c| coverage.count[c] == 0).count();
    let meets = |c: usize| {
        coverage.count[c] >= min_photos && (coverage.best_gsd_cm[c] as f64) <= max_gsd_cm
    };
    let meeting = cells.iter().filter(|&&c| meets(c)).count();
    let [across_m, _] = camera.footprint_m(targets.height_agl_m(camera));
    let shadow_m = across_m / 2.0;
    let keep_outs = area.airspace.keep_outs();
    let reason = |c: usize| -> Reason {
        let p = grid.centre_m(c);
        let seen = coverage.count[c];
        if keep_outs.iter().any(|k| distance_to(k, p) < shadow_m) {
            Reason::NoFlyZoneShadow
        } else if seen < min_photos && seen + coverage.occluded[c] >= min_photos {
            Reason::HiddenByTerrain
        } else if seen < min_photos && seen + coverage.facing_away[c] >= min_photos {
            Reason::FacingAway
        } else if seen >= min_photos {
            Reason::GsdTooCoarse
        } else {
            Reason::TooFewPhotos
        }
    };
    let mut by_reason: Vec<(Reason, Vec<Point2>)> = Vec::new();
    for &c in cells.iter().filter(|&&c| !meets(c)) {
        let r = reason(c);
        let p = grid.centre_m(c);
        match by_reason.iter_mut().find(|(q, _)| *q == r) {
            Some((_, v)) => v.push(p),
            None => by_reason.push((r, vec![p])),
        }
    }
    let place = |p: Point2| -> [f64; 2] {
        match &terrain.georef {
            Some(g) => {
                let ll = g.lonlat_from_local(p);
                [ll.x, ll.y]
            }
            None => [p.x, p.y],
        }
    };
    let mut shortfalls: Vec<Shortfall> = by_reason
        .into_iter()
        .map(|(reason, points)| {
            let mean =
                points.iter().fold(Vector2::zeros(), |s, p| s + p.coords) / points.len() as f64;
            let placed: Vec<[f64; 2]> = points.iter().map(|&p| place(p)).collect();
            let min = placed
                .iter()
                .fold([f64::INFINITY; 2], |m, q| [m[0].min(q[0]), m[1].min(q[1])]);
            let max = placed.iter().fold([f64::NEG_INFINITY; 2], |m, q| {
                [m[0].max(q[0]), m[1].max(q[1])]
            });
            Shortfall {
                reason,
                says: reason.says(),
                cells: points.len(),
                share: points.len() as f64 / n as f64,
                centre: place(Point2::from(mean)),
                min,
                max,
            }
        })
        .collect();
    shortfalls.sort_by_key(|s| std::cmp::Reverse(s.cells));
    Verification {
        cells: cells.len(),
        overlap_count,
        gsd_cm,
        unseen_cells,
        area_meeting_targets: meeting as f64 / n as f64,
        min_photos,
        max_gsd_cm,
        shortfalls,
        grid,
        coverage,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::scenario::FlightBand;
    use crate::terrain::TerrainSpec;
    use std::path::Path;

    #[test]
    fn level_ground_at_80_and_70_percent_sees_every_inner_cell_15_times_at_the_gsd() {
        // Photos of a nadir Mavic 3E 93.77 m over level ground, 19.84 m apart on lines
        // 39.6 m apart: a point lies in 5 photos of a line (99.19 / 19.84) and on 3 lines
        // (132 / 39.6 = 3.33), 15 at least; every one of them sees it at H pitch / f = 2.5 cm.
        let camera = Camera::built_in("mavic3e").unwrap();
        let band = FlightBand {
            min_m: 50.0,
            max_m: 120.0,
        };
        let targets = Targets::checked(2.5, 0.8, 0.7, 0.1, &camera, band).unwrap();
        let terrain = TaskTerrain::load(&TerrainSpec::Flat, 400.0, Path::new(".")).unwrap();
        let area = SurveyArea::whole();
        let grid = CellGrid::new(&terrain, &area, 5.0).unwrap();
        let [photo_m, line_m] = targets.flat_spacing_m(&camera);
        let h = targets.height_agl_m(&camera);
        let mut photos = Vec::new();
        for j in -3..14 {
            for k in -5..26 {
                photos.push(Pose {
                    position_m: Point3::new(j as f64 * line_m, k as f64 * photo_m, h),
                    yaw_deg: 0.0,
                    pitch_deg: -90.0,
                });
            }
        }
        let v = verify(grid, &terrain, &area, &camera, &targets, &photos, 2.0);
        let inner: Vec<usize> = (0..v.grid.len())
            .filter(|&c| {
                let p = v.grid.centre_m(c);
                v.grid.is_surveyed(c)
                    && (100.0..300.0).contains(&p.x)
                    && (100.0..300.0).contains(&p.y)
            })
            .collect();
        assert!(inner.len() > 1000);
        let least = inner.iter().map(|&c| v.coverage.count[c]).min().unwrap();
        assert_eq!(least, 15);
        for &c in &inner {
            assert!(
                (v.coverage.best_gsd_cm[c] - 2.5).abs() < 1e-3,
                "{}",
                v.coverage.best_gsd_cm[c]
            );
        }
        assert_eq!(v.area_meeting_targets, 1.0);
        assert!(v.shortfalls.is_empty());
        // Every other line left out: a cell sees one line or two, and falls short.
        let sparse: Vec<Pose> = photos
            .iter()
            .filter(|p| ((p.position_m.x / line_m).round() as i64).rem_euclid(2) == 0)
            .copied()
            .collect();
        let grid = CellGrid::new(&terrain, &area, 5.0).unwrap();
        let v = verify(grid, &terrain, &area, &camera, &targets, &sparse, 2.0);
        assert!(v.area_meeting_targets < 0.3, "{}", v.area_meeting_targets);
        assert_eq!(v.shortfalls[0].reason, Reason::TooFewPhotos);
    }

    #[test]
    fn photos_added_one_by_one_count_what_the_whole_plan_counts() {
        // The rule: a survey's progress, photo by photo, ends where the check of all its
        // photos at once does (on steep, projected ground: Fuji through its UTM grid).
        let camera = Camera::built_in("mavic3e").unwrap();
        let terrain =
            TaskTerrain::load(&TerrainSpec::Fuji { tile: 8 }, 2000.0, Path::new(".")).unwrap();
        let grid = CellGrid::new(&terrain, &SurveyArea::whole(), 10.0).unwrap();
        let mut photos = Vec::new();
        for j in 0..6 {
            for k in 0..8 {
                let (x, y) = (700.0 + j as f64 * 40.0, 700.0 + k as f64 * 30.0);
                photos.push(Pose {
                    position_m: Point3::new(x, y, terrain.elevation_m(x, y) + 90.0),
                    yaw_deg: 15.0 * j as f64,
                    pitch_deg: -80.0,
                });
            }
        }
        let whole = coverage(&grid, &terrain, &camera, &photos, 2.0);
        let mut added = Coverage::none(grid.len());
        for p in &photos {
            added.add_photo(&grid, &terrain, &camera, p, 2.0);
        }
        assert!(whole.count.iter().filter(|&&n| n > 0).count() > 500);
        assert_eq!(added.count, whole.count);
        assert_eq!(added.occluded, whole.occluded);
        assert_eq!(added.facing_away, whole.facing_away);
        for (a, b) in added.best_gsd_cm.iter().zip(&whole.best_gsd_cm) {
            assert!(a == b || (a.is_nan() && b.is_nan()), "{a} {b}");
        }
    }

    #[test]
    fn a_cell_is_found_again_from_its_centre_through_the_dems_crs() {
        // The Fuji DEM is projected (UTM zone 54N): cells are in its metres, found from
        // local points through the georef.
        let terrain =
            TaskTerrain::load(&TerrainSpec::Fuji { tile: 0 }, 2000.0, Path::new(".")).unwrap();
        let grid = CellGrid::new(&terrain, &SurveyArea::whole(), 50.0).unwrap();
        let dem_crs = &terrain.georef.as_ref().unwrap().crs;
        let crs = grid.crs.as_ref().unwrap();
        assert!(crs.epsg().is_some() && crs.epsg() == dem_crs.epsg() && !crs.is_geographic());
        assert!((grid.step.x - 50.0).abs() < 0.5, "{}", grid.step);
        let g = terrain.georef.as_ref();
        for c in (0..grid.len()).step_by(97) {
            assert_eq!(grid.cell_at(g, grid.centre_m(c)), Some(c), "{c}");
        }
        assert_eq!(grid.cell_at(g, Point2::new(-5000.0, 0.0)), None);
    }

    #[test]
    fn summaries_take_the_nearest_rank() {
        let s = Summary::of((1..=100).map(f64::from)).unwrap();
        assert_eq!((s.min, s.p5, s.p50, s.max), (1.0, 5.0, 50.0, 100.0));
        let s = Summary::of([3.0, f64::NAN, 1.0]).unwrap();
        assert_eq!((s.min, s.p50, s.max), (1.0, 1.0, 3.0));
        assert!(Summary::of([f64::NAN]).is_none());
    }
}
