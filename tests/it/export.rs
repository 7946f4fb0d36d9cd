//! Exported missions parsed back: every waypoint inside the task space, every altitude the DEM
//! plus the height flown there.

use crate::common::{Scratch, terrasweep, terrasweep_fails, terrasweep_json};
use std::path::Path;
use terrasweep_core::geometry::Point2;
use terrasweep_core::terrain::{TaskTerrain, TerrainSpec};
use terrasweep_core::trajectory::{TrackPoint, Trajectory};

/// Flies 3 UAVs over a terrain (Fuji task space 3 in most tests) and returns the trajectory
/// file and what it holds.
fn flown(dir: &Scratch, terrain: &str) -> (String, Trajectory) {
    let csv = dir.path("flight.csv");
    terrasweep_json(&[
        "simulate",
        "--terrain",
        terrain,
        "--uavs",
        "3",
        "--json",
        "--trajectory",
        csv.to_str().unwrap(),
    ]);
    let t = Trajectory::from_csv(&std::fs::read_to_string(&csv).unwrap()).unwrap();
    (csv.to_str().unwrap().to_string(), t)
}

/// Checks one exported waypoint against the terrain and the flown track.
fn check_waypoint(terrain: &TaskTerrain, track: &[TrackPoint], lon: f64, lat: f64, alt: f64) {
    let g = terrain.georef.as_ref().unwrap();
    let [x, y]: [f64; 2] = g.local_from_lonlat(Point2::new(lon, lat)).into();
    let size = terrain.size_m;
    assert!(
        (-1e-3..=size + 1e-3).contains(&x) && (-1e-3..=size + 1e-3).contains(&y),
        "waypoint at {x}, {y} m"
    );
    // The flown point it came from: one at this spot (a UAV hovering over a DP centre passes
    // through several heights there) whose height over the DEM gives this altitude.
    let ground = terrain.elevation_m(x, y) + terrain.base_elevation_m;
    let here: Vec<&TrackPoint> = track
        .iter()
        .filter(|p| (p.position_m[0] - x).hypot(p.position_m[1] - y) < 0.01)
        .collect();
    assert!(!here.is_empty(), "no flown point at {x}, {y}");
    assert!(
        here.iter()
            .any(|p| (alt - (ground + p.height_agl_m)).abs() < 0.05),
        "altitude {alt} is not the DEM ({ground}) plus a height flown there"
    );
}

/// Runs `terrasweep export` and expects it to succeed.
fn export(csv: &str, format: &str, out: &Path) {
    let run = terrasweep(&[
        "export",
        "--trajectory",
        csv,
        "--format",
        format,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

fn fuji3() -> TaskTerrain {
    TaskTerrain::load(&TerrainSpec::Fuji { tile: 3 }, 2000.0, Path::new(".")).unwrap()
}

#[test]
fn qgroundcontrol_plans_parse_back_onto_the_terrain() {
    let dir = Scratch::new("export-qgc");
    let (csv, trajectory) = flown(&dir, "fuji:3");
    let out = dir.path("mission.plan");
    export(&csv, "qgc", &out);
    let terrain = fuji3();
    for uav in 0..3 {
        let path = dir.path(&format!("mission-uav{uav}.plan"));
        let plan: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(plan["fileType"], "Plan");
        assert_eq!(plan["version"], 1);
        let mission = &plan["mission"];
        let home = crate::common::floats(&mission["plannedHomePosition"]);
        assert_eq!(home.len(), 3);
        let items = mission["items"].as_array().unwrap();
        assert!(items.len() >= 20, "{} waypoints", items.len());
        let track = &trajectory.tracks[uav];
        assert!(items.len() < track.len() / 2, "the track was not thinned");
        for item in items {
            assert_eq!(item["type"], "SimpleItem");
            assert_eq!(item["command"], 16);
            assert_eq!(item["frame"], 0, "absolute altitude (MAV_FRAME_GLOBAL)");
            assert_eq!(item["AltitudeMode"], 2);
            let p = &item["params"];
            let (lat, lon, alt) = (
                p[4].as_f64().unwrap(),
                p[5].as_f64().unwrap(),
                p[6].as_f64().unwrap(),
            );
            assert_eq!(item["Altitude"].as_f64().unwrap(), alt);
            check_waypoint(&terrain, track, lon, lat, alt);
        }
    }
}

#[test]
fn kml_lines_parse_back_onto_the_terrain() {
    let dir = Scratch::new("export-kml");
    let (csv, trajectory) = flown(&dir, "fuji:3");
    let out = dir.path("mission.kml");
    export(&csv, "kml", &out);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.starts_with("<?xml")
            && text.contains("<kml xmlns=\"http://www.opengis.net/kml/2.2\">")
    );
    let terrain = fuji3();
    let lines: Vec<&str> = text.split("<LineString>").skip(1).collect();
    assert_eq!(lines.len(), 3);
    for (uav, line) in lines.iter().enumerate() {
        assert!(line.contains("<altitudeMode>absolute</altitudeMode>"));
        let coords = line
            .split("<coordinates>")
            .nth(1)
            .unwrap()
            .split("</coordinates>")
            .next()
            .unwrap();
        let mut count = 0;
        for triple in coords.split_whitespace() {
            let v: Vec<f64> = triple.split(',').map(|s| s.parse().unwrap()).collect();
            check_waypoint(&terrain, &trajectory.tracks[uav], v[0], v[1], v[2]);
            count += 1;
        }
        assert!(count >= 20);
    }
}

#[test]
fn generated_terrain_cannot_be_exported() {
    let dir = Scratch::new("export-flat");
    let csv = dir.path("flat.csv");
    terrasweep_json(&[
        "simulate",
        "--terrain",
        "flat",
        "--json",
        "--trajectory",
        csv.to_str().unwrap(),
    ]);
    let err = terrasweep_fails(&[
        "export",
        "--trajectory",
        csv.to_str().unwrap(),
        "--format",
        "kml",
        "--out",
        dir.path("x.kml").to_str().unwrap(),
    ]);
    assert!(err.contains("geographic"), "{err}");
    assert!(!dir.path("x.kml").exists());
    let err = terrasweep_fails(&[
        "export",
        "--trajectory",
        dir.path("none.csv").to_str().unwrap(),
        "--format",
        "kml",
        "--out",
        "x.kml",
    ]);
    assert!(err.contains("none.csv"), "{err}");
    std::fs::write(dir.path("bad.csv"), "not,a,trajectory\n").unwrap();
    let err = terrasweep_fails(&[
        "export",
        "--trajectory",
        dir.path("bad.csv").to_str().unwrap(),
        "--format",
        "qgc",
        "--out",
        "x.plan",
    ]);
    assert!(err.contains("bad.csv") && err.contains("line 1"), "{err}");
}

#[test]
fn a_mission_flown_over_a_web_mercator_dem_lies_where_the_utm_original_says() {
    // Rule: the lon/lat a trajectory (and so every export) gives a point is where that point
    // is on Earth, whatever the DEM's CRS: over the Web Mercator fixture, each flown point's
    // altitude is the UTM original's ground at that lon/lat plus the height flown, within the
    // two DEMs' difference (GDAL's bilinear warp: about a metre RMS).
    let dir = Scratch::new("export-web-mercator");
    let (_, t) = flown(&dir, "dem:terrain/fixtures/fuji-3857.tif");
    let fuji = terrasweep_core::terrain::fuji::dem().unwrap();
    let (mut sum, mut n, mut worst) = (0.0, 0usize, 0.0f64);
    for p in t.tracks.iter().flatten() {
        let geo = p.geo.as_ref().expect("a DEM mission is geo-referenced");
        let xy = fuji
            .crs
            .xy_from_lonlat(Point2::new(geo.lon, geo.lat))
            .unwrap();
        let ground = fuji.sample(xy).unwrap();
        let off = geo.alt_amsl_m - (ground + p.height_agl_m);
        sum += off * off;
        n += 1;
        worst = worst.max(off.abs());
    }
    let rms = (sum / n as f64).sqrt();
    eprintln!(
        "{n} flown points: altitude off the UTM original's by RMS {rms:.2} m, worst {worst:.1} m"
    );
    assert!(
        n > 1000 && rms < 2.0 && worst < 15.0,
        "{n} points: RMS {rms} m, worst {worst} m"
    );
}
