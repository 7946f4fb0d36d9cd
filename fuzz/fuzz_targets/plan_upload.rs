//! Any bytes as a QGroundControl plan to upload: read into the mission protocol's three lists
//! (mission, geofence, rally points) and put on the wire, or refused with an error; never a
//! panic or a hang. Every item that goes on the wire comes back from its MISSION_ITEM_INT
//! exactly as it went.
#![no_main]

use libfuzzer_sys::fuzz_target;
use terrasweep_mavlink::items::{ListKind, WireItem};
use terrasweep_mavlink::upload::plan_lists;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(lists) = plan_lists(text) else {
        return;
    };
    for (kind, items) in ListKind::ALL.into_iter().zip(&lists) {
        for (seq, item) in items.iter().enumerate() {
            let message = item.to_message(seq as u16, kind, (1, 1), false);
            assert_eq!(WireItem::of_message(&message), *item);
        }
    }
});
