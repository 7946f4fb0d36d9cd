//! Mission items between the plan file's form and MISSION_ITEM_INT, and the three mission
//! types the protocol moves (mission, geofence, rally points).

use crate::MavMessage;
use mavlink::dialects::common::{
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MavCmd, MavFrame,
    MavMissionResult, MavMissionType,
};
use num_traits::FromPrimitive;
use terrasweep_core::formats::qgc_plan::{ProtocolItem, ProtocolPlan};

/// One of the lists the mission protocol moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ListKind {
    Mission,
    Fence,
    Rally,
}

impl ListKind {
    pub const ALL: [ListKind; 3] = [ListKind::Mission, ListKind::Fence, ListKind::Rally];

    pub fn mav(self) -> MavMissionType {
        match self {
            ListKind::Mission => MavMissionType::MAV_MISSION_TYPE_MISSION,
            ListKind::Fence => MavMissionType::MAV_MISSION_TYPE_FENCE,
            ListKind::Rally => MavMissionType::MAV_MISSION_TYPE_RALLY,
        }
    }

    pub fn of(mav: MavMissionType) -> Option<ListKind> {
        ListKind::ALL.into_iter().find(|k| k.mav() == mav)
    }

    pub fn label(self) -> &'static str {
        match self {
            ListKind::Mission => "mission",
            ListKind::Fence => "geofence",
            ListKind::Rally => "rally points",
        }
    }

    pub fn of_plan(self, plan: &ProtocolPlan) -> &[ProtocolItem] {
        match self {
            ListKind::Mission => &plan.mission,
            ListKind::Fence => &plan.fence,
            ListKind::Rally => &plan.rally,
        }
    }
}

/// MISSION_COUNT of a list of `count` items, to `target` (system, component).
pub fn mission_count(count: u16, mission_type: MavMissionType, target: (u8, u8)) -> MavMessage {
    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count,
        target_system: target.0,
        target_component: target.1,
        mission_type,
        opaque_id: 0,
    })
}

/// MISSION_ACK with `result`, to `target` (system, component).
pub fn mission_ack(
    result: MavMissionResult,
    mission_type: MavMissionType,
    target: (u8, u8),
) -> MavMessage {
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: target.0,
        target_component: target.1,
        mavtype: result,
        mission_type,
        opaque_id: 0,
    })
}

/// An item as it goes on the wire: latitude and longitude in 1e-7 degrees, the rest f32.
#[derive(Debug, Clone, Copy)]
pub struct WireItem {
    pub command: MavCmd,
    pub frame: MavFrame,
    pub params: [f32; 4],
    pub lat_e7: i32,
    pub lon_e7: i32,
    pub alt_m: f32,
    pub autocontinue: bool,
}

impl PartialEq for WireItem {
    /// Equal as the protocol carries them: bit for bit, so a NaN (unset) equals a NaN.
    fn eq(&self, other: &Self) -> bool {
        let bits = |p: &[f32; 4]| p.map(f32::to_bits);
        self.command == other.command
            && self.frame == other.frame
            && bits(&self.params) == bits(&other.params)
            && self.lat_e7 == other.lat_e7
            && self.lon_e7 == other.lon_e7
            && self.alt_m.to_bits() == other.alt_m.to_bits()
            && self.autocontinue == other.autocontinue
    }
}

fn degrees_e7(deg: f64) -> i32 {
    if deg.is_finite() {
        (deg * 1e7).round() as i32
    } else {
        0
    }
}

impl WireItem {
    /// The wire form of a plan's item; an error names a command or frame outside MAVLink's
    /// common dialect.
    pub fn of_plan(item: &ProtocolItem) -> Result<WireItem, String> {
        let command = MavCmd::from_u32(item.command).ok_or_else(|| {
            format!(
                "command {} is not in MAVLink's common dialect",
                item.command
            )
        })?;
        let frame = MavFrame::from_u32(item.frame)
            .ok_or_else(|| format!("frame {} is not a MAVLink frame", item.frame))?;
        let p = item.params;
        Ok(WireItem {
            command,
            frame,
            params: [p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32],
            lat_e7: degrees_e7(p[4]),
            lon_e7: degrees_e7(p[5]),
            alt_m: p[6] as f32,
            autocontinue: item.autocontinue,
        })
    }

    /// A waypoint at absolute altitude (MAV_FRAME_GLOBAL: above the datum).
    pub fn waypoint(lat_deg: f64, lon_deg: f64, alt_amsl_m: f64) -> WireItem {
        WireItem {
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            params: [0.0, 0.0, 0.0, f32::NAN],
            lat_e7: degrees_e7(lat_deg),
            lon_e7: degrees_e7(lon_deg),
            alt_m: alt_amsl_m as f32,
            autocontinue: true,
        }
    }

    pub fn to_message(
        &self,
        seq: u16,
        kind: ListKind,
        target: (u8, u8),
        current: bool,
    ) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            param1: self.params[0],
            param2: self.params[1],
            param3: self.params[2],
            param4: self.params[3],
            x: self.lat_e7,
            y: self.lon_e7,
            z: self.alt_m,
            seq,
            command: self.command,
            target_system: target.0,
            target_component: target.1,
            frame: self.frame,
            current: u8::from(current),
            autocontinue: u8::from(self.autocontinue),
            mission_type: kind.mav(),
        }
    }

    pub fn of_message(m: &MISSION_ITEM_INT_DATA) -> WireItem {
        WireItem {
            command: m.command,
            frame: m.frame,
            params: [m.param1, m.param2, m.param3, m.param4],
            lat_e7: m.x,
            lon_e7: m.y,
            alt_m: m.z,
            autocontinue: m.autocontinue != 0,
        }
    }
}

/// A plan's three lists in wire form.
pub fn wire_lists(plan: &ProtocolPlan) -> Result<[Vec<WireItem>; 3], String> {
    let convert = |kind: ListKind| -> Result<Vec<WireItem>, String> {
        kind.of_plan(plan)
            .iter()
            .enumerate()
            .map(|(k, item)| {
                WireItem::of_plan(item).map_err(|e| format!("{} item {k}: {e}", kind.label()))
            })
            .collect()
    };
    Ok([
        convert(ListKind::Mission)?,
        convert(ListKind::Fence)?,
        convert(ListKind::Rally)?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_item_survives_the_wire_to_the_bit() {
        let item = ProtocolItem {
            command: 16,
            frame: 0,
            params: [0.0, 2.0, 0.0, f64::NAN, 35.3612345, 138.7298765, 1234.5],
            autocontinue: true,
        };
        let wire = WireItem::of_plan(&item).unwrap();
        assert_eq!(wire.lat_e7, 353_612_345);
        let back = WireItem::of_message(&wire.to_message(3, ListKind::Mission, (1, 1), false));
        assert_eq!(back, wire);
        assert!(back.params[3].is_nan());
        let bad = ProtocolItem {
            command: 60_000,
            ..item
        };
        assert!(WireItem::of_plan(&bad).unwrap_err().contains("60000"));
    }
}
