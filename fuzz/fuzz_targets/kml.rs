//! Any bytes as a KML polygon file: see `polygons.rs`.
#![no_main]

#[path = "polygons.rs"]
mod polygons;

libfuzzer_sys::fuzz_target!(|data: &[u8]| polygons::polygons("input.kml", data));
