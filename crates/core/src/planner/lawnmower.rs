//! The classical reference planner (SPEC 12): a terrain-following boustrophedon.
//!
//! The DPs are ordered as one snake through the task space (lanes east-west or north-south,
//! whichever lets the fleet finish sooner) and the snake is cut into as many equal runs as there
//! are UAVs. A UAV may fly its run forwards or backwards (mirrored too, for a run of whole
//! lanes), entering it at any DP: on to one end, then back over the rest. Each UAV gets the run
//! and entry it can finish soonest, chosen so the slowest UAV finishes as early as possible (a
//! bottleneck assignment). It flies from DP centre to DP centre, arriving on a detection step:
//! at 10 m/s a 100 m lane takes exactly one 10 s cycle, so one DP is sensed per UAV per cycle.
//! DPs its belief map already shows as sensed are skipped; with its run done, a UAV heads for the
//! nearest DP it believes unsensed.
//!
//! Height: the UAV flies at mid-band, except where the exact detection model says a DP is seen
//! better from another height in the band: then it flies the leg to that DP at the height that
//! sees it best (the one nearest mid-band among equals). This is a deviation from the SPEC's
//! "mid-band height", made because on slopes a DP centre seen from mid-band loses its far
//! downhill cells to the field-of-view test, and the steeper task spaces could otherwise not
//! reach the coverage threshold at all. Each step the UAV looks ahead along its path over the
//! next waypoints and keeps a height it can hold within the flight band under the vertical speed
//! limit (a backward pass over the feasible bands), as close to the wanted height as that allows;
//! where even that cannot work it slows down, so it never leaves R^3.

use crate::area::Airspace;
use crate::geometry::{Point2, Point3, Vector3};
use crate::planner::Pilot;
use crate::planner::fleet_split::bottleneck_assignment;
use crate::planner::follow::RouteFollower;
use crate::sim::Env;
use crate::sim::sortie::swaps_overhead_s;
use std::collections::VecDeque;

#[derive(Debug, Clone, Default)]
pub struct Lawnmower {
    follower: RouteFollower,
    /// Which UAVs were flying when the routes were planned.
    flying: Vec<bool>,
}

impl Lawnmower {
    /// The height above ground from which the DP centre is seen best.
    pub fn detection_height_m(&self, plot: [usize; 2], env: &Env) -> Option<f64> {
        self.follower.detection_height_m(plot, env)
    }

    /// The waypoints (DP columns and rows) UAV `uav` has still to fly.
    pub fn route(&self, uav: usize) -> impl Iterator<Item = [usize; 2]> + '_ {
        self.follower.route(uav)
    }
}

/// The DPs as one snake: rows from the south, west to east on even rows, east to west on odd.
pub fn snake(plots_per_side: usize) -> Vec<[usize; 2]> {
    (0..plots_per_side)
        .flat_map(|row| {
            (0..plots_per_side).map(move |i| {
                let col = if row % 2 == 0 {
                    i
                } else {
                    plots_per_side - 1 - i
                };
                [col, row]
            })
        })
        .collect()
}

/// Cuts `order` into `parts` contiguous runs whose lengths differ by at most one.
pub fn split(order: &[[usize; 2]], parts: usize) -> Vec<Vec<[usize; 2]>> {
    let n = order.len();
    (0..parts)
        .map(|p| order[p * n / parts..(p + 1) * n / parts].to_vec())
        .collect()
}

/// The orders in which a run of the snake can be flown: forwards and backwards, and for a run of
/// whole rows, the same two mirrored east-west.
pub fn ways_to_fly(run: &[[usize; 2]], plots_per_side: usize) -> Vec<Vec<[usize; 2]>> {
    let reversed = |way: &[[usize; 2]]| way.iter().rev().copied().collect::<Vec<_>>();
    let mut ways = vec![run.to_vec(), reversed(run)];
    let whole_rows = run.len().is_multiple_of(plots_per_side)
        && run
            .first()
            .is_some_and(|p| p[0] == 0 || p[0] == plots_per_side - 1);
    if whole_rows {
        let mirrored: Vec<[usize; 2]> = run
            .iter()
            .map(|p| [plots_per_side - 1 - p[0], p[1]])
            .collect();
        ways.push(reversed(&mirrored));
        ways.push(mirrored);
    }
    ways
}

/// The quickest way to fly a run from `from`: one of its `ways`, entered at some DP of it,
/// flown on to its end, then back from the DP before the entry to its start. Returns the time
/// to fly it all, the way and the entry index.
pub fn quickest_entry(
    ways: &[Vec<[usize; 2]>],
    from: Point3,
    transit_s: impl Fn(Point3, [usize; 2]) -> f64,
    leg_s: impl Fn([usize; 2], [usize; 2]) -> f64,
) -> (f64, &[[usize; 2]], usize) {
    let mut best: (f64, &[[usize; 2]], usize) = (f64::INFINITY, &[], 0);
    for way in ways {
        let len = way.len();
        if len == 0 {
            continue;
        }
        // Along the way every leg joins neighbours; only the jump back differs.
        let along = |a: usize, b: usize| (a..b).map(|i| leg_s(way[i], way[i + 1])).sum::<f64>();
        let whole = along(0, len - 1);
        for start in 0..len {
            let mut t = transit_s(from, way[start]) + whole;
            if start > 0 {
                t += leg_s(way[len - 1], way[start - 1]) - leg_s(way[start - 1], way[start]);
            }
            if t < best.0 {
                best = (t, way, start);
            }
        }
    }
    best
}

/// Routes that cover the DPs `wanted` marks (row-major) with the UAVs `fleet` names (every
/// other UAV gets an empty route): the snake through them, in lanes east-west or north-south,
/// whichever lets the fleet finish sooner, cut into equal runs, each UAV given the run and
/// entry that let the slowest finish soonest.
fn plan_routes(env: &Env, wanted: &[bool], fleet: &[usize]) -> Vec<VecDeque<[usize; 2]>> {
    let plots = env.plot_grid();
    let n = plots.per_side();
    let speed = env.scenario().flight.max_speed_horizontal_mps;
    let airspace = &env.mission().area.airspace;
    let whole = wanted.iter().all(|&w| w);
    // Flight times: each horizontal velocity component is limited on its own; round the
    // no-fly zones' keep-outs where the straight line crosses one.
    let flight_s = |a: Point2, b: Point2| path_time_s(airspace, a, b, speed);
    let transit_s = |from: Point3, plot: [usize; 2]| flight_s(from.xy(), plots.centre_m(plot));
    let leg_s = |a: [usize; 2], b: [usize; 2]| flight_s(plots.centre_m(a), plots.centre_m(b));
    let plan = |north_south: bool| {
        let to_plot = |p: [usize; 2]| if north_south { [p[1], p[0]] } else { p };
        let order: Vec<[usize; 2]> = snake(n)
            .into_iter()
            .filter(|&p| wanted[plots.index(to_plot(p))])
            .collect();
        let ways: Vec<Vec<Vec<[usize; 2]>>> = split(&order, fleet.len())
            .iter()
            .map(|run| {
                // Mirrored runs of whole lanes exist only when every DP is wanted.
                let ways = if whole {
                    ways_to_fly(run, n)
                } else {
                    vec![run.clone(), run.iter().rev().copied().collect()]
                };
                ways.into_iter()
                    .map(|way| way.into_iter().map(to_plot).collect())
                    .collect()
            })
            .collect();
        let quickest = |from: Point3, r: usize| quickest_entry(&ways[r], from, transit_s, leg_s);
        let position = |i: usize| env.uavs()[fleet[i]].position_m;
        let cost: Vec<Vec<f64>> = (0..fleet.len())
            .map(|i| {
                (0..ways.len())
                    .map(|r| {
                        let (t, way, start) = quickest(position(i), r);
                        t + sortie_overhead_s(env, fleet[i], t, way.get(start).copied())
                    })
                    .collect()
            })
            .collect();
        let assignment = bottleneck_assignment(&cost);
        let times: Vec<f64> = (0..cost.len()).map(|i| cost[i][assignment[i]]).collect();
        let score = (
            times.iter().copied().fold(0.0, f64::max),
            times.iter().sum::<f64>(),
        );
        let mut routes = vec![VecDeque::new(); env.uav_count()];
        for (i, &r) in assignment.iter().enumerate() {
            let (_, way, start) = quickest(position(i), r);
            routes[fleet[i]] = way[start..]
                .iter()
                .chain(way[..start].iter().rev())
                .copied()
                .collect();
        }
        (score, routes)
    };
    if fleet.is_empty() {
        return vec![VecDeque::new(); env.uav_count()];
    }
    let (east_west, north_south) = (plan(false), plan(true));
    if north_south.0 < east_west.0 {
        north_south.1
    } else {
        east_west.1
    }
}

impl Lawnmower {
    /// What the lawnmower's routes lead each UAV to from the state `env` is in, at a decision
    /// of a pilot that is not this one (a learner it teaches): the routes planned at the
    /// episode's start, shared again only when who is flying changes, as it flies them.
    pub fn targets_at_decision(&mut self, env: &Env) -> Vec<Option<[usize; 2]>> {
        if self.follower.routes.len() != env.uav_count() {
            self.reset(env);
        }
        self.replan_if_the_fleet_changed(env);
        (0..env.uav_count())
            .map(|i| {
                if !env.uavs()[i].active {
                    return None;
                }
                self.follower.next_at_decision(env, i)
            })
            .collect()
    }

    /// A UAV lost (or out of battery): the survivors share what every route had left, by
    /// the same assignment.
    fn replan_if_the_fleet_changed(&mut self, env: &Env) {
        let plots = env.plot_grid();
        let flying: Vec<bool> = env.uavs().iter().map(|u| u.active).collect();
        if flying != self.flying {
            let mut wanted = vec![false; plots.count()];
            for &plot in self.follower.routes.iter().flatten() {
                wanted[plots.index(plot)] = true;
            }
            let fleet: Vec<usize> = (0..flying.len()).filter(|&i| flying[i]).collect();
            self.follower.routes = plan_routes(env, &wanted, &fleet);
            self.flying = flying;
        }
    }
}

impl Pilot for Lawnmower {
    fn planned_route_m(&self, env: &Env, uav: usize) -> Vec<Point3> {
        self.follower.planned_route_m(env, uav)
    }

    fn reset(&mut self, env: &Env) {
        let fleet: Vec<usize> = (0..env.uav_count())
            .filter(|&i| env.uavs()[i].active)
            .collect();
        let routes = plan_routes(env, env.mission().surveyed_plots(), &fleet);
        self.follower = RouteFollower::new(env, routes);
        self.flying = env.uavs().iter().map(|u| u.active).collect();
    }

    fn act(&mut self, env: &Env, actions: &mut [[f64; 3]]) {
        // Never reset, or reset for another fleet: plan for this one first.
        if self.follower.routes.len() != env.uav_count() {
            self.reset(env);
        }
        self.replan_if_the_fleet_changed(env);
        self.follower.act(env, &self.flying, actions);
    }
}

/// With takeoff sites: the time the battery swaps add to a run of `run_s` seconds of flight
/// for UAV `uav` (the routes are split by energy, not only by length), flown from and to the
/// run's start; 0 without takeoff sites.
fn sortie_overhead_s(env: &Env, uav: usize, run_s: f64, run_start: Option<[usize; 2]>) -> f64 {
    let m = env.mission();
    let (Some(pad), Some(start)) = (m.pads_m.get(uav), run_start) else {
        return 0.0;
    };
    let s = env.scenario();
    let f = &s.flight;
    let cruise_w = env.energy_model().step_energy_j(
        Vector3::new(f.max_speed_horizontal_mps, 0.0, 0.0),
        Vector3::zeros(),
        1.0,
    );
    let away_s = path_time_s(
        &m.area.airspace,
        *pad,
        env.plot_grid().centre_m(start),
        f.max_speed_horizontal_mps,
    );
    swaps_overhead_s(s, run_s * cruise_w, away_s, 0.0)
}

/// Seconds to fly from `a` to `b` at `speed_mps` (each horizontal component limited on its
/// own), round the keep-outs where the straight line crosses one.
fn path_time_s(airspace: &Airspace, a: Point2, b: Point2, speed_mps: f64) -> f64 {
    airspace.along_path(a, b, |p, q| (q - p).abs().max() / speed_mps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_snake_visits_every_plot_once_between_neighbours() {
        let order = snake(20);
        assert_eq!(order.len(), 400);
        let mut seen = std::collections::HashSet::new();
        for w in order.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert_eq!(
                a[0].abs_diff(b[0]) + a[1].abs_diff(b[1]),
                1,
                "{a:?} -> {b:?}"
            );
        }
        order.iter().for_each(|p| assert!(seen.insert(*p)));
    }

    #[test]
    fn runs_are_equal_to_within_one() {
        let order = snake(20);
        for parts in [1, 3, 4, 7, 15, 64] {
            let runs = split(&order, parts);
            let lens: Vec<usize> = runs.iter().map(Vec::len).collect();
            assert_eq!(lens.iter().sum::<usize>(), 400);
            assert!(
                lens.iter().max().unwrap() - lens.iter().min().unwrap() <= 1,
                "{lens:?}"
            );
        }
    }

    #[test]
    fn whole_row_runs_can_be_flown_from_any_corner() {
        let runs = split(&snake(4), 2);
        let ways = ways_to_fly(&runs[0], 4);
        assert_eq!(ways.len(), 4);
        let starts: std::collections::HashSet<[usize; 2]> = ways.iter().map(|w| w[0]).collect();
        assert_eq!(starts.len(), 4, "{starts:?}");
        for way in &ways {
            let mut sorted = way.clone();
            sorted.sort();
            let mut expected = runs[0].clone();
            expected.sort();
            assert_eq!(sorted, expected);
            for w in way.windows(2) {
                assert_eq!(w[0][0].abs_diff(w[1][0]) + w[0][1].abs_diff(w[1][1]), 1);
            }
        }
        // A run that ends mid-row can only be flown forwards or backwards.
        assert_eq!(ways_to_fly(&split(&snake(4), 3)[0], 4).len(), 2);
    }
}
