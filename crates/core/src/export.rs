//! Mission export for real ground stations: QGroundControl `.plan` files (one per UAV) and KML.
//!
//! Each UAV's flown track is thinned to waypoints with the Ramer-Douglas-Peucker rule in local
//! metres (every waypoint is a point that was flown, and no flown point lies further than the
//! tolerance from the path through them), and written with absolute altitudes: metres above the
//! DEM's datum, which for the Fuji DEM is the geoid (AMSL).

use crate::geometry::{Point3, distance};
use crate::trajectory::{GeoPoint, TrackPoint, Trajectory};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Largest distance a flown point may be from the exported path, metres.
pub const WAYPOINT_TOLERANCE_M: f64 = 1.0;
/// MAV_CMD_NAV_WAYPOINT.
const MAV_CMD_NAV_WAYPOINT: u32 = 16;
/// MAV_FRAME_GLOBAL: altitude above mean sea level.
const MAV_FRAME_GLOBAL: u32 = 0;
/// QGroundControl's AltitudeModeAbsolute.
const QGC_ALTITUDE_ABSOLUTE: u32 = 2;
/// QGroundControl's firmware and vehicle codes: PX4, multirotor.
const QGC_FIRMWARE_PX4: u32 = 12;
const QGC_VEHICLE_QUADROTOR: u32 = 2;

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
}

/// The files a format writes for a trajectory, named after `out`: a `.plan` per UAV
/// (`out` itself for a single UAV, else `out` with `-uavN` before its extension), or one KML.
pub fn render(
    trajectory: &Trajectory,
    format: ExportFormat,
    out: &Path,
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
            let single = waypoints.len() == 1;
            waypoints
                .iter()
                .map(|(uav, w)| ExportedFile {
                    path: if single {
                        out.to_path_buf()
                    } else {
                        numbered(out, *uav)
                    },
                    contents: qgc_plan(w),
                })
                .collect()
        }
        ExportFormat::Kml => vec![ExportedFile {
            path: out.to_path_buf(),
            contents: kml(&waypoints),
        }],
    })
}

/// Renders and writes the files, each atomically; returns their paths.
pub fn export(
    trajectory: &Trajectory,
    format: ExportFormat,
    out: &Path,
) -> Result<Vec<PathBuf>, ExportError> {
    let files = render(trajectory, format, out)?;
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

/// A QGroundControl Plan file (format version 1, mission version 2) flying the waypoints at
/// absolute altitude, with the first point's ground as the planned home.
fn qgc_plan(waypoints: &[(TrackPoint, GeoPoint)]) -> String {
    let items: Vec<serde_json::Value> = waypoints
        .iter()
        .enumerate()
        .map(|(k, (_, g))| {
            json!({
                "AMSLAltAboveTerrain": null,
                "Altitude": g.alt_amsl_m,
                "AltitudeMode": QGC_ALTITUDE_ABSOLUTE,
                "autoContinue": true,
                "command": MAV_CMD_NAV_WAYPOINT,
                "doJumpId": k + 1,
                "frame": MAV_FRAME_GLOBAL,
                "params": [0, 0, 0, null, g.lat, g.lon, g.alt_amsl_m],
                "type": "SimpleItem",
            })
        })
        .collect();
    let (first, home) = waypoints[0];
    let plan = json!({
        "fileType": "Plan",
        "geoFence": { "circles": [], "polygons": [], "version": 2 },
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 10,
            "firmwareType": QGC_FIRMWARE_PX4,
            "globalPlanAltitudeMode": QGC_ALTITUDE_ABSOLUTE,
            "hoverSpeed": 5,
            "items": items,
            "plannedHomePosition": [home.lat, home.lon, home.alt_amsl_m - first.height_agl_m],
            "vehicleType": QGC_VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": { "points": [], "version": 2 },
        "version": 1,
    });
    // A JSON value always serialises.
    serde_json::to_string_pretty(&plan).unwrap_or_default()
}

/// KML with one absolute-altitude LineString per UAV.
fn kml(tracks: &[(usize, Vec<(TrackPoint, GeoPoint)>)]) -> String {
    const COLOURS: [&str; 8] = [
        "ff3c14dc", "ff00a5ff", "ff32cd32", "ffff901e", "ffd355ba", "ff00d7ff", "ffd0e040",
        "ff8b008b",
    ];
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n  <name>terrasweep mission</name>\n",
    );
    for (uav, _) in tracks {
        let _ = writeln!(
            s,
            "  <Style id=\"uav{uav}\"><LineStyle><color>{}</color><width>3</width></LineStyle></Style>",
            COLOURS[uav % COLOURS.len()]
        );
    }
    for (uav, points) in tracks {
        let _ = write!(
            s,
            "  <Placemark>\n    <name>UAV {uav}</name>\n    <styleUrl>#uav{uav}</styleUrl>\n    <LineString>\n      <altitudeMode>absolute</altitudeMode>\n      <coordinates>\n"
        );
        for (_, g) in points {
            let _ = writeln!(s, "        {:.8},{:.8},{:.2}", g.lon, g.lat, g.alt_amsl_m);
        }
        s.push_str("      </coordinates>\n    </LineString>\n  </Placemark>\n");
    }
    s.push_str("</Document>\n</kml>\n");
    s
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
