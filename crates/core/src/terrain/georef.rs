//! Where a task space lies on Earth, and the terrain it is cut from.
//!
//! A task space's local frame is the plane tangent to the WGS84 ellipsoid at its centre: x east
//! and y north in true metres, the south-west corner at the origin, whatever the DEM's CRS. So a
//! Web Mercator DEM at 35 N is not stretched by its 1 / cos(lat), nor a UTM one turned by its
//! grid convergence (1.3 degrees at Fuji), nor a continental projection's grid turned and
//! sheared far from its centre (ETRS89-LAEA at Fuji: 125 degrees from north).
//!
//! The DEM's posts are resampled onto a grid in that frame, at the DEM's own ground spacing,
//! with Keys' cubic convolution (GDAL's "cubic"): it passes through the posts and, unlike
//! bilinear resampling, does not flatten slopes between them. The grid passes through the DEM
//! post nearest the centre, so where the DEM's grid already runs east and north (lon/lat, Web
//! Mercator) the new posts fall on the DEM's own, within 0.5 % of a post across a task space.
//!
//! Elevations stay the DEM's (above its vertical datum at each post's longitude and latitude):
//! the tangent plane falls below the ellipsoid by d^2 / 2R, 0.16 m at a task space's corner,
//! which the models do not need.

use crate::geometry::{Point2, Vector2, Vector3, square_outline};
use crate::terrain::TerrainError;
use crate::terrain::crs::{Crs, WGS84_A_M, WGS84_E2, WGS84_F};
use crate::terrain::heightfield::Heightfield;
use crate::terrain::raster::{MAX_POSTS, PostTransform, Raster};

/// How far a DEM's grid axes may be from east and north for the new grid to keep the DEM's
/// spacing along each axis; beyond it, both axes take the side of a square of a cell's area.
const ALIGNED_WITHIN_DEG: f64 = 10.0;

/// Maps local task-space metres (the south-west corner at the origin) to longitude/latitude
/// and to the DEM's CRS.
#[derive(Debug, Clone, PartialEq)]
pub struct Georef {
    pub crs: Crs,
    /// The task space's centre, longitude and latitude (degrees, WGS84).
    pub centre_lonlat: Point2,
    /// Side of the task space: local (size/2, size/2) is the centre.
    pub size_m: f64,
}

impl Georef {
    pub fn new(crs: Crs, centre_lonlat: Point2, size_m: f64) -> Georef {
        Georef {
            crs,
            centre_lonlat,
            size_m,
        }
    }

    /// East and north of the centre.
    fn east_north_m(&self, local_m: Point2) -> Vector2 {
        local_m.coords - Vector2::repeat(self.size_m / 2.0)
    }

    /// Longitude and latitude of the ellipsoid's normal through a point of the tangent plane.
    pub fn lonlat_from_local(&self, local_m: Point2) -> Point2 {
        let f = Frame::at(self.centre_lonlat);
        let en = self.east_north_m(local_m);
        lonlat_from_ecef(f.centre + f.east * en.x + f.north * en.y)
    }

    /// The point of the tangent plane at a longitude and latitude (its height dropped).
    pub fn local_from_lonlat(&self, lonlat: Point2) -> Point2 {
        let f = Frame::at(self.centre_lonlat);
        let d = ecef_from_lonlat(lonlat) - f.centre;
        Point2::new(d.dot(&f.east), d.dot(&f.north)) + Vector2::repeat(self.size_m / 2.0)
    }

    /// The DEM's CRS coordinates of a local point.
    pub fn crs_from_local(&self, local_m: Point2) -> Result<Point2, TerrainError> {
        self.crs.xy_from_lonlat(self.lonlat_from_local(local_m))
    }

    pub fn local_from_crs(&self, crs_xy: Point2) -> Result<Point2, TerrainError> {
        Ok(self.local_from_lonlat(self.crs.lonlat_from_xy(crs_xy)?))
    }
}

/// The tangent plane at a point: its centre in Earth-centred metres and its unit east and
/// north vectors.
struct Frame {
    centre: Vector3,
    east: Vector3,
    north: Vector3,
}

impl Frame {
    fn at(centre_lonlat: Point2) -> Frame {
        let (lambda, phi) = (centre_lonlat.x.to_radians(), centre_lonlat.y.to_radians());
        Frame {
            centre: ecef_from_lonlat(centre_lonlat),
            east: Vector3::new(-lambda.sin(), lambda.cos(), 0.0),
            north: Vector3::new(
                -phi.sin() * lambda.cos(),
                -phi.sin() * lambda.sin(),
                phi.cos(),
            ),
        }
    }
}

/// Earth-centred, Earth-fixed metres of a point on the WGS84 ellipsoid.
fn ecef_from_lonlat(lonlat: Point2) -> Vector3 {
    let (lambda, phi) = (lonlat.x.to_radians(), lonlat.y.to_radians());
    let n = WGS84_A_M / (1.0 - WGS84_E2 * phi.sin().powi(2)).sqrt();
    Vector3::new(
        n * phi.cos() * lambda.cos(),
        n * phi.cos() * lambda.sin(),
        n * (1.0 - WGS84_E2) * phi.sin(),
    )
}

/// Longitude and latitude of the ellipsoid normal through an Earth-centred point near the
/// surface (Bowring's formula, then two fixed-point steps: sub-millimetre at any height here).
fn lonlat_from_ecef(p: Vector3) -> Point2 {
    let b = WGS84_A_M * (1.0 - WGS84_F);
    let ep2 = WGS84_E2 / (1.0 - WGS84_E2);
    let r = p.x.hypot(p.y);
    let theta = (p.z * WGS84_A_M).atan2(r * b);
    let mut phi =
        (p.z + ep2 * b * theta.sin().powi(3)).atan2(r - WGS84_E2 * WGS84_A_M * theta.cos().powi(3));
    for _ in 0..2 {
        let n = WGS84_A_M / (1.0 - WGS84_E2 * phi.sin().powi(2)).sqrt();
        let h = r / phi.cos() - n;
        phi = (p.z / r / (1.0 - WGS84_E2 * n / (n + h))).atan();
    }
    Point2::new(p.y.atan2(p.x).to_degrees(), phi.to_degrees())
}

/// The corners of a task space of side `size_m` centred on `centre_crs`, in the CRS:
/// south-west, south-east, north-east, north-west. On a UTM grid the square is turned by the
/// grid's convergence; on a Web Mercator one it is 1 / cos(lat) times its ground size.
pub fn task_space_corners_crs(
    crs: &Crs,
    centre_crs: Point2,
    size_m: f64,
) -> Result<[Point2; 4], TerrainError> {
    let g = Georef::new(crs.clone(), crs.lonlat_from_xy(centre_crs)?, size_m);
    let corner = |x: f64, y: f64| g.crs_from_local(Point2::new(x, y));
    Ok([
        corner(0.0, 0.0)?,
        corner(size_m, 0.0)?,
        corner(size_m, size_m)?,
        corner(0.0, size_m)?,
    ])
}

/// The new grid's post spacing (east, north): the DEM's ground spacing along its grid axes
/// where they run within [`ALIGNED_WITHIN_DEG`] of east and north (either way), else the side
/// of a square of one cell's ground area.
fn east_north_spacing_m(raster: &Raster, centre_crs: Point2) -> Result<Vector2, TerrainError> {
    let [x_axis, y_axis] = raster.crs.ground_axes_m(centre_crs)?;
    let (x_cell, y_cell) = (
        x_axis * raster.transform.step.x.abs(),
        y_axis * raster.transform.step.y.abs(),
    );
    let within =
        |v: Vector2, axis: usize| v[axis].abs() >= v.norm() * ALIGNED_WITHIN_DEG.to_radians().cos();
    let spacing = if within(x_cell, 0) && within(y_cell, 1) {
        Vector2::new(x_cell.norm(), y_cell.norm())
    } else {
        Vector2::repeat((x_cell.x * y_cell.y - x_cell.y * y_cell.x).abs().sqrt())
    };
    if spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
        Ok(spacing)
    } else {
        Err(TerrainError::Invalid(format!(
            "the DEM's posts have no ground spacing at its task space's centre ({}, {})",
            centre_crs.x, centre_crs.y
        )))
    }
}

/// Keys' cubic convolution weights (a = -1/2) of the posts at offsets -1, 0, 1, 2 from a
/// point a fraction `t` in [0, 1] past post 0.
fn cubic_weights(t: f64) -> [f64; 4] {
    let near = |d: f64| (1.5 * d - 2.5) * d * d + 1.0;
    let far = |d: f64| ((-0.5 * d + 2.5) * d - 4.0) * d + 2.0;
    [far(1.0 + t), near(t), near(1.0 - t), far(2.0 - t)]
}

/// Cubic convolution of a void-free raster at fractional `(col, row)` inside its posts; the
/// edge posts stand in for the ones beyond them.
fn sample_cubic(raster: &Raster, col_row: Point2) -> f64 {
    let last = |n: usize| n as i64 - 1;
    let (c, r) = (col_row.x.floor(), col_row.y.floor());
    let (wc, wr) = (cubic_weights(col_row.x - c), cubic_weights(col_row.y - r));
    let (c, r) = (c as i64, r as i64);
    let mut z = 0.0;
    for (j, wy) in wr.iter().enumerate() {
        let row = (r + j as i64 - 1).clamp(0, last(raster.height)) as usize;
        let mut along = 0.0;
        for (i, wx) in wc.iter().enumerate() {
            let col = (c + i as i64 - 1).clamp(0, last(raster.width)) as usize;
            along += wx * raster.at(col, row) as f64;
        }
        z += wy * along;
    }
    z
}

/// The most posts a task space with its surroundings may be resampled onto (4096 x 4096: 6 km
/// at 1.5 m posts), so that a DEM's spacing cannot ask for more memory than a DEM may take.
const MAX_TASK_POSTS: u64 = MAX_POSTS / 4;

/// Posts between the lattice's, along each axis, where a post's place on the raster is
/// interpolated rather than projected.
const LATTICE_POSTS: usize = 16;
/// How far, in posts, an interpolated place may be from the projected one at a lattice cell's
/// centre.
const LATTICE_TOLERANCE_POSTS: f64 = 1e-3;

/// `exact(col, row)` for every post of a `cols x rows` grid, row by row: projected on a lattice
/// every [`LATTICE_POSTS`] posts and bilinear between, which is 100 times faster than projecting
/// every post. The map from the tangent plane to a CRS bends by millimetres over a lattice cell
/// (about 500 m); each cell's centre is projected too, and a cell whose centre is off by more
/// than [`LATTICE_TOLERANCE_POSTS`], or whose corners do not all project, is projected post
/// by post.
fn raster_positions(
    cols: usize,
    rows: usize,
    exact: impl Fn(usize, usize) -> Option<Point2>,
) -> Vec<Option<Point2>> {
    let nodes = |n: usize| {
        let mut v: Vec<usize> = (0..n).step_by(LATTICE_POSTS).collect();
        if v.last() != Some(&(n - 1)) {
            v.push(n - 1);
        }
        v
    };
    let (node_cols, node_rows) = (nodes(cols), nodes(rows));
    let lattice: Vec<Option<Point2>> = node_rows
        .iter()
        .flat_map(|&r| node_cols.iter().map(move |&c| (c, r)))
        .map(|(c, r)| exact(c, r))
        .collect();
    let mut out = vec![None; cols * rows];
    for (j, rows_of_cell) in node_rows.windows(2).enumerate() {
        for (i, cols_of_cell) in node_cols.windows(2).enumerate() {
            let (c0, c1, r0, r1) = (
                cols_of_cell[0],
                cols_of_cell[1],
                rows_of_cell[0],
                rows_of_cell[1],
            );
            let node = |di: usize, dj: usize| lattice[(j + dj) * node_cols.len() + i + di];
            let corners = [node(0, 0), node(1, 0), node(0, 1), node(1, 1)];
            let [p00, p10, p01, p11] = corners.map(|p| p.unwrap_or(Point2::origin()).coords);
            let interpolated = |c: usize, r: usize| {
                let u = (c - c0) as f64 / (c1 - c0) as f64;
                let v = (r - r0) as f64 / (r1 - r0) as f64;
                let south = p00 + (p10 - p00) * u;
                let north = p01 + (p11 - p01) * u;
                Point2::from(south + (north - south) * v)
            };
            let (cm, rm) = ((c0 + c1) / 2, (r0 + r1) / 2);
            let trusted = corners.iter().all(Option::is_some)
                && exact(cm, rm).is_some_and(|p| {
                    (p - interpolated(cm, rm)).abs().max() <= LATTICE_TOLERANCE_POSTS
                });
            for r in r0..=r1 {
                for c in c0..=c1 {
                    out[r * cols + c] = if trusted {
                        Some(interpolated(c, r))
                    } else {
                        exact(c, r)
                    };
                }
            }
        }
    }
    out
}

/// The raster resampled onto the local frame of a task space of side `size_m` centred on
/// `centre_crs` (the raster's CRS), with up to `surroundings_m` beyond it on each side where the
/// DEM reaches; unshifted, voids filled first.
pub fn local_grid(
    raster: &Raster,
    centre_crs: Point2,
    size_m: f64,
    surroundings_m: f64,
) -> Result<(Heightfield, Georef), TerrainError> {
    let centre_lonlat = raster.crs.lonlat_from_xy(centre_crs)?;
    let georef = Georef::new(raster.crs.clone(), centre_lonlat, size_m);
    let spacing = east_north_spacing_m(raster, centre_crs)?;
    let does_not_fit = || {
        TerrainError::Invalid(format!(
            "a {size_m} m task space centred at lon {:.5}, lat {:.5} does not fit inside the DEM",
            centre_lonlat.x, centre_lonlat.y
        ))
    };
    // The task space's edges on the DEM first: cheap, and it bounds the grid below by the
    // DEM's own posts.
    let on_dem = |local: Point2| {
        georef
            .crs_from_local(local)
            .is_ok_and(|xy| raster.within_posts(raster.transform.col_row(xy)))
    };
    const EDGE_PROBES: usize = 8;
    if !square_outline(size_m, EDGE_PROBES).all(|offset| on_dem(Point2::from(offset))) {
        return Err(does_not_fit());
    }
    // The posts: x = phase.x + k spacing.x, through the DEM post nearest the centre.
    let nearest = raster.transform.col_row(centre_crs).map(f64::round);
    let phase = georef
        .local_from_crs(raster.transform.xy(nearest.x, nearest.y))?
        .coords
        .zip_map(&spacing, |p, s| p.rem_euclid(s));
    let index = |m: f64, axis: usize| (m - phase[axis]) / spacing[axis];
    let (k0, k1) = (
        Vector2::new(index(-surroundings_m, 0), index(-surroundings_m, 1)).map(f64::floor),
        Vector2::new(
            index(size_m + surroundings_m, 0),
            index(size_m + surroundings_m, 1),
        )
        .map(f64::ceil),
    );
    let posts = k1 - k0 + Vector2::repeat(1.0);
    let post_count = posts.x * posts.y;
    if !post_count.is_finite() || post_count > MAX_TASK_POSTS as f64 {
        return Err(TerrainError::Invalid(format!(
            "a {size_m} m task space and its {surroundings_m} m surroundings on the DEM's posts \
             ({:.3} x {:.3} m apart on the ground) would take {:.0} x {:.0} posts, more than the \
             {MAX_TASK_POSTS} a task space may have",
            spacing.x, spacing.y, posts.x, posts.y
        )));
    }
    let (cols, rows) = (posts.x as usize, posts.y as usize);
    let post_m = |c: usize, r: usize| {
        Point2::from(phase + (k0 + Vector2::new(c as f64, r as f64)).component_mul(&spacing))
    };
    // Each post's fractional (col, row) on the raster; None beyond it or its CRS.
    let exact = |c: usize, r: usize| {
        georef
            .crs_from_local(post_m(c, r))
            .ok()
            .map(|xy| raster.transform.col_row(xy))
    };
    let sources: Vec<Option<Point2>> = raster_positions(cols, rows, exact)
        .into_iter()
        .map(|p| p.filter(|&p| raster.within_posts(p)))
        .collect();
    // Shrink the grid side by side until every post is on the DEM, each time dropping the side
    // with the largest share of posts beyond it (a row beyond the DEM's north edge before the
    // columns beyond its east edge that also make that row partly beyond); the task space
    // itself must stay, with the posts just around its edges.
    let inside = |c: usize, r: usize| sources[r * cols + c].is_some();
    let task_first = |axis: usize| (index(0.0, axis).floor() - k0[axis]) as usize;
    let task_last = |axis: usize| (index(size_m, axis).ceil() - k0[axis]) as usize;
    let (mut c0, mut c1, mut r0, mut r1) = (0, cols - 1, 0, rows - 1);
    loop {
        let share_beyond = |posts: &mut dyn Iterator<Item = (usize, usize)>| {
            let (mut beyond, mut all) = (0usize, 0usize);
            for (c, r) in posts {
                beyond += usize::from(!inside(c, r));
                all += 1;
            }
            beyond as f64 / all as f64
        };
        // West, east, south, north.
        let shares = [
            share_beyond(&mut (r0..=r1).map(|r| (c0, r))),
            share_beyond(&mut (r0..=r1).map(|r| (c1, r))),
            share_beyond(&mut (c0..=c1).map(|c| (c, r0))),
            share_beyond(&mut (c0..=c1).map(|c| (c, r1))),
        ];
        let (side, &share) = shares
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
            .unwrap_or((0, &0.0));
        if share == 0.0 {
            break;
        }
        let at_task = [
            c0 >= task_first(0),
            c1 <= task_last(0),
            r0 >= task_first(1),
            r1 <= task_last(1),
        ];
        if at_task[side] {
            return Err(does_not_fit());
        }
        match side {
            0 => c0 += 1,
            1 => c1 -= 1,
            2 => r0 += 1,
            _ => r1 -= 1,
        }
    }
    let kept = || (r0..=r1).flat_map(move |r| (c0..=c1).map(move |c| (c, r)));
    let source = |c: usize, r: usize| sources[r * cols + c].unwrap_or(Point2::origin());
    // The raster's posts under the grid and the cubic's reach, voids filled.
    let (lo, hi) = kept().fold(
        (
            Point2::from(Vector2::repeat(f64::INFINITY)),
            Point2::origin(),
        ),
        |(lo, hi), (c, r)| {
            let p = source(c, r);
            (lo.inf(&p), hi.sup(&p))
        },
    );
    let (sc0, sr0) = (
        (lo.x.floor() - 1.0).max(0.0) as usize,
        (lo.y.floor() - 1.0).max(0.0) as usize,
    );
    let (sc1, sr1) = (
        ((hi.x.ceil() + 2.0) as usize).min(raster.width - 1),
        ((hi.y.ceil() + 2.0) as usize).min(raster.height - 1),
    );
    let mut heights = Vec::with_capacity((sc1 - sc0 + 1) * (sr1 - sr0 + 1));
    for r in sr0..=sr1 {
        heights.extend((sc0..=sc1).map(|c| raster.at(c, r)));
    }
    let mut under = Raster::new(
        sc1 - sc0 + 1,
        sr1 - sr0 + 1,
        heights,
        raster.crs.clone(),
        PostTransform {
            origin: raster.transform.xy(sc0 as f64, sr0 as f64),
            step: raster.transform.step,
        },
    )?;
    if under.void_count() == under.width * under.height {
        // The window alone is void; the DEM may well have elevations elsewhere.
        let valid = raster.width * raster.height - raster.void_count();
        return Err(TerrainError::Invalid(format!(
            "the task space's window of the DEM is all voids ({} posts), while {valid} of its \
             {} posts have elevations: place the task space elsewhere (an --area over them, \
             or a scenario's terrain.centre_lonlat)",
            under.width * under.height,
            raster.width * raster.height
        )));
    }
    if under.void_count() > 0 {
        under.fill_voids()?;
    }
    let shift = Vector2::new(sc0 as f64, sr0 as f64);
    let heights = kept()
        .map(|(c, r)| sample_cubic(&under, source(c, r) - shift) as f32)
        .collect();
    let hf = Heightfield::new(c1 - c0 + 1, r1 - r0 + 1, post_m(c0, r0), spacing, heights);
    Ok((hf, georef))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::crs::metres_per_degree;

    #[test]
    fn the_local_frame_is_true_metres_east_and_north() {
        let g = Georef::new(Crs::wgs84(), Point2::new(138.7274, 35.3606), 2000.0);
        let centre = g.lonlat_from_local(Point2::new(1000.0, 1000.0));
        assert!((centre - g.centre_lonlat).norm() < 1e-12, "{centre:?}");
        // 1 km east and north of the centre, by the radii of curvature there (exact to the
        // plane's curvature, a few millimetres at this distance).
        let m = metres_per_degree(35.3606);
        let east = g.lonlat_from_local(Point2::new(2000.0, 1000.0));
        let north = g.lonlat_from_local(Point2::new(1000.0, 2000.0));
        assert!(
            ((east.x - 138.7274) * m.x - 1000.0).abs() < 0.01,
            "{east:?}"
        );
        assert!((east.y - 35.3606).abs() * m.y < 0.1, "{east:?}");
        assert!(
            ((north.y - 35.3606) * m.y - 1000.0).abs() < 0.01,
            "{north:?}"
        );
        assert!((north.x - 138.7274).abs() < 1e-12, "{north:?}");
        // Back from lon/lat lands on the plane along the normal there, which leans by d / R
        // from the plane's: the round trip is off by the plane's height above the ellipsoid
        // times that, 2.2 mm at 5.7 km, 0.3 mm at a task space's farthest surroundings.
        for (p, within_m) in [
            (Point2::new(-3000.0, 5000.0), 3e-3),
            (Point2::new(0.0, 0.0), 1e-4),
            (Point2::new(3000.0, -1000.0), 4e-4),
        ] {
            let back = g.local_from_lonlat(g.lonlat_from_local(p));
            assert!((back - p).norm() < within_m, "{p:?} -> {back:?}");
        }
    }

    #[test]
    fn cubic_convolution_passes_through_posts_and_keeps_a_cubic_s_slope() {
        // At a post the weights pick it alone; they always sum to one.
        assert_eq!(cubic_weights(0.0), [0.0, 1.0, 0.0, 0.0]);
        for t in [0.1, 0.5, 0.93] {
            assert!((cubic_weights(t).iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        // Keys' kernel reproduces quadratics: z = col^2 between posts.
        let raster = Raster::new(
            8,
            8,
            (0..64).map(|i| ((i % 8) * (i % 8)) as f32).collect(),
            Crs::wgs84(),
            PostTransform {
                origin: Point2::new(138.0, 35.0),
                step: Vector2::new(0.001, -0.001),
            },
        )
        .unwrap();
        let z = sample_cubic(&raster, Point2::new(3.3, 4.0));
        assert!((z - 3.3 * 3.3).abs() < 1e-9, "{z}");
    }

    /// A raster of `n x n` posts `step` CRS units apart centred on `centre` whose elevation is
    /// `elevation(lon/lat)`.
    fn raster_of(
        crs: Crs,
        centre: Point2,
        step: f64,
        n: usize,
        elevation: impl Fn(Point2) -> f64,
    ) -> Raster {
        let half = step * (n as f64 - 1.0) / 2.0;
        let transform = PostTransform {
            origin: centre + Vector2::new(-half, half),
            step: Vector2::new(step, -step),
        };
        let values = (0..n * n)
            .map(|i| {
                let xy = transform.xy((i % n) as f64, (i / n) as f64);
                elevation(crs.lonlat_from_xy(xy).unwrap()) as f32
            })
            .collect();
        Raster::new(n, n, values, crs, transform).unwrap()
    }

    /// Ground metres east and north of (138.7, 35.36) at a lon/lat, by the radii there.
    fn east_north_of_fuji(ll: Point2) -> Vector2 {
        (ll - Point2::new(138.7, 35.36)).component_mul(&metres_per_degree(35.36))
    }

    #[test]
    fn a_web_mercator_dem_is_cut_in_ground_metres() {
        // Elevation = ground metres east of the centre, on a Web Mercator grid at 35 N, where a
        // Mercator metre is about cos(35) of a ground metre: the task space must still rise
        // 1 m per metre, be 2 km wide on the ground, and keep the DEM's posts.
        let crs = Crs::from_epsg(3857).unwrap();
        let centre_ll = Point2::new(138.7, 35.36);
        let centre = crs.xy_from_lonlat(centre_ll).unwrap();
        let raster = raster_of(crs.clone(), centre, 40.0, 401, |ll| {
            east_north_of_fuji(ll).x
        });
        let (hf, g) = local_grid(&raster, centre, 2000.0, 1000.0).unwrap();
        let rise = hf.elevation_m(1800.0, 1000.0) - hf.elevation_m(200.0, 1000.0);
        assert!((rise - 1600.0).abs() < 0.5, "{rise}");
        let spacing = 40.0 * crs.metres_per_unit(centre).unwrap().x;
        assert!(
            (hf.spacing_m().x - spacing).abs() < 1e-6,
            "{:?}",
            hf.spacing_m()
        );
        let west = g.lonlat_from_local(Point2::new(0.0, 1000.0));
        let east = g.lonlat_from_local(Point2::new(2000.0, 1000.0));
        let width_m = (east.x - west.x) * metres_per_degree(35.36).x;
        assert!((width_m - 2000.0).abs() < 1.0, "{width_m}");
        let mid = g.lonlat_from_local(Point2::new(1000.0, 1000.0));
        assert!((mid - centre_ll).norm() < 1e-9);
        // The centre post is the DEM's own, and the others are within a few hundredths of a
        // post of the DEM's.
        let c = hf.locate(1000.0, 1000.0);
        let post = hf.post_xy(c.col, c.row)
            + Vector2::new(c.u.round(), c.v.round()).component_mul(&hf.spacing_m());
        let dem_post = g.local_from_crs(centre).unwrap();
        assert!((post - dem_post).norm() < 1e-6, "{post:?} {dem_post:?}");
        assert!(off_the_dems_posts(&hf, &g, &raster) < 0.01);
    }

    /// How far (in posts, the largest over x and y) a heightfield's posts over the task space
    /// lie from the raster's nearest.
    fn off_the_dems_posts(hf: &Heightfield, g: &Georef, raster: &Raster) -> f64 {
        let mut worst: f64 = 0.0;
        for r in 0..hf.rows() {
            for c in 0..hf.cols() {
                let p = hf.post_xy(c, r);
                if (0.0..=g.size_m).contains(&p.x) && (0.0..=g.size_m).contains(&p.y) {
                    let at = raster.transform.col_row(g.crs_from_local(p).unwrap());
                    worst = worst.max((at - at.map(f64::round)).abs().max());
                }
            }
        }
        worst
    }

    #[test]
    fn a_lon_lat_dem_keeps_its_own_posts() {
        // Meridians lean on the tangent plane and degrees of longitude shrink northwards, so
        // the posts drift off the DEM's away from the centre: measured, 0.0043 of a post
        // (0.1 m) at worst over a task space on 1 arc-second posts.
        let centre = Point2::new(138.7, 35.36);
        let raster = raster_of(Crs::wgs84(), centre, 1.0 / 3600.0, 301, |ll| {
            east_north_of_fuji(ll).x
        });
        let (hf, g) = local_grid(&raster, centre, 2000.0, 0.0).unwrap();
        let off = off_the_dems_posts(&hf, &g, &raster);
        assert!(off < 0.01, "{off}");
    }

    #[test]
    fn a_grid_turned_and_sheared_far_from_east_north_is_resampled_onto_it() {
        // ETRS89-LAEA Europe at Fuji, 130 degrees of longitude from its centre: the grid runs
        // 125 degrees from north and its axes are 30 degrees from square. A plane rising 0.1 m
        // per metre north must still rise so along the task space's y, and not along its x.
        let crs = Crs::from_epsg(3035).unwrap();
        let centre = crs.xy_from_lonlat(Point2::new(138.7, 35.36)).unwrap();
        let raster = raster_of(crs, centre, 30.0, 301, |ll| 0.1 * east_north_of_fuji(ll).y);
        let (hf, g) = local_grid(&raster, centre, 2000.0, 0.0).unwrap();
        for (x, y) in [
            (100.0, 100.0),
            (1000.0, 1000.0),
            (1900.0, 300.0),
            (400.0, 1800.0),
        ] {
            let grad = hf.gradient(x, y);
            assert!(
                grad.x.abs() < 1e-3 && (grad.y - 0.1).abs() < 1e-3,
                "{x} {y}: {grad:?}"
            );
        }
        let n = g.local_from_lonlat(Point2::new(138.7, 35.365));
        assert!((n.x - 1000.0).abs() < 0.01, "{n:?}");
    }

    #[test]
    fn a_utm_task_space_is_turned_by_the_grid_convergence_on_the_dem() {
        // UTM zone 54 at Fuji, west of its central meridian: true north runs 1.3 degrees east
        // of grid north, and the task space's east edge with it.
        let utm = Crs::from_epsg(32654).unwrap();
        let centre = utm.xy_from_lonlat(Point2::new(138.7, 35.36)).unwrap();
        let [sw, se, ne, _] = task_space_corners_crs(&utm, centre, 2000.0).unwrap();
        let turn = (ne - se).x.atan2((ne - se).y).to_degrees();
        assert!((turn - 1.33).abs() < 0.05, "{turn}");
        assert!(((se - sw).norm() / 2000.0 - 1.0).abs() < 2e-4);
    }

    #[test]
    fn interpolated_places_agree_with_projected_ones_and_a_bent_cell_is_projected() {
        // Rule: every post's place is within LATTICE_TOLERANCE_POSTS of its projection.
        let utm = Crs::from_epsg(32654).unwrap();
        let g = Georef::new(utm.clone(), Point2::new(138.7, 35.36), 2000.0);
        let exact = |c: usize, r: usize| {
            g.crs_from_local(Point2::new(
                c as f64 * 30.0 - 2000.0,
                r as f64 * 30.0 - 2000.0,
            ))
            .ok()
            .map(|xy| xy / 30.0)
        };
        let (cols, rows) = (203, 190);
        let places = raster_positions(cols, rows, exact);
        let worst = (0..rows)
            .flat_map(|r| (0..cols).map(move |c| (c, r)))
            .map(|(c, r)| {
                (places[r * cols + c].unwrap() - exact(c, r).unwrap())
                    .abs()
                    .max()
            })
            .fold(0.0, f64::max);
        assert!(worst <= LATTICE_TOLERANCE_POSTS, "{worst}");
        // A map that bends sharply inside one lattice cell: that cell is projected post by
        // post, the others still interpolated.
        let bent = |c: usize, r: usize| {
            let x = c as f64;
            Some(Point2::new(
                if x > 20.0 { x + (x - 20.0).powi(2) } else { x },
                r as f64,
            ))
        };
        let places = raster_positions(40, 20, bent);
        for r in 0..20 {
            for c in 0..40 {
                assert_eq!(places[r * 40 + c], bent(c, r), "{c} {r}");
            }
        }
        // A corner that does not project leaves its cell to the posts themselves.
        let holed =
            |c: usize, r: usize| (c != 0 || r != 0).then(|| Point2::new(c as f64, r as f64));
        let places = raster_positions(40, 20, holed);
        assert_eq!(places[0], None);
        assert_eq!(places[1], Some(Point2::new(1.0, 0.0)));
    }

    #[test]
    fn a_task_space_beyond_the_dem_is_refused() {
        let raster = raster_of(Crs::wgs84(), Point2::new(138.7, 35.36), 0.001, 20, |_| 1.0);
        let err = local_grid(&raster, Point2::new(138.7, 35.36), 2000.0, 0.0).unwrap_err();
        assert!(
            err.to_string().contains("does not fit inside the DEM"),
            "{err}"
        );
        // Posts 3 mm apart, enough of them for the task space: its 9 km of surroundings would
        // take 6 x 10^6 posts a side, refused before anything that size is allocated.
        let specks = raster_of(Crs::wgs84(), Point2::new(138.7, 35.36), 3e-8, 1200, |_| 1.0);
        let err = local_grid(&specks, Point2::new(138.7, 35.36), 2.0, 9000.0).unwrap_err();
        assert!(err.to_string().contains("more than the"), "{err}");
        // With surroundings the grid stops within a post of the DEM's edge, 20 posts (1818 m)
        // east of the centre.
        let raster = raster_of(Crs::wgs84(), Point2::new(138.7, 35.36), 0.001, 41, |_| 1.0);
        let (hf, _) = local_grid(&raster, Point2::new(138.7, 35.36), 2000.0, 5000.0).unwrap();
        let (lo, hi) = hf.extent_m();
        let edge_m = 1000.0 + 20.0 * 0.001 * metres_per_degree(35.36).x;
        assert!(hi.x <= edge_m && hi.x > edge_m - hf.spacing_m().x, "{hi:?}");
        assert!((lo.x - (2000.0 - hi.x)).abs() < 1.0, "{lo:?} {hi:?}");
    }
}
