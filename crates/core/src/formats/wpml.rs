//! DJI's wayline format (WPML 1.0.2, developer.dji.com's "DJI WPML"; what DJI Pilot 2 and
//! FlightHub 2 fly, and HOT's drone-flightplan writes): a `.kmz`, a ZIP of
//! `wpmz/template.kml` (the template: waypoints an operator can edit) and
//! `wpmz/waylines.wpml` (the executable wayline), KML with the `wpml:` namespace.
//!
//! Heights are relative to the takeoff point (`relativeToStartPoint` in both files): the DEM's
//! heights are above its vertical datum (the geoid, for most DEMs), not WGS84's ellipsoid
//! that the `WGS84` mode asks for, and a height relative to the pad is exact wherever the pad
//! is. Photos: a `multipleDistance` action group takes a photo every spacing metres from a
//! pass's first waypoint to its last (DJI's equal-distance capture); a pass of one photo, or
//! the photo trigger mode, takes each at its waypoint (`reachPoint`). The gimbal is set to the
//! camera's pitch at the first waypoint.

use std::fmt::Write as _;
use std::io::{Read, Write};

/// One waypoint: longitude, latitude, altitude above the DEM's datum, and the speed from it
/// to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaylinePoint {
    pub lon: f64,
    pub lat: f64,
    pub alt_amsl_m: f64,
    pub speed_mps: f64,
    /// A photo taken on arrival.
    pub photo: bool,
}

/// Photos every `spacing_m` from waypoint `from` to waypoint `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhotoRun {
    pub from: usize,
    pub to: usize,
    pub spacing_m: f64,
}

/// A wayline for one flight.
#[derive(Debug, Clone, PartialEq)]
pub struct Wayline {
    /// The takeoff point: longitude, latitude, and its ground's altitude above the datum
    /// (heights are written relative to it).
    pub takeoff: [f64; 3],
    pub speed_mps: f64,
    pub gimbal_pitch_deg: f64,
    /// Whether the drone goes home at the end (it took off from a pad).
    pub go_home: bool,
    pub points: Vec<WaylinePoint>,
    pub runs: Vec<PhotoRun>,
}

const HEAD: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\" xmlns:wpml=\"http://www.dji.com/wpmz/1.0.2\">\n<Document>\n";

fn mission_config(s: &mut String, w: &Wayline) {
    let finish = if w.go_home { "goHome" } else { "noAction" };
    let top = w
        .points
        .iter()
        .map(|p| p.alt_amsl_m - w.takeoff[2])
        .fold(20.0, f64::max);
    let _ = write!(
        s,
        "  <wpml:missionConfig>\n    <wpml:flyToWaylineMode>safely</wpml:flyToWaylineMode>\n    <wpml:finishAction>{finish}</wpml:finishAction>\n    <wpml:exitOnRCLost>executeLostAction</wpml:exitOnRCLost>\n    <wpml:executeRCLostAction>goBack</wpml:executeRCLostAction>\n    <wpml:takeOffSecurityHeight>20</wpml:takeOffSecurityHeight>\n    <wpml:globalTransitionalSpeed>{:.1}</wpml:globalTransitionalSpeed>\n    <wpml:globalRTHHeight>{top:.1}</wpml:globalRTHHeight>\n    <wpml:droneInfo>\n      <wpml:droneEnumValue>77</wpml:droneEnumValue>\n      <wpml:droneSubEnumValue>0</wpml:droneSubEnumValue>\n    </wpml:droneInfo>\n    <wpml:payloadInfo>\n      <wpml:payloadEnumValue>66</wpml:payloadEnumValue>\n      <wpml:payloadPositionIndex>0</wpml:payloadPositionIndex>\n    </wpml:payloadInfo>\n  </wpml:missionConfig>\n",
        w.speed_mps
    );
}

fn take_photo(s: &mut String, id: usize) {
    let _ = write!(
        s,
        "          <wpml:action>\n            <wpml:actionId>{id}</wpml:actionId>\n            <wpml:actionActuatorFunc>takePhoto</wpml:actionActuatorFunc>\n            <wpml:actionActuatorFuncParam>\n              <wpml:payloadPositionIndex>0</wpml:payloadPositionIndex>\n            </wpml:actionActuatorFuncParam>\n          </wpml:action>\n"
    );
}

/// The executable wayline, `waylines.wpml`.
pub fn waylines(w: &Wayline) -> String {
    let mut s = String::from(HEAD);
    mission_config(&mut s, w);
    let _ = write!(
        s,
        "  <Folder>\n    <wpml:templateId>0</wpml:templateId>\n    <wpml:executeHeightMode>relativeToStartPoint</wpml:executeHeightMode>\n    <wpml:waylineId>0</wpml:waylineId>\n    <wpml:autoFlightSpeed>{:.2}</wpml:autoFlightSpeed>\n",
        w.speed_mps
    );
    let mut group = 0;
    for (i, p) in w.points.iter().enumerate() {
        let _ = write!(
            s,
            "    <Placemark>\n      <Point>\n        <coordinates>{:.8},{:.8}</coordinates>\n      </Point>\n      <wpml:index>{i}</wpml:index>\n      <wpml:executeHeight>{:.2}</wpml:executeHeight>\n      <wpml:waypointSpeed>{:.2}</wpml:waypointSpeed>\n      <wpml:waypointHeadingParam>\n        <wpml:waypointHeadingMode>followWayline</wpml:waypointHeadingMode>\n      </wpml:waypointHeadingParam>\n      <wpml:waypointTurnParam>\n        <wpml:waypointTurnMode>toPointAndStopWithDiscontinuityCurvature</wpml:waypointTurnMode>\n        <wpml:waypointTurnDampingDist>0</wpml:waypointTurnDampingDist>\n      </wpml:waypointTurnParam>\n",
            p.lon,
            p.lat,
            p.alt_amsl_m - w.takeoff[2],
            p.speed_mps.max(0.1)
        );
        let mut reach: Vec<&str> = Vec::new();
        if i == 0 {
            reach.push("gimbal");
        }
        if p.photo {
            reach.push("photo");
        }
        if !reach.is_empty() {
            let _ = write!(
                s,
                "      <wpml:actionGroup>\n        <wpml:actionGroupId>{group}</wpml:actionGroupId>\n        <wpml:actionGroupStartIndex>{i}</wpml:actionGroupStartIndex>\n        <wpml:actionGroupEndIndex>{i}</wpml:actionGroupEndIndex>\n        <wpml:actionGroupMode>sequence</wpml:actionGroupMode>\n        <wpml:actionTrigger>\n          <wpml:actionTriggerType>reachPoint</wpml:actionTriggerType>\n        </wpml:actionTrigger>\n"
            );
            for (id, what) in reach.iter().enumerate() {
                if *what == "gimbal" {
                    let _ = write!(
                        s,
                        "          <wpml:action>\n            <wpml:actionId>{id}</wpml:actionId>\n            <wpml:actionActuatorFunc>gimbalRotate</wpml:actionActuatorFunc>\n            <wpml:actionActuatorFuncParam>\n              <wpml:gimbalRotateMode>absoluteAngle</wpml:gimbalRotateMode>\n              <wpml:gimbalPitchRotateEnable>1</wpml:gimbalPitchRotateEnable>\n              <wpml:gimbalPitchRotateAngle>{:.1}</wpml:gimbalPitchRotateAngle>\n              <wpml:gimbalRollRotateEnable>0</wpml:gimbalRollRotateEnable>\n              <wpml:gimbalRollRotateAngle>0</wpml:gimbalRollRotateAngle>\n              <wpml:gimbalYawRotateEnable>0</wpml:gimbalYawRotateEnable>\n              <wpml:gimbalYawRotateAngle>0</wpml:gimbalYawRotateAngle>\n              <wpml:gimbalRotateTimeEnable>0</wpml:gimbalRotateTimeEnable>\n              <wpml:gimbalRotateTime>0</wpml:gimbalRotateTime>\n              <wpml:payloadPositionIndex>0</wpml:payloadPositionIndex>\n            </wpml:actionActuatorFuncParam>\n          </wpml:action>\n",
                        w.gimbal_pitch_deg
                    );
                } else {
                    take_photo(&mut s, id);
                }
            }
            s.push_str("      </wpml:actionGroup>\n");
            group += 1;
        }
        for run in w.runs.iter().filter(|r| r.from == i && r.spacing_m > 0.0) {
            let _ = write!(
                s,
                "      <wpml:actionGroup>\n        <wpml:actionGroupId>{group}</wpml:actionGroupId>\n        <wpml:actionGroupStartIndex>{}</wpml:actionGroupStartIndex>\n        <wpml:actionGroupEndIndex>{}</wpml:actionGroupEndIndex>\n        <wpml:actionGroupMode>sequence</wpml:actionGroupMode>\n        <wpml:actionTrigger>\n          <wpml:actionTriggerType>multipleDistance</wpml:actionTriggerType>\n          <wpml:actionTriggerParam>{:.2}</wpml:actionTriggerParam>\n        </wpml:actionTrigger>\n",
                run.from, run.to, run.spacing_m
            );
            take_photo(&mut s, 0);
            s.push_str("      </wpml:actionGroup>\n");
            group += 1;
        }
        s.push_str("    </Placemark>\n");
    }
    s.push_str("  </Folder>\n</Document>\n</kml>\n");
    s
}

/// The template, `template.kml`: a waypoint template with the same waypoints.
pub fn template(w: &Wayline) -> String {
    let mut s = String::from(HEAD);
    s.push_str("  <wpml:author>terrasweep</wpml:author>\n  <wpml:createTime>0</wpml:createTime>\n  <wpml:updateTime>0</wpml:updateTime>\n");
    mission_config(&mut s, w);
    let _ = write!(
        s,
        "  <Folder>\n    <wpml:templateType>waypoint</wpml:templateType>\n    <wpml:templateId>0</wpml:templateId>\n    <wpml:waylineCoordinateSysParam>\n      <wpml:coordinateMode>WGS84</wpml:coordinateMode>\n      <wpml:heightMode>relativeToStartPoint</wpml:heightMode>\n    </wpml:waylineCoordinateSysParam>\n    <wpml:autoFlightSpeed>{:.2}</wpml:autoFlightSpeed>\n    <wpml:gimbalPitchMode>manual</wpml:gimbalPitchMode>\n    <wpml:globalWaypointHeadingParam>\n      <wpml:waypointHeadingMode>followWayline</wpml:waypointHeadingMode>\n    </wpml:globalWaypointHeadingParam>\n    <wpml:globalWaypointTurnMode>toPointAndStopWithDiscontinuityCurvature</wpml:globalWaypointTurnMode>\n    <wpml:globalUseStraightLine>1</wpml:globalUseStraightLine>\n",
        w.speed_mps
    );
    for (i, p) in w.points.iter().enumerate() {
        let _ = write!(
            s,
            "    <Placemark>\n      <Point>\n        <coordinates>{:.8},{:.8}</coordinates>\n      </Point>\n      <wpml:index>{i}</wpml:index>\n      <wpml:height>{:.2}</wpml:height>\n      <wpml:useGlobalHeight>0</wpml:useGlobalHeight>\n      <wpml:useGlobalSpeed>0</wpml:useGlobalSpeed>\n      <wpml:waypointSpeed>{:.2}</wpml:waypointSpeed>\n      <wpml:useGlobalHeadingParam>1</wpml:useGlobalHeadingParam>\n      <wpml:useGlobalTurnParam>1</wpml:useGlobalTurnParam>\n    </Placemark>\n",
            p.lon,
            p.lat,
            p.alt_amsl_m - w.takeoff[2],
            p.speed_mps.max(0.1)
        );
    }
    s.push_str("  </Folder>\n</Document>\n</kml>\n");
    s
}

/// The `.kmz`: `wpmz/template.kml` and `wpmz/waylines.wpml`, deflated.
pub fn write_kmz(w: &Wayline) -> Result<Vec<u8>, String> {
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options =
        zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, text) in [
        ("wpmz/template.kml", template(w)),
        ("wpmz/waylines.wpml", waylines(w)),
    ] {
        zip.start_file(name, options).map_err(|e| e.to_string())?;
        zip.write_all(text.as_bytes()).map_err(|e| e.to_string())?;
    }
    let cursor = zip.finish().map_err(|e| e.to_string())?;
    Ok(cursor.into_inner())
}

/// A wayline's waypoints and photo actions as a `.kmz` holds them: what a reader of the
/// format gets back.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadWayline {
    /// longitude, latitude, executeHeight.
    pub points: Vec<[f64; 3]>,
    pub groups: Vec<ActionGroup>,
    pub height_mode: String,
}

/// An action group as read: its trigger, the waypoints it spans, its actions.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ActionGroup {
    pub trigger: String,
    /// A distance (metres) or time (seconds) trigger's parameter.
    pub param: Option<f64>,
    pub from: usize,
    pub to: usize,
    pub actions: Vec<String>,
}

/// Reads `wpmz/waylines.wpml` of a `.kmz` (and checks `wpmz/template.kml` is there).
pub fn read_kmz(bytes: &[u8]) -> Result<ReadWayline, String> {
    let mut archive =
        zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| format!("not a KMZ: {e}"))?;
    archive
        .by_name("wpmz/template.kml")
        .map_err(|_| "no wpmz/template.kml in the KMZ".to_string())?;
    let mut text = String::new();
    archive
        .by_name("wpmz/waylines.wpml")
        .map_err(|_| "no wpmz/waylines.wpml in the KMZ".to_string())?
        .read_to_string(&mut text)
        .map_err(|e| e.to_string())?;
    read_waylines(&text)
}

/// The waypoints and action groups of a `waylines.wpml` text.
pub fn read_waylines(text: &str) -> Result<ReadWayline, String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut out = ReadWayline::default();
    let mut path: Vec<String> = Vec::new();
    let mut point: [f64; 3] = [f64::NAN; 3];
    let mut group: Option<ActionGroup> = None;
    loop {
        match reader.read_event().map_err(|e| format!("not XML: {e}"))? {
            Event::Start(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                if name == "wpml:actionGroup" {
                    group = Some(ActionGroup::default());
                }
                path.push(name);
            }
            Event::End(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                if name == "Placemark" {
                    out.points.push(point);
                    point = [f64::NAN; 3];
                }
                if name == "wpml:actionGroup"
                    && let Some(g) = group.take()
                {
                    out.groups.push(g);
                }
                path.pop();
            }
            Event::Text(t) => {
                let value = t
                    .decode()
                    .map_err(|e| format!("not text: {e}"))?
                    .trim()
                    .to_string();
                let here = path.last().map(String::as_str).unwrap_or("");
                let number = || {
                    value
                        .parse::<f64>()
                        .map_err(|_| format!("{here}: {value:?} is not a number"))
                };
                match here {
                    "coordinates" => {
                        let mut it = value.split(',').map(|v| v.trim().parse::<f64>());
                        match (it.next(), it.next()) {
                            (Some(Ok(lon)), Some(Ok(lat))) => {
                                point[0] = lon;
                                point[1] = lat;
                            }
                            _ => return Err(format!("coordinates {value:?} are not lon,lat")),
                        }
                    }
                    "wpml:executeHeight" => point[2] = number()?,
                    "wpml:executeHeightMode" => out.height_mode = value.clone(),
                    "wpml:actionTriggerType" => {
                        if let Some(g) = group.as_mut() {
                            g.trigger = value.clone();
                        }
                    }
                    "wpml:actionTriggerParam" => {
                        let v = number()?;
                        if let Some(g) = group.as_mut() {
                            g.param = Some(v);
                        }
                    }
                    "wpml:actionGroupStartIndex" => {
                        let v = number()? as usize;
                        if let Some(g) = group.as_mut() {
                            g.from = v;
                        }
                    }
                    "wpml:actionGroupEndIndex" => {
                        let v = number()? as usize;
                        if let Some(g) = group.as_mut() {
                            g.to = v;
                        }
                    }
                    "wpml:actionActuatorFunc" => {
                        if let Some(g) = group.as_mut() {
                            g.actions.push(value.clone());
                        }
                    }
                    _ => {}
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kmz_holds_both_files_and_reads_back_its_waypoints_and_photo_actions() {
        let p = |lon: f64, alt: f64| WaylinePoint {
            lon,
            lat: 34.5,
            alt_amsl_m: alt,
            speed_mps: 10.0,
            photo: false,
        };
        let w = Wayline {
            takeoff: [-118.9, 34.5, 900.0],
            speed_mps: 10.0,
            gimbal_pitch_deg: -90.0,
            go_home: true,
            points: vec![
                p(-118.90, 990.0),
                p(-118.91, 1000.0),
                p(-118.92, 1010.0),
                p(-118.93, 995.0),
            ],
            runs: vec![PhotoRun {
                from: 1,
                to: 2,
                spacing_m: 19.84,
            }],
        };
        let bytes = write_kmz(&w).unwrap();
        let back = read_kmz(&bytes).unwrap();
        assert_eq!(back.height_mode, "relativeToStartPoint");
        assert_eq!(back.points.len(), 4);
        assert_eq!(back.points[1], [-118.91, 34.5, 100.0]);
        let distance: Vec<_> = back
            .groups
            .iter()
            .filter(|g| g.trigger == "multipleDistance")
            .collect();
        assert_eq!(distance.len(), 1);
        let d = distance[0];
        assert_eq!((d.param, d.from, d.to), (Some(19.84), 1, 2));
        assert_eq!(d.actions, vec!["takePhoto".to_string()]);
        assert!(back.groups[0].actions.contains(&"gimbalRotate".to_string()));
        assert!(read_kmz(b"not a zip").is_err());
    }
}
