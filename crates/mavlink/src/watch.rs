//! Real vehicles heard on a link (telemetry in): each system's HEARTBEAT (type, autopilot,
//! mode, armed) and GLOBAL_POSITION_INT (where it is), its battery from SYS_STATUS or
//! BATTERY_STATUS, and the trail it has flown. A vehicle not heard for [`LOST_AFTER`] is lost.

use crate::GCS_SYSTEM_ID;
use crate::address::{LinkAddress, LinkError, LiveLink};
use mavlink::dialects::common::*;
use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub const LOST_AFTER: Duration = Duration::from_secs(5);
/// Trail points kept per vehicle (one per metre moved at least): a long flight's last part.
pub const TRAIL_POINTS: usize = 4000;

/// One vehicle as heard.
#[derive(Debug, Clone)]
pub struct HeardVehicle {
    pub sysid: u8,
    pub vehicle_type: String,
    pub mode: String,
    pub armed: bool,
    /// Longitude, latitude (degrees), altitude above the datum (metres), once it has sent one.
    pub position: Option<[f64; 3]>,
    pub height_above_home_m: Option<f64>,
    pub battery_percent: Option<f64>,
    /// Longitude, latitude, altitude above the datum of each point flown, oldest first.
    pub trail: VecDeque<[f64; 3]>,
    pub last_heard: Instant,
}

impl HeardVehicle {
    pub fn is_lost(&self, now: Instant) -> bool {
        now.duration_since(self.last_heard) > LOST_AFTER
    }
}

/// The vehicles heard on a link; its thread listens until dropped.
pub struct VehicleWatch {
    vehicles: Arc<Mutex<BTreeMap<u8, HeardVehicle>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    pub address: LinkAddress,
}

impl VehicleWatch {
    pub fn start(address: &LinkAddress) -> Result<VehicleWatch, LinkError> {
        let link = address.open()?;
        let vehicles = Arc::new(Mutex::new(BTreeMap::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (map, stop_flag, addr) = (vehicles.clone(), stop.clone(), address.clone());
        let thread = std::thread::Builder::new()
            .name("mavlink-watch".into())
            .spawn(move || {
                let mut link = LiveLink::new(&addr, link);
                while !stop_flag.load(Ordering::Relaxed) {
                    let Some((header, message)) = link.recv() else {
                        continue;
                    };
                    let sysid = header.system_id as u8;
                    if sysid != GCS_SYSTEM_ID
                        && let Ok(mut map) = map.lock()
                    {
                        hear(&mut map, sysid, &message, Instant::now());
                    }
                }
            })
            .map_err(|source| LinkError::Open {
                url: address.to_string(),
                source,
            })?;
        Ok(VehicleWatch {
            vehicles,
            stop,
            thread: Some(thread),
            address: address.clone(),
        })
    }

    /// Every vehicle heard so far, by system id.
    pub fn vehicles(&self) -> Vec<HeardVehicle> {
        self.vehicles
            .lock()
            .map(|m| m.values().cloned().collect())
            .unwrap_or_default()
    }
}

impl Drop for VehicleWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Takes one message from `sysid` into the map. A system is listed once it sends a
/// HEARTBEAT; ground stations and other non-vehicles are left out.
pub fn hear(map: &mut BTreeMap<u8, HeardVehicle>, sysid: u8, message: &MavMessage, now: Instant) {
    use crate::MavMessage as M;
    if let M::HEARTBEAT(hb) = message {
        if matches!(
            hb.mavtype,
            MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER | MavType::MAV_TYPE_GIMBAL
        ) || hb.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID
        {
            return;
        }
        let v = map.entry(sysid).or_insert_with(|| HeardVehicle {
            sysid,
            vehicle_type: String::new(),
            mode: String::new(),
            armed: false,
            position: None,
            height_above_home_m: None,
            battery_percent: None,
            trail: VecDeque::new(),
            last_heard: now,
        });
        v.vehicle_type = vehicle_type_label(hb.mavtype).to_string();
        v.mode = mode_label(hb);
        v.armed = hb
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        v.last_heard = now;
        return;
    }
    let Some(v) = map.get_mut(&sysid) else { return };
    v.last_heard = now;
    match message {
        M::GLOBAL_POSITION_INT(p) => {
            let here = [
                f64::from(p.lon) * 1e-7,
                f64::from(p.lat) * 1e-7,
                f64::from(p.alt) * 1e-3,
            ];
            if p.lat == 0 && p.lon == 0 {
                return; // no fix yet
            }
            let moved = v.trail.back().is_none_or(|last| {
                let m_per_deg = 111_320.0;
                let dx = (here[0] - last[0]) * m_per_deg * here[1].to_radians().cos();
                let dy = (here[1] - last[1]) * m_per_deg;
                (dx * dx + dy * dy + (here[2] - last[2]).powi(2)).sqrt() >= 1.0
            });
            if moved {
                v.trail.push_back(here);
                if v.trail.len() > TRAIL_POINTS {
                    v.trail.pop_front();
                }
            }
            v.position = Some(here);
            v.height_above_home_m = Some(f64::from(p.relative_alt) * 1e-3);
        }
        M::SYS_STATUS(s) if s.battery_remaining >= 0 => {
            v.battery_percent = Some(f64::from(s.battery_remaining));
        }
        M::BATTERY_STATUS(b) if b.battery_remaining >= 0 => {
            v.battery_percent = Some(f64::from(b.battery_remaining));
        }
        _ => {}
    }
}

fn vehicle_type_label(t: MavType) -> &'static str {
    match t {
        MavType::MAV_TYPE_QUADROTOR => "quadrotor",
        MavType::MAV_TYPE_HEXAROTOR => "hexarotor",
        MavType::MAV_TYPE_OCTOROTOR => "octorotor",
        MavType::MAV_TYPE_TRICOPTER => "tricopter",
        MavType::MAV_TYPE_HELICOPTER => "helicopter",
        MavType::MAV_TYPE_FIXED_WING => "fixed wing",
        MavType::MAV_TYPE_GROUND_ROVER => "rover",
        _ => "vehicle",
    }
}

/// The flight mode as the autopilot names it: PX4's main modes and ArduCopter's modes by
/// number, otherwise what the base mode's flags say.
fn mode_label(hb: &HEARTBEAT_DATA) -> String {
    let custom = hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED);
    match hb.autopilot {
        MavAutopilot::MAV_AUTOPILOT_PX4 if custom => {
            let main = (hb.custom_mode >> 16) & 0xff;
            let sub = hb.custom_mode >> 24;
            let name = match (main, sub) {
                (1, _) => "manual",
                (2, _) => "altitude",
                (3, _) => "position",
                (4, 2) => "takeoff",
                (4, 3) => "hold",
                (4, 4) => "mission",
                (4, 5) => "return",
                (4, 6) => "land",
                (4, _) => "auto",
                (5, _) => "acro",
                (6, _) => "offboard",
                (7, _) => "stabilized",
                _ => "",
            };
            if name.is_empty() {
                format!("PX4 mode {main}.{sub}")
            } else {
                name.into()
            }
        }
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA if custom => match hb.custom_mode {
            0 => "stabilize".into(),
            2 => "alt hold".into(),
            3 => "auto".into(),
            4 => "guided".into(),
            5 => "loiter".into(),
            6 => "rtl".into(),
            9 => "land".into(),
            16 => "pos hold".into(),
            n => format!("ArduPilot mode {n}"),
        },
        _ => {
            let flags = hb.base_mode;
            if flags.contains(MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED) {
                "auto".into()
            } else if flags.contains(MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED) {
                "guided".into()
            } else if flags.contains(MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED) {
                "manual".into()
            } else {
                "-".into()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn heartbeat(autopilot: MavAutopilot, custom_mode: u32, armed: bool) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot,
            base_mode,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    #[test]
    fn a_vehicle_heard_is_listed_with_its_trail_and_lost_after_five_silent_seconds() {
        let t0 = Instant::now();
        let mut map = BTreeMap::new();
        // A position before any heartbeat is nobody's.
        let at = |lat: i32| {
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                lat,
                lon: 1_387_000_000,
                alt: 2_000_000,
                relative_alt: 50_000,
                ..Default::default()
            })
        };
        hear(&mut map, 7, &at(353_000_000), t0);
        assert!(map.is_empty());
        hear(
            &mut map,
            7,
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4, 4 << 24 | 4 << 16, true),
            t0,
        );
        hear(&mut map, 7, &at(353_000_000), t0);
        hear(&mut map, 7, &at(353_000_001), t0); // 1 cm: not a new trail point
        hear(&mut map, 7, &at(353_010_000), t0);
        let v = &map[&7];
        assert_eq!((v.mode.as_str(), v.armed), ("mission", true));
        assert_eq!(v.trail.len(), 2);
        assert_eq!(v.height_above_home_m, Some(50.0));
        assert!(!v.is_lost(t0 + Duration::from_secs(4)));
        assert!(v.is_lost(t0 + Duration::from_secs(6)));
        // A ground station's heartbeat lists nothing.
        let gcs = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            ..Default::default()
        });
        hear(&mut map, 200, &gcs, t0);
        assert_eq!(map.len(), 1);
        hear(
            &mut map,
            3,
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 6, false),
            t0,
        );
        assert_eq!(map[&3].mode, "rtl");
    }
}
