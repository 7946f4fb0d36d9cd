//! Any text as a scenario file: an error or a valid scenario, never a panic. A scenario that
//! parses is written back (`to_toml`, what the app's "Save scenario" does) and must read back
//! as the same scenario, so nothing a user saved is lost or changed.
#![no_main]

use libfuzzer_sys::fuzz_target;
use terrasweep_core::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scenario) = Scenario::parse(text) else {
        return;
    };
    let _ = scenario.terrain_spec();
    let written = scenario.to_toml().expect("a valid scenario can be written");
    let reread = Scenario::parse(&written).expect("a written scenario reads back");
    assert_eq!(
        reread, scenario,
        "the scenario changed on the way through a file"
    );
});
