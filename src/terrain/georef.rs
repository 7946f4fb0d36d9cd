//! Where a task space lies on Earth, and the DEM posts it is cut from.
//!
//! The local frame is the DEM's own grid about the task space's centre, each axis scaled to
//! true metres on the ground there: `local = (crs_xy - origin_crs) * metres_per_unit`. A Web
//! Mercator DEM at 35 N is thus not stretched by its 1 / cos(lat), nor a geographic one by its
//! degrees, and the posts are the DEM's own, not resampled. The frame's axes are the grid's,
//! so the grid must run (nearly) east and north at the centre: a UTM grid turns by its
//! convergence (1.3 degrees at Fuji in zone 54), well inside [`MAX_GRID_TURN_DEG`]; a grid turned
//! or sheared further (a continental projection far from its centre) is refused by name.

use crate::geometry::{Point2, Vector2};
use crate::terrain::TerrainError;
use crate::terrain::crs::Crs;
use crate::terrain::heightfield::Heightfield;
use crate::terrain::raster::Raster;

/// How far a DEM's grid may turn from east-north at a task space's centre: beyond it, the task
/// space's axes would no longer be east and north. 5 degrees holds every UTM zone to 60 degrees
/// of latitude.
pub const MAX_GRID_TURN_DEG: f64 = 5.0;
/// How far the grid's axes may be from square on the ground at the centre.
pub const MAX_GRID_SHEAR_DEG: f64 = 0.5;

/// Maps local task-space metres (the south-west corner at the origin) to the DEM's CRS and to
/// longitude/latitude.
#[derive(Debug, Clone, PartialEq)]
pub struct Georef {
    pub crs: Crs,
    /// The local frame's origin (the task space's south-west corner) in the CRS.
    pub origin_crs: Point2,
    /// Ground metres per CRS unit along x and y at the task space's centre.
    pub metres_per_unit: Vector2,
}

impl Georef {
    pub fn crs_from_local(&self, local_m: Point2) -> Point2 {
        self.origin_crs + local_m.coords.component_div(&self.metres_per_unit)
    }

    pub fn local_from_crs(&self, crs: Point2) -> Point2 {
        Point2::from((crs - self.origin_crs).component_mul(&self.metres_per_unit))
    }

    pub fn lonlat_from_local(&self, local_m: Point2) -> Result<Point2, TerrainError> {
        self.crs.lonlat_from_xy(self.crs_from_local(local_m))
    }

    pub fn local_from_lonlat(&self, lonlat: Point2) -> Result<Point2, TerrainError> {
        Ok(self.local_from_crs(self.crs.xy_from_lonlat(lonlat)?))
    }
}

/// The bearings (degrees clockwise from north) of the CRS's +x and +y axes on the ground at
/// `xy`: 90 and 0 for a grid running east and north.
pub fn grid_bearings_deg(crs: &Crs, xy: Point2) -> Result<(f64, f64), TerrainError> {
    let bearing = |d: Vector2| d.x.atan2(d.y).to_degrees();
    let [x_axis, y_axis] = crs.ground_axes_m(xy)?;
    Ok((bearing(x_axis), bearing(y_axis)))
}

/// Half the side of a task space of side `size_m` centred on `centre_crs`, in the CRS's units
/// along x and y: what the task space spans either side of its centre on a DEM.
pub fn half_side_crs(crs: &Crs, centre_crs: Point2, size_m: f64) -> Result<Vector2, TerrainError> {
    Ok(half_side(crs.metres_per_unit(centre_crs)?, size_m))
}

fn half_side(metres_per_unit: Vector2, size_m: f64) -> Vector2 {
    Vector2::repeat(size_m / 2.0).component_div(&metres_per_unit)
}

/// The raster's posts over a task space of side `size_m` centred on `centre_crs` and up to
/// `surroundings_m` beyond it, in local metres (unshifted), with voids filled.
pub fn local_grid(
    raster: &Raster,
    centre_crs: Point2,
    size_m: f64,
    surroundings_m: f64,
) -> Result<(Heightfield, Georef), TerrainError> {
    let centre_lonlat = raster.crs.lonlat_from_xy(centre_crs)?;
    let (x_bearing, y_bearing) = grid_bearings_deg(&raster.crs, centre_crs)?;
    let turn = y_bearing;
    // The axes' angle from square, in (-180, 180].
    let shear = (x_bearing - y_bearing - 90.0 + 180.0).rem_euclid(360.0) - 180.0;
    if turn.abs() > MAX_GRID_TURN_DEG || shear.abs() > MAX_GRID_SHEAR_DEG {
        return Err(TerrainError::UnsupportedCrs(format!(
            "{}: at lon {:.5}, lat {:.5} its grid runs {y_bearing:.1} degrees from north and \
             its axes are {:.1} degrees from square; a task space is cut along the DEM's grid, \
             which must run within {MAX_GRID_TURN_DEG} degrees of north and within \
             {MAX_GRID_SHEAR_DEG} of square (reproject the DEM, e.g. to its UTM zone)",
            raster.crs.name(),
            centre_lonlat.x,
            centre_lonlat.y,
            shear.abs()
        )));
    }
    let metres_per_unit = raster.crs.metres_per_unit(centre_crs)?;
    // One scale for the frame and the task space's extent, probed once.
    let half = half_side(metres_per_unit, size_m);
    let georef = Georef {
        crs: raster.crs.clone(),
        origin_crs: centre_crs - half,
        metres_per_unit,
    };
    // Posts in local metres: x = a_x + col * s_x, y = a_y + row * s_y (s_y < 0 north-up).
    let post0 = georef.local_from_crs(raster.transform.origin);
    let step = raster.transform.step.component_mul(&metres_per_unit);
    let index_range = |axis: usize, count: usize, lo_m: f64, hi_m: f64| {
        let (a, b) = (
            (lo_m - post0[axis]) / step[axis],
            (hi_m - post0[axis]) / step[axis],
        );
        let (first, last) = (a.min(b).floor(), a.max(b).ceil());
        let clamp = |i: f64| i.clamp(0.0, count as f64 - 1.0) as usize;
        let inside = first >= 0.0 && last <= count as f64 - 1.0;
        (clamp(first), clamp(last), inside)
    };
    let (_, _, x_inside) = index_range(0, raster.width, 0.0, size_m);
    let (_, _, y_inside) = index_range(1, raster.height, 0.0, size_m);
    if !(x_inside && y_inside) {
        return Err(TerrainError::Invalid(format!(
            "a {size_m} m task space centred at lon {:.5}, lat {:.5} does not fit inside the DEM",
            centre_lonlat.x, centre_lonlat.y
        )));
    }
    let (c0, c1, _) = index_range(0, raster.width, -surroundings_m, size_m + surroundings_m);
    let (r0, r1, _) = index_range(1, raster.height, -surroundings_m, size_m + surroundings_m);
    let (cols, rows) = (c1 - c0 + 1, r1 - r0 + 1);
    // Local rows run south to north; flip the raster's rows when they run north to south.
    let north_up = step[1] < 0.0;
    let mut heights = Vec::with_capacity(cols * rows);
    for r in 0..rows {
        let src_row = if north_up { r1 - r } else { r0 + r };
        heights.extend((c0..=c1).map(|c| raster.at(c, src_row)));
    }
    let mut window = Raster::new(cols, rows, heights, raster.crs.clone(), raster.transform)?;
    if window.void_count() > 0 {
        window.fill_voids()?;
    }
    let south_row = if north_up { r1 } else { r0 };
    let origin = post0 + Vector2::new(c0 as f64, south_row as f64).component_mul(&step);
    let hf = Heightfield::new(cols, rows, origin, step.abs(), window.elevations_m);
    Ok((hf, georef))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::crs::metres_per_degree;
    use crate::terrain::raster::PostTransform;

    #[test]
    fn a_web_mercator_dem_is_cut_in_ground_metres() {
        // Elevation = ground metres east of the centre, on a Web Mercator grid at 35 N, where a
        // Mercator metre is about cos(35) of a ground metre: the task space must still rise
        // 1 m per metre, and be 2 km wide on the ground.
        let crs = Crs::from_epsg(3857).unwrap();
        let centre_ll = Point2::new(138.7, 35.0);
        let centre = crs.xy_from_lonlat(centre_ll).unwrap();
        let (step, n) = (40.0, 400usize);
        let origin = centre + Vector2::new(-step * 200.0, step * 200.0);
        let scale = crs.metres_per_unit(centre).unwrap();
        let values = (0..n * n)
            .map(|i| (((i % n) as f64 - 200.0) * step * scale.x) as f32)
            .collect();
        let transform = PostTransform {
            origin,
            step: Vector2::new(step, -step),
        };
        let raster = Raster::new(n, n, values, crs, transform).unwrap();
        let (hf, g) = local_grid(&raster, centre, 2000.0, 1000.0).unwrap();
        let rise = hf.elevation_m(1800.0, 1000.0) - hf.elevation_m(200.0, 1000.0);
        assert!((rise - 1600.0).abs() < 0.5, "{rise}");
        let west = g.lonlat_from_local(Point2::new(0.0, 1000.0)).unwrap();
        let east = g.lonlat_from_local(Point2::new(2000.0, 1000.0)).unwrap();
        let width_m = (east.x - west.x) * metres_per_degree(35.0).x;
        assert!((width_m - 2000.0).abs() < 1.0, "{width_m}");
        let mid = g.lonlat_from_local(Point2::new(1000.0, 1000.0)).unwrap();
        assert!((mid - centre_ll).norm() < 1e-9);
    }

    #[test]
    fn a_grid_turned_far_from_north_is_refused_by_name() {
        // ETRS89-LAEA Europe at Fuji, 130 degrees of longitude from its centre.
        let crs = Crs::from_epsg(3035).unwrap();
        let centre = crs.xy_from_lonlat(Point2::new(138.7, 35.36)).unwrap();
        let (x, y) = grid_bearings_deg(&crs, centre).unwrap();
        assert!(
            (y - 125.2).abs() < 0.5 && (x + 175.1).abs() < 0.5,
            "{x} {y}"
        );
        let raster = Raster::new(
            100,
            100,
            vec![0.0; 10_000],
            crs,
            PostTransform {
                origin: centre + Vector2::new(-1500.0, 1500.0),
                step: Vector2::new(30.0, -30.0),
            },
        )
        .unwrap();
        let err = local_grid(&raster, centre, 2000.0, 0.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("EPSG:3035 (ETRS89 / LAEA Europe)"), "{err}");
        assert!(err.contains("degrees from north"), "{err}");
        // UTM at Fuji turns by its convergence, about 1.3 degrees.
        let utm = Crs::from_epsg(32654).unwrap();
        let at = utm.xy_from_lonlat(Point2::new(138.7, 35.36)).unwrap();
        let (x, y) = grid_bearings_deg(&utm, at).unwrap();
        assert!(
            (y + 1.32).abs() < 0.05 && (x - 90.0 - y).abs() < 0.01,
            "{x} {y}"
        );
    }
}
