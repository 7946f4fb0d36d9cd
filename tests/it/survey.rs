//! Mapping surveys (issue 29) through `terrasweep survey`: on a steep real DEM (the Sespe test
//! DEM, 452 m of relief over 2 km) the targets are met with every photo in the height
//! tolerance and no climb over the vertical limit, the flat plan beside it; the files an
//! operator takes (QGroundControl plans read back by the project's reader and by MAVSDK's
//! mission import with their camera commands and uploaded over MAVLink, DJI waylines,
//! photos.csv, coverage.tif); the
//! flat way alone; a loss; and every bad camera or impossible target one error line.

use crate::common::{Scratch, terrasweep_fails, terrasweep_json};
use crate::mavlink::{free_port, run_python_json, script, spawn_python, upload, wait_for_file};
use std::path::{Path, PathBuf};
use std::time::Duration;
use terrasweep_core::formats::photos_csv;
use terrasweep_core::formats::qgc_plan::{
    self, MAV_CMD_DO_SET_CAM_TRIGG_DIST, MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
};
use terrasweep_core::formats::wpml;

/// About 820 x 730 m of the Sespe DEM's steepest slopes round its task space's centre (the
/// camp of scenarios/areas/sespe-camp.kml inside it).
const AREA: &str = r#"{"type": "Polygon", "coordinates": [[[-118.930891, 34.516985],
  [-118.922169, 34.516715], [-118.921951, 34.523295], [-118.930673, 34.523565],
  [-118.930891, 34.516985]]]}"#;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The Sespe survey scenario with batteries of 60 kJ, so a UAV's share of the small area
/// takes two sorties or more.
fn scenario(dir: &Scratch) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios/survey-sespe.toml")).unwrap();
    let dem = repo().join("terrain/test/california_sespe_nasadem_1s.tif");
    let text = text
        .replace(
            "dem:../terrain/test/california_sespe_nasadem_1s.tif",
            &format!("dem:{}", dem.display()),
        )
        .replace("battery_j = 150000.0", "battery_j = 60000.0")
        .replace("file = \"areas/sespe-slope.geojson\"\n", "")
        .replace("no_fly = [\"areas/sespe-camp.kml\"]\n", "");
    let path = dir.path("survey.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `terrasweep survey` of the small area with the Sespe scenario (4 UAVs from a road head,
/// the Mavic 3E), 80 % front and 70 % side at 2.5 cm, into `out`; `extra` flags after.
fn survey_args(dir: &Scratch, out: &Path, extra: &[&str]) -> Vec<String> {
    let area = dir.path("area.geojson");
    std::fs::write(&area, AREA).unwrap();
    let zone = repo().join("scenarios/areas/sespe-camp.kml");
    let scenario = scenario(dir);
    let mut args: Vec<String> = [
        "survey",
        "--scenario",
        scenario.to_str().unwrap(),
        "--area",
        area.to_str().unwrap(),
        "--no-fly",
        zone.to_str().unwrap(),
        "--gsd-cm",
        "2.5",
        "--front-overlap",
        "0.8",
        "--side-overlap",
        "0.7",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

fn survey(dir: &Scratch, out: &Path, extra: &[&str]) -> serde_json::Value {
    let args = survey_args(dir, out, extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    terrasweep_json(&args)
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

/// The plans of a survey folder, sorted by name.
fn plans(out: &Path, ext: &str) -> Vec<PathBuf> {
    let mut p: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    p.sort();
    p
}

#[test]
fn a_survey_on_steep_terrain_meets_its_targets_with_every_photo_in_tolerance() {
    // The rule (issue 29's Done-when, on a smaller area): at least 95 % of the area's cells
    // seen by the photos the overlaps ask for at a best GSD within 10 % of the target, every
    // photo within the height tolerance, no step over the vertical speed limit, no second in
    // a no-fly zone; the flat plan's figures beside them, and every interface key there.
    let dir = Scratch::new("survey-steep");
    let out = dir.path("out");
    let r = survey(&dir, &out, &[]);
    let ground = &r["ground"];
    assert!(f(&ground["relief_m"]) > 150.0, "{ground}");
    assert!(f(&ground["share_over_20_deg"]) > 0.3, "{ground}");
    for plan in [&r, &r["flat"]] {
        for key in [
            "images",
            "completion_time_s",
            "height_agl_m",
            "area_meeting_targets",
        ] {
            assert!(plan[key].is_number(), "{key} in {plan}");
        }
        assert!(plan["sorties"].is_array());
        for key in ["gsd_cm", "overlap_count"] {
            for q in ["min", "p5", "p50", "max"] {
                // A GSD is null where no photo sees any cell (a flat plan under the ground).
                let v = &plan[key][q];
                assert!(
                    v.is_number() || (key == "gsd_cm" && v.is_null()),
                    "{key}.{q} in {plan}"
                );
            }
        }
    }
    assert_eq!(r["plan"], "terrain");
    assert_eq!(r["targets"]["min_photos"], 12);
    assert!(f(&r["area_meeting_targets"]) >= 0.95, "{r}");
    assert!(f(&r["overlap_count"]["p5"]) >= 12.0, "{r}");
    assert!(f(&r["gsd_cm"]["p50"]) <= 2.75);
    let [lo, hi] = [0, 1].map(|k| f(&r["targets"]["height_window_m"][k]));
    let agl = &r["photo_height_agl_m"];
    assert!(
        f(&agl["min"]) >= lo - 1e-6 && f(&agl["max"]) <= hi + 1e-6,
        "{agl} {lo} {hi}"
    );
    assert_eq!(r["photos_outside_height_tolerance"], 0);
    assert!(f(&r["max_vertical_speed_mps"]) <= 5.0 + 1e-9, "{r}");
    assert_eq!(f(&r["nofly_violations_s"]), 0.0);
    // Flown as planned: every planned photo taken, each once.
    assert_eq!(r["photos_taken"], r["images"]);
    // The flat plan, at one altitude above the takeoff, falls short where the ground rises.
    assert!(f(&r["flat"]["area_meeting_targets"]) < 0.5, "{}", r["flat"]);
    assert!(r["flat"]["flown"] == false && r["flown"] == true);
    // The waypoints thinned: a fraction of the points the heights were worked out on.
    assert!(f(&r["waypoints"]) < 0.2 * f(&r["dense_points"]), "{r}");
    // photos.csv: its header exactly, a row per photo taken.
    let text = std::fs::read_to_string(out.join("photos.csv")).unwrap();
    assert!(text.starts_with("uav,sortie,time_s,lon,lat,alt_amsl_m,yaw_deg,pitch_deg\n"));
    let rows = photos_csv::read(&text).unwrap();
    assert_eq!(rows.len() as u64, r["images"].as_u64().unwrap());
    assert!(
        rows.iter()
            .all(|p| p.pitch_deg == -90.0 && (0.0..360.0).contains(&p.yaw_deg))
    );
    let sorties: Vec<u64> = r["sorties"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert!(sorties.iter().any(|&n| n >= 2), "{sorties:?}");
    for (uav, &flown) in sorties.iter().enumerate() {
        let most = rows
            .iter()
            .filter(|p| p.uav == uav)
            .map(|p| p.sortie as u64)
            .max();
        assert_eq!(most, Some(flown), "UAV {uav}");
    }
    // One plan and one wayline per UAV and sortie.
    let total: u64 = sorties.iter().sum();
    assert_eq!(plans(&out, "plan").len() as u64, total);
    assert_eq!(plans(&out, "kmz").len() as u64, total);
    for file in ["survey.kml", "coverage.tif", "report.json"] {
        assert!(out.join(file).is_file(), "{file}");
    }
}

#[test]
fn survey_plans_read_back_with_their_camera_commands_and_waylines_with_their_photo_actions() {
    // Each plan, read by the project's reader: a takeoff, waypoints at absolute altitude
    // (MAV_FRAME_GLOBAL), the camera started by distance at each pass's first photo and
    // stopped at its last as often as started, a return to launch; its DJI wayline holds the
    // same waypoints, heights relative to the takeoff, a distance-triggered photo run for
    // each stretch.
    let dir = Scratch::new("survey-plans");
    let out = dir.path("out");
    let r = survey(&dir, &out, &[]);
    let mut starts = 0;
    for plan in plans(&out, "plan") {
        let p = qgc_plan::read_protocol_plan(&std::fs::read_to_string(&plan).unwrap()).unwrap();
        let m = &p.mission;
        assert_eq!(m[0].command, MAV_CMD_NAV_TAKEOFF, "{}", plan.display());
        assert_eq!(m[m.len() - 1].command, MAV_CMD_NAV_RETURN_TO_LAUNCH);
        let triggers: Vec<&qgc_plan::ProtocolItem> = m
            .iter()
            .filter(|i| i.command == MAV_CMD_DO_SET_CAM_TRIGG_DIST)
            .collect();
        let on = triggers.iter().filter(|i| i.params[0] > 0.0).count();
        let off = triggers.iter().filter(|i| i.params[0] == 0.0).count();
        assert!(on >= 1 && off >= 1, "{}", plan.display());
        assert!(triggers.iter().all(|i| i.frame == 2 && i.params[2] == 1.0));
        assert!(
            triggers.iter().all(|i| i.params[0] < 30.0),
            "spacings under 1.6 x 19.8 m"
        );
        starts += on;
        for w in m.iter().filter(|i| i.command == MAV_CMD_NAV_WAYPOINT) {
            assert_eq!(w.frame, 0, "MAV_FRAME_GLOBAL");
            assert!((300.0..1700.0).contains(&w.params[6]), "{}", w.params[6]);
        }
        assert!(!p.fence.is_empty() && p.rally.len() == 1);
        // The wayline beside it.
        let kmz = plan.with_extension("kmz");
        let w = wpml::read_kmz(&std::fs::read(&kmz).unwrap()).unwrap();
        assert_eq!(w.height_mode, "relativeToStartPoint");
        let placed = m
            .iter()
            .filter(|i| i.command == MAV_CMD_NAV_WAYPOINT)
            .count();
        // The takeoff's point is the wayline's first waypoint.
        assert_eq!(w.points.len(), placed + 1, "{}", kmz.display());
        // A distance-triggered run for each trigger distance the plan sets.
        let runs = w
            .groups
            .iter()
            .filter(|g| g.trigger == "multipleDistance")
            .count();
        assert_eq!(runs, on, "{}", kmz.display());
        // It starts over the pad, mid-band (85 m of the scenario's 50-120), where the
        // climb ends.
        assert!((w.points[0][2] - 85.0).abs() < 0.01, "{:?}", w.points[0]);
    }
    assert!(starts >= 10, "{starts} passes started");
    assert!(r["waypoints"].as_u64().unwrap() > 0);
}

#[test]
fn mavsdk_imports_every_survey_plan_with_its_camera_commands_in_place() {
    // MAVSDK's QGroundControl import (MissionRaw.import_qgroundcontrol_mission, with a
    // vehicle on the link as it needs) makes of each plan the items the project's reader
    // does: the same commands in the same order, the trigger distances, the altitudes.
    let dir = Scratch::new("survey-mavsdk");
    let out = dir.path("out");
    survey(&dir, &out, &["--uavs", "2"]);
    let files = plans(&out, "plan");
    let port = free_port();
    let _vehicle = spawn_python(&[
        script("mavsdk_vehicle.py").to_str().unwrap(),
        "--url",
        &format!("udpin://127.0.0.1:{port}"),
        "--out",
        dir.path("received.json").to_str().unwrap(),
        "--seconds",
        "60",
    ]);
    std::thread::sleep(Duration::from_millis(1500));
    let url = format!("udpout://127.0.0.1:{port}");
    let mut args = vec![
        script("mavsdk_import.py").to_str().unwrap().to_string(),
        "--url".into(),
        url,
    ];
    args.extend(files.iter().map(|p| p.to_str().unwrap().to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let imported = run_python_json(&args, Duration::from_secs(60));
    for plan in &files {
        let ours = qgc_plan::read_protocol_plan(&std::fs::read_to_string(plan).unwrap()).unwrap();
        let theirs = imported[plan.to_str().unwrap()]["mission"]
            .as_array()
            .unwrap()
            .clone();
        assert_eq!(theirs.len(), ours.mission.len(), "{}", plan.display());
        for (k, (t, o)) in theirs.iter().zip(&ours.mission).enumerate() {
            assert_eq!(t[2].as_u64().unwrap(), u64::from(o.command), "item {k}");
            if o.command == MAV_CMD_DO_SET_CAM_TRIGG_DIST {
                assert!((f(&t[3]) - o.params[0]).abs() < 1e-3, "item {k}: distance");
                assert_eq!(f(&t[5]), 1.0, "item {k}: a photo at once");
            }
            if o.command == MAV_CMD_NAV_WAYPOINT {
                assert!((f(&t[9]) - o.params[6]).abs() < 1e-2, "item {k}: altitude");
                let lat_e7 = (o.params[4] * 1e7).round() as i64;
                assert!(
                    (t[7].as_i64().unwrap() - lat_e7).abs() <= 1,
                    "item {k}: latitude"
                );
            }
        }
        assert!(
            imported[plan.to_str().unwrap()]["geofence"]
                .as_u64()
                .unwrap()
                > 0
        );
    }
    // Uploaded over MAVLink as every plan is: to the same vehicle, read back intact, item
    // for item as MAVSDK's server holds it, the camera commands among them.
    let received = dir.path("received.json");
    let out = upload(&[&files[0]], port, &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("uploaded and read back intact"), "{stdout}");
    wait_for_file(&received, Duration::from_secs(10));
    let got: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&received).unwrap()).unwrap();
    let held = got[0]["items"].as_array().unwrap();
    let ours = qgc_plan::read_protocol_plan(&std::fs::read_to_string(&files[0]).unwrap()).unwrap();
    assert_eq!(held.len(), ours.mission.len());
    let commands =
        |v: &[serde_json::Value]| v.iter().map(|i| i[2].as_u64().unwrap()).collect::<Vec<_>>();
    assert_eq!(
        commands(held),
        ours.mission
            .iter()
            .map(|i| u64::from(i.command))
            .collect::<Vec<_>>()
    );
    assert!(commands(held).contains(&u64::from(MAV_CMD_DO_SET_CAM_TRIGG_DIST)));
}

#[test]
fn the_flat_way_alone_is_planned_verified_and_exported_with_flat() {
    // --flat: the plan exported is the flat one (its lines at one altitude above the
    // takeoff), the report says so, and its figures are the ones under `flat` too.
    let dir = Scratch::new("survey-flat");
    let out = dir.path("out");
    let r = survey(&dir, &out, &["--flat"]);
    assert_eq!(r["plan"], "flat");
    assert_eq!(r["images"], r["flat"]["images"]);
    assert_eq!(r["area_meeting_targets"], r["flat"]["area_meeting_targets"]);
    assert_eq!(r["photos_taken"], 0, "not flown");
    let plan = &plans(&out, "plan")[0];
    let p = qgc_plan::read_protocol_plan(&std::fs::read_to_string(plan).unwrap()).unwrap();
    let trigger = p
        .mission
        .iter()
        .position(|i| i.command == MAV_CMD_DO_SET_CAM_TRIGG_DIST)
        .unwrap();
    let altitudes: Vec<f64> = p.mission[trigger..]
        .iter()
        .filter(|i| i.command == MAV_CMD_NAV_WAYPOINT)
        .map(|i| i.params[6])
        .collect();
    let first = altitudes[0];
    assert!(
        altitudes[..altitudes.len() - 1]
            .iter()
            .all(|a| (a - first).abs() < 0.01),
        "{altitudes:?}"
    );
}

#[test]
fn a_uav_lost_mid_survey_leaves_its_share_to_the_others() {
    // UAV 1 lost 600 s in: the others take what it had left, so every planned photo is
    // still taken, each once, and the survey takes longer.
    let dir = Scratch::new("survey-loss");
    let (whole, lost) = (dir.path("whole"), dir.path("lost"));
    let a = survey(&dir, &whole, &["--uavs", "3"]);
    let b = survey(&dir, &lost, &["--uavs", "3", "--fail", "1@600"]);
    assert_eq!(a["images"], b["images"]);
    assert_eq!(b["photos_taken"], b["images"], "{b}");
    assert!(f(&b["completion_time_s"]) > f(&a["completion_time_s"]));
    let rows =
        photos_csv::read(&std::fs::read_to_string(lost.join("photos.csv")).unwrap()).unwrap();
    assert!(
        rows.iter()
            .filter(|p| p.uav == 1)
            .all(|p| p.time_s <= 600.0)
    );
}

#[test]
fn coverage_tif_is_a_two_band_geotiff_of_the_areas_cells_in_the_dems_crs() {
    // Band 1 the photos that see each cell, band 2 its best GSD in cm, no-data outside the
    // area; georeferenced in the DEM's CRS (EPSG:4326 for the Sespe DEM), as QGIS reads it.
    use tiff::decoder::{Decoder, DecodingResult};
    use tiff::tags::Tag;
    let dir = Scratch::new("survey-tif");
    let out = dir.path("out");
    let r = survey(&dir, &out, &["--uavs", "2"]);
    let bytes = std::fs::read(out.join("coverage.tif")).unwrap();
    let mut d = Decoder::new(std::io::Cursor::new(bytes)).unwrap();
    let (w, h) = d.dimensions().unwrap();
    assert_eq!(
        d.find_tag_unsigned::<u32>(Tag::SamplesPerPixel).unwrap(),
        Some(2)
    );
    let dir_keys = d
        .find_tag(Tag::GeoKeyDirectoryTag)
        .unwrap()
        .unwrap()
        .into_u16_vec()
        .unwrap();
    let keys = terrasweep_core::terrain::geokeys::GeoKeys::parse(&dir_keys, &[], "").unwrap();
    assert_eq!(keys.crs().unwrap().epsg(), Some(4326));
    let Ok(DecodingResult::F32(v)) = d.read_image() else {
        panic!("not float32");
    };
    assert_eq!(v.len(), 2 * (w * h) as usize);
    let cells: Vec<(f32, f32)> = v
        .chunks(2)
        .map(|c| (c[0], c[1]))
        .filter(|c| c.0 >= 0.0)
        .collect();
    assert_eq!(cells.len() as u64, r["cells"].as_u64().unwrap());
    let most = cells.iter().map(|c| c.0).fold(0.0, f32::max);
    assert_eq!(most as f64, f(&r["overlap_count"]["max"]));
    let seen: Vec<f32> = cells.iter().filter(|c| c.0 > 0.0).map(|c| c.1).collect();
    assert!(seen.iter().all(|&g| g > 0.5 && g < 4.0));
}

#[test]
fn bad_cameras_and_impossible_targets_are_one_error_line_each() {
    // Each is refused before anything is written, in one `error:` line naming what is wrong.
    let dir = Scratch::new("survey-bad");
    let out = dir.path("out");
    let cam = dir.path("cam.toml");
    std::fs::write(&cam, "sensor_width_mm = 13.2\nsensor_height_mm = 8.8\nimage_width_px = 5472\nimage_height_px = 3648\n").unwrap();
    let base = survey_args(&dir, &out, &[]);
    let with = |changes: &[(&str, &str)], extra: &[&str]| {
        let mut args = base.clone();
        for (flag, value) in changes {
            let k = args.iter().position(|a| a == flag).unwrap();
            args[k + 1] = value.to_string();
        }
        args.extend(extra.iter().map(|s| s.to_string()));
        args
    };
    for (args, says) in [
        (
            with(&[], &["--camera", "hasselblad"]),
            "no camera \"hasselblad\"",
        ),
        (
            with(&[], &["--camera", cam.to_str().unwrap()]),
            "focal_length_mm",
        ),
        (with(&[("--gsd-cm", "0.5")], &[]), "outside the flight band"),
        (with(&[("--gsd-cm", "9")], &[]), "outside the flight band"),
        (
            with(&[("--front-overlap", "1.0")], &[]),
            "--front-overlap 1",
        ),
        (
            with(&[("--side-overlap", "1.2")], &[]),
            "--side-overlap 1.2",
        ),
        (
            with(&[("--front-overlap", "0.95")], &[]),
            "needs 0.7 s between photos",
        ),
    ] {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let stderr = terrasweep_fails(&args);
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(says),
            "{args:?}: {stderr}"
        );
        assert!(!out.exists(), "{args:?} wrote files");
    }
    // Batteries that reach a photo or two from the pad before they need the way home.
    let small = dir.path("small.toml");
    let text = std::fs::read_to_string(dir.path("survey.toml")).unwrap();
    std::fs::write(
        &small,
        text.replace("battery_j = 60000.0", "battery_j = 25000.0"),
    )
    .unwrap();
    let k = base.iter().position(|a| a == "--scenario").unwrap();
    let mut args = base.clone();
    args[k + 1] = small.to_str().unwrap().to_string();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let stderr = terrasweep_fails(&args);
    assert!(
        stderr.contains("too far from the takeoff for the battery"),
        "{stderr}"
    );
    assert!(!out.exists());
    // Without an area.
    let stderr = terrasweep_fails(&[
        "survey",
        "--terrain",
        "fuji:0",
        "--camera",
        "mavic3e",
        "--gsd-cm",
        "2.5",
        "--front-overlap",
        "0.8",
        "--side-overlap",
        "0.7",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(stderr.contains("needs an area"), "{stderr}");
}

#[test]
fn issue_34_a_survey_shares_its_passes_by_the_makespan_and_flies_the_quicker_split() {
    // The rule: the routes flown are the quicker (as built: climbs, landings and swaps) of the
    // equal-time split and the split the makespan search found, and the flight keeps to the
    // plan. On the Sespe survey (4 UAVs from one pad, two sorties each) the equal-time cuts
    // leave two UAVs a third sortie; the search's shares need no more than two each and
    // finish over a tenth sooner.
    let dir = Scratch::new("survey-split");
    let out = dir.path("out");
    let r = terrasweep_json(&[
        "survey",
        "--scenario",
        "scenarios/survey-sespe.toml",
        "--gsd-cm",
        "2.5",
        "--front-overlap",
        "0.8",
        "--side-overlap",
        "0.7",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let split = &r["split"];
    let equal = split["equal_time_planned_s"].as_f64().unwrap();
    let searched = split["searched_planned_s"].as_f64().unwrap();
    assert!(searched < 0.9 * equal, "{split}");
    assert!(split["evaluations"].as_u64().unwrap() > 1, "{split}");
    let flown = r["completion_time_s"].as_f64().unwrap();
    assert!(
        (flown / searched - 1.0).abs() < 0.02,
        "{flown} s flown, {split}"
    );
    let sorties: Vec<u64> = r["sorties"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert!(sorties.iter().all(|&n| n <= 2), "{sorties:?}");
    assert!(r["area_meeting_targets"].as_f64().unwrap() >= 0.99, "{r}");
    assert_eq!(r["nofly_violations_s"].as_f64().unwrap(), 0.0);
    // The flat plan beside it chooses the same way.
    let flat = &r["flat"]["split"];
    let flat_planned = r["flat"]["completion_time_s"].as_f64().unwrap();
    let quicker = flat["equal_time_planned_s"]
        .as_f64()
        .unwrap()
        .min(flat["searched_planned_s"].as_f64().unwrap());
    assert_eq!(flat_planned, quicker, "{flat}");
}
