//! Any bytes as an ESRI ASCII grid (in WGS84 lon/lat): an error or a raster, never a panic, a
//! hang or a huge allocation. A raster that reads has every post its header promised.
#![no_main]

use libfuzzer_sys::fuzz_target;
use terrasweep_core::terrain::ascii_grid::read_ascii_grid;
use terrasweep_core::terrain::crs::Crs;

fuzz_target!(|data: &[u8]| {
    if let Ok(mut raster) = read_ascii_grid(data, data.len() as u64, Crs::wgs84()) {
        assert_eq!(raster.width * raster.height, raster.elevations_m.len());
        if raster.fill_voids().is_ok() {
            assert_eq!(raster.void_count(), 0);
        }
    }
});
