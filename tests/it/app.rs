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
        "800x450",
    ]);
    assert_ran(&out, "the offscreen snapshot");
    let (w, h, px) = pixels(&png);
    assert_eq!((w, h), (800, 450));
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
    // The fleet: every UAV's colour (unlit models, trails and footprints).
    for (i, rgb) in terrasweep::app::UAV_COLOURS.iter().take(4).enumerate() {
        let n = count(&|p| close(p, *rgb, 12));
        assert!(n > 30, "UAV {i}: {n} pixels of {rgb:?}");
    }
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
    assert_eq!(
        terrasweep::app::capture::find_on_path("ffmpeg").is_some(),
        frames.join("mission.mp4").exists(),
        "an MP4 exactly when ffmpeg is on PATH"
    );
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
}
