//! Terrain: DEM readers, the local metric grid of a task space, and its line-of-sight collider.
//!
//! A [`TaskTerrain`] is what the simulator flies over: a square task space `[0, size]^2` in local
//! metres (x east, y north, z up), with elevations shifted so the task space's lowest point is
//! 0 m, some surrounding terrain beyond it, and the geo-reference back to longitude/latitude.

pub mod ascii_grid;
pub mod collider;
pub mod crs;
pub mod datum;
pub mod fuji;
pub mod geokeys;
pub mod georef;
pub mod geotiff;
pub mod heightfield;
pub mod hgt;
pub mod hillshade;
pub mod horizon;
pub mod procedural;
pub mod raster;

use crate::geometry::Point2;
use crate::terrain::collider::TerrainCollider;
use crate::terrain::crs::Crs;
pub use crate::terrain::georef::{Georef, local_grid, task_space_corners_crs};
use crate::terrain::heightfield::Heightfield;
use crate::terrain::raster::Raster;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

#[derive(Debug, thiserror::Error)]
pub enum TerrainError {
    #[error("{0}")]
    Invalid(String),
    #[error("unsupported coordinate reference system: {0}")]
    UnsupportedCrs(String),
    #[error("not a readable TIFF: {0}")]
    Tiff(#[from] tiff::TiffError),
    #[error("{path}: {source}")]
    File {
        path: PathBuf,
        source: Box<TerrainError>,
    },
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl TerrainError {
    fn in_file(self, path: &Path) -> TerrainError {
        match self {
            e @ (TerrainError::File { .. } | TerrainError::Io { .. }) => e,
            e => TerrainError::File {
                path: path.to_path_buf(),
                source: Box::new(e),
            },
        }
    }
}

/// Reads a DEM file, by its name: SRTM `.hgt` (also zipped, `.hgt.zip` or `.zip`, or gzipped,
/// `.hgt.gz`), ESRI ASCII grid `.asc` (with the `.prj` beside it), GeoTIFF otherwise. Only a
/// regular file is opened (a FIFO would block, a device never ends), an `.hgt` must have one
/// of its two sizes before it is read, and a GeoTIFF or grid is decoded as it is read, never
/// held whole.
pub fn read_dem(path: &Path) -> Result<Raster, TerrainError> {
    let io = |source| TerrainError::Io {
        path: path.to_path_buf(),
        source,
    };
    let metadata = crate::io::regular_file(path).map_err(io)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let lower = name.to_ascii_lowercase();
    let open = || {
        std::fs::File::open(path)
            .map(std::io::BufReader::new)
            .map_err(io)
    };
    let result = if lower.ends_with(".hgt") {
        hgt::check_size(metadata.len()).and_then(|()| {
            let bytes = std::fs::read(path).map_err(io)?;
            hgt::read_hgt(&bytes, name)
        })
    } else if lower.ends_with(".zip") {
        open().and_then(|f| hgt::read_hgt_zip(f, name))
    } else if lower.ends_with(".hgt.gz") {
        open().and_then(|f| hgt::read_hgt_gz(f, &name[..name.len() - 3]))
    } else if lower.ends_with(".asc") {
        read_prj(path).and_then(|crs| {
            open().and_then(|f| ascii_grid::read_ascii_grid(f, metadata.len(), crs))
        })
    } else {
        open().and_then(geotiff::read_geotiff)
    };
    result.map_err(|e| e.in_file(path))
}

/// The CRS of an ESRI ASCII grid, from the `.prj` beside it (same stem).
fn read_prj(grid: &Path) -> Result<Crs, TerrainError> {
    let prj = ["prj", "PRJ"]
        .iter()
        .map(|e| grid.with_extension(e))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            TerrainError::UnsupportedCrs(format!(
                "an ASCII grid's CRS comes from the .prj beside it, and there is no {}",
                grid.with_extension("prj").display()
            ))
        })?;
    let wkt = crate::io::read_text(&prj).map_err(|source| TerrainError::Io {
        path: prj.clone(),
        source,
    })?;
    Crs::from_wkt(wkt.trim()).map_err(|e| e.in_file(&prj))
}

/// Which terrain a mission flies over; the `--terrain` syntax.
#[derive(Debug, Clone, PartialEq)]
pub enum TerrainSpec {
    /// `fuji:N`: task space N of the bundled Mt Fuji DEM.
    Fuji { tile: usize },
    /// `flat`: level ground.
    Flat,
    /// `plane:SLOPE_DEG`: a plane rising along +x.
    Plane { slope_deg: f64 },
    /// `procedural:SEED[:RELIEF_M]`: seeded fractal hills.
    Procedural { seed: u64, relief_m: f64 },
    /// `dem:FILE`: a GeoTIFF or .hgt DEM, the task space centred on `centre_lonlat` or, without
    /// it, on the DEM's centre.
    Dem {
        path: PathBuf,
        centre_lonlat: Option<Point2>,
    },
}

impl FromStr for TerrainSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let usage =
            "expected fuji:N, flat, plane:SLOPE_DEG, procedural:SEED[:RELIEF_M] or dem:FILE";
        let (kind, arg) = s.split_once(':').unwrap_or((s, ""));
        let number = |what: &str, text: &str| -> Result<f64, String> {
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{s:?}: {what} {text:?} is not a number ({usage})"))
        };
        match kind {
            "fuji" => {
                let tile = arg.parse::<usize>().ok().filter(|&t| t < fuji::TILE_COUNT);
                tile.map(|tile| TerrainSpec::Fuji { tile }).ok_or_else(|| {
                    format!(
                        "{s:?}: the Fuji tile must be 0..={} ({usage})",
                        fuji::TILE_COUNT - 1
                    )
                })
            }
            "flat" if arg.is_empty() => Ok(TerrainSpec::Flat),
            "plane" => {
                let slope_deg = number("the slope", arg)?;
                if !(0.0..=60.0).contains(&slope_deg) {
                    return Err(format!("{s:?}: the slope must be 0..=60 degrees"));
                }
                Ok(TerrainSpec::Plane { slope_deg })
            }
            "procedural" => {
                let (seed, relief) = arg.split_once(':').unwrap_or((arg, "300"));
                let seed = seed
                    .parse::<u64>()
                    .map_err(|_| format!("{s:?}: the seed {seed:?} is not a whole number"))?;
                let relief_m = number("the relief", relief)?;
                if !(0.0..=3000.0).contains(&relief_m) {
                    return Err(format!("{s:?}: the relief must be 0..=3000 m"));
                }
                Ok(TerrainSpec::Procedural { seed, relief_m })
            }
            "dem" if !arg.is_empty() => Ok(TerrainSpec::Dem {
                path: PathBuf::from(arg),
                centre_lonlat: None,
            }),
            _ => Err(format!("{s:?}: {usage}")),
        }
    }
}

impl fmt::Display for TerrainSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TerrainSpec::Fuji { tile } => write!(f, "fuji:{tile}"),
            TerrainSpec::Flat => write!(f, "flat"),
            TerrainSpec::Plane { slope_deg } => write!(f, "plane:{slope_deg}"),
            TerrainSpec::Procedural { seed, relief_m } => write!(f, "procedural:{seed}:{relief_m}"),
            TerrainSpec::Dem { path, .. } => write!(f, "dem:{}", path.display()),
        }
    }
}

/// The error for `what` asked of generated terrain `name`, which lies nowhere.
fn lies_nowhere(name: &str, what: &str) -> TerrainError {
    TerrainError::Invalid(format!(
        "{name} is generated terrain, which lies nowhere: {what} need fuji:N (the bundled Fuji \
         DEM) or dem:FILE"
    ))
}

/// Terrain shown and sampled beyond the task space's edges, where the source has it.
pub const SURROUNDINGS_M: f64 = 2000.0;
/// Post spacing of the generated terrains.
const SYNTHETIC_SPACING_M: f64 = 20.0;

/// The terrain of one task space, in local metres.
#[derive(Debug, Clone)]
pub struct TaskTerrain {
    /// The spec it was made from, as text.
    pub name: String,
    /// Side of the square task space.
    pub size_m: f64,
    /// Elevations over the task space and its surroundings, shifted so the task space's lowest
    /// point is 0 m.
    pub heightfield: Heightfield,
    /// Elevation in the source DEM's datum (metres above the geoid for the Fuji DEM) of local
    /// z = 0.
    pub base_elevation_m: f64,
    /// None for generated terrain, which lies nowhere.
    pub georef: Option<Georef>,
    /// Line of sight over the task space.
    pub collider: TerrainCollider,
}

impl TaskTerrain {
    /// Builds the terrain a spec names. Relative DEM paths are resolved against `base_dir`.
    pub fn load(
        spec: &TerrainSpec,
        size_m: f64,
        base_dir: &Path,
    ) -> Result<TaskTerrain, TerrainError> {
        let name = spec.to_string();
        match spec {
            TerrainSpec::Fuji { tile } => {
                let t = fuji::tile(*tile)?;
                Self::from_raster(name, fuji::dem()?, t.centre_utm_m(), size_m)
            }
            TerrainSpec::Flat => Ok(Self::synthetic(name, size_m, |_, _| 0.0)),
            TerrainSpec::Plane { slope_deg } => {
                let rise = slope_deg.to_radians().tan();
                Ok(Self::synthetic(name, size_m, |x, _| rise * x))
            }
            TerrainSpec::Procedural { seed, relief_m } => {
                let hills = procedural::Hills::new(*seed, size_m, *relief_m);
                Ok(Self::synthetic(name, size_m, |x, y| {
                    hills.elevation_m(x, y)
                }))
            }
            TerrainSpec::Dem {
                path,
                centre_lonlat,
            } => {
                let path = base_dir.join(path);
                let raster = read_dem(&path)?;
                let centre = match centre_lonlat {
                    Some(ll) => raster.crs.xy_from_lonlat(*ll)?,
                    None => raster.transform.xy(
                        (raster.width as f64 - 1.0) / 2.0,
                        (raster.height as f64 - 1.0) / 2.0,
                    ),
                };
                Self::from_raster(name, &raster, centre, size_m).map_err(|e| e.in_file(&path))
            }
        }
    }

    /// The task space of side `size_m` centred on a longitude and latitude, over the DEM a
    /// spec names (`fuji:N`: the bundled Fuji DEM, wherever on it; `dem:FILE`). Generated
    /// terrain lies nowhere, so it has no such task space.
    pub fn load_centred(
        spec: &TerrainSpec,
        centre_lonlat: Point2,
        size_m: f64,
        base_dir: &Path,
    ) -> Result<TaskTerrain, TerrainError> {
        match spec {
            TerrainSpec::Fuji { .. } => {
                let raster = fuji::dem()?;
                let centre = raster.crs.xy_from_lonlat(centre_lonlat)?;
                Self::from_raster("fuji".into(), raster, centre, size_m)
            }
            TerrainSpec::Dem { path, .. } => {
                let path = base_dir.join(path);
                let raster = read_dem(&path)?;
                let centre = raster.crs.xy_from_lonlat(centre_lonlat)?;
                Self::from_raster(spec.to_string(), &raster, centre, size_m)
                    .map_err(|e| e.in_file(&path))
            }
            other => Err(lies_nowhere(
                &other.to_string(),
                "places in longitude and latitude",
            )),
        }
    }

    /// Where the task space lies on Earth, or the error saying that `what` (plural: "takeoff
    /// sites") need terrain that lies somewhere.
    pub fn georef_for(&self, what: &str) -> Result<&Georef, TerrainError> {
        self.georef
            .as_ref()
            .ok_or_else(|| lies_nowhere(&self.name, what))
    }

    /// A task space of side `size_m` centred on `centre_crs` (the raster's CRS), in the
    /// east-north plane tangent at its centre (see [`georef`]). Voids are filled.
    pub fn from_raster(
        name: String,
        raster: &Raster,
        centre_crs: Point2,
        size_m: f64,
    ) -> Result<TaskTerrain, TerrainError> {
        let (hf, georef) = local_grid(raster, centre_crs, size_m, SURROUNDINGS_M)?;
        Ok(Self::shifted(name, size_m, hf, Some(georef)))
    }

    /// Generated terrain sampled on a regular grid over the task space and its surroundings.
    pub fn synthetic(name: String, size_m: f64, elevation_m: impl Fn(f64, f64) -> f64) -> Self {
        let hf = Heightfield::from_fn(
            Point2::new(-SURROUNDINGS_M, -SURROUNDINGS_M),
            Point2::new(size_m + SURROUNDINGS_M, size_m + SURROUNDINGS_M),
            SYNTHETIC_SPACING_M,
            elevation_m,
        );
        Self::shifted(name, size_m, hf, None)
    }

    /// Shifts the heightfield so the task space's lowest point is 0 m.
    fn shifted(name: String, size_m: f64, mut hf: Heightfield, georef: Option<Georef>) -> Self {
        let (lowest, _) = hf.range_over(Point2::origin(), Point2::new(size_m, size_m));
        hf.offset(-lowest);
        let collider =
            TerrainCollider::new(&hf.window(Point2::origin(), Point2::new(size_m, size_m)));
        TaskTerrain {
            name,
            size_m,
            heightfield: hf,
            base_elevation_m: lowest,
            georef,
            collider,
        }
    }

    /// The same terrain with its relief multiplied by `factor` (vertical exaggeration: the
    /// lowest point stays at 0 m, every slope steepens), for training data. It lies nowhere.
    pub fn exaggerated(&self, factor: f64) -> TaskTerrain {
        let mut hf = self.heightfield.clone();
        hf.scale(factor);
        Self::shifted(format!("{} x{factor}", self.name), self.size_m, hf, None)
    }

    pub fn elevation_m(&self, x: f64, y: f64) -> f64 {
        self.heightfield.elevation_m(x, y)
    }

    /// Highest minus lowest point of the task space.
    pub fn relief_m(&self) -> f64 {
        let (lo, hi) = self
            .heightfield
            .range_over(Point2::origin(), Point2::new(self.size_m, self.size_m));
        hi - lo
    }

    /// Mean slope angle over the task space, sampled on a 10 m grid.
    pub fn mean_slope_deg(&self) -> f64 {
        const STEP_M: f64 = 10.0;
        let n = (self.size_m / STEP_M).round().max(1.0) as usize;
        let mut sum = 0.0;
        for j in 0..n {
            for i in 0..n {
                let x = (i as f64 + 0.5) * self.size_m / n as f64;
                let y = (j as f64 + 0.5) * self.size_m / n as f64;
                let g = self.heightfield.gradient(x, y);
                sum += g.x.hypot(g.y).atan().to_degrees();
            }
        }
        sum / (n * n) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vector2;
    use crate::terrain::raster::PostTransform;

    #[test]
    fn only_regular_files_are_read_as_dems() {
        // A device never ends and a FIFO blocks whoever opens it: both are refused unopened.
        let dir = std::env::temp_dir().join(format!("terrasweep-dem-kinds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("pipe.tif");
        crate::io::make_fifo(&fifo);
        for path in [Path::new("/dev/zero"), dir.as_path(), fifo.as_path()] {
            let err = read_dem(path).unwrap_err().to_string();
            assert_eq!(
                err,
                format!("cannot read {}: not a regular file", path.display())
            );
        }
        let wrong_size = dir.join("N35E138.hgt");
        std::fs::write(&wrong_size, [0u8; 10]).unwrap();
        let err = read_dem(&wrong_size).unwrap_err().to_string();
        assert!(err.contains("this one has 10 bytes"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn specs_parse_and_print_back() {
        for text in [
            "fuji:3",
            "flat",
            "plane:12.5",
            "procedural:7:250",
            "dem:a/b.tif",
        ] {
            let spec: TerrainSpec = text.parse().unwrap();
            assert_eq!(spec.to_string(), text);
        }
        assert_eq!(
            "procedural:9".parse::<TerrainSpec>().unwrap(),
            TerrainSpec::Procedural {
                seed: 9,
                relief_m: 300.0
            }
        );
        for bad in [
            "fuji:10", "fuji:x", "plane:", "plane:90", "dem:", "hills", "flat:2",
        ] {
            assert!(bad.parse::<TerrainSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_plane_is_shifted_to_start_at_zero() {
        let t = TaskTerrain::load(
            &TerrainSpec::Plane { slope_deg: 45.0 },
            2000.0,
            Path::new("."),
        )
        .unwrap();
        assert!(t.elevation_m(0.0, 500.0).abs() < 1e-3);
        assert!((t.elevation_m(1000.0, 500.0) - 1000.0).abs() < 1e-2);
        assert!((t.relief_m() - 2000.0).abs() < 1e-2);
        assert!((t.mean_slope_deg() - 45.0).abs() < 1e-3);
        assert!(t.georef.is_none());
    }

    #[test]
    fn exaggerating_a_terrain_multiplies_its_relief_and_keeps_its_lowest_point() {
        let t = TaskTerrain::load(
            &TerrainSpec::Plane { slope_deg: 10.0 },
            2000.0,
            Path::new("."),
        )
        .unwrap();
        let steep = t.exaggerated(2.0);
        assert!((steep.relief_m() - 2.0 * t.relief_m()).abs() < 1e-2);
        assert!(steep.elevation_m(0.0, 100.0).abs() < 1e-3);
        let rise = steep.elevation_m(1000.0, 100.0) - steep.elevation_m(900.0, 100.0);
        assert!(
            (rise - 200.0 * 10f64.to_radians().tan()).abs() < 1e-2,
            "{rise}"
        );
        assert!(steep.georef.is_none());
    }

    #[test]
    fn a_geographic_raster_becomes_local_metres() {
        // 0.001 degree posts around (138.7 E, 35.35 N), elevation = 10 * column.
        let (w, h) = (100usize, 100usize);
        let values = (0..w * h).map(|i| (i % w) as f32 * 10.0).collect();
        let raster = Raster::new(
            w,
            h,
            values,
            Crs::wgs84(),
            PostTransform {
                origin: Point2::new(138.65, 35.40),
                step: Vector2::new(0.001, -0.001),
            },
        )
        .unwrap();
        let t = TaskTerrain::from_raster("test".into(), &raster, Point2::new(138.7, 35.35), 2000.0)
            .unwrap();
        let g = t.georef.clone().unwrap();
        let centre = g.lonlat_from_local(Point2::new(1000.0, 1000.0));
        assert!((centre[0] - 138.7).abs() < 1e-9 && (centre[1] - 35.35).abs() < 1e-9);
        // Elevation rises 10 m per 0.001 degree of longitude, about 90.9 m at this latitude.
        let rise_per_m = 10.0 / (0.001 * crs::metres_per_degree(35.35)[0]);
        let dz = t.elevation_m(1500.0, 700.0) - t.elevation_m(500.0, 700.0);
        assert!((dz - 1000.0 * rise_per_m).abs() < 1e-2, "{dz}");
        // Meridians lean on the tangent plane (0.006 degrees 1 km west of the centre), so the
        // lowest point is the north-west corner, 0.2 m of longitude west of the south-west one.
        assert!(
            t.elevation_m(0.0, 0.0).abs() < 0.05,
            "{}",
            t.elevation_m(0.0, 0.0)
        );
        // Too close to the raster's edge for a 2 km task space.
        assert!(
            TaskTerrain::from_raster("x".into(), &raster, Point2::new(138.655, 35.35), 2000.0)
                .is_err()
        );
    }
}
