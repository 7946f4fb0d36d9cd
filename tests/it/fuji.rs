//! The bundled Fuji DEM and its ten task spaces, against the paper's box and the reference SRTM
//! crop.

use crate::common::reference_dem;
use terrasweep_core::geometry::Point2;
use terrasweep_core::terrain::fuji::{self, PAPER_BOX_LONLAT, TILE_SIZE_M};
use terrasweep_core::terrain::{TaskTerrain, TerrainSpec, read_dem};

#[test]
fn the_bundled_dem_covers_the_paper_box_with_surroundings() {
    let dem = fuji::dem().unwrap();
    let info = dem.info().unwrap();
    let [lon0, lat0, lon1, lat1] = PAPER_BOX_LONLAT;
    let b = info.bounds_lonlat;
    assert!(
        b[0] < lon0 - 0.02 && b[1] < lat0 - 0.02 && b[2] > lon1 + 0.02 && b[3] > lat1 + 0.02,
        "{b:?}"
    );
    assert_eq!(info.voids, 0);
    // Every post of the box has an elevation sampled from both corners' neighbourhood.
    for ll in [[lon0, lat0], [lon1, lat0], [lon0, lat1], [lon1, lat1]] {
        assert!(
            dem.sample(dem.crs.xy_from_lonlat(Point2::from(ll)).unwrap())
                .is_some(),
            "{ll:?}"
        );
    }
}

#[test]
fn the_tile_rule_gives_these_ten_task_spaces() {
    // Pinned: a change to the rule or the DEM shows up here.
    let expected = [
        [282000.0, 3913000.0],
        [282000.0, 3909250.0],
        [282500.0, 3917750.0],
        [282000.0, 3915500.0],
        [284000.0, 3913750.0],
        [284500.0, 3916750.0],
        [285250.0, 3909250.0],
        [286750.0, 3913000.0],
        [287250.0, 3915000.0],
        [297750.0, 3912000.0],
    ];
    let tiles = fuji::tiles().unwrap();
    let corners: Vec<[f64; 2]> = tiles.iter().map(|t| t.corner_utm_m.into()).collect();
    assert_eq!(corners, expected);
}

#[test]
fn tiles_do_not_overlap_lie_in_the_box_and_span_gentle_to_steep() {
    let tiles = fuji::tiles().unwrap();
    for (i, a) in tiles.iter().enumerate() {
        for b in &tiles[i + 1..] {
            let apart = (a.corner_utm_m[0] - b.corner_utm_m[0]).abs() >= TILE_SIZE_M
                || (a.corner_utm_m[1] - b.corner_utm_m[1]).abs() >= TILE_SIZE_M;
            assert!(apart, "tiles {} and {} overlap", a.index, b.index);
        }
        let [lon0, lat0, lon1, lat1] = PAPER_BOX_LONLAT;
        let t = TaskTerrain::load(
            &TerrainSpec::Fuji { tile: i },
            TILE_SIZE_M,
            std::path::Path::new("."),
        )
        .unwrap();
        let g = t.georef.unwrap();
        for corner in [
            Point2::new(0.0, 0.0),
            Point2::new(TILE_SIZE_M, 0.0),
            Point2::new(0.0, TILE_SIZE_M),
            Point2::new(TILE_SIZE_M, TILE_SIZE_M),
        ] {
            let [lon, lat]: [f64; 2] = g.lonlat_from_local(corner).into();
            assert!(
                (lon0..=lon1).contains(&lon) && (lat0..=lat1).contains(&lat),
                "tile {i}: {lon}, {lat}"
            );
        }
        // Shifted so the lowest point is 0 m; the relief the listing reports.
        let (lo, hi) = t
            .heightfield
            .range_over(Point2::new(0.0, 0.0), Point2::new(TILE_SIZE_M, TILE_SIZE_M));
        assert!(lo.abs() < 1e-3, "tile {i}: lowest {lo}");
        assert!((hi - a.relief_m).abs() < 1e-3);
    }
    assert!(tiles[0].relief_m < 200.0, "gentlest {}", tiles[0].relief_m);
    assert!(tiles[9].relief_m > 500.0, "steepest {}", tiles[9].relief_m);
    assert!(tiles[9].mean_slope_deg > 2.0 * tiles[0].mean_slope_deg);
}

#[test]
fn the_bundled_dem_agrees_with_the_reference_srtm_crop() {
    let path = reference_dem();
    let reference = read_dem(&path).unwrap();
    let dem = fuji::dem().unwrap();
    let mut diffs = Vec::new();
    for j in 0..=50 {
        for i in 0..=100 {
            let ll = Point2::new(
                138.601 + 0.198 * i as f64 / 100.0,
                35.301 + 0.098 * j as f64 / 50.0,
            );
            let ours = dem.sample(dem.crs.xy_from_lonlat(ll).unwrap()).unwrap();
            let theirs = reference.sample(ll).unwrap();
            diffs.push(ours - theirs);
        }
    }
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    let mut abs: Vec<f64> = diffs.iter().map(|d| d.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let (median, p95) = (abs[abs.len() / 2], abs[abs.len() * 95 / 100]);
    // Measured: mean -1.2 m, median 6.2 m, 95th percentile 24.8 m (30 m UTM posts against
    // 1 arc-second ones, on slopes of up to 40 degrees).
    assert!(
        mean.abs() < 5.0 && median < 12.0 && p95 < 50.0,
        "mean {mean} median {median} p95 {p95}"
    );
    // Both put the summit in the same place.
    let ours = dem.info().unwrap().max_lonlat;
    let theirs = reference.info().unwrap().max_lonlat;
    let m = terrasweep_core::terrain::crs::metres_per_degree(35.36);
    let apart_m = ((ours[0] - theirs[0]) * m[0]).hypot((ours[1] - theirs[1]) * m[1]);
    assert!(apart_m < 100.0, "summits {apart_m} m apart");
}

#[test]
fn a_task_space_resampled_onto_east_north_keeps_the_dems_surface() {
    // Rule: the east-north task space's ground is the DEM's own (its bilinear surface at the
    // same place) within a fraction of the DEM's own error (a median 6.2 m against SRTM), on
    // every tile. Measured: RMS 0.59 m (fuji:1) to 1.67 m (fuji:9, the steepest).
    let dem = fuji::dem().unwrap();
    let mut worst_rms_m: f64 = 0.0;
    for tile in 0..fuji::TILE_COUNT {
        let t = TaskTerrain::load(
            &TerrainSpec::Fuji { tile },
            TILE_SIZE_M,
            std::path::Path::new("."),
        )
        .unwrap();
        let g = t.georef.as_ref().unwrap();
        let (mut sum, mut n) = (0.0, 0);
        for j in 0..=80 {
            for i in 0..=80 {
                let p = Point2::new(i as f64 * 25.0, j as f64 * 25.0);
                let theirs = dem.sample(g.crs_from_local(p).unwrap()).unwrap();
                let ours = t.elevation_m(p.x, p.y) + t.base_elevation_m;
                sum += (ours - theirs).powi(2);
                n += 1;
            }
        }
        let rms_m = (sum / n as f64).sqrt();
        eprintln!("fuji:{tile}: resampled against the DEM's own surface, RMS {rms_m:.2} m");
        worst_rms_m = worst_rms_m.max(rms_m);
    }
    assert!(worst_rms_m < 2.5, "{worst_rms_m}");
}
