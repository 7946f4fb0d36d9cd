//! The files a survey writes into its folder, each atomically: `photos.csv` (every photo
//! taken), one QGroundControl `.plan` and one DJI `.kmz` per UAV and sortie
//! (`survey-uavU-sortieK`), `survey.kml` (the lines and every footprint), `coverage.tif` (per
//! cell of the area: photos that see it, best GSD in cm) and `report.json`.
//!
//! A plan's mission: a takeoff from the pad (where there is one), the cruise speed, every
//! waypoint of the route at its absolute altitude (MAV_FRAME_GLOBAL: the DEM's datum),
//! MAV_CMD_DO_CHANGE_SPEED where a leg is flown slower (a climb the vertical limit allows only
//! slowly; in steps of 0.5 m/s, rounded down) and back, the camera by distance (MAV_CMD_DO_SET_CAM_TRIGG_DIST with the pass's
//! spacing at its first photo, taking one there, and 0 at its last, taking that one) or per photo
//! (`[survey] trigger = "photo"`: a waypoint and MAV_CMD_IMAGE_START_CAPTURE at each), and a
//! return to launch. Its geofence keeps the task space (inclusion) and the no-fly zones
//! (exclusions); its rally point is the pad.

use crate::formats::kml::{self, KmlFootprint, KmlTrack};
use crate::formats::photos_csv::{self, PhotoRow};
use crate::formats::qgc_plan::{
    self, MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_DO_SET_CAM_TRIGG_DIST, MAV_CMD_IMAGE_START_CAPTURE,
    MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_TAKEOFF, Plan, PlanItem,
};
use crate::formats::wpml::{self, PhotoRun, Wayline, WaylinePoint};
use crate::geometry::{Point2, Point3};
use crate::scenario::CameraTrigger;
use crate::sim::Mission;
use crate::survey::camera::Camera;
use crate::survey::fly::Flight;
use crate::survey::route::{Mark, Sortie};
use crate::survey::verify::Verification;
use crate::survey::{SurveyError, SurveyPlan};
use crate::terrain::Georef;
use crate::terrain::geotiff::{self, Bands};
use std::path::{Path, PathBuf};

/// No data in coverage.tif: cells outside the area (both bands) and cells no photo sees (the
/// GSD band).
pub const NODATA: f32 = -9999.0;

/// Speeds are written in steps of this, rounded down (a leg flown no faster than planned),
/// m/s: a plan changes its speed only where a climb needs a step slower or allows one faster.
const SPEED_STEP_MPS: f64 = 0.5;

/// The speed written for a leg planned at `v`: a whole number of steps, rounded down, at most
/// the cruise speed.
fn written_speed(v: f64, cruise_mps: f64) -> f64 {
    if v >= cruise_mps - 1e-9 {
        cruise_mps
    } else {
        ((v / SPEED_STEP_MPS).floor() * SPEED_STEP_MPS).max(SPEED_STEP_MPS)
    }
}

/// One file to write: its name in the folder and its bytes.
pub struct OutFile {
    pub name: String,
    pub bytes: Vec<u8>,
}

/// Where the survey lies on Earth: its local frame's place and datum.
struct Placed<'a> {
    georef: &'a Georef,
    base_m: f64,
}

impl Placed<'_> {
    fn lon_lat_alt(&self, p: Point3) -> [f64; 3] {
        let ll = self.georef.lonlat_from_local(p.xy());
        [ll.x, ll.y, p.z + self.base_m]
    }
}

fn placed(mission: &Mission) -> Result<Placed<'_>, SurveyError> {
    Ok(Placed {
        georef: mission.terrain.georef_for("a survey's plans and photos")?,
        base_m: mission.terrain.base_elevation_m,
    })
}

/// Seconds from the mission's start at which each sortie's route starts (after its climb),
/// by the plan's own timing.
fn sortie_starts_s(mission: &Mission, sorties: &[Sortie]) -> Vec<f64> {
    let f = &mission.scenario.flight;
    let climb_s = f.band().mid_m() / f.max_speed_vertical_mps;
    let mut t = 0.0;
    let mut out = Vec::new();
    for s in sorties {
        if s.pad_m.is_some() {
            t += climb_s;
        }
        out.push(t);
        t += s.duration_s();
        if s.pad_m.is_some() {
            t += s.landing_m / f.max_speed_vertical_mps + mission.scenario.fleet.swap_s;
        }
    }
    out
}

/// photos.csv: the flight's photos where it was flown, else the plan's at their planned
/// times.
pub fn photo_rows(
    mission: &Mission,
    plan: &SurveyPlan,
    flight: Option<&Flight>,
) -> Result<Vec<PhotoRow>, SurveyError> {
    let at = placed(mission)?;
    let row = |uav: usize, sortie: u32, time_s: f64, pose: &crate::survey::pose::Pose| {
        let [lon, lat, alt_amsl_m] = at.lon_lat_alt(pose.position_m);
        PhotoRow {
            uav,
            sortie,
            time_s,
            lon,
            lat,
            alt_amsl_m,
            yaw_deg: pose.yaw_deg.rem_euclid(360.0),
            pitch_deg: pose.pitch_deg,
        }
    };
    Ok(match flight {
        Some(f) => f
            .photos
            .iter()
            .map(|p| row(p.uav, p.sortie, p.time_s, &p.pose))
            .collect(),
        None => {
            let mut rows = Vec::new();
            for r in &plan.routes {
                let starts = sortie_starts_s(mission, &r.sorties);
                for (k, s) in r.sorties.iter().enumerate() {
                    for p in &s.photos {
                        rows.push(row(r.uav, k as u32 + 1, starts[k] + p.time_s, &p.pose));
                    }
                }
            }
            rows.sort_by(|a, b| a.time_s.total_cmp(&b.time_s).then(a.uav.cmp(&b.uav)));
            rows
        }
    })
}

/// A leg's horizontal speed (None for a vertical leg).
fn leg_speed(
    a: &crate::survey::route::RoutePoint,
    b: &crate::survey::route::RoutePoint,
) -> Option<f64> {
    let len = (b.position_m.xy() - a.position_m.xy()).norm();
    let dt = b.time_s - a.time_s;
    (len > 0.01 && dt > 0.0).then(|| len / dt)
}

/// What is flown of a sortie, in order: its waypoints, and (per photo) a waypoint at each
/// photo.
enum Step {
    Point(usize),
    Photo(usize),
}

fn steps(s: &Sortie, per_photo: bool) -> Vec<Step> {
    let mut out = Vec::new();
    let mut photos = s.photos.iter().enumerate().peekable();
    for (i, p) in s.points.iter().enumerate() {
        if per_photo {
            while let Some((k, _)) = photos.next_if(|(_, q)| q.time_s < p.time_s - 1e-6) {
                out.push(Step::Photo(k));
            }
        }
        out.push(Step::Point(i));
        if per_photo {
            while let Some((k, _)) = photos.next_if(|(_, q)| (q.time_s - p.time_s).abs() <= 1e-6) {
                out.push(Step::Photo(k));
            }
        }
    }
    if per_photo {
        out.extend(photos.map(|(k, _)| Step::Photo(k)));
    }
    out
}

/// The `.plan` of one sortie.
fn qgc_sortie(
    mission: &Mission,
    at: &Placed,
    s: &Sortie,
    trigger: CameraTrigger,
    cruise_mps: f64,
) -> String {
    let per_photo = trigger == CameraTrigger::Photo;
    let mut items: Vec<PlanItem> = Vec::new();
    let first = s
        .points
        .first()
        .map(|p| p.position_m)
        .unwrap_or(Point3::origin());
    let home_xy: Point2 = s.pad_m.unwrap_or(first.xy());
    let ground = mission.terrain.elevation_m(home_xy.x, home_xy.y);
    let [hlon, hlat, halt] = at.lon_lat_alt(Point3::new(home_xy.x, home_xy.y, ground));
    if s.pad_m.is_some() {
        let [_, _, alt] = at.lon_lat_alt(first);
        items.push(PlanItem {
            command: MAV_CMD_NAV_TAKEOFF,
            ..PlanItem::waypoint(hlon, hlat, alt)
        });
    }
    let speed_item = |v: f64| PlanItem::command(MAV_CMD_DO_CHANGE_SPEED, [1.0, v, -1.0, 0.0]);
    let mut speed = cruise_mps;
    items.push(speed_item(speed));
    let waypoint = |p: Point3| {
        let [lon, lat, alt] = at.lon_lat_alt(p);
        PlanItem::waypoint(lon, lat, alt)
    };
    for step in steps(s, per_photo) {
        match step {
            Step::Photo(k) => {
                items.push(waypoint(s.photos[k].pose.position_m));
                items.push(PlanItem::command(
                    MAV_CMD_IMAGE_START_CAPTURE,
                    [0.0, 0.0, 1.0, 0.0],
                ));
            }
            Step::Point(i) => {
                let p = &s.points[i];
                if !(i == 0 && s.pad_m.is_some()) {
                    items.push(waypoint(p.position_m));
                }
                if !per_photo {
                    match p.mark {
                        Mark::Camera { spacing_m, .. } => items.push(PlanItem::command(
                            MAV_CMD_DO_SET_CAM_TRIGG_DIST,
                            [spacing_m, 0.0, 1.0, 0.0],
                        )),
                        // Stopped, with the pass's last photo taken here (the distance
                        // trigger may not have reached it as the waypoint is accepted).
                        Mark::CameraOff { .. } => items.push(PlanItem::command(
                            MAV_CMD_DO_SET_CAM_TRIGG_DIST,
                            [0.0, 0.0, 1.0, 0.0],
                        )),
                        Mark::Waypoint => {}
                    }
                }
                if let Some(v) = s.points.get(i + 1).and_then(|q| leg_speed(p, q)) {
                    let v = written_speed(v, cruise_mps);
                    if (v - speed).abs() > 1e-9 {
                        speed = v;
                        items.push(speed_item(v));
                    }
                }
            }
        }
    }
    if s.pad_m.is_some() {
        items.push(PlanItem::command(MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 4]));
    }
    let size = mission.terrain.size_m;
    let square: Vec<geo::Coord<f64>> = [
        (0.0, 0.0),
        (size, 0.0),
        (size, size),
        (0.0, size),
        (0.0, 0.0),
    ]
    .iter()
    .map(|&(x, y)| {
        let ll = at.georef.lonlat_from_local(Point2::new(x, y));
        geo::coord! { x: ll.x, y: ll.y }
    })
    .collect();
    qgc_plan::write(&Plan {
        items,
        home: [hlon, hlat, halt],
        inclusion: vec![geo::Polygon::new(geo::LineString::new(square), vec![])],
        exclusion: mission.area.no_fly_lonlat(),
        rally: if s.pad_m.is_some() {
            vec![[hlon, hlat, halt]]
        } else {
            Vec::new()
        },
    })
}

/// The `.kmz` of one sortie.
fn wpml_sortie(
    mission: &Mission,
    at: &Placed,
    s: &Sortie,
    trigger: CameraTrigger,
    camera: &Camera,
    cruise_mps: f64,
) -> Result<Vec<u8>, SurveyError> {
    let per_photo = trigger == CameraTrigger::Photo;
    let first = s
        .points
        .first()
        .map(|p| p.position_m)
        .unwrap_or(Point3::origin());
    let home_xy = s.pad_m.unwrap_or(first.xy());
    let ground = mission.terrain.elevation_m(home_xy.x, home_xy.y);
    let takeoff = at.lon_lat_alt(Point3::new(home_xy.x, home_xy.y, ground));
    let mut points: Vec<WaylinePoint> = Vec::new();
    let mut runs = Vec::new();
    let mut open: Option<(usize, f64)> = None;
    let mut times = Vec::new();
    for step in steps(s, per_photo) {
        let (p, t, photo) = match step {
            Step::Photo(k) => (s.photos[k].pose.position_m, s.photos[k].time_s, true),
            Step::Point(i) => (s.points[i].position_m, s.points[i].time_s, false),
        };
        let [lon, lat, alt_amsl_m] = at.lon_lat_alt(p);
        let index = points.len();
        points.push(WaylinePoint {
            lon,
            lat,
            alt_amsl_m,
            speed_mps: cruise_mps,
            photo,
        });
        times.push((p, t));
        if let (Step::Point(i), false) = (&step, per_photo) {
            match s.points[*i].mark {
                Mark::Camera { spacing_m, .. } => {
                    if let Some((from, spacing_m)) = open.take() {
                        runs.push(PhotoRun {
                            from,
                            to: index,
                            spacing_m,
                        });
                    }
                    if spacing_m > 0.0 {
                        open = Some((index, spacing_m));
                    } else if let Some(last) = points.last_mut() {
                        last.photo = true;
                    }
                }
                Mark::CameraOff { .. } => {
                    if let Some((from, spacing_m)) = open.take() {
                        runs.push(PhotoRun {
                            from,
                            to: index,
                            spacing_m,
                        });
                    }
                }
                Mark::Waypoint => {}
            }
        }
    }
    // Each point's speed is the speed to the next one.
    for k in 0..points.len().saturating_sub(1) {
        let ((a, ta), (b, tb)) = (times[k], times[k + 1]);
        let len = (b.xy() - a.xy()).norm();
        if len > 0.01 && tb > ta {
            points[k].speed_mps = len / (tb - ta);
        }
    }
    wpml::write_kmz(&Wayline {
        takeoff,
        speed_mps: cruise_mps,
        gimbal_pitch_deg: camera.gimbal_pitch_deg,
        go_home: s.pad_m.is_some(),
        points,
        runs,
    })
    .map_err(SurveyError::Plan)
}

/// survey.kml: the area, the zones, every sortie's route and every photo's footprint.
fn survey_kml(
    mission: &Mission,
    at: &Placed,
    plan: &SurveyPlan,
    flight: Option<&Flight>,
    camera: &Camera,
) -> String {
    let tracks: Vec<KmlTrack> = plan
        .routes
        .iter()
        .flat_map(|r| {
            r.sorties.iter().map(move |s| KmlTrack {
                uav: r.uav,
                points: s
                    .points
                    .iter()
                    .map(|p| at.lon_lat_alt(p.position_m))
                    .collect(),
            })
        })
        .collect();
    let poses: Vec<(usize, crate::survey::pose::Pose)> = match flight {
        Some(f) => f.photos.iter().map(|p| (p.uav, p.pose)).collect(),
        None => plan
            .routes
            .iter()
            .flat_map(|r| {
                r.sorties
                    .iter()
                    .flat_map(move |s| s.photos.iter().map(move |p| (r.uav, p.pose)))
            })
            .collect(),
    };
    let footprints: Vec<KmlFootprint> = poses
        .iter()
        .filter_map(|(uav, pose)| {
            let corners = pose.footprint(camera, &mission.terrain)?;
            Some(KmlFootprint {
                uav: *uav,
                corners: corners.map(|c| at.lon_lat_alt(c)),
            })
        })
        .collect();
    kml::write_survey(
        &mission.area.area_lonlat(),
        &mission.area.no_fly_lonlat(),
        &tracks,
        &footprints,
    )
}

/// coverage.tif: band 1 the photos that see each cell, band 2 its best GSD in cm.
pub fn coverage_tif(v: &Verification) -> Vec<u8> {
    let g = &v.grid;
    let count: Vec<f32> = (0..g.len())
        .map(|c| {
            if g.is_surveyed(c) {
                v.coverage.count[c] as f32
            } else {
                NODATA
            }
        })
        .collect();
    let gsd: Vec<f32> = (0..g.len())
        .map(|c| {
            let best = v.coverage.best_gsd_cm[c];
            if g.is_surveyed(c) && best.is_finite() {
                best
            } else {
                NODATA
            }
        })
        .collect();
    let epsg = g
        .crs
        .as_ref()
        .and_then(|c| Some((u16::try_from(c.epsg()?).ok()?, c.is_geographic())));
    geotiff::write_geotiff(&Bands {
        width: g.width,
        height: g.height,
        bands: &[&count, &gsd],
        names: &["overlap_count", "best_gsd_cm"],
        top_left: [g.top_left.x, g.top_left.y],
        pixel: [g.step.x, g.step.y],
        epsg,
        nodata: NODATA,
    })
}

/// Every file of a survey: of `plan` (the one flown, `flight`, where it was), verified by
/// `verification`, with `report_json`.
pub fn files(
    mission: &Mission,
    camera: &Camera,
    plan: &SurveyPlan,
    flight: Option<&Flight>,
    verification: &Verification,
    report_json: &str,
) -> Result<Vec<OutFile>, SurveyError> {
    let at = placed(mission)?;
    let s = &mission.scenario;
    let trigger = s.survey.trigger;
    let cruise = s.flight.max_speed_horizontal_mps;
    let mut out = vec![OutFile {
        name: "photos.csv".into(),
        bytes: photos_csv::write(&photo_rows(mission, plan, flight)?).into_bytes(),
    }];
    for r in &plan.routes {
        for (k, sortie) in r.sorties.iter().enumerate() {
            let stem = format!("survey-uav{}-sortie{}", r.uav, k + 1);
            out.push(OutFile {
                name: format!("{stem}.plan"),
                bytes: qgc_sortie(mission, &at, sortie, trigger, cruise).into_bytes(),
            });
            out.push(OutFile {
                name: format!("{stem}.kmz"),
                bytes: wpml_sortie(mission, &at, sortie, trigger, camera, cruise)?,
            });
        }
    }
    out.push(OutFile {
        name: "survey.kml".into(),
        bytes: survey_kml(mission, &at, plan, flight, camera).into_bytes(),
    });
    out.push(OutFile {
        name: "coverage.tif".into(),
        bytes: coverage_tif(verification),
    });
    out.push(OutFile {
        name: "report.json".into(),
        bytes: report_json.as_bytes().to_vec(),
    });
    Ok(out)
}

/// Writes the files into `dir` (made if missing), each atomically; returns their paths.
pub fn write(dir: &Path, files: &[OutFile]) -> Result<Vec<PathBuf>, SurveyError> {
    std::fs::create_dir_all(dir).map_err(|source| SurveyError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut paths = Vec::new();
    for f in files {
        let path = dir.join(&f.name);
        crate::io::write_atomically(&path, &f.bytes).map_err(|source| SurveyError::Write {
            path: path.clone(),
            source,
        })?;
        paths.push(path);
    }
    Ok(paths)
}
