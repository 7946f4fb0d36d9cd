//! The fuzzers' seed corpus (`fuzz/seeds/`): small valid inputs for each target, so fuzzing
//! starts from files the readers accept and mutates from there. `write_fuzz_seeds` (ignored)
//! regenerates them; `every_fuzz_seed_is_accepted_by_its_reader` keeps them valid as the
//! readers change. And what the fuzzers found (`fuzz/regressions/`), each pinned by a test named
//! after it.

use crate::common::{Compression, Georeference, Layout, SampleType, Scratch, TestTiff, terrasweep};
use std::path::{Path, PathBuf};
use terrasweep_core::formats::{PolygonRole, polygons_from_text};
use terrasweep_core::scenario::Scenario;
use terrasweep_core::terrain::ascii_grid::read_ascii_grid;
use terrasweep_core::terrain::crs::Crs;
use terrasweep_core::terrain::geotiff::read_geotiff;
use terrasweep_core::terrain::hgt::read_hgt;
use terrasweep_core::trajectory::Trajectory;

const SMALL_HGT_BYTES: usize = 1201 * 1201 * 2;

fn seeds(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/seeds")
        .join(target)
}

fn seed_files(target: &str) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(seeds(target))
        .unwrap_or_else(|e| panic!("fuzz/seeds/{target}: {e}"))
        .map(|entry| {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).unwrap())
        })
        .collect();
    files.sort();
    files
}

/// What the hgt fuzz target does with a name line starting with '*': the body repeated to a
/// legal size.
fn hgt_from_seed(seed: &[u8]) -> (String, Vec<u8>) {
    let split = seed.iter().position(|&b| b == b'\n').unwrap();
    let name = std::str::from_utf8(&seed[..split]).unwrap();
    let body = &seed[split + 1..];
    let tiled = body.iter().copied().cycle().take(SMALL_HGT_BYTES).collect();
    (name.trim_start_matches('*').to_string(), tiled)
}

#[test]
fn every_fuzz_seed_is_accepted_by_its_reader() {
    let tiffs = seed_files("geotiff");
    assert!(tiffs.len() >= 6, "{} GeoTIFF seeds", tiffs.len());
    for (name, bytes) in &tiffs {
        let raster = read_geotiff(std::io::Cursor::new(bytes))
            .unwrap_or_else(|e| panic!("seed {name}: {e}"));
        assert!(raster.width >= 2 && raster.height >= 2, "seed {name}");
    }
    for (name, seed) in seed_files("hgt") {
        let (file_name, bytes) = hgt_from_seed(&seed);
        read_hgt(&bytes, &file_name).unwrap_or_else(|e| panic!("seed {name}: {e}"));
    }
    for (name, text) in seed_files("ascii_grid") {
        read_ascii_grid(&text[..], text.len() as u64, Crs::wgs84())
            .unwrap_or_else(|e| panic!("seed {name}: {e}"));
    }
    for (name, text) in seed_files("scenario") {
        Scenario::parse(std::str::from_utf8(&text).unwrap())
            .unwrap_or_else(|e| panic!("seed {name}: {e}"));
    }
    for (name, text) in seed_files("trajectory_csv") {
        let t = Trajectory::from_csv(std::str::from_utf8(&text).unwrap())
            .unwrap_or_else(|e| panic!("seed {name}: {e}"));
        assert!(!t.is_empty(), "seed {name}");
    }
    for (target, path, role) in [
        ("kml", "seed.kml", PolygonRole::Area),
        ("geojson", "seed", PolygonRole::Area),
    ] {
        let seeds = seed_files(target);
        assert!(seeds.len() >= 3, "{} {target} seeds", seeds.len());
        for (name, text) in seeds {
            let text = std::str::from_utf8(&text).unwrap();
            // A .plan seed holds zones only.
            let role = if text.contains("\"fileType\"") {
                PolygonRole::NoFly
            } else {
                role
            };
            polygons_from_text(Path::new(path), text, role)
                .unwrap_or_else(|e| panic!("seed {name}: {e}"));
        }
    }
    let plans = seed_files("plan_upload");
    assert!(plans.len() >= 3, "{} plan_upload seeds", plans.len());
    for (name, text) in plans {
        let lists = terrasweep_mavlink::upload::plan_lists(std::str::from_utf8(&text).unwrap())
            .unwrap_or_else(|e| panic!("seed {name}: {e}"));
        assert!(lists.iter().any(|l| !l.is_empty()), "seed {name}");
    }
}

#[test]
fn issue_fuzz_geotiff_a_tag_claiming_millions_of_values_is_refused_before_allocating() {
    // The GeoKey directory of this 482-byte file claims 16.8 million values; the reader asked
    // for 512 MiB for them before reading any (libFuzzer's malloc limit caught it). A tag's
    // size is now checked first, and tags are read within a 16 MiB limit.
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions/geotiff/oom-tag-count.tif");
    let err = terrasweep_core::terrain::read_dem(&path).unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("GeoKeyDirectoryTag claims 16777216 values"),
        "{message}"
    );
    let out = terrasweep(&["terrain", "info", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        stderr.lines().filter(|l| l.starts_with("error:")).count(),
        1,
        "{stderr}"
    );
}

#[test]
fn issue_fuzz_geotiff_float64_beyond_f32_is_a_void_and_every_void_fills() {
    // A float64 sample of 1e300 became +inf in f32, another -inf; the void between them filled
    // with their mean, NaN, and stayed a void. Such samples are voids now.
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/regressions/geotiff/void-left-after-fill.tif");
    let mut raster = terrasweep_core::terrain::read_dem(&path).unwrap();
    assert!(
        raster
            .elevations_m
            .iter()
            .all(|e| e.is_nan() || e.is_finite())
    );
    raster.fill_voids().unwrap();
    assert_eq!(raster.void_count(), 0);
}

#[test]
fn issue_fuzz_hgt_half_voids_fill_and_read() {
    // Under the fuzzer's instrumentation, filling 720,000 voids of a tiled .hgt took over the
    // 2 s limit (0.01 s in a release build); the target no longer fills voids (the GeoTIFF
    // target does, on small rasters). The file itself reads and fills.
    let seed = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions/hgt/timeout-half-voids.seed"),
    )
    .unwrap();
    let (name, bytes) = hgt_from_seed(&seed);
    let mut raster = read_hgt(&bytes, &name).unwrap();
    assert_eq!(raster.void_count(), 1201 * 1201 / 2);
    raster.fill_voids().unwrap();
    assert_eq!(raster.void_count(), 0);
}

#[test]
#[ignore = "writes fuzz/seeds/; run after changing a reader's formats"]
fn write_fuzz_seeds() {
    let elevation = |col: u32, row: u32| (100 + col * 2 + row * 3) as f64;
    let dir = seeds("geotiff");
    std::fs::create_dir_all(&dir).unwrap();
    let variants = [
        ("i16-strips-geographic.tif", TestTiff::geographic(9, 7)),
        (
            "u8-tiles-deflate.tif",
            TestTiff {
                sample: SampleType::U8,
                layout: Layout::Tiles {
                    width: 16,
                    height: 16,
                },
                compression: Compression::Deflate,
                ..TestTiff::geographic(17, 5)
            },
        ),
        (
            "f32-utm-transformation.tif",
            TestTiff {
                sample: SampleType::F32,
                georeference: Georeference::Transformation {
                    corner: [300_000.0, 3_920_000.0],
                    pixel: [30.0, 30.0],
                },
                crs: Some((1, 32654)),
                ..TestTiff::geographic(8, 8)
            },
        ),
        (
            "f64-nodata.tif",
            TestTiff {
                sample: SampleType::F64,
                nodata: Some("-1e300".into()),
                ..TestTiff::geographic(6, 6)
            },
        ),
        (
            "u16-deflate-strips.tif",
            TestTiff {
                sample: SampleType::U16,
                compression: Compression::Deflate,
                ..TestTiff::geographic(12, 4)
            },
        ),
        (
            "i32-nodata-tiles.tif",
            TestTiff {
                sample: SampleType::I32,
                layout: Layout::Tiles {
                    width: 16,
                    height: 16,
                },
                nodata: Some("-9999".into()),
                ..TestTiff::geographic(5, 9)
            },
        ),
    ];
    for (name, tiff) in variants {
        tiff.write(&dir.join(name), |c, r| {
            if (c, r) == (1, 1) && tiff.nodata.is_some() {
                tiff.nodata.as_deref().unwrap().parse().unwrap()
            } else {
                elevation(c, r)
            }
        });
    }

    let dir = seeds("hgt");
    std::fs::create_dir_all(&dir).unwrap();
    let mut body = b"*N35E138.hgt\n".to_vec();
    for v in [1000i16, 1001, -32768, 1003, 990, 3776, 12, 0] {
        body.extend_from_slice(&v.to_be_bytes());
    }
    std::fs::write(dir.join("fuji-void.seed"), &body).unwrap();
    let mut body = b"*s12w077.HGT\n".to_vec();
    body.extend_from_slice(&250i16.to_be_bytes());
    std::fs::write(dir.join("south-west.seed"), &body).unwrap();

    let dir = seeds("ascii_grid");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("corner.asc"),
        "ncols 4\nnrows 3\nxllcorner 138.6\nyllcorner 35.3\ncellsize 0.001\n\
         NODATA_value -9999\n1 2 3 4\n5 -9999 7 8\n9.5 10 11 12\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("centre-dx-dy.asc"),
        "NCOLS 3\nNROWS 2\nXLLCENTER 138.6\nYLLCENTER 35.3\nDX 0.001\nDY 0.002\n\
         100 200 300\n400 500 600\n",
    )
    .unwrap();

    let dir = seeds("scenario");
    std::fs::create_dir_all(&dir).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for name in ["paper.toml", "paper-wideband.toml", "fuji-3.toml"] {
        std::fs::copy(root.join("scenarios").join(name), dir.join(name)).unwrap();
    }

    let dir = seeds("trajectory_csv");
    std::fs::create_dir_all(&dir).unwrap();
    let scratch = Scratch::new("fuzz-seeds");
    for (terrain, file) in [("flat", "flat.csv"), ("fuji:3", "fuji-3.csv")] {
        let csv = scratch.path(file);
        let out = terrasweep(&[
            "simulate",
            "--terrain",
            terrain,
            "--json",
            "--trajectory",
            csv.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        // The header and the first 40 points: enough for every field's shape, small to mutate.
        let text = std::fs::read_to_string(&csv).unwrap();
        let head: String = text.lines().take(41).map(|l| format!("{l}\n")).collect();
        std::fs::write(dir.join(file), head).unwrap();
    }
}
