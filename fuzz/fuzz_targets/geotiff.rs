//! Any bytes as a GeoTIFF DEM: an error or a raster, never a panic, a hang or a huge allocation
//! (libFuzzer's -rss_limit_mb and -malloc_limit_mb catch those). A raster that reads is then
//! used the way `terrain info` and a task space use it (GeoKeys reach proj4rs: any projection
//! parameters a file holds): a 200 m task space about its middle resampled onto east-north.
#![no_main]

use libfuzzer_sys::fuzz_target;
use terrasweep_core::terrain::geotiff::read_geotiff;
use terrasweep_core::terrain::local_grid;

fuzz_target!(|data: &[u8]| {
    if let Ok(mut raster) = read_geotiff(std::io::Cursor::new(data)) {
        // A CRS that cannot project the raster's corners is an error, not a panic.
        if let Ok(info) = raster.info() {
            assert_eq!(info.width * info.height, raster.elevations_m.len());
        }
        let centre = raster
            .transform
            .xy(raster.width as f64 / 2.0, raster.height as f64 / 2.0);
        if let Ok((hf, georef)) = local_grid(&raster, centre, 200.0, 0.0) {
            assert!(hf.cols() >= 2 && hf.rows() >= 2);
            let _ = georef.crs_from_local(hf.origin_m());
        }
        if raster.fill_voids().is_ok() {
            assert_eq!(raster.void_count(), 0);
            let _ = raster.sample(centre);
        }
    }
});
