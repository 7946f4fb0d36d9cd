//! Mission export for real ground stations: QGroundControl `.plan` files (one per UAV) and KML.
//!
//! Each UAV's flown track is thinned to waypoints with the Ramer-Douglas-Peucker rule in local
//! metres (every waypoint is a point that was flown, and no flown point lies further than the
//! tolerance from the path through them), and written with absolute altitudes: metres above the
//! DEM's datum, which for the Fuji DEM is the geoid (AMSL).

use crate::formats::kml::{self, KmlTrack};
use crate::formats::qgc_plan::{
    self, MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_TAKEOFF, Plan, PlanItem, ProtocolItem,
};
use crate::formats::{self, FormatError, LonLatPolygon, PolygonRole};
use crate::geometry::{Point3, distance};
use crate::trajectory::{GeoPoint, TrackPoint, Trajectory};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Largest distance a flown point may be from the exported path, metres.
pub const WAYPOINT_TOLERANCE_M: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    Qgc,
    Kml,
}

impl FromStr for ExportFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "qgc" => Ok(ExportFormat::Qgc),
            "kml" => Ok(ExportFormat::Kml),
            _ => Err(format!("unknown format {s:?}: expected qgc or kml")),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(
        "the trajectory has no geographic positions (it was flown over generated terrain); \
         fly it over a DEM to export it"
    )]
    NotGeoReferenced,
    #[error("the trajectory is empty")]
    Empty,
    #[error(transparent)]
    Polygons(#[from] FormatError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// One exported file's name and contents.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportedFile {
    pub path: PathBuf,
    pub contents: String,
    /// A plan's UAV and sortie (from 1); none for a file of the whole fleet (KML).
    pub flight: Option<(usize, usize)>,
}

/// What a plan carries beside the tracks: the survey area (the geofence's inclusion) and the
/// no-fly zones (its exclusions).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MissionOutline {
    pub area: Vec<LonLatPolygon>,
    pub no_fly: Vec<LonLatPolygon>,
}

impl MissionOutline {
    /// The outline of an area file and no-fly files (either may be absent).
    pub fn read(area: Option<&Path>, no_fly: &[PathBuf]) -> Result<MissionOutline, ExportError> {
        let mut outline = MissionOutline::default();
        if let Some(a) = area {
            outline.area = formats::read_polygons(a, PolygonRole::Area)?;
        }
        for f in no_fly {
            outline
                .no_fly
                .extend(formats::read_polygons(f, PolygonRole::NoFly)?);
        }
        Ok(outline)
    }
}

/// The files a format writes for a trajectory, named after `out`: a `.plan` per UAV
/// (`out` itself for a single UAV, else `out` with `-uavN` before its extension), or one KML.
pub fn render(
    trajectory: &Trajectory,
    format: ExportFormat,
    out: &Path,
    outline: &MissionOutline,
) -> Result<Vec<ExportedFile>, ExportError> {
    let tracks: Vec<(usize, Vec<(TrackPoint, GeoPoint)>)> = trajectory
        .tracks
        .iter()
        .enumerate()
        .filter(|(_, t)| !t.is_empty())
        .map(|(i, t)| {
            let geo: Option<Vec<(TrackPoint, GeoPoint)>> =
                t.iter().map(|p| p.geo.map(|g| (*p, g))).collect();
            geo.map(|g| (i, g)).ok_or(ExportError::NotGeoReferenced)
        })
        .collect::<Result<_, _>>()?;
    if tracks.is_empty() {
        return Err(ExportError::Empty);
    }
    let waypoints: Vec<(usize, Vec<(TrackPoint, GeoPoint)>)> = tracks
        .into_iter()
        .map(|(i, t)| {
            let positions: Vec<Point3> = t.iter().map(|(p, _)| p.position_m).collect();
            let kept = simplify(&positions, WAYPOINT_TOLERANCE_M);
            (i, kept.into_iter().map(|k| t[k]).collect())
        })
        .collect();
    Ok(match format {
        ExportFormat::Qgc => {
            // One plan per sortie: a UAV that takes off from the ground flies each battery
            // from its pad back to it.
            let sorties: Vec<(usize, Vec<Flown>)> = waypoints
                .iter()
                .map(|(uav, w)| (*uav, sorties_of(w)))
                .collect();
            let single = sorties.len() == 1 && sorties[0].1.len() == 1;
            let mut files = Vec::new();
            for (uav, flights) in &sorties {
                for (k, flight) in flights.iter().enumerate() {
                    let path = match (single, flights.len()) {
                        (true, _) => out.to_path_buf(),
                        (false, 1) => numbered(out, *uav),
                        (false, _) => numbered_sortie(out, *uav, k + 1),
                    };
                    files.push(ExportedFile {
                        path,
                        contents: qgc_plan(flight, outline),
                        flight: Some((*uav, k + 1)),
                    });
                }
            }
            files
        }
        ExportFormat::Kml => {
            let tracks: Vec<KmlTrack> = waypoints
                .iter()
                .map(|(uav, w)| KmlTrack {
                    uav: *uav,
                    points: w
                        .iter()
                        .map(|(_, g)| [g.lon, g.lat, g.alt_amsl_m])
                        .collect(),
                })
                .collect();
            vec![ExportedFile {
                path: out.to_path_buf(),
                contents: kml::write_mission(&outline.area, &outline.no_fly, &tracks),
                flight: None,
            }]
        }
    })
}

/// Renders and writes the files, each atomically; returns their paths.
pub fn export(
    trajectory: &Trajectory,
    format: ExportFormat,
    out: &Path,
    outline: &MissionOutline,
) -> Result<Vec<PathBuf>, ExportError> {
    let files = render(trajectory, format, out, outline)?;
    for f in &files {
        crate::io::write_atomically(&f.path, f.contents.as_bytes()).map_err(|source| {
            ExportError::Write {
                path: f.path.clone(),
                source,
            }
        })?;
    }
    Ok(files.into_iter().map(|f| f.path).collect())
}

/// Flown points with their places on Earth.
type Flown = Vec<(TrackPoint, GeoPoint)>;

/// A point on its pad rather than in flight, metres above the ground.
const ON_THE_GROUND_M: f64 = 0.5;

/// The sorties of a UAV's waypoints: each from a point on the ground through the flight to
/// the next point on the ground. A track that never touches the ground is one sortie.
fn sorties_of(w: &[(TrackPoint, GeoPoint)]) -> Vec<Flown> {
    let grounded = |k: usize| w[k].0.height_agl_m < ON_THE_GROUND_M;
    let mut flights = Vec::new();
    let mut start: Option<usize> = None;
    for k in 0..w.len() {
        match (start, grounded(k)) {
            (None, true) if k + 1 < w.len() && !grounded(k + 1) => start = Some(k),
            (Some(s0), true) => {
                flights.push(w[s0..=k].to_vec());
                start = (k + 1 < w.len() && !grounded(k + 1)).then_some(k);
            }
            _ => {}
        }
    }
    if let Some(s0) = start {
        flights.push(w[s0..].to_vec());
    }
    if flights.is_empty() {
        flights.push(w.to_vec());
    }
    flights
}

/// `mission.plan` -> `mission-uav3-sortie2.plan`.
fn numbered_sortie(out: &Path, uav: usize, sortie: usize) -> PathBuf {
    let uav_path = numbered(out, uav);
    let stem = uav_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match out.extension() {
        Some(ext) => format!("{stem}-sortie{sortie}.{}", ext.to_string_lossy()),
        None => format!("{stem}-sortie{sortie}"),
    };
    out.with_file_name(name)
}

/// `mission.plan` -> `mission-uav3.plan`.
fn numbered(out: &Path, uav: usize) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy())
        .unwrap_or_default();
    let name = match out.extension() {
        Some(ext) => format!("{stem}-uav{uav}.{}", ext.to_string_lossy()),
        None => format!("{stem}-uav{uav}"),
    };
    out.with_file_name(name)
}

/// Indices of the points Ramer-Douglas-Peucker keeps: the first, the last, and every point
/// needed so that none lies further than `tolerance_m` from the polyline through the kept ones.
pub fn simplify(points: &[Point3], tolerance_m: f64) -> Vec<usize> {
    if points.len() <= 2 {
        return (0..points.len()).collect();
    }
    let mut keep = vec![false; points.len()];
    keep[0] = true;
    keep[points.len() - 1] = true;
    let mut stack = vec![(0, points.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (mut worst, mut at) = (0.0, a);
        for (k, p) in points.iter().enumerate().take(b).skip(a + 1) {
            let d = distance_to_segment(p, &points[a], &points[b]);
            if d > worst {
                (worst, at) = (d, k);
            }
        }
        if worst > tolerance_m {
            keep[at] = true;
            stack.push((a, at));
            stack.push((at, b));
        }
    }
    (0..points.len()).filter(|&k| keep[k]).collect()
}

fn distance_to_segment(p: &Point3, a: &Point3, b: &Point3) -> f64 {
    let ab = b - a;
    let len_sq = ab.norm_squared();
    let t = if len_sq > 0.0 {
        ((p - a).dot(&ab) / len_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    distance(p, &(a + ab * t))
}

/// A UAV's QGroundControl plan for one flight: its waypoints at absolute altitude, the area as
/// the geofence's inclusion, the zones as its exclusions, the first point's ground as the
/// planned home. A flight that starts on the ground (a takeoff site) begins with a takeoff
/// item to its first height in the air and ends with a return to launch, and its pad is the
/// plan's rally point.
fn qgc_plan(waypoints: &[(TrackPoint, GeoPoint)], outline: &MissionOutline) -> String {
    let (first, home) = waypoints[0];
    let home = [home.lon, home.lat, home.alt_amsl_m - first.height_agl_m];
    let takes_off = first.height_agl_m < ON_THE_GROUND_M;
    let mut items: Vec<PlanItem> = Vec::new();
    let mut rally = Vec::new();
    if takes_off {
        let airborne = waypoints
            .iter()
            .find(|(p, _)| p.height_agl_m >= ON_THE_GROUND_M)
            .map_or(home[2], |(_, g)| g.alt_amsl_m);
        items.push(PlanItem {
            command: MAV_CMD_NAV_TAKEOFF,
            ..PlanItem::waypoint(home[0], home[1], airborne)
        });
        rally.push(home);
    }
    items.extend(
        waypoints
            .iter()
            .filter(|(p, _)| !takes_off || p.height_agl_m >= ON_THE_GROUND_M)
            .map(|(_, g)| PlanItem::waypoint(g.lon, g.lat, g.alt_amsl_m)),
    );
    if takes_off {
        items.push(PlanItem {
            command: MAV_CMD_NAV_RETURN_TO_LAUNCH,
            ..PlanItem::waypoint(home[0], home[1], home[2])
        });
    }
    qgc_plan::write(&plan_of(items, home, outline, rally))
}

/// A plan's contents: its items and home, the outline as its geofence (the area the
/// inclusion, the zones the exclusions), its rally points.
fn plan_of(
    items: Vec<PlanItem>,
    home: [f64; 3],
    outline: &MissionOutline,
    rally: Vec<[f64; 3]>,
) -> Plan {
    Plan {
        items,
        home,
        inclusion: outline.area.clone(),
        exclusion: outline.no_fly.clone(),
        rally,
    }
}

/// A UAV's geofence and rally points as the mission protocol carries them, item for item what
/// `upload` sends of the plan this module writes for it: the outline's area as inclusion
/// polygons (their holes and the zones as exclusion polygons, a `.plan`'s circles among them
/// as the polygons they were read as), and its pad (longitude, latitude, the ground's altitude
/// above the datum), where it takes off from one, as the rally point. What a simulated
/// vehicle serves (`mavlink::fleet`).
pub fn protocol_fence_and_rally(
    outline: &MissionOutline,
    pad: Option<[f64; 3]>,
) -> Result<(Vec<ProtocolItem>, Vec<ProtocolItem>), String> {
    let plan = plan_of(
        Vec::new(),
        pad.unwrap_or_default(),
        outline,
        pad.into_iter().collect(),
    );
    let lists = qgc_plan::read_protocol_plan(&qgc_plan::write(&plan))?;
    Ok((lists.fence, lists.rally))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplify_keeps_corners_and_drops_straight_runs() {
        let mut pts: Vec<Point3> = (0..=10)
            .map(|i| Point3::new(i as f64 * 10.0, 0.0, 75.0))
            .collect();
        pts.extend((1..=10).map(|i| Point3::new(100.0, i as f64 * 10.0, 75.0)));
        assert_eq!(simplify(&pts, 1.0), vec![0, 10, 20]);
        // A 2 m bump in height is kept at 1 m tolerance, dropped at 3 m.
        let mut bumpy = pts.clone();
        bumpy[5].z += 2.0;
        assert_eq!(simplify(&bumpy, 1.0), vec![0, 4, 5, 6, 10, 20]);
        assert_eq!(simplify(&bumpy, 3.0), vec![0, 10, 20]);
        assert_eq!(simplify(&pts[..1], 1.0), vec![0]);
    }

    #[test]
    fn the_protocols_fence_and_rally_are_the_written_plans() {
        // Rule: what a vehicle serves as its geofence and rally points is, item for item, what
        // `upload` reads from the plan export writes with the same outline and pad.
        use geo::polygon;
        let mut area = polygon![(x: 138.60, y: 35.30), (x: 138.62, y: 35.30),
            (x: 138.62, y: 35.32), (x: 138.60, y: 35.32)];
        area.interiors_push(
            polygon![(x: 138.605, y: 35.305), (x: 138.606, y: 35.305), (x: 138.606, y: 35.306)]
                .exterior()
                .clone(),
        );
        let zone = polygon![(x: 138.61, y: 35.31), (x: 138.612, y: 35.31), (x: 138.611, y: 35.312)];
        let outline = MissionOutline {
            area: vec![area],
            no_fly: vec![zone],
        };
        let pad = [138.601, 35.301, 912.5];
        let (fence, rally) = protocol_fence_and_rally(&outline, Some(pad)).unwrap();
        let written = qgc_plan::write(&plan_of(Vec::new(), pad, &outline, vec![pad]));
        let read = qgc_plan::read_protocol_plan(&written).unwrap();
        assert_eq!((&fence, &rally), (&read.fence, &read.rally));
        // The area's 4 vertices as an inclusion, the hole's 3 and the zone's 3 as exclusions.
        let commands: Vec<u32> = fence.iter().map(|i| i.command).collect();
        assert_eq!(commands, [[5001; 4].as_slice(), &[5002; 6]].concat());
        assert_eq!(
            fence[4].params[0], 3.0,
            "each vertex carries its polygon's count"
        );
        assert_eq!(rally.len(), 1);
        assert_eq!(rally[0].params[4..], [35.301, 138.601, 912.5]);
        let (none, no_rally) = protocol_fence_and_rally(&MissionOutline::default(), None).unwrap();
        assert!(none.is_empty() && no_rally.is_empty());
    }

    #[test]
    fn qgc_files_are_numbered_per_uav() {
        assert_eq!(
            numbered(Path::new("out/m.plan"), 3),
            PathBuf::from("out/m-uav3.plan")
        );
        assert_eq!(numbered(Path::new("m"), 0), PathBuf::from("m-uav0"));
        assert_eq!("kml".parse::<ExportFormat>(), Ok(ExportFormat::Kml));
        assert!("gpx".parse::<ExportFormat>().is_err());
    }
}
