//! The command line: every command's JSON keys and values, and the trajectory file.

use crate::common::{Scratch, floats, reference_dem, terrasweep_json};

#[test]
fn terrain_info_on_the_bundled_dem() {
    let v = terrasweep_json(&["terrain", "info", "terrain/fuji_utm54n_30m.tif", "--json"]);
    assert_eq!(v["width"], 805);
    assert_eq!(v["height"], 542);
    assert_eq!(v["crs"], "EPSG:8692 (NAD83(MA11) / UTM zone 54N)");
    assert_eq!(v["epsg"], 8692);
    assert_eq!(v["voids"], 0);
    let res = v["resolution_m"].as_array().unwrap();
    assert!((res[0].as_f64().unwrap() - 30.005).abs() < 0.01);
    let b: Vec<f64> = floats(&v["bounds_lonlat"]);
    assert!(
        b[0] < 138.6 && b[1] < 35.3 && b[2] > 138.8 && b[3] > 35.4,
        "{b:?}"
    );
    // The summit, 3776 m, lies at 138.7274 E, 35.3606 N.
    let max = v["max_m"].as_f64().unwrap();
    assert!((3700.0..3780.0).contains(&max), "{max}");
    let at: Vec<f64> = floats(&v["max_lonlat"]);
    assert!(
        (at[0] - 138.727).abs() < 0.003 && (at[1] - 35.361).abs() < 0.003,
        "{at:?}"
    );
}

#[test]
fn terrain_info_on_the_reference_srtm_crop() {
    let path = reference_dem();
    let v = terrasweep_json(&["terrain", "info", path.to_str().unwrap(), "--json"]);
    assert_eq!(v["width"], 721);
    assert_eq!(v["height"], 361);
    assert_eq!(v["crs"], "EPSG:4326 (WGS 84)");
    assert_eq!(v["epsg"], 4326);
    assert_eq!(v["min_m"], 443.0);
    assert_eq!(v["max_m"], 3759.0);
    assert_eq!(v["voids"], 0);
    let at: Vec<f64> = floats(&v["max_lonlat"]);
    assert!(
        (at[0] - 138.7272).abs() < 0.0005 && (at[1] - 35.3608).abs() < 0.0005,
        "{at:?}"
    );
    let b: Vec<f64> = floats(&v["bounds_lonlat"]);
    let expected = [138.5998611, 35.2998611, 138.8001389, 35.4001389];
    for (got, want) in b.iter().zip(expected) {
        assert!((got - want).abs() < 1e-6, "{b:?}");
    }
}

#[test]
fn terrain_tiles_lists_ten_from_gentle_to_steep() {
    let v = terrasweep_json(&["terrain", "tiles", "--json"]);
    let tiles = v["tiles"].as_array().unwrap();
    assert_eq!(tiles.len(), 10);
    let reliefs: Vec<f64> = tiles
        .iter()
        .map(|t| t["relief_m"].as_f64().unwrap())
        .collect();
    assert!(reliefs.windows(2).all(|w| w[0] <= w[1]), "{reliefs:?}");
    assert!(reliefs[0] < 200.0 && reliefs[9] > 500.0, "{reliefs:?}");
    for t in tiles {
        assert!(t["corner_lonlat"].is_array() && t["mean_slope_deg"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn detect_reports_the_exact_quality() {
    let v = terrasweep_json(&[
        "detect",
        "--terrain",
        "flat",
        "--x",
        "1050",
        "--y",
        "1050",
        "--height",
        "75",
        "--json",
    ]);
    assert_eq!(v["quality"], 1.0);
    assert_eq!(v["cells"], 10_000);
    assert_eq!(
        (
            v["too_far"].as_u64(),
            v["too_oblique"].as_u64(),
            v["occluded"].as_u64()
        ),
        (Some(0), Some(0), Some(0))
    );
    // 40 m up over flat ground sees a disc of radius 40 m: pi 40^2 = 5027 cells.
    let v = terrasweep_json(&[
        "detect",
        "--terrain",
        "flat",
        "--x",
        "1050",
        "--y",
        "1050",
        "--height",
        "40",
        "--json",
    ]);
    let q = v["quality"].as_f64().unwrap();
    assert!((q - 0.5027).abs() < 0.005, "{q}");
    assert_eq!(
        v["too_oblique"].as_u64().unwrap() + (q * 10_000.0).round() as u64,
        10_000
    );
    // 160 m up is beyond d_th everywhere.
    let v = terrasweep_json(&[
        "detect",
        "--terrain",
        "flat",
        "--x",
        "10",
        "--y",
        "10",
        "--height",
        "160",
        "--json",
    ]);
    assert_eq!(v["too_far"], 10_000);
}

#[test]
fn simulate_prints_the_metrics_and_writes_the_trajectory() {
    let dir = Scratch::new("simulate");
    let csv = dir.path("trajectory.csv");
    let v = terrasweep_json(&[
        "simulate",
        "--uavs",
        "3",
        "--seed",
        "5",
        "--json",
        "--trajectory",
        csv.to_str().unwrap(),
    ]);
    for key in [
        "coverage",
        "completion_time_s",
        "steps",
        "reward_per_agent",
        "energy_j",
        "redundant",
        "flyouts",
        "near_events",
        "collisions",
        "comm",
    ] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    for key in [
        "broadcasts_sent",
        "broadcasts_received",
        "records_delivered",
        "records_relayed",
        "records_lost",
    ] {
        assert!(v["comm"].get(key).is_some(), "missing comm.{key}");
    }
    assert_eq!(v["energy_j"].as_array().unwrap().len(), 3);
    let steps = v["steps"].as_u64().unwrap();
    assert!(v["coverage"].as_f64().unwrap() >= 0.85);
    assert_eq!(v["completion_time_s"].as_f64().unwrap(), steps as f64);
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("step,time_s,uav,x_m,y_m,z_m,height_agl_m,lon,lat,alt_amsl_m"));
    assert_eq!(lines.len() as u64, 1 + 3 * (steps + 1));
    // Fuji terrain is geo-referenced: every row has lon, lat and an AMSL altitude.
    let last: Vec<&str> = lines.last().unwrap().split(',').collect();
    let (lon, lat): (f64, f64) = (last[7].parse().unwrap(), last[8].parse().unwrap());
    assert!((138.5..138.9).contains(&lon) && (35.2..35.5).contains(&lat));
}

#[test]
fn simulate_without_a_completion_reports_null() {
    let v = terrasweep_json(&[
        "simulate",
        "--planner",
        "hold",
        "--terrain",
        "procedural:3",
        "--json",
    ]);
    assert!(v["completion_time_s"].is_null());
    assert_eq!(v["steps"], 2000);
    assert_eq!(v["flyouts"], 0);
}

#[test]
fn bench_sim_reports_throughput_and_dp_cost() {
    let v = terrasweep_json(&["bench", "sim", "--envs", "4", "--steps", "40", "--json"]);
    for key in ["uav_steps_per_s", "uav_steps_per_s_1thread", "dp_eval_us"] {
        assert!(v[key].as_f64().unwrap() > 0.0, "{key}: {v}");
    }
    // Issue 37 item 1: the step's time split part by part; the shares add up to the whole,
    // and the detection cycle and the observations, which every step of this workload has
    // some of, take time.
    let parts = v["parts"].as_array().expect("parts");
    assert_eq!(parts.len(), 9, "{v}");
    let share = |name: &str| {
        parts
            .iter()
            .find(|p| p["part"] == name)
            .and_then(|p| p["share"].as_f64())
            .unwrap_or_else(|| panic!("no part {name}: {v}"))
    };
    let sum: f64 = parts.iter().map(|p| p["share"].as_f64().unwrap()).sum();
    assert!((sum - 1.0).abs() < 1e-9, "{sum}");
    assert!(
        share("detection") > 0.0 && share("observation") > 0.0,
        "{v}"
    );
}

#[test]
fn issue_37_the_area_bench_meets_its_zones_and_ends_sorties() {
    // The rule: the 10 km area's bench workload (scenarios/fuji-10km-bench.toml, what README's
    // area row measures) flies into its no-fly zones and swaps batteries, so their models'
    // costs are in the rate it reports; the paper's square has neither.
    let v = terrasweep_json(&[
        "bench",
        "sim",
        "--scenario",
        "scenarios/fuji-10km-bench.toml",
        "--uavs",
        "15",
        "--envs",
        "2",
        "--steps",
        "4000",
        "--json",
    ]);
    assert_eq!(v["no_fly_zones"], 2, "{v}");
    assert!(v["uav_steps_in_zones"].as_u64().unwrap() > 0, "{v}");
    assert!(v["sorties_after_swaps"].as_u64().unwrap() > 0, "{v}");
    assert!(
        v["surveyed_plots"].as_u64().unwrap() < 9999,
        "the zones' DPs: {v}"
    );
    let square = terrasweep_json(&["bench", "sim", "--envs", "2", "--steps", "40", "--json"]);
    assert_eq!(
        (
            square["no_fly_zones"].as_u64(),
            square["sorties_after_swaps"].as_u64()
        ),
        (Some(0), Some(0))
    );
}

#[test]
fn a_dem_file_can_be_flown_over() {
    // A 6 km x 7 km geographic DEM, a ramp rising 1 m per post eastwards.
    let dir = Scratch::new("dem-terrain");
    let path = dir.path("ramp.tif");
    crate::common::TestTiff::geographic(60, 60).write(&path, |c, _| 500.0 + c as f64);
    let spec = format!("dem:{}", path.display());
    let v = terrasweep_json(&[
        "detect",
        "--terrain",
        &spec,
        "--x",
        "1050",
        "--y",
        "1050",
        "--height",
        "75",
        "--json",
    ]);
    assert!(v["quality"].as_f64().unwrap() > 0.99, "{v}");
    let v = terrasweep_json(&["simulate", "--terrain", &spec, "--uavs", "10", "--json"]);
    assert!(v["coverage"].as_f64().unwrap() >= 0.85, "{v}");
    // A scenario names its DEM relative to itself, and may centre the task space elsewhere.
    let scenario = dir.path("ramp.toml");
    std::fs::write(
        &scenario,
        "[terrain]\nsource = \"dem:ramp.tif\"\ncentre_lonlat = [138.625, 35.37]\n",
    )
    .unwrap();
    let v = terrasweep_json(&[
        "detect",
        "--scenario",
        scenario.to_str().unwrap(),
        "--x",
        "10",
        "--y",
        "10",
        "--height",
        "75",
        "--json",
    ]);
    assert_eq!(v["cells"], 10_000);
    // Too near the DEM's edge for a whole task space.
    std::fs::write(
        &scenario,
        "[terrain]\nsource = \"dem:ramp.tif\"\ncentre_lonlat = [138.602, 35.37]\n",
    )
    .unwrap();
    let err = crate::common::terrasweep_fails(&[
        "detect",
        "--scenario",
        scenario.to_str().unwrap(),
        "--x",
        "10",
        "--y",
        "10",
        "--height",
        "75",
    ]);
    assert!(err.contains("does not fit"), "{err}");
}

#[test]
fn simulate_and_eval_report_the_bound_beside_the_completion_time() {
    // Issue 34: `bound_s` and `gap_to_bound` in simulate's JSON, and in eval's per task space
    // and per episode; the gap is completion / bound - 1.
    let sim = terrasweep_json(&[
        "simulate",
        "--terrain",
        "fuji:8",
        "--planner",
        "route",
        "--json",
    ]);
    let (t, b) = (
        sim["completion_time_s"].as_f64().unwrap(),
        sim["bound_s"].as_f64().unwrap(),
    );
    assert!(t >= b && b == 850.0, "{t} {b}");
    let gap = sim["gap_to_bound"].as_f64().unwrap();
    assert!((gap - (t / b - 1.0)).abs() < 1e-9, "{gap}");
    assert!(
        sim["planner_notes"][0]
            .as_str()
            .unwrap()
            .contains("candidates flown")
    );
    let eval = terrasweep_json(&[
        "eval",
        "--planner",
        "route",
        "--tiles",
        "8",
        "--episodes",
        "2",
        "--json",
    ]);
    let tile = &eval["tiles"][0];
    assert_eq!(tile["bound_s"].as_f64(), Some(850.0), "{tile}");
    for run in tile["runs"].as_array().unwrap() {
        let (t, b) = (
            run["completion_time_s"].as_f64().unwrap(),
            run["bound_s"].as_f64().unwrap(),
        );
        assert!(t >= b);
        assert!((run["gap_to_bound"].as_f64().unwrap() - (t / b - 1.0)).abs() < 1e-9);
    }
}

#[test]
fn an_impossible_mission_for_the_route_planner_is_one_error_line_naming_the_shortfall() {
    let scratch = crate::common::Scratch::new("impossible-mission");
    let file = scratch.path("short.toml");
    std::fs::write(
        &file,
        "[terrain]\nsource = \"flat\"\n\n[time]\nend_s = 600.0\n",
    )
    .unwrap();
    let file = file.to_string_lossy().to_string();
    let stderr =
        crate::common::terrasweep_fails(&["simulate", "--scenario", &file, "--planner", "route"]);
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.starts_with("error:"), "{stderr}");
    assert!(
        stderr.contains("at least 340 detections") && stderr.contains("at most 240"),
        "{stderr}"
    );
}

#[test]
fn eval_with_fixed_starts_flies_one_distinct_episode_and_says_so() {
    // Issue 36: takeoff sites fix the starts, so a deterministic planner's episodes would all
    // be one: eval flies it once, says so in one line, and gives no interval for it.
    let out = crate::common::terrasweep(&[
        "eval",
        "--scenario",
        "scenarios/survey-fuji.toml",
        "--planner",
        "lawnmower",
        "--episodes",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("1 distinct episode") && stderr.contains("instead of 3"),
        "{stderr}"
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["episodes"], 1);
    assert_eq!(report["tiles"][0]["episodes"], 1);
    assert!(report["tiles"][0]["completion_time_interval_s"].is_null());
}

#[test]
fn a_dem_whose_centre_window_is_void_says_so_and_that_it_has_elevations_elsewhere() {
    // Issue 36: the SRTM fixture's centre 2 km is void, the rest is not: the error names the
    // window, not "every post".
    let err = crate::common::terrasweep_fails(&[
        "simulate",
        "--terrain",
        "dem:terrain/fixtures/N35E138.hgt.zip",
    ]);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("window of the DEM is all voids"), "{err}");
    assert!(
        err.contains("504792 of its 12967201 posts have elevations"),
        "{err}"
    );
}
