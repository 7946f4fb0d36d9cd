//! QGroundControl Plan files (`.plan`: format version 1, mission version 2, geofence and rally
//! points version 2): the mission a UAV flies, its geofence (the survey area as an inclusion
//! polygon, its holes and the no-fly zones as exclusion polygons) and its rally points (the
//! takeoff sites); and the polygons an operator drew in QGroundControl read back (a survey
//! item's polygon, geofence polygons and circles).

use crate::formats::{LonLatPolygon, PolygonRole};
use serde_json::{Value, json};

/// MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_DELAY.
pub const MAV_CMD_NAV_WAYPOINT: u32 = 16;
pub const MAV_CMD_NAV_TAKEOFF: u32 = 22;
pub const MAV_CMD_NAV_RETURN_TO_LAUNCH: u32 = 20;
/// MAV_CMD_DO_CHANGE_SPEED (param 1: speed type, 1 ground speed; 2: metres a second; 3:
/// throttle, -1 unchanged).
pub const MAV_CMD_DO_CHANGE_SPEED: u32 = 178;
/// MAV_CMD_DO_SET_CAM_TRIGG_DIST (param 1: distance between photos, metres, 0 stops; 2:
/// shutter integration, 0 the default; 3: 1 takes one photo at once).
pub const MAV_CMD_DO_SET_CAM_TRIGG_DIST: u32 = 206;
/// MAV_CMD_IMAGE_START_CAPTURE (param 2: interval, 0; 3: photos, 1; 4: sequence number).
pub const MAV_CMD_IMAGE_START_CAPTURE: u32 = 2000;
/// MAV_FRAME_GLOBAL: altitude above mean sea level.
const MAV_FRAME_GLOBAL: u32 = 0;
/// MAV_FRAME_MISSION, for commands without a position.
const MAV_FRAME_MISSION: u32 = 2;
/// QGroundControl's AltitudeModeAbsolute.
const QGC_ALTITUDE_ABSOLUTE: u32 = 2;
/// QGroundControl's firmware and vehicle codes: PX4, multirotor.
const QGC_FIRMWARE_PX4: u32 = 12;
const QGC_VEHICLE_QUADROTOR: u32 = 2;
/// Vertices a geofence circle becomes when read as a polygon.
const CIRCLE_VERTICES: usize = 36;

/// One mission item: a command at a place (latitude, longitude in degrees, altitude above the
/// datum in metres), or a command without one (return to launch, speed, camera).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanItem {
    pub command: u32,
    pub lat: f64,
    pub lon: f64,
    pub alt_amsl_m: f64,
    /// Parameters 1 to 4 (NaN: unset, as QGroundControl writes a waypoint's yaw).
    pub params: [f64; 4],
}

impl PlanItem {
    pub fn waypoint(lon: f64, lat: f64, alt_amsl_m: f64) -> PlanItem {
        PlanItem {
            command: MAV_CMD_NAV_WAYPOINT,
            lat,
            lon,
            alt_amsl_m,
            params: [0.0, 0.0, 0.0, f64::NAN],
        }
    }

    /// A command without a place (frame MAV_FRAME_MISSION), its first four parameters.
    pub fn command(command: u32, params: [f64; 4]) -> PlanItem {
        PlanItem {
            command,
            lat: 0.0,
            lon: 0.0,
            alt_amsl_m: 0.0,
            params,
        }
    }

    /// Whether the command has a place (latitude, longitude, altitude).
    pub fn is_placed(&self) -> bool {
        !matches!(
            self.command,
            MAV_CMD_NAV_RETURN_TO_LAUNCH
                | MAV_CMD_DO_CHANGE_SPEED
                | MAV_CMD_DO_SET_CAM_TRIGG_DIST
                | MAV_CMD_IMAGE_START_CAPTURE
        )
    }
}

/// Everything one `.plan` file carries.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plan {
    pub items: Vec<PlanItem>,
    /// Planned home: longitude, latitude, altitude above the datum of the ground.
    pub home: [f64; 3],
    pub inclusion: Vec<LonLatPolygon>,
    pub exclusion: Vec<LonLatPolygon>,
    /// Rally points: longitude, latitude, altitude above the datum.
    pub rally: Vec<[f64; 3]>,
}

/// A ring as QGroundControl lists it: `[lat, lon]` pairs, not closed.
fn ring_json(ring: &geo::LineString<f64>) -> Vec<[f64; 2]> {
    let mut points: Vec<[f64; 2]> = ring.coords().map(|c| [c.y, c.x]).collect();
    if points.len() > 1 && points.first() == points.last() {
        points.pop();
    }
    points
}

/// The plan as QGroundControl writes it.
pub fn write(plan: &Plan) -> String {
    let items: Vec<Value> = plan
        .items
        .iter()
        .enumerate()
        .map(|(k, item)| {
            let placed = item.is_placed();
            let [p1, p2, p3, p4] = item.params;
            let unset_is_zero = |v: f64| if v.is_nan() { 0.0 } else { v };
            json!({
                "AMSLAltAboveTerrain": null,
                "Altitude": if placed { item.alt_amsl_m } else { 0.0 },
                "AltitudeMode": QGC_ALTITUDE_ABSOLUTE,
                "autoContinue": true,
                "command": item.command,
                "doJumpId": k + 1,
                "frame": if placed { MAV_FRAME_GLOBAL } else { MAV_FRAME_MISSION },
                "params": if placed {
                    json!([p1, p2, p3, p4, item.lat, item.lon, item.alt_amsl_m])
                } else {
                    json!([
                        unset_is_zero(p1),
                        unset_is_zero(p2),
                        unset_is_zero(p3),
                        unset_is_zero(p4),
                        0,
                        0,
                        0
                    ])
                },
                "type": "SimpleItem",
            })
        })
        .collect();
    let mut fences: Vec<Value> = Vec::new();
    for p in &plan.inclusion {
        fences.push(json!({ "inclusion": true, "polygon": ring_json(p.exterior()), "version": 1 }));
        // A QGroundControl fence polygon has no holes: each hole is an exclusion of its own.
        for hole in p.interiors() {
            fences.push(json!({ "inclusion": false, "polygon": ring_json(hole), "version": 1 }));
        }
    }
    for p in &plan.exclusion {
        fences
            .push(json!({ "inclusion": false, "polygon": ring_json(p.exterior()), "version": 1 }));
    }
    let rally: Vec<[f64; 3]> = plan
        .rally
        .iter()
        .map(|&[lon, lat, alt]| [lat, lon, alt])
        .collect();
    let [home_lon, home_lat, home_alt] = plan.home;
    let document = json!({
        "fileType": "Plan",
        "geoFence": { "circles": [], "polygons": fences, "version": 2 },
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 10,
            "firmwareType": QGC_FIRMWARE_PX4,
            "globalPlanAltitudeMode": QGC_ALTITUDE_ABSOLUTE,
            "hoverSpeed": 5,
            "items": items,
            "plannedHomePosition": [home_lat, home_lon, home_alt],
            "vehicleType": QGC_VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": { "points": rally, "version": 2 },
        "version": 1,
    });
    // A JSON value always serialises.
    serde_json::to_string_pretty(&document).unwrap_or_default()
}

/// A `[[lat, lon], ...]` list as a closed polygon.
fn polygon_from_json(value: &Value, what: &str) -> Result<LonLatPolygon, String> {
    let points = value
        .as_array()
        .ok_or_else(|| format!("{what} is not a list of [lat, lon] points"))?;
    let mut coords = Vec::with_capacity(points.len() + 1);
    for (k, p) in points.iter().enumerate() {
        let pair = p.as_array().filter(|a| a.len() >= 2);
        let (lat, lon) = match pair.map(|a| (a[0].as_f64(), a[1].as_f64())) {
            Some((Some(lat), Some(lon))) => (lat, lon),
            _ => {
                return Err(format!(
                    "{what}, point {k}: not a [lat, lon] pair of numbers"
                ));
            }
        };
        coords.push(geo::coord! { x: lon, y: lat });
    }
    Ok(geo::Polygon::new(geo::LineString::new(coords), vec![]))
}

/// A geofence circle (centre `[lat, lon]`, radius in metres) as a polygon of
/// [`CIRCLE_VERTICES`] vertices on the sphere's local tangent (metres per degree at its
/// latitude), circumscribing the circle.
fn circle_polygon(centre: &Value, radius: &Value, what: &str) -> Result<LonLatPolygon, String> {
    let c = centre.as_array().filter(|a| a.len() >= 2);
    let (Some((Some(lat), Some(lon))), Some(r)) =
        (c.map(|a| (a[0].as_f64(), a[1].as_f64())), radius.as_f64())
    else {
        return Err(format!("{what}: not a centre [lat, lon] and a radius"));
    };
    if !(r.is_finite() && r > 0.0 && r < 1e6 && lat.abs() < 89.0) {
        return Err(format!(
            "{what}: radius {r} m at latitude {lat} is not a circle terrasweep can fly around"
        ));
    }
    const EARTH_M: f64 = 6_371_008.8;
    let circumscribed = r / (std::f64::consts::PI / CIRCLE_VERTICES as f64).cos();
    let deg_per_m_lat = (1.0 / EARTH_M).to_degrees();
    let deg_per_m_lon = deg_per_m_lat / lat.to_radians().cos();
    let coords: Vec<geo::Coord<f64>> = (0..CIRCLE_VERTICES)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / CIRCLE_VERTICES as f64;
            geo::coord! {
                x: lon + circumscribed * a.cos() * deg_per_m_lon,
                y: lat + circumscribed * a.sin() * deg_per_m_lat,
            }
        })
        .collect();
    Ok(geo::Polygon::new(geo::LineString::new(coords), vec![]))
}

/// The polygons of `role` in a `.plan` text.
pub fn read_polygons(text: &str, role: PolygonRole) -> Result<Vec<LonLatPolygon>, String> {
    let plan: Value =
        serde_json::from_str(text).map_err(|e| format!("not a QGroundControl plan: {e}"))?;
    if plan.get("fileType").and_then(Value::as_str) != Some("Plan") {
        return Err("not a QGroundControl plan: its fileType is not \"Plan\"".into());
    }
    let fence = plan.get("geoFence");
    let list = |key: &str| -> Vec<Value> {
        fence
            .and_then(|f| f.get(key))
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default()
    };
    let inclusion = |v: &Value| v.get("inclusion").and_then(Value::as_bool).unwrap_or(true);
    let mut out = Vec::new();
    match role {
        PolygonRole::Area => {
            let items = plan
                .pointer("/mission/items")
                .and_then(Value::as_array)
                .cloned()
                .unwrap_or_default();
            for (k, item) in items.iter().enumerate() {
                let survey = item.get("complexItemType").and_then(Value::as_str) == Some("survey");
                if let (true, Some(polygon)) = (survey, item.get("polygon")) {
                    out.push(polygon_from_json(
                        polygon,
                        &format!("mission item {k}'s survey polygon"),
                    )?);
                }
            }
            if out.is_empty() {
                for (k, f) in list("polygons")
                    .iter()
                    .enumerate()
                    .filter(|(_, f)| inclusion(f))
                {
                    let polygon = f.get("polygon").unwrap_or(&Value::Null);
                    out.push(polygon_from_json(
                        polygon,
                        &format!("geofence polygon {k}"),
                    )?);
                }
            }
        }
        PolygonRole::NoFly => {
            for (k, f) in list("polygons")
                .iter()
                .enumerate()
                .filter(|(_, f)| !inclusion(f))
            {
                let polygon = f.get("polygon").unwrap_or(&Value::Null);
                out.push(polygon_from_json(
                    polygon,
                    &format!("geofence polygon {k}"),
                )?);
            }
            for (k, f) in list("circles")
                .iter()
                .enumerate()
                .filter(|(_, f)| !inclusion(f))
            {
                let circle = f.get("circle").unwrap_or(&Value::Null);
                let what = format!("geofence circle {k}");
                out.push(circle_polygon(
                    circle.get("center").unwrap_or(&Value::Null),
                    circle.get("radius").unwrap_or(&Value::Null),
                    &what,
                )?);
            }
        }
    }
    Ok(out)
}

/// MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION and _EXCLUSION (param 1: the polygon's vertex
/// count), MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION and _EXCLUSION (param 1: the radius),
/// MAV_CMD_NAV_RALLY_POINT: how the mission protocol carries a geofence and rally points.
pub const MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: u32 = 5001;
pub const MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: u32 = 5002;
pub const MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: u32 = 5003;
pub const MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: u32 = 5004;
pub const MAV_CMD_NAV_RALLY_POINT: u32 = 5100;

/// One item as the MAVLink mission protocol carries it: a command, its frame and its seven
/// parameters (5, 6 and 7 are latitude, longitude and altitude for a placed command; NaN
/// where the plan leaves one unset).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtocolItem {
    pub command: u32,
    pub frame: u32,
    pub params: [f64; 7],
    pub autocontinue: bool,
}

/// A plan as the three lists the mission protocol uploads: the mission (type 0), the geofence
/// (type 1) and the rally points (type 2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProtocolPlan {
    pub mission: Vec<ProtocolItem>,
    pub fence: Vec<ProtocolItem>,
    pub rally: Vec<ProtocolItem>,
}

fn number_or_nan(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// A fence or rally item at `[lat, lon]` (altitude 0 for a fence vertex).
fn placed_item(command: u32, param1: f64, lat: f64, lon: f64, alt_m: f64) -> ProtocolItem {
    ProtocolItem {
        command,
        frame: MAV_FRAME_GLOBAL,
        params: [param1, 0.0, 0.0, 0.0, lat, lon, alt_m],
        autocontinue: true,
    }
}

/// A `.plan` text as the items the mission protocol uploads: its simple mission items as
/// they are; each geofence polygon as its vertices (QGroundControl's encoding), each circle
/// as one item; each rally point. A survey pattern (a complex item) is refused: it is
/// QGroundControl's to turn into waypoints.
pub fn read_protocol_plan(text: &str) -> Result<ProtocolPlan, String> {
    let plan: Value =
        serde_json::from_str(text).map_err(|e| format!("not a QGroundControl plan: {e}"))?;
    if plan.get("fileType").and_then(Value::as_str) != Some("Plan") {
        return Err("not a QGroundControl plan: its fileType is not \"Plan\"".into());
    }
    let list = |pointer: &str| -> Vec<Value> {
        plan.pointer(pointer)
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default()
    };
    let mut out = ProtocolPlan::default();
    for (k, item) in list("/mission/items").iter().enumerate() {
        if item.get("type").and_then(Value::as_str) != Some("SimpleItem") {
            return Err(format!(
                "mission item {k} is not a simple item (a survey or other pattern): open the \
                 plan in QGroundControl to turn it into waypoints, or export it from terrasweep"
            ));
        }
        let command = item.get("command").and_then(Value::as_u64);
        let frame = item.get("frame").and_then(Value::as_u64);
        let params = item.get("params").and_then(Value::as_array);
        let (Some(command), Some(frame), Some(params)) = (command, frame, params) else {
            return Err(format!(
                "mission item {k}: no command, frame and params list"
            ));
        };
        if params.len() != 7 || command > u32::from(u16::MAX) as u64 || frame > 255 {
            return Err(format!(
                "mission item {k}: command {command}, frame {frame} and {} params are not a \
                 MAVLink mission item (seven params)",
                params.len()
            ));
        }
        let mut p = [f64::NAN; 7];
        for (slot, v) in p.iter_mut().zip(params) {
            *slot = number_or_nan(v);
        }
        out.mission.push(ProtocolItem {
            command: command as u32,
            frame: frame as u32,
            params: p,
            autocontinue: item
                .get("autoContinue")
                .and_then(Value::as_bool)
                .unwrap_or(true),
        });
    }
    for (k, f) in list("/geoFence/polygons").iter().enumerate() {
        let polygon = polygon_from_json(
            f.get("polygon").unwrap_or(&Value::Null),
            &format!("geofence polygon {k}"),
        )?;
        let ring = ring_json(polygon.exterior());
        if ring.len() < 3 {
            return Err(format!("geofence polygon {k} has fewer than 3 vertices"));
        }
        let inclusion = f.get("inclusion").and_then(Value::as_bool).unwrap_or(true);
        let command = if inclusion {
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
        } else {
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        };
        for [lat, lon] in &ring {
            out.fence
                .push(placed_item(command, ring.len() as f64, *lat, *lon, 0.0));
        }
    }
    for (k, f) in list("/geoFence/circles").iter().enumerate() {
        let circle = f.get("circle").unwrap_or(&Value::Null);
        let centre = circle.get("center").and_then(Value::as_array);
        let radius = circle.get("radius").and_then(Value::as_f64);
        let (Some(centre), Some(radius)) = (centre, radius) else {
            return Err(format!("geofence circle {k}: not a centre and a radius"));
        };
        let (Some(lat), Some(lon)) = (
            centre.first().and_then(Value::as_f64),
            centre.get(1).and_then(Value::as_f64),
        ) else {
            return Err(format!("geofence circle {k}: its centre is not [lat, lon]"));
        };
        let inclusion = f.get("inclusion").and_then(Value::as_bool).unwrap_or(true);
        let command = if inclusion {
            MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
        } else {
            MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        };
        out.fence.push(placed_item(command, radius, lat, lon, 0.0));
    }
    for (k, point) in list("/rallyPoints/points").iter().enumerate() {
        let p = point.as_array().filter(|a| a.len() == 3);
        let Some([Some(lat), Some(lon), Some(alt)]) =
            p.map(|a| [a[0].as_f64(), a[1].as_f64(), a[2].as_f64()])
        else {
            return Err(format!("rally point {k} is not [lat, lon, altitude]"));
        };
        out.rally
            .push(placed_item(MAV_CMD_NAV_RALLY_POINT, 0.0, lat, lon, alt));
    }
    let placed = out.mission.iter().chain(&out.fence).chain(&out.rally);
    for item in placed.filter(|i| i.frame != MAV_FRAME_MISSION) {
        let [lat, lon] = [item.params[4], item.params[5]];
        let on_earth = lat.abs() <= 90.0 && lon.abs() <= 180.0;
        let unplaced = lat.is_nan() && lon.is_nan();
        if !(on_earth || unplaced) {
            return Err(format!(
                "an item of command {} lies at latitude {lat}, longitude {lon}: not on Earth",
                item.command
            ));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::polygon;

    fn square(lon: f64, lat: f64, d: f64) -> LonLatPolygon {
        polygon![(x: lon, y: lat), (x: lon + d, y: lat), (x: lon + d, y: lat + d), (x: lon, y: lat + d)]
    }

    #[test]
    fn a_written_plan_has_its_geofence_rally_points_takeoff_and_return() {
        let mut area = square(138.70, 35.30, 0.02);
        area.interiors_push(square(138.705, 35.305, 0.002).exterior().clone());
        let plan = Plan {
            items: vec![
                PlanItem {
                    command: MAV_CMD_NAV_TAKEOFF,
                    ..PlanItem::waypoint(138.70, 35.30, 1000.0)
                },
                PlanItem::waypoint(138.71, 35.31, 1050.0),
                PlanItem {
                    command: MAV_CMD_NAV_RETURN_TO_LAUNCH,
                    ..PlanItem::waypoint(0.0, 0.0, 0.0)
                },
            ],
            home: [138.70, 35.30, 950.0],
            inclusion: vec![area.clone()],
            exclusion: vec![square(138.715, 35.315, 0.001)],
            rally: vec![[138.70, 35.30, 950.0]],
        };
        let text = write(&plan);
        let v: Value = serde_json::from_str(&text).unwrap();
        let items = v.pointer("/mission/items").unwrap().as_array().unwrap();
        assert_eq!(items[0]["command"], MAV_CMD_NAV_TAKEOFF);
        assert_eq!(items[2]["command"], MAV_CMD_NAV_RETURN_TO_LAUNCH);
        let fences = v.pointer("/geoFence/polygons").unwrap().as_array().unwrap();
        assert_eq!(fences.len(), 3, "the area, its hole, the zone");
        assert_eq!(fences[0]["inclusion"], true);
        assert_eq!(fences[0]["polygon"][1], json!([35.30, 138.72]));
        assert_eq!(
            v.pointer("/rallyPoints/points/0").unwrap(),
            &json!([35.30, 138.70, 950.0])
        );
        // Read back: the area is the inclusion polygon, the hole and the zone are exclusions.
        let back = read_polygons(&text, PolygonRole::Area).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].exterior().0.len(), 5);
        assert_eq!(read_polygons(&text, PolygonRole::NoFly).unwrap().len(), 2);
    }

    #[test]
    fn camera_and_speed_commands_are_written_without_a_place_and_read_back_with_their_params() {
        let plan = Plan {
            items: vec![
                PlanItem::waypoint(138.71, 35.31, 1050.0),
                PlanItem::command(MAV_CMD_DO_SET_CAM_TRIGG_DIST, [19.84, 0.0, 1.0, 0.0]),
                PlanItem::command(MAV_CMD_DO_CHANGE_SPEED, [1.0, 6.5, -1.0, 0.0]),
                PlanItem::waypoint(138.72, 35.31, 1060.0),
                PlanItem::command(MAV_CMD_IMAGE_START_CAPTURE, [0.0, 0.0, 1.0, 0.0]),
                PlanItem::command(MAV_CMD_DO_SET_CAM_TRIGG_DIST, [0.0, 0.0, 1.0, 0.0]),
            ],
            ..Plan::default()
        };
        let text = write(&plan);
        let v: Value = serde_json::from_str(&text).unwrap();
        let trigger = &v.pointer("/mission/items/1").unwrap();
        assert_eq!(trigger["frame"], MAV_FRAME_MISSION);
        assert_eq!(trigger["params"], json!([19.84, 0.0, 1.0, 0.0, 0, 0, 0]));
        let p = read_protocol_plan(&text).unwrap();
        let commands: Vec<u32> = p.mission.iter().map(|i| i.command).collect();
        assert_eq!(commands, vec![16, 206, 178, 16, 2000, 206]);
        assert_eq!(p.mission[1].params[..3], [19.84, 0.0, 1.0]);
        assert_eq!(p.mission[2].params[1], 6.5);
        assert_eq!(p.mission[5].params[0], 0.0);
        assert!(
            p.mission[0].params[3].is_nan(),
            "a waypoint's yaw stays unset"
        );
    }

    #[test]
    fn a_survey_item_is_the_area_and_circles_are_zones() {
        let text = r#"{"fileType": "Plan", "version": 1,
          "mission": {"items": [{"type": "ComplexItem", "complexItemType": "survey",
             "polygon": [[35.30, 138.70], [35.30, 138.72], [35.32, 138.72]]}]},
          "geoFence": {"polygons": [{"inclusion": true, "polygon": [[0, 0], [0, 1], [1, 1]]}],
             "circles": [{"inclusion": false, "circle": {"center": [35.31, 138.71], "radius": 100}}]}}"#;
        let area = read_polygons(text, PolygonRole::Area).unwrap();
        assert_eq!(area.len(), 1, "the survey, not the fence");
        assert_eq!(area[0].exterior().0[1].x, 138.72);
        let zones = read_polygons(text, PolygonRole::NoFly).unwrap();
        assert_eq!(zones.len(), 1);
        assert_eq!(zones[0].exterior().0.len(), CIRCLE_VERTICES + 1);
        let bad = r#"{"fileType": "Plan", "geoFence": {"polygons": [{"inclusion": false, "polygon": [[1, "x"]]}]}}"#;
        assert!(
            read_polygons(bad, PolygonRole::NoFly)
                .unwrap_err()
                .contains("point 0")
        );
        assert!(
            read_polygons("{}", PolygonRole::Area)
                .unwrap_err()
                .contains("fileType")
        );
    }

    #[test]
    fn a_plan_becomes_the_protocols_mission_fence_and_rally_lists() {
        let mut area = square(138.70, 35.30, 0.02);
        area.interiors_push(square(138.705, 35.305, 0.002).exterior().clone());
        let plan = Plan {
            items: vec![
                PlanItem::waypoint(138.71, 35.31, 1050.0),
                PlanItem {
                    command: MAV_CMD_NAV_RETURN_TO_LAUNCH,
                    ..PlanItem::waypoint(0.0, 0.0, 0.0)
                },
            ],
            home: [138.70, 35.30, 950.0],
            inclusion: vec![area],
            exclusion: vec![],
            rally: vec![[138.70, 35.30, 950.0]],
        };
        let p = read_protocol_plan(&write(&plan)).unwrap();
        assert_eq!(p.mission.len(), 2);
        assert_eq!(p.mission[0].command, MAV_CMD_NAV_WAYPOINT);
        assert_eq!(p.mission[0].params[4..], [35.31, 138.71, 1050.0]);
        assert!(p.mission[0].params[3].is_nan(), "the unset yaw stays unset");
        assert_eq!(p.mission[1].frame, MAV_FRAME_MISSION);
        // The area's 4 vertices, then its hole's 4 as an exclusion.
        assert_eq!(p.fence.len(), 8);
        assert_eq!(
            p.fence[0].command,
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
        );
        assert_eq!(p.fence[0].params[0], 4.0);
        assert_eq!(
            p.fence[4].command,
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        );
        assert_eq!(p.rally.len(), 1);
        assert_eq!(p.rally[0].params[4..], [35.30, 138.70, 950.0]);
        let survey = r#"{"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem"}]}}"#;
        assert!(
            read_protocol_plan(survey)
                .unwrap_err()
                .contains("simple item")
        );
        let short = r#"{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem",
            "command": 16, "frame": 0, "params": [0, 0, 0]}]}}"#;
        assert!(
            read_protocol_plan(short)
                .unwrap_err()
                .contains("seven params")
        );
    }
}
