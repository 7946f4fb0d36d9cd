//! Flying planned routes of DPs (the lawnmower's and the route planner's): each UAV flies from
//! DP centre to DP centre (or, for the route planner's plans that choose it, from sighting to
//! sighting: the point over each DP that sees it best and keeps the route's timing), arriving
//! on a detection step, at the height that sees the next DP best (held within the band under
//! the vertical speed limit over the next legs, slowing down where even that cannot work); DPs
//! its belief already shows as sensed are skipped, and with its route done it helps with the
//! nearest DP it believes unsensed, where a detection can still add, that nobody is heading for.

use crate::geometry::{Point2, Point3, Vector2, distance};
use crate::sim::Env;
use crate::sim::kinematics::commanded_velocity;
use crate::sim::mission::BAND_MARGIN_M;
use crate::sim::sortie::return_height_m;
use std::collections::VecDeque;

/// Steps of look-ahead for the height profile, and the waypoints it may reach across.
const HORIZON_STEPS: usize = 30;
const LOOKAHEAD_WAYPOINTS: usize = 3;
/// A UAV within this of a waypoint's centre is over it.
const ARRIVED_M: f64 = 0.5;
/// The least coverage a helper's detection must be able to add to a DP (its quality from
/// over the centre less what is believed) for the DP to be worth helping with.
const HELP_MIN_GAIN: f64 = 0.02;

/// Every UAV's route of DPs (columns and rows), flown in order.
#[derive(Debug, Clone, Default)]
pub struct RouteFollower {
    pub routes: Vec<VecDeque<[usize; 2]>>,
    /// Per DP (row-major), the height above its centre's ground that sees it best.
    detection_height_m: Vec<f64>,
    /// Whether a UAV whose next step would come within twice the collision distance of a
    /// UAV before it in the fleet's order holds where it is for that step (the
    /// route planner's; the lawnmower flies without it, as it always has).
    pub keep_apart: bool,
    /// Whether each DP is detected from the best of its sightings (`Mission::sightings`) that
    /// keeps the route's timing, instead of from over its centre (the route planner's; the
    /// lawnmower flies centre to centre, as it always has).
    pub sightings: bool,
    /// Per UAV, the sightings last aimed at ([`aim`]).
    aims: Vec<Option<Aim>>,
}

/// The sightings chosen for a look-ahead of a route: valid while the route's next DPs and the
/// detection step the first is due at stay the same and its sighting is still in reach (what
/// is in reach then only shrinks, so the choice made stays the best: the same as choosing
/// again, at a step's cost instead of a search's).
#[derive(Debug, Clone)]
struct Aim {
    dps: Vec<[usize; 2]>,
    due_step: u64,
    targets: Vec<(Point2, f64)>,
}

impl RouteFollower {
    pub fn new(env: &Env, routes: Vec<VecDeque<[usize; 2]>>) -> RouteFollower {
        RouteFollower {
            routes,
            detection_height_m: env.mission().detection_heights_m().to_vec(),
            keep_apart: false,
            sightings: false,
            aims: Vec::new(),
        }
    }

    /// The height above ground from which the DP centre is seen best.
    pub fn detection_height_m(&self, plot: [usize; 2], env: &Env) -> Option<f64> {
        self.detection_height_m
            .get(env.plot_grid().index(plot))
            .copied()
    }

    /// The waypoints (DP columns and rows) UAV `uav` has still to fly.
    pub fn route(&self, uav: usize) -> impl Iterator<Item = [usize; 2]> + '_ {
        self.routes.get(uav).into_iter().flatten().copied()
    }

    /// The DP UAV `uav`'s route leads to at a decision, as a teacher names it: DPs its belief
    /// shows sensed dropped, and the DP it is over once a detection has just looked at it;
    /// None with its route done.
    pub fn next_at_decision(&mut self, env: &Env, uav: usize) -> Option<[usize; 2]> {
        let plots = env.plot_grid();
        let q_th = env.scenario().detection.quality_threshold as f32;
        let just_detected =
            env.step_index() > 0 && env.step_index().is_multiple_of(env.detection_every());
        let p = env.uavs()[uav].position_m;
        let over = plots.plot_at(p.x, p.y);
        let belief = env.network().belief_map(uav);
        let route = self.routes.get_mut(uav)?;
        while let Some(&next) = route.front() {
            if belief[plots.index(next)] >= q_th || (next == over && just_detected) {
                route.pop_front();
            } else {
                break;
            }
        }
        route.front().copied()
    }

    /// The rest of UAV `uav`'s route as points over the DPs' centres, at their heights.
    pub fn planned_route_m(&self, env: &Env, uav: usize) -> Vec<Point3> {
        let plots = env.plot_grid();
        let terrain = env.terrain();
        self.route(uav)
            .map(|plot| {
                let c = plots.centre_m(plot);
                let height_m = self
                    .detection_height_m(plot, env)
                    .unwrap_or_else(|| env.scenario().flight.band().mid_m());
                Point3::new(c.x, c.y, terrain.elevation_m(c.x, c.y) + height_m)
            })
            .collect()
    }

    /// Every UAV's action for this step; `flying` says which UAVs are still in the air.
    pub fn act(&mut self, env: &Env, flying: &[bool], actions: &mut [[f64; 3]]) {
        let s = env.scenario();
        let plots = env.plot_grid();
        if self.routes.len() != env.uav_count() {
            self.routes.resize(env.uav_count(), VecDeque::new());
        }
        if self.detection_height_m.len() != plots.count() {
            self.detection_height_m = env.mission().detection_heights_m().to_vec();
        }
        let q_th = s.detection.quality_threshold as f32;
        let just_detected =
            env.step_index() > 0 && env.step_index().is_multiple_of(env.detection_every());
        for (i, action) in actions.iter_mut().enumerate() {
            let uav = &env.uavs()[i];
            let p = uav.position_m;
            let belief = env.network().belief_map(i);
            let sensed = |plot: [usize; 2]| belief[plots.index(plot)] >= q_th;
            let route = &mut self.routes[i];
            let sightings = self.sightings;
            while let Some(&next) = route.front() {
                let over = if sightings {
                    plots.plot_at(p.x, p.y) == next
                } else {
                    distance(&plots.centre_m(next), &p.xy()) <= ARRIVED_M
                };
                if sensed(next) || (over && just_detected) {
                    route.pop_front();
                } else {
                    break;
                }
            }
            if route.is_empty() {
                // Help with what is left: the nearest DP this UAV believes unsensed that no
                // other UAV is heading for, one in nobody's route first (two helpers going for
                // the same DP would fly on top of each other).
                // Which DPs the other flying UAVs head for now and have in their routes,
                // counted once (this UAV's route is empty).
                let mut headed = vec![false; plots.count()];
                let mut planned = vec![false; plots.count()];
                for (j, r) in self.routes.iter().enumerate() {
                    if j == i || !flying.get(j).copied().unwrap_or(false) {
                        continue;
                    }
                    if let Some(&front) = r.front() {
                        headed[plots.index(front)] = true;
                    }
                    for &plot in r {
                        planned[plots.index(plot)] = true;
                    }
                }
                // Only where a detection can still add (a DP whose best is below the
                // threshold stays unsensed for good: helpers went back to it for ever).
                let best = env.mission().best_qualities();
                let can_add = |plot: [usize; 2]| {
                    let k = plots.index(plot);
                    best[k] - f64::from(belief[k]) > HELP_MIN_GAIN
                };
                let nearest = plots
                    .plots()
                    .filter(|&plot| !sensed(plot) && can_add(plot))
                    .filter_map(|plot| {
                        let k = plots.index(plot);
                        let d = (plots.centre_m(plot) - p.xy()).abs().max();
                        (!headed[k]).then_some((planned[k], d, plot))
                    })
                    .min_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)))
                    .map(|(_, _, plot)| plot);
                if let Some(plot) = nearest {
                    self.routes[i].push_back(plot);
                }
            }
            let route = &self.routes[i];
            let mut targets: Vec<(Point2, f64)> = if self.sightings {
                self.aims.resize(env.uav_count(), None);
                aim(env, p.xy(), route, &mut self.aims[i])
            } else {
                route
                    .iter()
                    .take(LOOKAHEAD_WAYPOINTS)
                    .map(|&plot| {
                        (
                            plots.centre_m(plot),
                            self.detection_height_m[plots.index(plot)],
                        )
                    })
                    .collect()
            };
            // Coming from a pad, UAVs share the way out: a transit longer than a DP flies at
            // the UAV's own height (as the returns do) so they pass above each other. Only
            // with takeoff sites, so the paper's missions fly as they always have.
            let transit = targets.first().is_some_and(|&(first, _)| {
                (first - p.xy()).abs().max() > 1.5 * plots.plot_size_m()
            });
            if transit && !env.mission().pads_m.is_empty() {
                let own_m = return_height_m(
                    s.flight.band(),
                    env.reward_section().collision_distance_m,
                    i,
                );
                targets[0].1 = own_m;
            }
            // Round the no-fly zones: the path's corners first, at the first DP's height.
            let airspace = &env.mission().area.airspace;
            if let Some(&(first, height)) = targets.first()
                && !airspace.is_empty()
                && let Some(path) = airspace.path(p.xy(), first)
            {
                let corners = path[..path.len() - 1].iter().map(|&c| (c, height));
                targets = corners.chain(targets).take(LOOKAHEAD_WAYPOINTS).collect();
            }
            *action = steer(env, p, &targets);
        }
        if self.keep_apart {
            keep_apart(env, actions);
        }
    }
}

/// The points (and heights above their ground) to detect the route's next DPs from: for the
/// look-ahead's DPs, the sightings of most quality in all (`Mission::sightings`) such that each
/// is reached by the detection step that flying centre to centre would reach it by, and the DP
/// after them still by its own, so the route's timing holds whatever is chosen (the centres
/// themselves always qualify). A first DP round a no-fly zone is aimed at its centre.
fn aim(
    env: &Env,
    p: Point2,
    route: &VecDeque<[usize; 2]>,
    last: &mut Option<Aim>,
) -> Vec<(Point2, f64)> {
    let s = env.scenario();
    let plots = env.plot_grid();
    let mission = env.mission();
    let every = env.detection_every().max(1) as usize;
    let max_step_m = s.flight.max_speed_horizontal_mps * s.time.step_s;
    let steps_to = |d_m: f64| (d_m / max_step_m - 1e-9).ceil().max(0.0) as usize;
    let window: Vec<[usize; 2]> = route.iter().take(LOOKAHEAD_WAYPOINTS).copied().collect();
    let Some(&first) = window.first() else {
        return Vec::new();
    };
    let centre = |plot: [usize; 2]| plots.centre_m(plot);
    let at = |plot: [usize; 2], k: usize| {
        let w = mission.sightings(plot)[k];
        (centre(plot) + w.offset_m, w.height_m)
    };
    let centre_aim = |plot: [usize; 2]| at(plot, mission.sightings(plot).len() - 1);
    let airspace = &mission.area.airspace;
    if !airspace.is_empty()
        && airspace
            .path(p, centre(first))
            .is_some_and(|path| path.len() > 1)
    {
        *last = None;
        return window.iter().map(|&plot| centre_aim(plot)).collect();
    }
    // The steps to the first DP's detection: the first detection step at or after the
    // centre's arrival.
    let now = env.step_index() as usize;
    let arrive = steps_to((centre(first) - p).abs().max()).max(1);
    let first_steps = arrive + (every - (now + arrive) % every) % every;
    // Between two DPs of the route: whole cycles, as the centres are apart.
    let leg_steps = |a: [usize; 2], b: [usize; 2]| {
        steps_to((centre(b) - centre(a)).abs().max())
            .div_ceil(every)
            .max(1)
            * every
    };
    let reach = |from: Point2, to: Point2, steps: usize| {
        (to - from).abs().max() <= steps as f64 * max_step_m + 1e-6
    };
    let n = window.len();
    let dps: Vec<[usize; 2]> = route.iter().take(n + 1).copied().collect();
    let due_step = (now + first_steps) as u64;
    if let Some(a) = last.as_ref()
        && a.due_step == due_step
        && a.dps == dps
        && reach(p, a.targets[0].0, first_steps)
    {
        return a.targets.clone();
    }
    // Best total quality from each sighting of window DP k to the window's end, and the
    // sighting it goes on to.
    let mut value: Vec<Vec<f64>> = vec![Vec::new(); n];
    let mut next: Vec<Vec<usize>> = vec![Vec::new(); n];
    for k in (0..n).rev() {
        let ws = mission.sightings(window[k]);
        value[k] = vec![f64::NEG_INFINITY; ws.len()];
        next[k] = vec![0; ws.len()];
        for (a, w) in ws.iter().enumerate() {
            let (pa, _) = at(window[k], a);
            if k + 1 == n {
                // The DP after the window stays reachable by its centre.
                let ok = route
                    .get(n)
                    .is_none_or(|&after| reach(pa, centre(after), leg_steps(window[k], after)));
                if ok {
                    value[k][a] = w.quality;
                }
                continue;
            }
            let steps = leg_steps(window[k], window[k + 1]);
            for b in 0..value[k + 1].len() {
                let (pb, _) = at(window[k + 1], b);
                let v = w.quality + value[k + 1][b];
                if v > value[k][a] && reach(pa, pb, steps) {
                    value[k][a] = v;
                    next[k][a] = b;
                }
            }
        }
    }
    let best_first = (0..value[0].len())
        .filter(|&a| reach(p, at(first, a).0, first_steps))
        .max_by(|&a, &b| value[0][a].total_cmp(&value[0][b]).then(b.cmp(&a)));
    let Some(mut a) = best_first.filter(|&a| value[0][a].is_finite()) else {
        *last = None;
        return window.iter().map(|&plot| centre_aim(plot)).collect();
    };
    let mut targets = Vec::with_capacity(n);
    for k in 0..n {
        targets.push(at(window[k], a));
        a = next[k][a];
    }
    *last = Some(Aim {
        dps,
        due_step,
        targets: targets.clone(),
    });
    targets
}

/// Holds where it is, for this step, each UAV whose next position would come within twice
/// the collision distance of the next position of a UAV before it (in the fleet's order, after
/// that one's own hold): two helpers heading for neighbouring DPs, or lines crossing at a
/// corner, pass one after the other instead of through each other.
fn keep_apart(env: &Env, actions: &mut [[f64; 3]]) {
    let s = env.scenario();
    let apart_m = 2.0 * env.reward_section().collision_distance_m;
    let next = |p: Point3, a: [f64; 3]| p + commanded_velocity(&s.flight, a) * s.time.step_s;
    let uavs = env.uavs();
    let mut placed: Vec<Point3> = Vec::with_capacity(uavs.len());
    for (i, u) in uavs.iter().enumerate() {
        if !u.active || !u.phase.surveys() {
            continue;
        }
        let mut to = next(u.position_m, actions[i]);
        if placed.iter().any(|q| distance(q, &to) < apart_m) {
            // Where it is, it is in the band: holding still keeps it there.
            actions[i] = [0.0; 3];
            to = u.position_m;
        }
        placed.push(to);
    }
}

/// The action that flies from `p` along `targets` (DP centres, each with the height above the
/// ground to fly at; hovering at mid-band without any): straight to the first, arriving in as few
/// steps as the speed limits allow, at a height that stays inside the band over the next legs.
fn steer(env: &Env, p: Point3, targets: &[(Point2, f64)]) -> [f64; 3] {
    let s = env.scenario();
    let f = &s.flight;
    let dt = s.time.step_s;
    let max_step_m = f.max_speed_horizontal_mps * dt;
    let climb_m = f.max_speed_vertical_mps * dt;
    let mid = f.band().mid_m();
    let Some(&(first, height)) = targets.first() else {
        let ground = env.terrain().elevation_m(p.x, p.y);
        return [0.0, 0.0, ((ground + mid - p.z) / climb_m).clamp(-1.0, 1.0)];
    };
    let to_first = first - p.xy();
    let mut steps = (to_first.abs().max() / max_step_m).ceil().max(1.0) as usize;
    // Slow down (halving the speed) only when no height works at the faster one.
    for _ in 0..6 {
        let step_xy = to_first / steps as f64;
        let path = lookahead(p, step_xy, steps, targets, max_step_m);
        if let Some(z) = feasible_height(env, p.z, &path, height) {
            return [
                step_xy.x / max_step_m,
                step_xy.y / max_step_m,
                ((z - p.z) / climb_m).clamp(-1.0, 1.0),
            ];
        }
        steps *= 2;
    }
    let ground = env.terrain().elevation_m(p.x, p.y);
    [0.0, 0.0, ((ground + mid - p.z) / climb_m).clamp(-1.0, 1.0)]
}

/// Horizontal positions at the next steps: `steps` steps of `step_xy` to the first target, then
/// on to the next targets at full speed, up to the look-ahead horizon.
fn lookahead(
    p: Point3,
    step_xy: Vector2,
    steps: usize,
    targets: &[(Point2, f64)],
    max_step_m: f64,
) -> Vec<Point2> {
    let mut path: Vec<Point2> = (1..=steps.min(HORIZON_STEPS))
        .map(|j| p.xy() + step_xy * j as f64)
        .collect();
    for leg in targets.windows(2) {
        let (from, to) = (leg[0].0, leg[1].0);
        let d = to - from;
        let leg_steps = (d.abs().max() / max_step_m).ceil().max(1.0) as usize;
        for j in 1..=leg_steps {
            if path.len() >= HORIZON_STEPS {
                return path;
            }
            let t = j as f64 / leg_steps as f64;
            path.push(from + d * t);
        }
    }
    path
}

/// The next height, from `z_m`, such that the band can be held at every point of `path` under
/// the vertical speed limit, as near `height_m` above the ground at the next point as that
/// allows. None when no height is reachable.
fn feasible_height(env: &Env, z_m: f64, path: &[Point2], height_m: f64) -> Option<f64> {
    let s = env.scenario();
    let f = &s.flight;
    let climb_m = f.max_speed_vertical_mps * s.time.step_s;
    let size = s.terrain.size_m;
    let ground = |q: Point2| {
        env.terrain()
            .elevation_m(q.x.clamp(0.0, size), q.y.clamp(0.0, size))
    };
    let flyable = f.band().shrunk(BAND_MARGIN_M);
    let band = |g: f64| flyable.over(g);
    // Backward pass: the heights at each point from which the rest of the path stays in band.
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for &q in path.iter().rev() {
        let (blo, bhi) = band(ground(q));
        lo = blo.max(lo - climb_m);
        hi = bhi.min(hi + climb_m);
        if lo > hi {
            return None;
        }
    }
    let (lo, hi) = (lo.max(z_m - climb_m), hi.min(z_m + climb_m));
    if lo > hi {
        return None;
    }
    let next_ground = path.first().map_or(0.0, |&q| ground(q));
    Some((next_ground + height_m).clamp(lo, hi))
}
