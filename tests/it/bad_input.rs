//! Bad input gives a clear error, never a panic or a huge allocation.

use crate::common::{Georeference, Scratch, TestTiff, terrasweep_fails};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Cursor;
use terrasweep_core::scenario::Scenario;
use terrasweep_core::terrain::geotiff::read_geotiff;
use terrasweep_core::terrain::read_dem;

fn valid_tiff() -> Vec<u8> {
    TestTiff::geographic(20, 12).encode(|c, r| (c + r) as f64)
}

/// Sets a field of every IFD entry of a little-endian TIFF whose tag is one of `tags`: the count
/// at `COUNT`, or the inline value at `VALUE`.
fn patch_entries(bytes: &mut [u8], tags: &[u16], field: usize, value: u32) {
    let ifd = u32::from_le_bytes(bytes[4..8].try_into().unwrap()) as usize;
    let count = u16::from_le_bytes(bytes[ifd..ifd + 2].try_into().unwrap()) as usize;
    for at in (0..count).map(|e| ifd + 2 + 12 * e) {
        if tags.contains(&u16::from_le_bytes(bytes[at..at + 2].try_into().unwrap())) {
            bytes[at + field..at + field + 4].copy_from_slice(&value.to_le_bytes());
        }
    }
}

const COUNT: usize = 4;
const VALUE: usize = 8;

#[test]
fn every_truncation_of_a_geotiff_is_an_error() {
    let bytes = valid_tiff();
    for len in (0..bytes.len()).step_by(7) {
        assert!(
            read_geotiff(Cursor::new(&bytes[..len])).is_err(),
            "truncated to {len} bytes"
        );
    }
}

#[test]
fn corrupted_geotiffs_never_panic() {
    let bytes = valid_tiff();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..2000 {
        let mut copy = bytes.clone();
        for _ in 0..rng.random_range(1..8) {
            let i = rng.random_range(0..copy.len());
            copy[i] = rng.random();
        }
        // Either reads or fails; what matters is that it returns.
        let _ = read_geotiff(Cursor::new(&copy));
    }
    let garbage: Vec<u8> = (0..4096).map(|_| rng.random()).collect();
    assert!(read_geotiff(Cursor::new(&garbage)).is_err());
}

#[test]
fn absurd_dimensions_are_refused_without_allocating() {
    // A header that claims 1,000,000 x 1,000,000 posts in one strip, over a few bytes of data.
    let one_strip = TestTiff {
        layout: crate::common::Layout::Strips { rows_per_strip: 12 },
        ..TestTiff::geographic(20, 12)
    };
    let mut bytes = one_strip.encode(|c, r| (c + r) as f64);
    patch_entries(&mut bytes, &[256, 257, 278], VALUE, 1_000_000);
    let err = read_geotiff(Cursor::new(&bytes)).unwrap_err().to_string();
    assert!(err.contains("1000000 x 1000000"), "{err}");
}

#[test]
fn a_header_promising_more_posts_than_the_file_holds_is_refused_before_decoding() {
    // 8000 x 8000 int16 posts is 128 MB the decoder would allocate before finding that the
    // strip holds 480 bytes: the data is checked against the header first.
    let one_strip = TestTiff {
        layout: crate::common::Layout::Strips { rows_per_strip: 12 },
        ..TestTiff::geographic(20, 12)
    };
    let mut bytes = one_strip.encode(|c, r| (c + r) as f64);
    patch_entries(&mut bytes, &[256, 257, 278], VALUE, 8000);
    let err = read_geotiff(Cursor::new(&bytes)).unwrap_err().to_string();
    assert!(err.contains("promises 64000000 posts"), "{err}");
    // A strip that starts past the end of the file.
    let mut bytes = one_strip.encode(|c, r| (c + r) as f64);
    patch_entries(&mut bytes, &[273], VALUE, 1_000_000);
    let err = read_geotiff(Cursor::new(&bytes)).unwrap_err().to_string();
    assert!(err.contains("past the end"), "{err}");
}

#[test]
fn a_text_tag_claiming_20_million_bytes_gives_one_error_line() {
    // The tiff crate refuses such a tag but prints a debugging line to stderr as it does; the
    // reader refuses it first, so the user sees one line.
    let tiff = TestTiff {
        nodata: Some("-9999".into()),
        ..TestTiff::geographic(8, 8)
    };
    let mut bytes = tiff.encode(|c, r| (c + r) as f64);
    patch_entries(&mut bytes, &[42113], COUNT, 20_000_000);
    let dir = Scratch::new("huge-text-tag");
    let path = dir.path("dem.tif");
    std::fs::write(&path, &bytes).unwrap();
    let err = terrasweep_fails(&["terrain", "info", path.to_str().unwrap()]);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("GdalNodata") && err.contains("20000000"),
        "{err}"
    );
}

#[test]
fn a_multi_band_image_is_not_a_dem() {
    let tiff = TestTiff {
        bands: 3,
        ..TestTiff::geographic(8, 8)
    };
    let err = read_geotiff(Cursor::new(tiff.encode(|_, _| 1.0)))
        .unwrap_err()
        .to_string();
    assert!(err.contains("3 bands"), "{err}");
}

#[test]
fn a_tiff_without_geo_referencing_is_refused() {
    let missing_model = TestTiff {
        georeference: Georeference::Missing,
        ..TestTiff::geographic(8, 8)
    };
    let err = read_geotiff(Cursor::new(missing_model.encode(|_, _| 1.0)))
        .unwrap_err()
        .to_string();
    assert!(err.contains("geo-referencing"), "{err}");
    let missing_keys = TestTiff {
        crs: None,
        ..TestTiff::geographic(8, 8)
    };
    let err = read_geotiff(Cursor::new(missing_keys.encode(|_, _| 1.0)))
        .unwrap_err()
        .to_string();
    assert!(err.contains("GeoKey"), "{err}");
}

#[test]
fn issue_30_a_nad27_geotiff_is_shifted_as_proj_shifts_it_there_and_says_by_what() {
    // NAD27's grid shift is a file terrasweep does not carry: it is read as PROJ reads it
    // without the grid (issue 21), now by the EPSG transformation PROJ uses for the data's
    // area rather than its ballpark (issue 30), and `terrain info` says which and what it
    // costs.
    let dir = Scratch::new("nad27");
    let nad27 = TestTiff {
        crs: Some((1, 26711)),
        georeference: Georeference::ScaleTiepoint {
            corner: [300_000.0, 3_820_000.0],
            pixel: [30.0, 30.0],
        },
        ..TestTiff::geographic(8, 8)
    };
    let bytes = nad27.encode(|_, _| 1.0);
    let raster = read_geotiff(Cursor::new(&bytes)).unwrap();
    assert!(raster.crs.accuracy_note().is_some());
    let path = dir.path("nad27.tif");
    std::fs::write(&path, &bytes).unwrap();
    let out = crate::common::terrasweep(&["terrain", "info", path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("EPSG:26711 (NAD27 / UTM zone 11N)"), "{text}");
    assert!(
        text.contains(
            "accuracy    NAD27 to WGS 84 by EPSG:1175 (NAD27 to WGS 84 (6)), the \
             transformation PROJ uses for the data's area without grid files: accurate to \
             about 7 m"
        ),
        "{text}"
    );
    assert!(text.contains("+towgs84=-8,159,175"), "{text}");
}

#[test]
fn bad_hgt_files_are_clear_errors() {
    let dir = Scratch::new("bad-hgt");
    let wrong_size = dir.path("N35E138.hgt");
    std::fs::write(&wrong_size, vec![0u8; 1201 * 1200 * 2]).unwrap();
    let err = read_dem(&wrong_size).unwrap_err().to_string();
    assert!(
        err.contains("N35E138.hgt") && err.contains("bytes"),
        "{err}"
    );
    let nameless = dir.path("fuji.hgt");
    std::fs::write(&nameless, vec![0u8; 1201 * 1201 * 2]).unwrap();
    let err = read_dem(&nameless).unwrap_err().to_string();
    assert!(err.contains("N35E138"), "{err}");
    let err = read_dem(&dir.path("missing.tif")).unwrap_err().to_string();
    assert!(err.contains("missing.tif"), "{err}");
}

#[test]
fn the_command_line_reports_bad_files_and_values() {
    let dir = Scratch::new("bad-cli");
    let garbage = dir.path("garbage.tif");
    std::fs::write(&garbage, b"this is not a TIFF at all").unwrap();
    let garbage = garbage.to_str().unwrap();
    let err = terrasweep_fails(&["terrain", "info", garbage]);
    assert!(err.contains("garbage.tif"), "{err}");
    let err = terrasweep_fails(&["simulate", "--terrain", &format!("dem:{garbage}")]);
    assert!(err.contains("garbage.tif"), "{err}");

    let scenario = dir.path("bad.toml");
    std::fs::write(&scenario, "[detection]\ncoverage_threshold = 1.5\n").unwrap();
    let err = terrasweep_fails(&["simulate", "--scenario", scenario.to_str().unwrap()]);
    assert!(
        err.contains("detection.coverage_threshold") && err.contains("allowed"),
        "{err}"
    );
    std::fs::write(&scenario, "[fleet]\nuav = 4\n").unwrap();
    let err = terrasweep_fails(&["simulate", "--scenario", scenario.to_str().unwrap()]);
    assert!(err.contains("uav"), "{err}");

    let err = terrasweep_fails(&["simulate", "--uavs", "65"]);
    assert!(err.contains("fleet.uavs"), "{err}");
    let err = terrasweep_fails(&["simulate", "--terrain", "fuji:12"]);
    assert!(err.contains("fuji"), "{err}");
    let err = terrasweep_fails(&["detect", "--x", "2500", "--y", "10", "--height", "75"]);
    assert!(err.contains("--x"), "{err}");
    let err = terrasweep_fails(&[
        "simulate",
        "--trajectory",
        dir.path("no/such/dir/t.csv").to_str().unwrap(),
    ]);
    assert!(err.contains("t.csv"), "{err}");
}

#[test]
fn every_scenario_file_in_the_repository_is_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            seen += 1;
        }
    }
    assert!(seen >= 12, "{seen} scenarios");
}

#[test]
fn scenarios_trajectories_and_dqpn_models_are_read_only_from_regular_files() {
    // `simulate --scenario /dev/zero` read until memory ran out, a FIFO blocked forever: every
    // text input goes through one reader that refuses both unopened, with one error line.
    let dir = Scratch::new("text-inputs");
    let fifo = dir.path("pipe.toml");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let fifo = fifo.to_str().unwrap();
    let out = dir.path("out.kml");
    let out = out.to_str().unwrap();
    let model = format!("[detection]\nuse_dqpn = true\ndqpn_model = \"{fifo}\"\n");
    let with_model = dir.path("with-model.toml");
    std::fs::write(&with_model, model).unwrap();
    for path in ["/dev/zero", fifo] {
        for args in [
            vec!["simulate", "--scenario", path],
            vec![
                "export",
                "--trajectory",
                path,
                "--format",
                "kml",
                "--out",
                out,
            ],
        ] {
            let err = terrasweep_fails(&args);
            assert!(err.contains("not a regular file"), "{args:?}: {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        }
    }
    let err = terrasweep_fails(&["simulate", "--scenario", with_model.to_str().unwrap()]);
    assert!(err.contains("not a regular file"), "{err}");
}

#[test]
fn devices_and_directories_are_not_dems_and_a_closed_pipe_is_not_a_panic() {
    // terrain info /dev/zero used to read until memory ran out.
    for path in ["/dev/zero", "terrain"] {
        let err = terrasweep_fails(&["terrain", "info", path]);
        assert!(err.contains("not a regular file"), "{path}: {err}");
    }
    // `terrain info FILE | head -0`: the reader is gone before anything is printed.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_terrasweep"))
        .args(["terrain", "info", "terrain/fuji_utm54n_30m.tif"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}
