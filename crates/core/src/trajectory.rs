//! Flown trajectories: every UAV's position at every step, with its geographic position when the
//! terrain has one. Recorded from a simulator, written and read as CSV.

use crate::geometry::Point3;
use crate::sim::Env;
use std::fmt::Write as _;

/// One UAV at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    pub step: u64,
    pub time_s: f64,
    /// Local task-space metres (z in the task space's frame, lowest point 0 m).
    pub position_m: Point3,
    pub height_agl_m: f64,
    /// Longitude and latitude (degrees) and altitude above the DEM's datum (metres above the
    /// geoid for the Fuji DEM); None over generated terrain.
    pub geo: Option<GeoPoint>,
    pub battery_j: f64,
    pub active: bool,
    /// The fleet's coverage after this step.
    pub coverage: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoPoint {
    pub lon: f64,
    pub lat: f64,
    pub alt_amsl_m: f64,
}

/// Every UAV's track.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    pub tracks: Vec<Vec<TrackPoint>>,
}

#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    #[error("line {line}: {message}")]
    Csv { line: usize, message: String },
    #[error("the trajectory is empty")]
    Empty,
}

pub const CSV_HEADER: &str =
    "step,time_s,uav,x_m,y_m,z_m,height_agl_m,lon,lat,alt_amsl_m,battery_j,active,coverage";

impl Trajectory {
    /// A trajectory holding the simulator's current state as its first point.
    pub fn starting_at(env: &Env) -> Trajectory {
        let mut t = Trajectory::default();
        t.restart_at(env);
        t
    }

    /// Empties every track, keeping the memory each holds, and records the simulator's current
    /// state as the first point: the same as [`Trajectory::starting_at`], but a mission reset
    /// again and again (the app's Reset) writes into what its first run grew instead of
    /// growing every UAV's track anew, which left malloc's arenas fragmented (an hour's soak
    /// gained resident memory at each reset while the heap in use stayed flat).
    pub fn restart_at(&mut self, env: &Env) {
        for track in &mut self.tracks {
            track.clear();
        }
        // `record` fits the tracks to the fleet.
        self.record(env);
    }

    /// Appends every UAV's current state.
    pub fn record(&mut self, env: &Env) {
        let terrain = env.terrain();
        if self.tracks.len() != env.uav_count() {
            self.tracks.resize(env.uav_count(), Vec::new());
        }
        for (track, u) in self.tracks.iter_mut().zip(env.uavs()) {
            // None over generated terrain, which lies nowhere.
            let geo = terrain.georef.as_ref().map(|g| {
                let ll = g.lonlat_from_local(u.position_m.xy());
                GeoPoint {
                    lon: ll.x,
                    lat: ll.y,
                    alt_amsl_m: u.position_m.z + terrain.base_elevation_m,
                }
            });
            track.push(TrackPoint {
                step: env.step_index(),
                time_s: env.time_s(),
                position_m: u.position_m,
                height_agl_m: u.height_agl_m,
                geo,
                battery_j: u.battery_j,
                active: u.active,
                coverage: env.coverage(),
            });
        }
    }

    pub fn is_empty(&self) -> bool {
        self.tracks.iter().all(Vec::is_empty)
    }

    /// CSV, one row per UAV per step in step order.
    pub fn to_csv(&self) -> String {
        let mut text = format!("{CSV_HEADER}\n");
        let steps = self.tracks.iter().map(Vec::len).max().unwrap_or(0);
        for k in 0..steps {
            for (uav, track) in self.tracks.iter().enumerate() {
                let Some(p) = track.get(k) else { continue };
                let (x, y, z) = (p.position_m.x, p.position_m.y, p.position_m.z);
                let geo = match p.geo {
                    Some(g) => format!("{:.8},{:.8},{:.3}", g.lon, g.lat, g.alt_amsl_m),
                    None => ",,".into(),
                };
                let _ = writeln!(
                    text,
                    "{},{},{uav},{x:.3},{y:.3},{z:.3},{:.3},{geo},{:.1},{},{:.6}",
                    p.step, p.time_s, p.height_agl_m, p.battery_j, p.active as u8, p.coverage
                );
            }
        }
        text
    }

    /// Parses what [`Trajectory::to_csv`] writes.
    pub fn from_csv(text: &str) -> Result<Trajectory, TrajectoryError> {
        let mut lines = text.lines().enumerate();
        match lines.next() {
            Some((_, header)) if header.trim() == CSV_HEADER => {}
            _ => {
                return Err(TrajectoryError::Csv {
                    line: 1,
                    message: format!("expected the header {CSV_HEADER}"),
                });
            }
        }
        let mut t = Trajectory::default();
        for (i, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let line_no = i + 1;
            let bad = |message: String| TrajectoryError::Csv {
                line: line_no,
                message,
            };
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != 13 {
                return Err(bad(format!("expected 13 fields, found {}", fields.len())));
            }
            let number = |k: usize| -> Result<f64, TrajectoryError> {
                fields[k]
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        bad(format!("field {} ({:?}) is not a number", k + 1, fields[k]))
                    })
            };
            // Step numbers and UAV indices are whole numbers as written, never rounded.
            let whole = |k: usize, what: &str| -> Result<u64, TrajectoryError> {
                fields[k]
                    .trim()
                    .parse::<u64>()
                    .map_err(|_| bad(format!("field {} ({:?}) is not {what}", k + 1, fields[k])))
            };
            let step = whole(0, "a step number")?;
            let uav = whole(2, "a UAV index")?;
            if uav >= crate::scenario::MAX_UAVS as u64 {
                return Err(bad(format!(
                    "UAV {uav} is past the last index, {}",
                    crate::scenario::MAX_UAVS - 1
                )));
            }
            let geo = if fields[7].trim().is_empty() {
                None
            } else {
                Some(GeoPoint {
                    lon: number(7)?,
                    lat: number(8)?,
                    alt_amsl_m: number(9)?,
                })
            };
            let point = TrackPoint {
                step,
                time_s: number(1)?,
                position_m: Point3::new(number(3)?, number(4)?, number(5)?),
                height_agl_m: number(6)?,
                geo,
                battery_j: number(10)?,
                active: number(11)? != 0.0,
                coverage: number(12)?,
            };
            let uav = uav as usize;
            if t.tracks.len() <= uav {
                t.tracks.resize(uav + 1, Vec::new());
            }
            t.tracks[uav].push(point);
        }
        if t.is_empty() {
            return Err(TrajectoryError::Empty);
        }
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::{PlannerKind, fly};
    use crate::scenario::Scenario;
    use crate::sim::Mission;
    use std::path::Path;
    use std::sync::Arc;

    /// Two UAVs flown by the lawnmower to the end of a 30-s mission, every step recorded.
    fn two_uavs_flown_for_30_s() -> (Env, Trajectory) {
        let mut s = Scenario::default();
        s.fleet.uavs = 2;
        s.time.end_s = 30.0;
        let mut env = Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()));
        let mut t = Trajectory::starting_at(&env);
        fly(&mut env, PlannerKind::Lawnmower.pilot(0).as_mut(), |e| {
            t.record(e)
        });
        (env, t)
    }

    #[test]
    fn a_restarted_trajectory_is_a_fresh_start_in_the_memory_it_already_had() {
        let (mut env, mut t) = two_uavs_flown_for_30_s();
        let grown: Vec<usize> = t.tracks.iter().map(Vec::capacity).collect();
        env.reset(env.seed());
        t.restart_at(&env);
        assert_eq!(t, Trajectory::starting_at(&env));
        for (track, capacity) in t.tracks.iter().zip(grown) {
            assert_eq!(track.capacity(), capacity);
        }
    }

    #[test]
    fn csv_round_trips() {
        let (_, t) = two_uavs_flown_for_30_s();
        assert_eq!(t.tracks.len(), 2);
        assert_eq!(t.tracks[0].len(), 31);
        let back = Trajectory::from_csv(&t.to_csv()).unwrap();
        assert_eq!(back.tracks.len(), 2);
        for (a, b) in back.tracks.iter().flatten().zip(t.tracks.iter().flatten()) {
            assert_eq!(a.step, b.step);
            assert!((a.position_m.x - b.position_m.x).abs() < 1e-3);
            let (ga, gb) = (a.geo.unwrap(), b.geo.unwrap());
            assert!((ga.lon - gb.lon).abs() < 1e-7 && (ga.alt_amsl_m - gb.alt_amsl_m).abs() < 1e-3);
        }
    }

    #[test]
    fn bad_csv_names_the_line() {
        let err = Trajectory::from_csv("x,y\n").unwrap_err().to_string();
        assert!(err.contains("line 1"), "{err}");
        let text = format!("{CSV_HEADER}\n0,0,0,1,2,3,4,,,,5,1,0\n1,1,0,1,two,3,4,,,,5,1,0\n");
        let err = Trajectory::from_csv(&text).unwrap_err().to_string();
        assert!(err.contains("line 3") && err.contains("two"), "{err}");
        assert!(matches!(
            Trajectory::from_csv(&format!("{CSV_HEADER}\n")),
            Err(TrajectoryError::Empty)
        ));
    }

    #[test]
    fn uav_indices_past_the_fleet_and_steps_that_are_not_whole_are_refused() {
        let last = crate::scenario::MAX_UAVS - 1;
        let row =
            |step: &str, uav: &str| format!("{CSV_HEADER}\n{step},0,{uav},1,2,3,4,,,,5,1,0\n");
        assert!(Trajectory::from_csv(&row("0", &last.to_string())).is_ok());
        for (step, uav) in [
            ("0", (last + 1).to_string()),
            ("-1", "0".to_string()),
            ("2.5", "0".to_string()),
            ("0", "1.0".to_string()),
        ] {
            let err = Trajectory::from_csv(&row(step, &uav))
                .unwrap_err()
                .to_string();
            assert!(err.contains("line 2"), "step {step}, uav {uav}: {err}");
        }
    }
}
