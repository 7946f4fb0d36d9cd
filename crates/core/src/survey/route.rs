//! A UAV's route through its share of the passes: the way out from its takeoff pad (or its
//! start in the air), each pass (or part of one) flown one way or the other with the camera
//! on, the turns and the ways round the no-fly zones between them, and the way home; timed
//! leg by leg, and cut into sorties where the battery needs its swap.
//!
//! Heights everywhere come from [`profile`]: the tolerance window on the passes, the flight
//! band on turns and transits (turns at the survey's height, transits at the UAV's own
//! height in the band, as `sim::sortie` flies returns, so UAVs on the same way pass above
//! each other). Every leg is flown at its pass's speed or the cruise speed, slower where its
//! climb would ask more than the vertical speed limit.
//!
//! A sortie ends where the simulator's own rule (`sim::sortie::Home::is_due`, with 2 % of the
//! battery to spare) would call the UAV home anywhere along it or its way home: at a photo,
//! the rest of the pass left for the next sortie.

use crate::area::Airspace;
use crate::geometry::{Point2, Point3, Vector3};
use crate::scenario::FlightBand;
use crate::sim::Mission;
use crate::sim::energy::EnergyModel;
use crate::sim::sortie::{self, Home, Limits};
use crate::survey::Context;
use crate::survey::lines::Pass;
use crate::survey::pose::Pose;
use crate::survey::profile::{self, Window};
use crate::survey::targets::BAND_MARGIN_M;

/// The share of the battery a sortie keeps beyond what the simulator's return rule asks.
const SPARE_SHARE: f64 = 0.02;

/// What a route point is, beyond a waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    Waypoint,
    /// A photo here, and from here one every `spacing_m` (horizontally; 0: this one only):
    /// a pass's first photo, or where its spacing changes.
    Camera {
        pass: usize,
        spacing_m: f64,
    },
    /// A pass's last photo: the camera stops (taking this one).
    CameraOff {
        pass: usize,
    },
}

/// A waypoint of a sortie and when the UAV is there (seconds from the sortie's start: the end
/// of its climb, or where a replanned route starts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoutePoint {
    pub position_m: Point3,
    pub time_s: f64,
    pub mark: Mark,
}

/// A photo the plan takes, and when.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedPhoto {
    pub pose: Pose,
    pub time_s: f64,
    pub pass: usize,
    /// Its index along its pass (from the pass's start).
    pub index: usize,
}

/// Photos `from..to` of a pass, flown backwards (from its end) when `reversed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PassPart {
    pub pass: usize,
    pub from: usize,
    pub to: usize,
    pub reversed: bool,
}

impl PassPart {
    pub fn whole(pass: &Pass, index: usize, reversed: bool) -> PassPart {
        PassPart {
            pass: index,
            from: 0,
            to: pass.photos(),
            reversed,
        }
    }

    pub fn photos(&self) -> usize {
        self.to - self.from
    }

    /// The photo indices in the order they are flown.
    pub fn order(&self) -> Vec<usize> {
        if self.reversed {
            (self.from..self.to).rev().collect()
        } else {
            (self.from..self.to).collect()
        }
    }

    /// The first `k` photos flown, and the rest.
    pub fn split(&self, k: usize) -> (PassPart, PassPart) {
        if self.reversed {
            let cut = self.to - k;
            (
                PassPart { from: cut, ..*self },
                PassPart { to: cut, ..*self },
            )
        } else {
            let cut = self.from + k;
            (
                PassPart { to: cut, ..*self },
                PassPart { from: cut, ..*self },
            )
        }
    }
}

/// One flight: from its start (the pad's top of climb, or where the UAV is) to its end (over
/// the pad, or the last photo without a takeoff site).
#[derive(Debug, Clone, PartialEq)]
pub struct Sortie {
    pub points: Vec<RoutePoint>,
    pub photos: Vec<PlannedPhoto>,
    pub parts: Vec<PassPart>,
    /// The pad it takes off from and lands on.
    pub pad_m: Option<Point2>,
    /// Energy its route takes (the climb and the landing not counted), joules.
    pub energy_j: f64,
    /// How high above its pad it ends (its landing's height; 0 without a pad).
    pub landing_m: f64,
}

impl Sortie {
    pub fn duration_s(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.time_s)
    }

    /// Where the route is at `t_s` (held at its ends).
    pub fn at(&self, t_s: f64) -> Point3 {
        let p = &self.points;
        if p.is_empty() {
            return Point3::origin();
        }
        let k = p.partition_point(|q| q.time_s <= t_s);
        if k == 0 {
            return p[0].position_m;
        }
        if k >= p.len() {
            return p[p.len() - 1].position_m;
        }
        let (a, b) = (p[k - 1], p[k]);
        let f = (t_s - a.time_s) / (b.time_s - a.time_s).max(1e-12);
        a.position_m + (b.position_m - a.position_m) * f
    }
}

/// Every sortie of one UAV.
#[derive(Debug, Clone, PartialEq)]
pub struct UavRoute {
    pub uav: usize,
    pub sorties: Vec<Sortie>,
}

/// The planned makespan of `routes` (the last UAV's [`UavRoute::planned_s`]), 0 for none.
pub fn makespan_s(routes: &[UavRoute], scenario: &crate::scenario::Scenario) -> f64 {
    let f = &scenario.flight;
    routes
        .iter()
        .map(|r| r.planned_s(f.band(), f.max_speed_vertical_mps, scenario.fleet.swap_s))
        .fold(0.0, f64::max)
}

impl UavRoute {
    /// Seconds from takeoff to the last landing (or the last photo), climbs, landings and
    /// swaps included, as planned.
    pub fn planned_s(&self, band: FlightBand, vertical_mps: f64, swap_s: f64) -> f64 {
        let mut t = 0.0;
        for (k, s) in self.sorties.iter().enumerate() {
            if s.pad_m.is_some() {
                t += band.mid_m() / vertical_mps + s.landing_m / vertical_mps;
                if k + 1 < self.sorties.len() {
                    t += swap_s;
                }
            }
            t += s.duration_s();
        }
        t
    }

    pub fn waypoint_count(&self) -> usize {
        self.sorties.iter().map(|s| s.points.len()).sum()
    }
}

/// Builds a UAV's sorties.
pub struct Builder<'a> {
    ctx: &'a Context<'a>,
    passes: &'a [Pass],
    airspace: &'a Airspace,
    energy: EnergyModel,
    limits: Limits,
    battery_j: f64,
    reserve_j: f64,
    pad_m: Option<Point2>,
    /// Its height above the ground on transits.
    transit_agl_m: f64,
    /// The flat way: every turn and transit at this one altitude (elevation), straight.
    altitude_m: Option<f64>,
}

/// A sortie as it grows: its points, photos, parts and the energy used at each point.
#[derive(Clone)]
struct Growing {
    points: Vec<RoutePoint>,
    used_j: Vec<f64>,
    photos: Vec<PlannedPhoto>,
    parts: Vec<PassPart>,
    battery_j: f64,
    /// Points before this one were checked against the return rule already.
    checked: usize,
}

impl<'a> Builder<'a> {
    pub fn new(
        mission: &'a Mission,
        ctx: &'a Context<'a>,
        passes: &'a [Pass],
        uav: usize,
    ) -> Builder<'a> {
        let s = &mission.scenario;
        Builder {
            ctx,
            passes,
            airspace: &mission.area.airspace,
            energy: EnergyModel::new(&s.energy, &s.comm),
            limits: Limits {
                band: s.flight.band(),
                horizontal_mps: s.flight.max_speed_horizontal_mps,
                vertical_mps: s.flight.max_speed_vertical_mps,
                step_s: s.time.step_s,
            },
            battery_j: s.energy.battery_j,
            reserve_j: s.fleet.battery_reserve * s.energy.battery_j,
            pad_m: mission.pads_m.get(uav).copied(),
            transit_agl_m: sortie::return_height_m(
                s.flight.band(),
                s.reward.collision_distance_m,
                uav,
            ),
            altitude_m: None,
        }
    }

    /// The same builder for the flat way: turns and transits at one altitude, as the usual
    /// tools fly a survey.
    pub fn at_altitude(self, altitude_m: f64) -> Builder<'a> {
        Builder {
            altitude_m: Some(altitude_m),
            ..self
        }
    }

    /// Where a sortie from the pad starts: over it at mid-band, where the simulator's climb
    /// ends.
    pub fn pad_start(&self) -> Option<Point3> {
        let pad = self.pad_m?;
        let g = self.ctx.terrain.elevation_m(pad.x, pad.y);
        Some(Point3::new(pad.x, pad.y, g + self.limits.band.mid_m()))
    }

    /// The sorties that fly `parts` in order from `start` (the UAV in the air with
    /// `battery_j` left).
    pub fn build(&self, start: Point3, battery_j: f64, parts: &[PassPart]) -> Vec<Sortie> {
        let mut sorties = Vec::new();
        let mut queue: std::collections::VecDeque<PassPart> = parts.iter().copied().collect();
        let mut current = self.begin(start, battery_j);
        while let Some(part) = queue.pop_front() {
            if part.photos() == 0 {
                continue;
            }
            let Some(pad_start) = self.pad_start() else {
                self.append(&mut current, part, self.ctx.window.target_m);
                continue;
            };
            let mut trial = current.clone();
            self.append(&mut trial, part, self.ctx.window.target_m);
            if self.fits(&trial) {
                trial.checked = trial.points.len();
                current = trial;
                continue;
            }
            // The largest first stretch of the pass that still fits.
            let (mut lo, mut hi) = (0usize, part.photos());
            while lo + 1 < hi {
                let mid = (lo + hi) / 2;
                let mut t = current.clone();
                self.append(&mut t, part.split(mid).0, self.ctx.window.target_m);
                if self.fits(&t) { lo = mid } else { hi = mid }
            }
            let nothing_yet = current.parts.is_empty();
            if lo == 0 && !nothing_yet {
                // Not one more photo: home, and the pass from the next sortie.
                sorties.push(self.finish(current));
                current = self.begin(pad_start, self.battery_j);
                queue.push_front(part);
                continue;
            }
            // A fresh battery cannot fly one photo of it (and the way there and back): fly it
            // anyway, one photo at a time, so the plan moves on (the simulator calls the UAV
            // home when it must).
            let k = lo.max(1);
            let (first, rest) = part.split(k);
            self.append(&mut current, first, self.ctx.window.target_m);
            if rest.photos() > 0 {
                queue.push_front(rest);
            }
            sorties.push(self.finish(current));
            current = self.begin(pad_start, self.battery_j);
        }
        if !current.parts.is_empty() || sorties.is_empty() {
            sorties.push(self.finish(current));
        }
        sorties
    }

    fn begin(&self, start: Point3, battery_j: f64) -> Growing {
        Growing {
            points: vec![RoutePoint {
                position_m: start,
                time_s: 0.0,
                mark: Mark::Waypoint,
            }],
            used_j: vec![0.0],
            photos: Vec::new(),
            parts: Vec::new(),
            battery_j,
            checked: 0,
        }
    }

    /// The sortie closed: home to its pad, when it has one.
    fn finish(&self, mut g: Growing) -> Sortie {
        let mut landing_m = 0.0;
        if let Some(pad) = self.pad_m {
            landing_m = self.transit_agl_m;
            let ground = self.ctx.terrain.elevation_m(pad.x, pad.y);
            let home = Point3::new(pad.x, pad.y, ground + self.transit_agl_m);
            self.go_to(&mut g, home, self.transit_agl_m);
        }
        Sortie {
            energy_j: g.used_j.last().copied().unwrap_or(0.0),
            points: g.points,
            photos: g.photos,
            parts: g.parts,
            pad_m: self.pad_m,
            landing_m,
        }
    }

    /// Whether a sortie grown so far, and its way home from its end, keep clear of the
    /// simulator's return rule at every point (with the spare share) and land above the
    /// reserve.
    fn fits(&self, g: &Growing) -> bool {
        let Some(pad) = self.pad_m else {
            return true;
        };
        let mut t = g.clone();
        let ground = self.ctx.terrain.elevation_m(pad.x, pad.y);
        self.go_to(
            &mut t,
            Point3::new(pad.x, pad.y, ground + self.transit_agl_m),
            self.transit_agl_m,
        );
        let home = Home {
            pad,
            airspace: self.airspace,
        };
        let spare_j = SPARE_SHARE * self.battery_j;
        let last = t.points.len() - 1;
        for (k, (p, used)) in t.points.iter().zip(&t.used_j).enumerate().skip(g.checked) {
            let q = p.position_m;
            let agl = q.z - self.ctx.terrain.elevation_m(q.x, q.y);
            let left_j = t.battery_j - used - self.reserve_j - spare_j;
            if k < last && home.is_due(&self.energy, self.limits, q, agl, left_j) {
                return false;
            }
            if k == last && left_j < home.energy_j(&self.energy, self.limits, q, agl) {
                return false;
            }
        }
        true
    }

    /// Flies `part` next: a turn (round the keep-outs) to its first photo, then along it,
    /// the camera's spacing marked where it starts and changes and where it stops.
    fn append(&self, g: &mut Growing, part: PassPart, turn_agl_m: f64) {
        let pass = &self.passes[part.pass];
        let order = part.order();
        let (Some(&first), Some(&last)) = (order.first(), order.last()) else {
            return;
        };
        let (s_first, s_last) = (pass.photo_s(first), pass.photo_s(last));
        self.go_to(g, pass.point_at(s_first), turn_agl_m);
        // Where the spacing (in the order flown) starts and changes.
        let flown: Vec<f64> = order.iter().map(|&k| pass.photo_s(k)).collect();
        let mut changes: Vec<(f64, f64)> = Vec::new();
        for i in 0..flown.len().saturating_sub(1) {
            let gap = (flown[i + 1] - flown[i]).abs();
            let previous = changes.last().map(|c| c.1);
            if previous.is_none_or(|p| (gap - p).abs() > 1e-6) {
                changes.push((flown[i], gap));
            }
        }
        let (lo, hi) = (s_first.min(s_last), s_first.max(s_last));
        let mut stations: Vec<f64> = pass
            .waypoints
            .iter()
            .map(|w| w[0])
            .chain(changes.iter().skip(1).map(|c| c.0))
            .filter(|&s| s > lo + 1e-6 && s < hi - 1e-6)
            .chain(std::iter::once(s_last))
            .collect();
        if part.reversed {
            stations.sort_by(|a, b| b.total_cmp(a));
        } else {
            stations.sort_by(f64::total_cmp);
        }
        stations.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
        // A point that marks something already (a pass's end) is not the next one's start.
        if let Some(&p) = g.points.last()
            && p.mark != Mark::Waypoint
        {
            g.points.push(RoutePoint {
                mark: Mark::Waypoint,
                ..p
            });
            let used = g.used_j.last().copied().unwrap_or(0.0);
            g.used_j.push(used);
        }
        let start_index = g.points.len() - 1;
        let camera = |s: f64| -> Option<Mark> {
            changes
                .iter()
                .find(|c| (c.0 - s).abs() < 1e-6)
                .map(|c| Mark::Camera {
                    pass: part.pass,
                    spacing_m: c.1,
                })
        };
        if let Some(p) = g.points.last_mut() {
            p.mark = camera(s_first).unwrap_or(Mark::Camera {
                pass: part.pass,
                spacing_m: 0.0,
            });
        }
        for &s in &stations {
            if (s - s_first).abs() < 1e-9 {
                continue;
            }
            self.leg(g, pass.point_at(s), pass.speed_mps);
            if let (Some(mark), Some(p)) = (camera(s), g.points.last_mut()) {
                p.mark = mark;
            }
        }
        if order.len() > 1
            && let Some(p) = g.points.last_mut()
        {
            p.mark = Mark::CameraOff { pass: part.pass };
        }
        // The photos, timed along the legs just flown (constant speed on each).
        let yaw_deg = if part.reversed {
            (pass.bearing_deg + 180.0).rem_euclid(360.0)
        } else {
            pass.bearing_deg
        };
        let legs = &g.points[start_index..];
        for &k in &order {
            let s = pass.photo_s(k);
            let along = (s - s_first).abs();
            let time_s = time_along(legs, along);
            g.photos.push(PlannedPhoto {
                pose: Pose {
                    position_m: pass.point_at(s),
                    yaw_deg,
                    pitch_deg: self.ctx.camera.gimbal_pitch_deg,
                },
                time_s,
                pass: part.pass,
                index: k,
            });
        }
        g.parts.push(part);
    }

    /// A way from the sortie's last point to `to` round the keep-outs, at `agl_m` above the
    /// ground in the band (its ends fixed), thinned; the flat way, straight at its altitude.
    fn go_to(&self, g: &mut Growing, to: Point3, agl_m: f64) {
        let Some(from) = g.points.last().map(|p| p.position_m) else {
            return;
        };
        if (to - from).norm() < 1e-6 {
            return;
        }
        let corners = self
            .airspace
            .path(from.xy(), to.xy())
            .unwrap_or_else(|| vec![to.xy()]);
        if let Some(altitude) = self.altitude_m {
            let last = corners.len().saturating_sub(1);
            for (k, c) in corners.iter().enumerate() {
                let z = if k == last { to.z } else { altitude };
                self.leg(g, Point3::new(c.x, c.y, z), self.ctx.cruise_mps);
            }
            return;
        }
        let path: Vec<Point2> = std::iter::once(from.xy()).chain(corners).collect();
        let flyable = self.limits.band.shrunk(BAND_MARGIN_M);
        let window = Window {
            min_agl_m: flyable.min_m,
            max_agl_m: flyable.max_m,
            target_agl_m: agl_m.clamp(flyable.min_m, flyable.max_m),
        };
        let samples = profile::sample_path(&path, self.ctx.terrain, window);
        if samples.len() < 2 {
            self.leg(g, to, self.ctx.cruise_mps);
            return;
        }
        let slope = self.limits.vertical_mps / self.ctx.cruise_mps;
        let (z, _) = profile::heights(&samples, Some(from.z), Some(to.z), slope);
        for &k in profile::thin(&samples, &z).iter().skip(1) {
            let xy = samples[k].xy;
            self.leg(g, Point3::new(xy.x, xy.y, z[k]), self.ctx.cruise_mps);
        }
    }

    /// One straight leg to `to` at up to `speed_mps` horizontally, slower where its climb
    /// asks more than the vertical limit.
    fn leg(&self, g: &mut Growing, to: Point3, speed_mps: f64) {
        let Some(last) = g.points.last().copied() else {
            return;
        };
        let from = last.position_m;
        let dt = profile::leg_time_s(from, to, speed_mps, self.limits.vertical_mps);
        if dt <= 0.0 {
            return;
        }
        let v: Vector3 = (to - from) / dt;
        let e = self.energy.step_energy_j(v, Vector3::zeros(), dt);
        let used = g.used_j.last().copied().unwrap_or(0.0) + e;
        g.points.push(RoutePoint {
            position_m: to,
            time_s: last.time_s + dt,
            mark: Mark::Waypoint,
        });
        g.used_j.push(used);
    }
}

/// The time at `along_m` horizontal metres along the legs `legs` (constant speed on each).
fn time_along(legs: &[RoutePoint], along_m: f64) -> f64 {
    let mut done = 0.0;
    for w in legs.windows(2) {
        let len = (w[1].position_m.xy() - w[0].position_m.xy()).norm();
        if along_m <= done + len + 1e-9 {
            let f = if len > 0.0 {
                ((along_m - done) / len).clamp(0.0, 1.0)
            } else {
                1.0
            };
            return w[0].time_s + f * (w[1].time_s - w[0].time_s);
        }
        done += len;
    }
    legs.last().map_or(0.0, |p| p.time_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_part_splits_into_the_photos_flown_first_and_the_rest() {
        let forward = PassPart {
            pass: 3,
            from: 0,
            to: 10,
            reversed: false,
        };
        let (a, b) = forward.split(4);
        assert_eq!(
            (a.order(), b.order()),
            ((0..4).collect(), (4..10).collect())
        );
        let backward = PassPart {
            reversed: true,
            ..forward
        };
        let (a, b) = backward.split(4);
        assert_eq!(a.order(), vec![9, 8, 7, 6]);
        assert_eq!(b.order(), (0..6).rev().collect::<Vec<_>>());
    }

    #[test]
    fn a_sortie_is_where_its_legs_put_it_at_any_time() {
        let p = |x: f64, t: f64| RoutePoint {
            position_m: Point3::new(x, 0.0, 100.0),
            time_s: t,
            mark: Mark::Waypoint,
        };
        let s = Sortie {
            points: vec![p(0.0, 0.0), p(100.0, 10.0), p(150.0, 20.0)],
            photos: vec![],
            parts: vec![],
            pad_m: None,
            energy_j: 0.0,
            landing_m: 0.0,
        };
        assert_eq!(s.at(5.0).x, 50.0);
        assert_eq!(s.at(15.0).x, 125.0);
        assert_eq!(s.at(99.0).x, 150.0);
        assert_eq!(time_along(&s.points, 125.0), 15.0);
    }
}
