//! The Fuji DEM warped by GDAL into other CRSs and containers (`terrain/fixtures`, made by its
//! `make-fixtures.py`): each reads as GDAL reads it, and the same task space cut from each is the
//! same terrain and the same mission.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use terrasweep_core::geometry::Point2;
use terrasweep_core::planner::{PlannerKind, fly};
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Env;
use terrasweep_core::sim::Mission;
use terrasweep_core::terrain::{TaskTerrain, TerrainSpec, read_dem};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("terrain/fixtures")
}

fn expected() -> serde_json::Value {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn centre() -> [f64; 2] {
    let c = &expected()["centre_lonlat"];
    [c[0].as_f64().unwrap(), c[1].as_f64().unwrap()]
}

/// Every fixture, by name, and what GDAL says of it.
fn files() -> Vec<(String, serde_json::Value)> {
    let e = expected();
    let files = e["files"].as_object().unwrap();
    assert!(files.len() >= 9, "{} fixtures", files.len());
    files.iter().map(|(k, v)| (k.clone(), v.clone())).collect()
}

#[test]
fn every_fixture_reads_as_gdal_does() {
    // Rule: size, corners (1e-6 degree) and min/max (0.01 m) agree with GDAL's.
    for (name, gdal) in files() {
        let raster = read_dem(&fixtures().join(&name)).unwrap_or_else(|e| panic!("{e}"));
        let info = raster.info().unwrap();
        assert_eq!(info.width as u64, gdal["width"].as_u64().unwrap(), "{name}");
        assert_eq!(
            info.height as u64,
            gdal["height"].as_u64().unwrap(),
            "{name}"
        );
        for (ours, theirs) in info
            .corners_lonlat
            .iter()
            .zip(gdal["corners_lonlat"].as_array().unwrap())
        {
            let theirs = [theirs[0].as_f64().unwrap(), theirs[1].as_f64().unwrap()];
            let off = (ours[0] - theirs[0]).abs().max((ours[1] - theirs[1]).abs());
            assert!(
                off < 1e-6,
                "{name}: corner {ours:?}, GDAL {theirs:?} ({off:e} degrees)"
            );
        }
        for (ours, key) in [(info.min_m, "min_m"), (info.max_m, "max_m")] {
            let theirs = gdal[key].as_f64().unwrap();
            assert!(
                (ours - theirs).abs() < 0.01,
                "{name}: {key} {ours}, GDAL {theirs}"
            );
        }
    }
}

fn cut(path: &Path) -> Result<TaskTerrain, String> {
    let spec = TerrainSpec::Dem {
        path: path.to_path_buf(),
        centre_lonlat: Some(Point2::from(centre())),
    };
    TaskTerrain::load(&spec, 2000.0, Path::new(".")).map_err(|e| e.to_string())
}

fn lawnmower_completion_s(terrain: TaskTerrain) -> f64 {
    let mut s = Scenario::default();
    s.terrain.source = terrain.name.clone();
    let mission = Mission::with_terrain(s, Arc::new(terrain), Path::new(".")).unwrap();
    let mut env = Env::new(Arc::new(mission));
    fly(&mut env, PlannerKind::Lawnmower.pilot(0).as_mut(), |_| {});
    env.metrics().completion_time_s.unwrap_or(f64::INFINITY)
}

#[test]
fn the_same_task_space_from_every_crs_is_the_same_terrain_and_mission() {
    let original = Path::new(env!("CARGO_MANIFEST_DIR")).join("terrain/fuji_utm54n_30m.tif");
    let reference = cut(&original).unwrap();
    let reference_g = reference.georef.clone().unwrap();
    let cycle_s = Scenario::default().time.detection_cycle_s;
    let reference_s = lawnmower_completion_s(reference.clone());
    for (name, _) in files() {
        // LAEA Europe's grid at Fuji runs 125 degrees from north, 30 degrees from square: it
        // is resampled onto east-north like the others.
        let terrain = cut(&fixtures().join(&name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let g = terrain.georef.clone().unwrap();
        // The same places: elevations above the datum at the same lon/lat, every 50 m; and the
        // same local frame, east and north about the same centre, whatever the CRS.
        let (mut sum, mut n) = (0.0, 0);
        for j in 0..=40 {
            for i in 0..=40 {
                let p = Point2::new(i as f64 * 50.0, j as f64 * 50.0);
                let q = g.local_from_lonlat(reference_g.lonlat_from_local(p));
                assert!((q - p).norm() < 0.01, "{name}: {p:?} is at {q:?}");
                let ours = terrain.elevation_m(q.x, q.y) + terrain.base_elevation_m;
                let theirs = reference.elevation_m(p.x, p.y) + reference.base_elevation_m;
                sum += (ours - theirs).powi(2);
                n += 1;
            }
        }
        let rms_m = (sum / n as f64).sqrt();
        eprintln!("{name}: elevation RMS {rms_m:.2} m");
        assert!(
            rms_m < 5.0,
            "{name}: elevation RMS {rms_m:.2} m against the UTM original"
        );
        let t = lawnmower_completion_s(terrain);
        eprintln!("{name}: lawnmower {t} s, the UTM original {reference_s} s");
        assert!(
            (t - reference_s).abs() <= cycle_s,
            "{name}: the lawnmower completes at {t} s, over the UTM original at {reference_s} s"
        );
    }
}

/// The datum fixtures, by name, and what GDAL says of each.
fn datum_files() -> Vec<(String, serde_json::Value)> {
    let e = expected();
    let files = e["datum_files"].as_object().unwrap();
    assert_eq!(files.len(), 4, "NAD27, ED50, OSGB36, Tokyo");
    files.iter().map(|(k, v)| (k.clone(), v.clone())).collect()
}

#[test]
fn issue_30_dems_on_nad27_ed50_osgb36_and_tokyo_are_placed_within_2_m_of_gdal() {
    // Rule: a DEM on a datum PROJ shifts by region (each fixture inside its datum's area) is
    // shifted by the transformation PROJ uses there without grid files, so its corners lie
    // within 2 m of GDAL's `gdalinfo -json` wgs84Extent (NAD27 was 80 m off, read by PROJ's
    // ballpark), and `terrain info`'s accuracy line names that transformation.
    for (name, gdal) in datum_files() {
        let raster = read_dem(&fixtures().join(&name)).unwrap_or_else(|e| panic!("{e}"));
        let info = raster.info().unwrap();
        assert_eq!(info.width as u64, gdal["width"].as_u64().unwrap(), "{name}");
        let mut worst_m: f64 = 0.0;
        for (ours, theirs) in info
            .corners_lonlat
            .iter()
            .zip(gdal["corners_lonlat"].as_array().unwrap())
        {
            let theirs = [theirs[0].as_f64().unwrap(), theirs[1].as_f64().unwrap()];
            let m = terrasweep_core::terrain::crs::metres_per_degree(theirs[1]);
            let off_m = ((ours[0] - theirs[0]) * m[0]).hypot((ours[1] - theirs[1]) * m[1]);
            worst_m = worst_m.max(off_m);
        }
        eprintln!("{name}: corners within {worst_m:.3} m of GDAL's");
        assert!(worst_m < 2.0, "{name}: a corner {worst_m:.2} m from GDAL's");
        let transformation = gdal["transformation"].as_str().unwrap();
        let note = info.accuracy_note.unwrap_or_default();
        let shift = transformation.rsplit(" + ").next().unwrap();
        assert!(
            note.contains(&format!("({shift})")),
            "{name}: GDAL used {transformation}, terrain info says {note}"
        );
        for (ours, key) in [(info.min_m, "min_m"), (info.max_m, "max_m")] {
            let theirs = gdal[key].as_f64().unwrap();
            assert!(
                (ours - theirs).abs() < 0.01,
                "{name}: {key} {ours}, GDAL {theirs}"
            );
        }
    }
}
