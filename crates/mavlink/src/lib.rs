//! terrasweep on MAVLink (common dialect, MAVLink 2), through the `mavlink` crate:
//! - `address`: the link URLs MAVLink tools write (`udpout:HOST:PORT`, `udpin:`, `tcpout:`,
//!   `tcpin:`), opened with a short read timeout so every loop here can also send and stop;
//! - `items`: mission items between the plan file's form (`formats::qgc_plan::ProtocolItem`)
//!   and MISSION_ITEM_INT, and the three mission types;
//! - `fleet`: the simulated UAVs as vehicles (telemetry out, mission download answered);
//! - `upload`: plans uploaded to vehicles over the mission protocol, then read back;
//! - `watch`: real vehicles heard on a link (telemetry in).

pub mod address;
pub mod fleet;
pub mod items;
pub mod upload;
pub mod watch;

pub use address::{LinkAddress, LinkError};
pub use mavlink::dialects::common::MavMessage;

/// The system and component id terrasweep speaks as when it is the ground station
/// (MAV_COMP_ID_MISSIONPLANNER).
pub const GCS_SYSTEM_ID: u8 = 255;
pub const GCS_COMPONENT_ID: u8 = 190;
/// The component id of every vehicle terrasweep simulates and of the one it uploads to
/// (MAV_COMP_ID_AUTOPILOT1).
pub const AUTOPILOT_COMPONENT_ID: u8 = 1;
