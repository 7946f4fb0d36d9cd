//! The bundled Mt Fuji DEM and the ten task spaces of the paper cut from it.
//!
//! The DEM (`terrain/fuji_utm54n_30m.tif`, see terrain/README.md) is compiled into the binary.
//!
//! # How the ten task spaces are chosen
//! 1. Candidates: 2 km squares aligned with the UTM grid whose south-west corners lie on a 250 m
//!    lattice of UTM coordinates and which lie wholly inside the paper's box, lon 138.6-138.8 E,
//!    lat 35.3-35.4 N.
//! 2. Each candidate's relief is its highest minus its lowest point (bilinear surface of the
//!    DEM's posts, in UTM metres).
//! 3. Ten target reliefs, geometrically spaced from [`RELIEF_MIN_M`] to [`RELIEF_MAX_M`]: gentle to
//!    steep.
//! 4. For each target in turn, from the gentlest, the candidate that overlaps no tile chosen so
//!    far and whose relief is nearest the target (ties: the more southern, then the more western
//!    corner) becomes the next tile. Tile N is the N-th target's.
//!
//! A tile's task space is then the 2 km square about its candidate's centre in the east-north
//! plane tangent there (see [`crate::terrain::georef`]): turned from the UTM square by the grid
//! convergence, 1.3 degrees, so its reported relief and slope are the task space's own.

use crate::geometry::{Point2, Vector2, square_outline};
use crate::terrain::heightfield::Heightfield;
use crate::terrain::raster::Raster;
use crate::terrain::{TaskTerrain, TerrainError, geotiff};
use serde::Serialize;
use std::sync::OnceLock;

static DEM_TIFF: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../terrain/fuji_utm54n_30m.tif"
));

pub const TILE_COUNT: usize = 10;
pub const TILE_SIZE_M: f64 = 2000.0;
pub const RELIEF_MIN_M: f64 = 150.0;
pub const RELIEF_MAX_M: f64 = 550.0;
const LATTICE_M: f64 = 250.0;
/// The paper's region: `[min_lon, min_lat, max_lon, max_lat]`.
pub const PAPER_BOX_LONLAT: [f64; 4] = [138.6, 35.3, 138.8, 35.4];

/// One of the ten task spaces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FujiTile {
    pub index: usize,
    /// South-west corner of the candidate UTM square the rule chose (zone 54N easting and
    /// northing); the task space is the east-north square about the same centre.
    pub corner_utm_m: Point2,
    /// The task space's south-west corner as longitude/latitude.
    pub corner_lonlat: Point2,
    pub centre_lonlat: Point2,
    pub relief_m: f64,
    pub mean_slope_deg: f64,
    /// Lowest point, metres above the geoid.
    pub base_elevation_m: f64,
}

impl FujiTile {
    pub fn centre_utm_m(&self) -> Point2 {
        self.corner_utm_m + Vector2::repeat(TILE_SIZE_M / 2.0)
    }
}

/// The bundled DEM, decoded once.
pub fn dem() -> Result<&'static Raster, TerrainError> {
    static DEM: OnceLock<Result<Raster, String>> = OnceLock::new();
    DEM.get_or_init(|| {
        geotiff::read_geotiff(std::io::Cursor::new(DEM_TIFF)).map_err(|e| e.to_string())
    })
    .as_ref()
    .map_err(|e| TerrainError::Invalid(format!("the bundled Fuji DEM is unreadable: {e}")))
}

/// The ten task spaces, chosen by the rule in this module's documentation.
pub fn tiles() -> Result<&'static [FujiTile], TerrainError> {
    static TILES: OnceLock<Result<Vec<FujiTile>, String>> = OnceLock::new();
    TILES
        .get_or_init(|| select_tiles(dem().map_err(|e| e.to_string())?).map_err(|e| e.to_string()))
        .as_deref()
        .map_err(|e| TerrainError::Invalid(e.clone()))
}

pub fn tile(index: usize) -> Result<FujiTile, TerrainError> {
    tiles()?.get(index).copied().ok_or_else(|| {
        TerrainError::Invalid(format!(
            "there is no Fuji tile {index}: tiles are 0..={}",
            TILE_COUNT - 1
        ))
    })
}

struct Candidate {
    corner: Point2,
    relief_m: f64,
}

fn inside_paper_box(raster: &Raster, corner: Point2) -> Result<bool, TerrainError> {
    // The box's edges are curved in UTM: test points along each side of the square.
    const PER_SIDE: usize = 8;
    let [lon0, lat0, lon1, lat1] = PAPER_BOX_LONLAT;
    for offset in square_outline(TILE_SIZE_M, PER_SIDE) {
        let ll = raster.crs.lonlat_from_xy(corner + offset)?;
        if !((lon0..=lon1).contains(&ll.x) && (lat0..=lat1).contains(&ll.y)) {
            return Ok(false);
        }
    }
    Ok(true)
}

fn candidates(raster: &Raster) -> Result<Vec<Candidate>, TerrainError> {
    let [lon0, lat0, lon1, lat1] = PAPER_BOX_LONLAT;
    let corners = [[lon0, lat0], [lon1, lat0], [lon0, lat1], [lon1, lat1]]
        .map(|[lon, lat]| raster.crs.xy_from_lonlat(Point2::new(lon, lat)));
    let corners = corners.into_iter().collect::<Result<Vec<_>, _>>()?;
    let min_e = corners.iter().map(|c| c[0]).fold(f64::INFINITY, f64::min);
    let max_e = corners
        .iter()
        .map(|c| c[0])
        .fold(f64::NEG_INFINITY, f64::max);
    let min_n = corners.iter().map(|c| c[1]).fold(f64::INFINITY, f64::min);
    let max_n = corners
        .iter()
        .map(|c| c[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let mut out = Vec::new();
    let mut n = (min_n / LATTICE_M).floor() * LATTICE_M;
    while n + TILE_SIZE_M <= max_n {
        let mut e = (min_e / LATTICE_M).floor() * LATTICE_M;
        while e + TILE_SIZE_M <= max_e {
            let corner = Point2::new(e, n);
            if inside_paper_box(raster, corner)? {
                out.push(Candidate {
                    corner,
                    relief_m: grid_square_relief_m(raster, corner)?,
                });
            }
            e += LATTICE_M;
        }
        n += LATTICE_M;
    }
    Ok(out)
}

/// Relief of the square of side [`TILE_SIZE_M`] with south-west corner `corner`, aligned with
/// the DEM's grid, over the bilinear surface of the DEM's posts in CRS units (the bundled DEM's
/// columns run east).
fn grid_square_relief_m(raster: &Raster, corner: Point2) -> Result<f64, TerrainError> {
    let far = corner + Vector2::repeat(TILE_SIZE_M);
    let (a, b) = (
        raster.transform.col_row(corner),
        raster.transform.col_row(far),
    );
    let clamp = |i: f64, n: usize| i.clamp(0.0, n as f64 - 1.0) as usize;
    let (c0, c1) = (
        clamp(a.x.min(b.x).floor(), raster.width),
        clamp(a.x.max(b.x).ceil(), raster.width),
    );
    let (r0, r1) = (
        clamp(a.y.min(b.y).floor(), raster.height),
        clamp(a.y.max(b.y).ceil(), raster.height),
    );
    if c1 <= c0 || r1 <= r0 {
        return Err(TerrainError::Invalid(format!(
            "the square at ({}, {}) is not on the DEM",
            corner.x, corner.y
        )));
    }
    // Heightfield rows run south to north: the raster's run north to south where step.y < 0.
    let north_up = raster.transform.step.y < 0.0;
    let rows: Vec<usize> = if north_up {
        (r0..=r1).rev().collect()
    } else {
        (r0..=r1).collect()
    };
    let heights = rows
        .iter()
        .flat_map(|&r| (c0..=c1).map(move |c| raster.at(c, r)))
        .collect();
    let south_row = if north_up { r1 } else { r0 };
    let hf = Heightfield::new(
        c1 - c0 + 1,
        r1 - r0 + 1,
        raster.transform.xy(c0 as f64, south_row as f64),
        raster.transform.step.abs(),
        heights,
    );
    let (lo, hi) = hf.range_over(corner, far);
    Ok(hi - lo)
}

fn overlaps(a: Point2, b: Point2) -> bool {
    (a - b).abs().max() < TILE_SIZE_M
}

/// Applies the selection rule to a DEM in a UTM CRS.
pub fn select_tiles(raster: &Raster) -> Result<Vec<FujiTile>, TerrainError> {
    let candidates = candidates(raster)?;
    let mut chosen: Vec<Point2> = Vec::with_capacity(TILE_COUNT);
    for k in 0..TILE_COUNT {
        let target =
            RELIEF_MIN_M * (RELIEF_MAX_M / RELIEF_MIN_M).powf(k as f64 / (TILE_COUNT - 1) as f64);
        let best = candidates
            .iter()
            .filter(|c| chosen.iter().all(|&t| !overlaps(t, c.corner)))
            .min_by(|a, b| {
                let da = (a.relief_m - target).abs();
                let db = (b.relief_m - target).abs();
                da.total_cmp(&db)
                    .then(a.corner.y.total_cmp(&b.corner.y))
                    .then(a.corner.x.total_cmp(&b.corner.x))
            })
            .ok_or_else(|| {
                TerrainError::Invalid(format!(
                    "only {k} non-overlapping task spaces fit inside the paper's box"
                ))
            })?;
        chosen.push(best.corner);
    }
    chosen
        .iter()
        .enumerate()
        .map(|(index, &corner)| {
            let centre = corner + Vector2::repeat(TILE_SIZE_M / 2.0);
            let t = TaskTerrain::from_raster(String::new(), raster, centre, TILE_SIZE_M)?;
            let georef = t.georef.as_ref().ok_or_else(|| {
                TerrainError::Invalid("a task space cut from a DEM lies somewhere".into())
            })?;
            Ok(FujiTile {
                index,
                corner_utm_m: corner,
                corner_lonlat: georef.lonlat_from_local(Point2::origin()),
                centre_lonlat: raster.crs.lonlat_from_xy(centre)?,
                relief_m: t.relief_m(),
                mean_slope_deg: t.mean_slope_deg(),
                base_elevation_m: t.base_elevation_m,
            })
        })
        .collect()
}
