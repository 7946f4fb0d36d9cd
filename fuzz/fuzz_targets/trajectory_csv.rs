//! Any text as a trajectory CSV: an error with a line number or a trajectory, never a panic. A
//! trajectory that parses is written back; the written text reads back and writes the same text.
#![no_main]

use libfuzzer_sys::fuzz_target;
use terrasweep_core::trajectory::Trajectory;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(trajectory) = Trajectory::from_csv(text) else {
        return;
    };
    let written = trajectory.to_csv();
    let reread = Trajectory::from_csv(&written).expect("a written trajectory reads back");
    assert_eq!(
        reread.to_csv(),
        written,
        "writing a trajectory twice gave two texts"
    );
});
