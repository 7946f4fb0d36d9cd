//! The desktop app, rendered with no window (Vulkan software rendering does) and in a virtual X
//! server: the picture has the terrain, the heatmap and the fleet in it.

use crate::common::{Scratch, terrasweep, terrasweep_fails};
use std::path::Path;
use std::process::Command;

fn app(args: &[&str]) -> std::process::Output {
    terrasweep(&[&["app"], args].concat())
}

fn assert_ran(out: &std::process::Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Pixels of the PNG as RGB, and its size.
fn pixels(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    let (w, h) = img.dimensions();
    (w, h, img.pixels().map(|p| p.0).collect())
}

fn close(a: [u8; 3], b: [u8; 3], tolerance: i32) -> bool {
    a.iter()
        .zip(b)
        .all(|(&x, y)| (x as i32 - y as i32).abs() <= tolerance)
}

/// Hue in degrees, saturation and value in [0, 1].
fn hsv(p: [u8; 3]) -> (f32, f32, f32) {
    let [r, g, b] = p.map(|c| c as f32 / 255.0);
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    let d = max - min;
    let hue = if d == 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (hue, if max == 0.0 { 0.0 } else { d / max }, max)
}

#[test]
fn an_offscreen_snapshot_shows_terrain_heatmap_and_fleet() {
    let dir = Scratch::new("snapshot");
    let png = dir.path("shot.png");
    let out = app(&[
        "--render",
        "offscreen",
        "--out",
        png.to_str().unwrap(),
        "--size",
        "1280x720",
    ]);
    assert_ran(&out, "the offscreen snapshot");
    let (w, h, px) = pixels(&png);
    assert_eq!((w, h), (1280, 720));
    let distinct: std::collections::HashSet<[u8; 3]> = px.iter().copied().collect();
    assert!(
        distinct.len() > 500,
        "a blank picture: {} colours",
        distinct.len()
    );
    let count = |f: &dyn Fn([u8; 3]) -> bool| px.iter().filter(|&&p| f(p)).count();
    // Terrain: the lit green-brown surroundings and the unseen DPs' tan.
    let terrain = count(&|p| {
        let (hue, s, v) = hsv(p);
        (40.0..110.0).contains(&hue) && (0.1..0.6).contains(&s) && v > 0.2
    });
    // Heatmap: well-sensed DPs are viridis yellow, strongly saturated.
    let heatmap = count(&|p| {
        let (hue, s, v) = hsv(p);
        (45.0..65.0).contains(&hue) && s > 0.7 && v > 0.5
    });
    assert!(terrain > 20_000, "{terrain} terrain pixels");
    assert!(heatmap > 2_000, "{heatmap} heatmap pixels");
    assert_fleet_shows(&px, 4);
}

#[test]
fn a_window_under_xvfb_quits_after_its_frames_with_a_screenshot() {
    let dir = Scratch::new("xvfb");
    let png = dir.path("window.png");
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1024x768x24"])
        .arg(env!("CARGO_BIN_EXE_terrasweep"))
        .args([
            "app",
            "--frames",
            "4",
            "--size",
            "800x600",
            "--terrain",
            "fuji:7",
        ])
        .args(["--out", png.to_str().unwrap()])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("xvfb-run is installed (bash scripts/setup installs it)");
    assert_ran(&out, "the windowed run");
    let (w, h, px) = pixels(&png);
    assert_eq!((w, h), (800, 600));
    let distinct: std::collections::HashSet<[u8; 3]> = px.into_iter().collect();
    assert!(distinct.len() > 200, "{} colours", distinct.len());
}

#[test]
fn a_recording_writes_numbered_frames() {
    let dir = Scratch::new("record");
    let frames = dir.path("frames");
    let out = app(&[
        "--render",
        "offscreen",
        "--record",
        frames.to_str().unwrap(),
        "--frames",
        "4",
        "--size",
        "320x240",
        "--terrain",
        "flat",
    ]);
    assert_ran(&out, "the recording");
    for k in 1..=4 {
        let f = frames.join(format!("frame_{k:05}.png"));
        let (w, h, _) = pixels(&f);
        assert_eq!((w, h), (320, 240), "{}", f.display());
    }
    // Exactly the frames asked for (it once went on recording until the exit, 9 for 4).
    assert!(!frames.join("frame_00005.png").exists());
    // A playable video of those frames (bash scripts/setup installs ffmpeg and ffprobe).
    let mp4 = frames.join("mission.mp4");
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_frames"])
        .args([
            "-show_entries",
            "stream=codec_name,nb_read_frames,width,height:format=duration",
        ])
        .args(["-of", "json"])
        .arg(&mp4)
        .output()
        .expect("ffprobe is installed (bash scripts/setup installs ffmpeg)");
    assert!(
        probe.status.success(),
        "{}",
        String::from_utf8_lossy(&probe.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&probe.stdout).unwrap();
    let stream = &v["streams"][0];
    let codec = stream["codec_name"].as_str().unwrap_or_default();
    assert!(matches!(codec, "h264" | "mpeg4"), "codec {codec}");
    assert_eq!(stream["nb_read_frames"].as_str(), Some("4"), "{v}");
    assert_eq!(
        (stream["width"].as_u64(), stream["height"].as_u64()),
        (Some(320), Some(240))
    );
    let duration: f64 = v["format"]["duration"].as_str().unwrap().parse().unwrap();
    assert!(
        (duration - 4.0 / 30.0).abs() < 0.02,
        "{duration} s for 4 frames at 30 fps"
    );
}

/// Shares of terrain-coloured and of sky-coloured pixels in the lower half of the part of a
/// 1280 x 720 frame that the side panels leave to the view.
fn lower_view_shares(path: &Path) -> (f64, f64) {
    let (w, h, px) = pixels(path);
    assert_eq!((w, h), (1280, 720), "{}", path.display());
    let (mut terrain, mut sky, mut all) = (0, 0, 0);
    for y in 360..690 {
        for x in 320..850 {
            let (hue, s, v) = hsv(px[(y * w + x) as usize]);
            all += 1;
            // The lit surroundings, unseen DPs' tan and the heatmap's viridis yellow to green.
            if (35.0..130.0).contains(&hue) && s > 0.1 && v > 0.2 {
                terrain += 1;
            }
            // The clear colour: a pale blue.
            if (195.0..230.0).contains(&hue) && (0.2..0.55).contains(&s) && v > 0.6 {
                sky += 1;
            }
        }
    }
    (terrain as f64 / all as f64, sky as f64 / all as f64)
}

#[test]
fn issue_36_the_first_recorded_frame_is_as_whole_as_the_third() {
    // Every recorded frame shows the whole scene: the first once came out black and the second
    // with sky where the terrain is, in both views.
    for view in ["3d", "top"] {
        let dir = Scratch::new(&format!("whole-{view}"));
        let frames = dir.path("frames");
        let out = app(&[
            "--render",
            "offscreen",
            "--record",
            frames.to_str().unwrap(),
            "--frames",
            "3",
            "--view",
            view,
            "--size",
            "1280x720",
        ]);
        assert_ran(&out, "the recording");
        let (terrain_1, sky_1) = lower_view_shares(&frames.join("frame_00001.png"));
        let (terrain_3, sky_3) = lower_view_shares(&frames.join("frame_00003.png"));
        let what = format!(
            "{view}: terrain {terrain_1:.3} then {terrain_3:.3}, sky {sky_1:.3} then {sky_3:.3}"
        );
        assert!(terrain_3 > 0.5, "the third frame shows no terrain: {what}");
        assert!((terrain_1 - terrain_3).abs() < 0.03, "{what}");
        assert!((sky_1 - sky_3).abs() < 0.03, "{what}");
    }
}

#[test]
fn issue_36_each_uav_is_drawn_big_enough_to_find_in_both_views() {
    // Every UAV in the picture is drawn at a size that can be found, whatever the view: around
    // the centre of its marker, its colour covers a patch of the picture (the 3D model alone
    // was a thin cross of some twenty pixels), outlined in its state's colour (white: flying).
    for view in ["3d", "top"] {
        let dir = Scratch::new(&format!("vehicles-{view}"));
        let png = dir.path("shot.png");
        let v = crate::common::terrasweep_json(&[
            "bench",
            "app",
            "--render",
            "offscreen",
            "--view",
            view,
            "--uavs",
            "3",
            "--frames",
            "4",
            "--json",
            "--out",
            png.to_str().unwrap(),
        ]);
        let (w, h, px) = pixels(&png);
        let markers = v["vehicles"].as_array().expect("vehicles in the report");
        assert_eq!(markers.len(), 3, "{view}: {markers:?}");
        let centres: Vec<(usize, [f64; 2])> = markers
            .iter()
            .map(|m| {
                let c = crate::common::floats(&m["px"]);
                (m["uav"].as_u64().unwrap() as usize, [c[0], c[1]])
            })
            .collect();
        let mut checked = 0;
        for &(uav, [cx, cy]) in &centres {
            assert_eq!(markers[uav]["state"], "flying", "{view}: {markers:?}");
            // A marker another one covers is not judged.
            let apart = centres
                .iter()
                .filter(|&&(other, _)| other != uav)
                .all(|&(_, [ox, oy])| (ox - cx).hypot(oy - cy) > 30.0);
            if !apart {
                continue;
            }
            let colour = terrasweep_app::UAV_COLOURS[uav];
            let (mut own, mut outline) = (0, 0);
            for y in (cy - 14.0).max(0.0) as u32..((cy + 14.0) as u32).min(h) {
                for x in (cx - 14.0).max(0.0) as u32..((cx + 14.0) as u32).min(w) {
                    let p = px[(y * w + x) as usize];
                    if close(p, colour, 12) {
                        own += 1;
                    }
                    if p.iter().all(|&c| c > 225) {
                        outline += 1;
                    }
                }
            }
            assert!(
                own >= 110 && outline >= 25,
                "{view}: UAV {uav} at ({cx:.0}, {cy:.0}): {own} pixels of its colour, \
                 {outline} of the outline"
            );
            checked += 1;
        }
        assert!(checked >= 2, "{view}: the markers overlap: {centres:?}");
    }
}

#[test]
fn issue_36_the_scene_has_a_legend_of_its_colours() {
    // The picture explains its colours: in the upper left corner of the scene, a colour bar of
    // the heatmap's detection quality (viridis, purple at 0 to yellow at 1) and one of the
    // links' SNR (red at the threshold to green above it).
    let dir = Scratch::new("legend");
    let png = dir.path("shot.png");
    let v = crate::common::terrasweep_json(&[
        "bench",
        "app",
        "--render",
        "offscreen",
        "--uavs",
        "4",
        "--frames",
        "4",
        "--json",
        "--out",
        png.to_str().unwrap(),
    ]);
    let free = crate::common::floats(&v["layout"]["free_px"]);
    let (w, _, px) = pixels(&png);
    let corner: Vec<[u8; 3]> = (free[1] as u32..free[1] as u32 + 260)
        .flat_map(|y| (free[0] as u32..free[0] as u32 + 260).map(move |x| (x, y)))
        .map(|(x, y)| px[(y * w + x) as usize])
        .collect();
    let count = |rgb: [u8; 3]| corner.iter().filter(|&&p| close(p, rgb, 10)).count();
    for q in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let rgb = terrasweep_app::scene::quality_rgb(q);
        assert!(
            count(rgb) >= 8,
            "quality {q} ({rgb:?}): {} pixels",
            count(rgb)
        );
    }
    assert!(
        count([255, 0, 0]) >= 20,
        "no SNR red: {}",
        count([255, 0, 0])
    );
    assert!(
        count([255, 255, 0]) >= 8,
        "no SNR yellow: {}",
        count([255, 255, 0])
    );
}

#[test]
fn issue_36_a_surveys_heatmap_shows_the_photos_taken_so_far_and_the_plan_on_request() {
    // Midway through a survey the photos-per-cell heatmap shows what is taken: much of the
    // area still short of the target (red); the plan's (--heatmap-planned) meets it nearly
    // everywhere. It once showed the plan whatever had been flown.
    let dir = Scratch::new("survey-progress");
    let red_share = |extra: &[&str], name: &str| {
        let png = dir.path(name);
        let out = app(&[
            &[
                "--render",
                "offscreen",
                "--scenario",
                "scenarios/survey-sespe.toml",
                "--camera",
                "mavic3e",
                "--gsd-cm",
                "2.5",
                "--front-overlap",
                "0.8",
                "--side-overlap",
                "0.7",
                "--heatmap",
                "photos",
                "--start-at",
                "1200",
                "--view",
                "top",
                "--size",
                "1280x720",
                "--out",
                png.to_str().unwrap(),
            ],
            extra,
        ]
        .concat());
        assert_ran(&out, name);
        let (w, _, px) = pixels(&png);
        // The middle of the area, clear of the legend and the panels.
        let middle: Vec<[u8; 3]> = (250..480)
            .flat_map(|y| (420..740).map(move |x| (x, y)))
            .map(|(x, y)| px[(y * w + x) as usize])
            .collect();
        // SHORT_RGB under the terrain's shading: a saturated red.
        let red = middle
            .iter()
            .filter(|&&p| {
                let (hue, s, v) = hsv(p);
                !(12.0..348.0).contains(&hue) && s > 0.6 && v > 0.3
            })
            .count();
        red as f64 / middle.len() as f64
    };
    let taken = red_share(&[], "taken.png");
    let planned = red_share(&["--heatmap-planned"], "planned.png");
    assert!(
        taken > 0.3 && planned < 0.05,
        "short of the target: {taken:.3} of the middle taken so far, {planned:.3} planned"
    );
}

#[test]
fn a_recording_without_ffmpeg_is_refused_before_it_starts() {
    let dir = Scratch::new("no-ffmpeg");
    let frames = dir.path("frames");
    let out = Command::new(env!("CARGO_BIN_EXE_terrasweep"))
        .args([
            "app",
            "--render",
            "offscreen",
            "--terrain",
            "flat",
            "--record",
        ])
        .arg(&frames)
        .env("PATH", dir.path("empty"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("ffmpeg") && err.contains("scripts/setup"),
        "{err}"
    );
    assert!(!frames.exists(), "nothing was recorded");
}

/// Pixels of each UAV's colour (unlit models, trails and footprints) in a snapshot.
fn assert_fleet_shows(px: &[[u8; 3]], uavs: usize) {
    for (i, rgb) in terrasweep_app::UAV_COLOURS.iter().take(uavs).enumerate() {
        let n = px.iter().filter(|&&p| close(p, *rgb, 12)).count();
        assert!(n > 30, "UAV {i}: {n} pixels of {rgb:?}");
    }
}

#[test]
fn an_offscreen_snapshot_flies_a_trained_policy_and_shows_its_uavs() {
    let dir = Scratch::new("policy-snapshot");
    let png = dir.path("shot.png");
    let out = app(&[
        "--render",
        "offscreen",
        "--planner",
        "policy:results/quick/fa-eimarl",
        "--terrain",
        "fuji:8",
        "--out",
        png.to_str().unwrap(),
        "--size",
        "1280x720",
    ]);
    assert_ran(&out, "the snapshot with a policy");
    let (_, _, px) = pixels(&png);
    assert_fleet_shows(&px, 4);
}

#[test]
fn the_apps_training_learns_the_train_scenario_not_the_mission_on_the_screen() {
    // With --train-scenario the training learns that mission (here 2 UAVs) while the app flies
    // its own (4 UAVs over flat terrain); --quit-when-trained ends the app with the training.
    let dir = Scratch::new("train-scenario");
    let scenario = dir.path("train.toml");
    std::fs::write(&scenario, "name = \"two\"\n[fleet]\nuavs = 2\n").unwrap();
    let run = dir.path("run");
    let out = app(&[
        "--render",
        "offscreen",
        "--terrain",
        "flat",
        "--size",
        "160x120",
        "--out",
        dir.path("shot.png").to_str().unwrap(),
        "--frames",
        "1000000000",
        "--train",
        "--preset",
        "tests/data/tiny-preset.toml",
        "--episodes",
        "2",
        "--train-scenario",
        scenario.to_str().unwrap(),
        "--train-out",
        run.to_str().unwrap(),
        "--quit-when-trained",
    ]);
    assert_ran(&out, "the app training its own scenario");
    let description: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(description["scenario"]["fleet"]["uavs"], 2);
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 3, "{metrics}");
    let err = terrasweep_fails(&[
        "app",
        "--render",
        "offscreen",
        "--out",
        "never.png",
        "--train",
        "--train-scenario",
        dir.path("missing.toml").to_str().unwrap(),
    ]);
    assert!(err.contains("missing.toml"), "{err}");
}

#[test]
fn an_offscreen_run_with_train_shows_the_training_panel_after_its_first_episode() {
    let dir = Scratch::new("train-snapshot");
    let png = dir.path("shot.png");
    let run = dir.path("run");
    let out = app(&[
        "--render",
        "offscreen",
        "--train",
        "--preset",
        "tests/data/tiny-preset.toml",
        "--train-out",
        run.to_str().unwrap(),
        "--frames",
        "3",
        "--terrain",
        "flat",
        "--out",
        png.to_str().unwrap(),
        "--size",
        "1024x640",
    ]);
    assert_ran(&out, "the offscreen run with --train");
    // The snapshot waited for an episode, and the exit wrote a checkpoint of the run.
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert!(metrics.lines().count() >= 2, "{metrics}");
    assert!(run.join("checkpoint.safetensors").is_file());
    assert!(run.join("policy.safetensors").is_file());
    // The Training panel covers the bottom of the view: egui's dark greys, not terrain.
    let (w, h, px) = pixels(&png);
    let band: Vec<[u8; 3]> = (h - 220..h - 60)
        .flat_map(|y| (w / 2 - 100..w / 2 + 100).map(move |x| (x, y)))
        .map(|(x, y)| px[(y * w + x) as usize])
        .collect();
    let panel = band
        .iter()
        .filter(|&&p| {
            let (_, s, v) = hsv(p);
            s < 0.15 && v < 0.25
        })
        .count();
    assert!(
        panel * 10 > band.len() * 6,
        "{panel} of {} pixels look like the panel",
        band.len()
    );
}

#[test]
fn issue_30_the_readmes_training_example_runs_twice_in_a_row_each_in_a_folder_of_its_own() {
    // README's `app --render offscreen --train --frames 30 --out t.png`, run twice in one
    // folder, refused the second time (runs/training already held a run). Without
    // --train-out each run now starts a folder of its own under runs/training, named after
    // when it starts, and says which; --resume without a folder continues the latest.
    let dir = Scratch::new("train-default-folder");
    let run = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_terrasweep"))
            .args([
                "app",
                "--render",
                "offscreen",
                "--train",
                "--frames",
                "30",
                "--out",
                "t.png",
                // The README's runs the quick preset; the tiny one trains in seconds.
                "--preset",
                concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny-preset.toml"),
                "--terrain",
                "flat",
                "--size",
                "160x120",
            ])
            .args(extra)
            .current_dir(&dir.0)
            .output()
            .unwrap();
        assert_ran(&out, &format!("app --train {extra:?}"));
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        stdout
            .lines()
            .find_map(|l| l.strip_prefix("training in "))
            .unwrap_or_else(|| panic!("no 'training in' line: {stdout}"))
            .to_string()
    };
    let nothing = Command::new(env!("CARGO_BIN_EXE_terrasweep"))
        .args([
            "app",
            "--render",
            "offscreen",
            "--out",
            "t.png",
            "--train",
            "--resume",
        ])
        .current_dir(&dir.0)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&nothing.stderr);
    assert_eq!(nothing.status.code(), Some(1), "{err}");
    assert!(
        err.contains("error: --resume: runs/training holds no training with a checkpoint"),
        "{err}"
    );
    let first = run(&[]);
    let second = run(&[]);
    assert_ne!(first, second);
    for folder in [&first, &second] {
        assert!(folder.starts_with("runs/training/20"), "{folder}");
        assert!(
            dir.0.join(folder).join("checkpoint.safetensors").is_file(),
            "{folder}: the exit checkpointed it"
        );
    }
    assert_eq!(run(&["--resume"]), second, "the latest is resumed");
}

#[test]
fn no_display_and_bad_options_are_clear_errors() {
    let out = Command::new(env!("CARGO_BIN_EXE_terrasweep"))
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no display") && err.contains("--render offscreen"),
        "{err}"
    );
    let err = terrasweep_fails(&["app", "--render", "offscreen"]);
    assert!(err.contains("--out"), "{err}");
    let err = terrasweep_fails(&["app", "--render", "offscreen", "--out", "x.jpg"]);
    assert!(err.contains(".png"), "{err}");
    let err = terrasweep_fails(&[
        "app",
        "--size",
        "10x10",
        "--render",
        "offscreen",
        "--out",
        "x.png",
    ]);
    assert!(err.contains("WIDTHxHEIGHT"), "{err}");
    let err = terrasweep_fails(&[
        "app",
        "--speed",
        "500",
        "--render",
        "offscreen",
        "--out",
        "x.png",
    ]);
    assert!(err.contains("--speed"), "{err}");
    // Issue 36: a survey's heatmap without a survey is refused, not drawn as coverage.
    let err = terrasweep_fails(&[
        "app",
        "--heatmap",
        "photos",
        "--render",
        "offscreen",
        "--out",
        "x.png",
    ]);
    assert!(
        err.contains("--heatmap photos") && err.contains("--gsd-cm"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn every_view_keeps_the_task_space_clear_of_the_panels() {
    // In the 3D and the top-down view, at 1280 x 720 and at 1920 x 1080, the task space's box
    // as drawn (its ground square from the lowest to the highest ground) lies inside the part
    // of the picture the side panels and the status bar leave free, and fills a good part of
    // it (a view zoomed out to a speck would pass the first rule alone).
    for view in ["3d", "top"] {
        for size in ["1280x720", "1920x1080"] {
            let v = crate::common::terrasweep_json(&[
                "bench",
                "app",
                "--render",
                "offscreen",
                "--view",
                view,
                "--size",
                size,
                "--frames",
                "6",
                "--uavs",
                "4",
                "--json",
            ]);
            let free = crate::common::floats(&v["layout"]["free_px"]);
            let box_px = crate::common::floats(&v["layout"]["terrain_px"]);
            let what = format!("{view} at {size}: free {free:?}, task space {box_px:?}");
            assert!(
                free[2] > free[0] + 100.0 && free[3] > free[1] + 100.0,
                "{what}"
            );
            assert!(
                box_px[0] >= free[0] - 1.0
                    && box_px[1] >= free[1] - 1.0
                    && box_px[2] <= free[2] + 1.0
                    && box_px[3] <= free[3] + 1.0,
                "the task space runs under a panel: {what}"
            );
            let filled = ((box_px[2] - box_px[0]) / (free[2] - free[0]))
                .max((box_px[3] - box_px[1]) / (free[3] - free[1]));
            assert!(
                filled >= 0.6,
                "the task space fills {filled:.2} of it: {what}"
            );
        }
    }
}

#[test]
fn issue_36_every_panels_content_is_reachable_at_720p_and_1080p_with_the_training_panel_open_or_closed()
 {
    // Every panel lies inside the picture and beside the others, and what it holds is
    // reachable: its content shows in a part of it at least 120 px tall that scrolls (the
    // controls, the telemetry, the training settings), or fits where it is drawn (the
    // training curves). At 1280 x 720 with the Training panel open the left panel was cut off
    // below "Pause Step Reset".
    for size in ["1280x720", "1920x1080"] {
        let [w, h]: [f64; 2] = {
            let (w, h) = size.split_once('x').unwrap();
            [w.parse().unwrap(), h.parse().unwrap()]
        };
        for training in [false, true] {
            let dir = Scratch::new(&format!("panels-{size}-{training}"));
            let run = dir.path("run");
            let mut args = vec![
                "bench",
                "app",
                "--render",
                "offscreen",
                "--size",
                size,
                "--frames",
                "4",
                "--uavs",
                "4",
                "--json",
            ];
            if training {
                args.extend([
                    "--train",
                    "--preset",
                    "tests/data/tiny-preset.toml",
                    "--train-out",
                    run.to_str().unwrap(),
                ]);
            }
            let v = crate::common::terrasweep_json(&args);
            let panels = v["panels"].as_array().expect("panels in the report");
            let names: Vec<&str> = panels
                .iter()
                .map(|p| p["panel"].as_str().unwrap())
                .collect();
            let mut wanted = vec!["controls", "telemetry"];
            if training {
                wanted.extend(["training", "training curves"]);
            }
            for name in &wanted {
                assert!(names.contains(name), "{size} {training}: {names:?}");
            }
            let rect = |p: &serde_json::Value, key: &str| crate::common::floats(&p[key]);
            let inside = |a: &[f64], b: &[f64]| {
                a[0] >= b[0] - 1.0 && a[1] >= b[1] - 1.0 && a[2] <= b[2] + 1.0 && a[3] <= b[3] + 1.0
            };
            let window = [0.0, 0.0, w, h];
            for p in panels {
                let what = format!("{size}, training {training}: {p}");
                let (panel, view) = (rect(p, "panel_px"), rect(p, "view_px"));
                let content = p["content_height_px"].as_f64().unwrap();
                assert!(inside(&panel, &window), "outside the picture: {what}");
                assert!(inside(&view, &panel), "content outside its panel: {what}");
                assert!(view[3] - view[1] >= 120.0, "too little room: {what}");
                assert!(view[2] - view[0] >= 200.0, "too narrow: {what}");
                if p["panel"] == "training curves" {
                    assert!(content <= view[3] - view[1] + 1.0, "curves cut off: {what}");
                }
            }
            // The side panels end where the Training panel begins.
            if training {
                let bottom = panels.iter().find(|p| p["panel"] == "training").unwrap();
                let top = rect(bottom, "panel_px")[1];
                for p in panels
                    .iter()
                    .filter(|p| ["controls", "telemetry"].contains(&p["panel"].as_str().unwrap()))
                {
                    assert!(
                        rect(p, "panel_px")[3] <= top + 1.0,
                        "{size}: {p} runs under the Training panel"
                    );
                }
            }
        }
    }
}
