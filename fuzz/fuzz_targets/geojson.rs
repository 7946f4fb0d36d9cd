//! Any bytes as a GeoJSON (or, sniffed, QGroundControl .plan) polygon file: see `polygons.rs`.
#![no_main]

#[path = "polygons.rs"]
mod polygons;

libfuzzer_sys::fuzz_target!(|data: &[u8]| polygons::polygons("input", data));
