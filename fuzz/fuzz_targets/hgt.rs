//! Any file name and bytes as an SRTM .hgt file. The input's first line is the file name, the
//! rest the body. A body of a size an .hgt can have is rare, so when the name line starts with
//! '*' the body is repeated to 1201 x 1201 posts and the decoder runs on fuzzer-chosen samples.
#![no_main]

use libfuzzer_sys::fuzz_target;
use terrasweep_core::terrain::hgt::read_hgt;

const SMALL_BYTES: usize = 1201 * 1201 * 2;

fuzz_target!(|data: &[u8]| {
    let split = data.iter().position(|&b| b == b'\n').unwrap_or(data.len());
    let Ok(name) = std::str::from_utf8(&data[..split]) else {
        return;
    };
    let body = data.get(split + 1..).unwrap_or(&[]);
    let result = match name.strip_prefix('*') {
        Some(name) if !body.is_empty() => {
            let tiled: Vec<u8> = body.iter().copied().cycle().take(SMALL_BYTES).collect();
            read_hgt(&tiled, name)
        }
        _ => read_hgt(body, name),
    };
    // Voids are not filled here: over 1201 x 1201 posts that takes seconds under the fuzzer's
    // instrumentation (tests/it/fuzzing.rs); the GeoTIFF target fills them on small rasters.
    if let Ok(raster) = result {
        assert_eq!(raster.width, 1201);
        let info = raster.info().expect("lon/lat always projects");
        assert_eq!(info.voids, raster.void_count());
    }
});
