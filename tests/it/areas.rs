//! Survey missions from the command line (issue 19): the example scenarios run as README
//! writes them, and every bad area, zone or fleet file is one clear error.

use crate::common::{Scratch, terrasweep, terrasweep_fails, terrasweep_json};

#[test]
fn the_example_survey_missions_run_as_the_readme_writes_them() {
    // Rule: each example flies to completion with the lawnmower, nobody in a no-fly zone, and
    // the Fuji mission needs at least two sorties per UAV.
    let fuji = terrasweep_json(&[
        "simulate",
        "--scenario",
        "scenarios/survey-fuji.toml",
        "--json",
    ]);
    assert!(fuji["completion_time_s"].is_number(), "{fuji}");
    assert_eq!(fuji["nofly_violations_s"], 0.0);
    assert_eq!(fuji["collisions"], 0);
    let sorties = fuji["sorties"].as_array().unwrap();
    assert!(
        sorties.len() == 4 && sorties.iter().all(|n| n.as_u64().unwrap() >= 2),
        "{fuji}"
    );
    assert!(fuji["surveyed_plots"].as_u64().unwrap() > 500);
    let laea = terrasweep_json(&[
        "simulate",
        "--scenario",
        "scenarios/survey-laea.toml",
        "--json",
    ]);
    assert!(laea["completion_time_s"].is_number(), "{laea}");
    assert_eq!(laea["nofly_violations_s"], 0.0);
    // A loss from the command line: the survivors finish.
    let lost = terrasweep_json(&[
        "simulate",
        "--scenario",
        "scenarios/survey-laea.toml",
        "--fail",
        "1@400",
        "--json",
    ]);
    assert!(
        lost["completion_time_s"].as_f64().unwrap() > laea["completion_time_s"].as_f64().unwrap()
    );
    let scratch = Scratch::new("areas-export");
    let track = scratch.path("t.csv");
    let out = terrasweep(&[
        "simulate",
        "--scenario",
        "scenarios/survey-fuji.toml",
        "--trajectory",
        track.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let plan = scratch.path("m.plan");
    let out = terrasweep(&[
        "export",
        "--trajectory",
        track.to_str().unwrap(),
        "--format",
        "qgc",
        "--out",
        plan.to_str().unwrap(),
        "--area",
        "scenarios/areas/fuji-slope.geojson",
        "--no-fly",
        "scenarios/areas/fuji-hut.kml",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let first = std::fs::read_to_string(scratch.path("m-uav0-sortie1.plan")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&first).unwrap();
    // The area's outer ring and its hole (an exclusion of its own), and the hut.
    assert_eq!(
        v.pointer("/geoFence/polygons")
            .unwrap()
            .as_array()
            .unwrap()
            .len(),
        3
    );
}

#[test]
fn every_bad_area_or_zone_is_one_clear_error_naming_its_file() {
    // Rule: a malformed, hostile or impossible polygon file gives one `error:` line naming
    // the file and a non-zero exit, never a panic.
    let scratch = Scratch::new("areas-bad");
    let write = |name: &str, text: &str| {
        let p = scratch.path(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let polygon = |ring: &str| format!(r#"{{"type": "Polygon", "coordinates": [[{ring}]]}}"#);
    let cases = [
        (
            write("broken.kml", "<kml><Document><Placemark><Polygon>"),
            "broken.kml",
        ),
        (
            write(
                "notjson.geojson",
                "{\"type\": \"Polygon\", \"coordinates\": [[[1, 2",
            ),
            "notjson.geojson",
        ),
        (
            write(
                "point.geojson",
                r#"{"type": "Point", "coordinates": [138.65, 35.34]}"#,
            ),
            "no polygon",
        ),
        (
            write(
                "bowtie.geojson",
                &polygon(
                    "[138.64, 35.33], [138.66, 35.35], [138.66, 35.33], [138.64, 35.35], [138.64, 35.33]",
                ),
            ),
            "simple",
        ),
        (
            write(
                "two.geojson",
                &polygon("[138.64, 35.33], [138.66, 35.35], [138.64, 35.33]"),
            ),
            "at least 3",
        ),
        (
            write(
                "tiny.geojson",
                &polygon(
                    "[138.650, 35.340], [138.6502, 35.340], [138.650, 35.3402], [138.650, 35.340]",
                ),
            ),
            "less than one",
        ),
        (
            write(
                "europe.geojson",
                &polygon("[10.0, 47.0], [10.02, 47.0], [10.02, 47.02], [10.0, 47.0]"),
            ),
            "europe.geojson",
        ),
        (
            write(
                "huge.geojson",
                &polygon("[138.0, 35.0], [139.0, 35.0], [139.0, 36.0], [138.0, 35.0]"),
            ),
            "at most 20 km",
        ),
        (
            write(
                "bad.plan",
                r#"{"fileType": "Plan", "geoFence": {"polygons": [{"inclusion": true, "polygon": [[35.3, "x"]]}]}}"#,
            ),
            "point 0",
        ),
        ("/dev/zero".to_string(), "not a regular file"),
        (
            scratch.path("missing.kml").display().to_string(),
            "missing.kml",
        ),
    ];
    for (file, expected) in &cases {
        let stderr = terrasweep_fails(&["simulate", "--terrain", "fuji:0", "--area", file]);
        assert_eq!(stderr.trim().lines().count(), 1, "{file}: {stderr}");
        assert!(
            stderr.starts_with("error:") && stderr.contains(expected),
            "{file}: {stderr}"
        );
    }
    let area = write(
        "ok.geojson",
        &polygon("[138.64, 35.33], [138.66, 35.33], [138.66, 35.35], [138.64, 35.33]"),
    );
    let stderr = terrasweep_fails(&["simulate", "--terrain", "flat", "--area", &area]);
    assert!(stderr.contains("lies nowhere"), "{stderr}");
    let stderr = terrasweep_fails(&[
        "simulate",
        "--terrain",
        "fuji:0",
        "--area",
        &area,
        "--no-fly",
        &cases[0].0,
    ]);
    assert!(stderr.contains("broken.kml"), "{stderr}");
    // A zone that covers the whole area leaves nothing to survey.
    let stderr = terrasweep_fails(&[
        "simulate",
        "--terrain",
        "fuji:0",
        "--area",
        &area,
        "--no-fly",
        &area,
    ]);
    assert!(stderr.contains("nothing to survey"), "{stderr}");
    let stderr = terrasweep_fails(&["simulate", "--fail", "2@nope"]);
    assert!(stderr.contains("UAV@SECONDS"), "{stderr}");
}
