//! The passes split over the fleet by the rule the route planner splits its DPs by
//! (`planner::fleet_split`): one boustrophedon snake through every pass (line by line across
//! the area, every other line flown back), cut into as many runs of equal flying time as there
//! are UAVs, the cuts then moved by local search for the makespan (each UAV's way out, its
//! run, its way home and its battery swaps counted, the runs assigned by the bottleneck rule);
//! the routes of both cuts are built and the quicker flown. After a loss the same rule shares
//! what the lost UAV had left among the others.

use crate::geometry::{Point2, Point3, Vector3};
use crate::planner::fleet_split::{self, Cuts, Piece, SearchReport, Split};
use crate::sim::energy::EnergyModel;
use crate::sim::sortie::swaps_overhead_s;
use crate::sim::{Env, Mission};
use crate::survey::Context;
use crate::survey::lines::Pass;
use crate::survey::route::{Builder, PassPart, UavRoute, makespan_s};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

/// Every pass as one snake: line by line, every other line's passes flown back.
pub fn snake(passes: &[Pass]) -> Vec<PassPart> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < passes.len() {
        let line = passes[k].line;
        let end = (k..passes.len())
            .find(|&j| passes[j].line != line)
            .unwrap_or(passes.len());
        let back = line % 2 == 1;
        let mut parts: Vec<PassPart> = (k..end)
            .map(|j| PassPart::whole(&passes[j], j, back))
            .collect();
        if back {
            parts.reverse();
        }
        out.extend(parts);
        k = end;
    }
    out
}

/// The first and last photo's places of a part, in the order flown.
fn ends(passes: &[Pass], part: &PassPart) -> (Point2, Point2) {
    let pass = &passes[part.pass];
    let order = part.order();
    let at = |k: Option<&usize>| pass.xy_at(pass.photo_s(k.copied().unwrap_or(0)));
    (at(order.first()), at(order.last()))
}

/// Seconds to fly `parts` in order (their lengths at their speeds, the straight turns between
/// them at the cruise speed).
fn run_s(passes: &[Pass], parts: &[PassPart], cruise_mps: f64) -> f64 {
    let mut t = 0.0;
    let mut previous: Option<Point2> = None;
    for part in parts {
        let pass = &passes[part.pass];
        let (a, b) = ends(passes, part);
        if let Some(p) = previous {
            t += (a - p).norm() / cruise_mps;
        }
        t += (b - a).norm() / pass.speed_mps.max(1e-6);
        previous = Some(b);
    }
    t
}

/// `parts` reversed: the last one first, each flown the other way.
fn reversed(parts: &[PassPart]) -> Vec<PassPart> {
    parts
        .iter()
        .rev()
        .map(|p| PassPart {
            reversed: !p.reversed,
            ..*p
        })
        .collect()
}

/// `parts` cut into `n` contiguous runs whose longest takes as little time as it can (runs
/// may be empty when there are fewer parts than UAVs).
fn equal_runs(
    passes: &[Pass],
    parts: &[PassPart],
    n: usize,
    cruise_mps: f64,
) -> Vec<Vec<PassPart>> {
    let times: Vec<f64> = parts
        .iter()
        .map(|p| run_s(passes, std::slice::from_ref(p), cruise_mps))
        .collect();
    let pack = |bound: f64| -> Vec<Vec<PassPart>> {
        let mut runs: Vec<Vec<PassPart>> = vec![Vec::new()];
        let mut t = 0.0;
        for (part, &dt) in parts.iter().zip(&times) {
            let last = runs.len() - 1;
            if t + dt > bound && !runs[last].is_empty() {
                runs.push(Vec::new());
                t = 0.0;
            }
            let last = runs.len() - 1;
            runs[last].push(*part);
            t += dt;
        }
        runs
    };
    let (mut lo, mut hi) = (
        times.iter().copied().fold(0.0, f64::max),
        times.iter().sum::<f64>().max(1e-9),
    );
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if pack(mid).len() <= n {
            hi = mid
        } else {
            lo = mid
        }
    }
    let mut runs = pack(hi);
    runs.resize(n.max(runs.len()), Vec::new());
    runs
}

/// The time a UAV at `from` (with `busy_s` of its own work first) takes to fly `parts` in
/// order and get home, with the swaps its battery needs (drawing `cruise_w` while it flies).
#[allow(clippy::too_many_arguments)]
fn run_cost(
    mission: &Mission,
    ctx: &Context,
    passes: &[Pass],
    from: Point3,
    pad: Option<Point2>,
    parts: &[PassPart],
    busy_s: f64,
    cruise_w: f64,
) -> f64 {
    let Some(first) = parts.first() else {
        return busy_s;
    };
    let s = &mission.scenario;
    let cruise = ctx.cruise_mps;
    let airspace = &mission.area.airspace;
    let way_s = |a: Point2, b: Point2| airspace.along_path(a, b, |p, q| (q - p).norm() / cruise);
    let (start, _) = ends(passes, first);
    let (_, end) = ends(passes, &parts[parts.len() - 1]);
    let flying = run_s(passes, parts, cruise);
    let mut t = busy_s + way_s(from.xy(), start) + flying;
    if let Some(pad) = pad {
        t += way_s(end, pad);
        let middle = Point2::from((start.coords + end.coords) / 2.0);
        let away_s = way_s(pad, middle);
        t += swaps_overhead_s(s, flying * cruise_w, away_s, away_s * cruise_w);
    }
    t
}

/// Evaluations the split's search may spend (deterministic), and the wall clock that stops
/// it anyway.
const BUDGET_EVALUATIONS: u64 = 20_000;
const CLOCK_CAP: Duration = Duration::from_secs(10);

/// How the passes were shared: the planned makespan (climbs, landings and swaps included, as
/// the routes are built) of the equal-time cuts, today's split before the search, and of the
/// searched cuts; the plan flies the quicker.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SplitReport {
    pub equal_time_planned_s: f64,
    pub searched_planned_s: f64,
    pub evaluations: u64,
    pub cut_by_clock: bool,
}

/// Each UAV's parts, in the fleet's order.
type Shares = Vec<Vec<PassPart>>;

/// Each UAV's parts by the fleet's split (`planner::fleet_split`, the route planner's rule):
/// the snake cut into runs of equal flying time, those cuts moved by local search for the
/// makespan (every part flown: no gaps), the runs assigned by the bottleneck rule. Also the
/// parts of the equal-time cuts alone (today's split before the search), for the caller to
/// judge both by the routes they build.
fn split(
    mission: &Mission,
    ctx: &Context,
    passes: &[Pass],
    parts: &[PassPart],
    uavs: &[(usize, Point3, f64)],
) -> Option<(Shares, Shares, SearchReport)> {
    let m = uavs.len();
    if m == 0 {
        return None;
    }
    let runs = equal_runs(passes, parts, m, ctx.cruise_mps);
    let initial = Cuts::contiguous(runs.iter().map(Vec::len));
    let pad = |uav: usize| mission.pads_m.get(uav).copied();
    let s = &mission.scenario;
    let cruise_w = EnergyModel::new(&s.energy, &s.comm).step_energy_j(
        Vector3::new(ctx.cruise_mps, 0.0, 0.0),
        Vector3::zeros(),
        1.0,
    );
    let mut memo: HashMap<(usize, Piece), f64> = HashMap::new();
    let mut cost = |v: usize, piece: Piece| -> f64 {
        *memo.entry((v, piece)).or_insert_with(|| {
            let (uav, from, busy) = uavs[v];
            run_cost(
                mission,
                ctx,
                passes,
                from,
                pad(uav),
                &flown(parts, piece),
                busy,
                cruise_w,
            )
        })
    };
    let n = parts.len();
    let equal = Split::of(&initial, m, &mut cost);
    let (best, report) = fleet_split::search(initial, n, BUDGET_EVALUATIONS, CLOCK_CAP, |cuts| {
        cuts.covers(n).then(|| Split::of(cuts, m, &mut cost))
    })?;
    let shares = |split: &Split| split.pieces.iter().map(|&p| flown(parts, p)).collect();
    Some((shares(&best), shares(&equal), report))
}

/// The parts of `piece`, in the order it flies them.
fn flown(parts: &[PassPart], piece: Piece) -> Vec<PassPart> {
    let run = &parts[piece.a..piece.b];
    if piece.reverse {
        reversed(run)
    } else {
        run.to_vec()
    }
}

/// Every UAV's route through the passes, from where the mission starts it (the flat way,
/// with `altitude_m`, its turns and transits at that altitude), and how the split was found.
pub fn assign(
    mission: &Arc<Mission>,
    ctx: &Context,
    passes: &[Pass],
    altitude_m: Option<f64>,
) -> (Vec<UavRoute>, SplitReport) {
    let env = Env::new(mission.clone());
    let starts: Vec<(usize, Point3, f64)> = (0..env.uav_count())
        .map(|i| {
            let b = Builder::new(mission, ctx, passes, i);
            (i, b.pad_start().unwrap_or(env.uavs()[i].position_m), 0.0)
        })
        .collect();
    let s = &mission.scenario;
    let build = |shares: Vec<Vec<PassPart>>| -> (Vec<UavRoute>, f64) {
        let routes: Vec<UavRoute> = starts
            .iter()
            .zip(shares)
            .map(|(&(uav, start, _), parts)| {
                let mut b = Builder::new(mission, ctx, passes, uav);
                if let Some(a) = altitude_m {
                    b = b.at_altitude(a);
                }
                UavRoute {
                    uav,
                    sorties: b.build(start, s.energy.battery_j, &parts),
                }
            })
            .collect();
        let makespan_s = makespan_s(&routes, s);
        (routes, makespan_s)
    };
    let Some((searched, equal, search)) = split(mission, ctx, passes, &snake(passes), &starts)
    else {
        let (routes, _) = build(Vec::new());
        let report = SplitReport {
            equal_time_planned_s: 0.0,
            searched_planned_s: 0.0,
            evaluations: 0,
            cut_by_clock: false,
        };
        return (routes, report);
    };
    let (searched, searched_s) = build(searched);
    let (equal, equal_s) = build(equal);
    let report = SplitReport {
        equal_time_planned_s: equal_s,
        searched_planned_s: searched_s,
        evaluations: search.evaluations,
        cut_by_clock: search.cut_by_clock,
    };
    let routes = if searched_s <= equal_s {
        searched
    } else {
        equal
    };
    (routes, report)
}

/// What a lost UAV had left, shared among the UAVs still flying by the same split: each is
/// `(uav, where it is, seconds of its own work left)`; returns each one's extra parts, in
/// the same order.
pub fn share(
    mission: &Mission,
    ctx: &Context,
    passes: &[Pass],
    left: &[PassPart],
    survivors: &[(usize, Point3, f64)],
) -> Vec<Vec<PassPart>> {
    split(mission, ctx, passes, left, survivors)
        .map(|(searched, _, _)| searched)
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point2;

    fn pass(line: usize, x: f64) -> Pass {
        Pass {
            line,
            start_m: Point2::new(x, 0.0),
            bearing_deg: 0.0,
            photo_s_m: (0..11).map(|k| 20.0 * k as f64).collect(),
            waypoints: vec![[0.0, 100.0], [200.0, 100.0]],
            speed_mps: 10.0,
        }
    }

    #[test]
    fn the_snake_flies_every_other_line_back_and_runs_are_equal() {
        // Lines 0 and 2 of one pass, line 1 of two (a zone between): 1's are flown back, the
        // second first.
        let passes = vec![pass(0, 0.0), pass(1, 40.0), pass(1, 40.0), pass(2, 80.0)];
        let order = snake(&passes);
        let got: Vec<(usize, bool)> = order.iter().map(|p| (p.pass, p.reversed)).collect();
        assert_eq!(got, vec![(0, false), (2, true), (1, true), (3, false)]);
        let runs = equal_runs(&passes, &order, 2, 10.0);
        assert_eq!(runs.iter().map(Vec::len).collect::<Vec<_>>(), vec![2, 2]);
        let runs = equal_runs(&passes, &order, 6, 10.0);
        assert_eq!(runs.len(), 6);
        assert_eq!(runs.iter().map(Vec::len).sum::<usize>(), 4);
        let back = reversed(&order);
        assert_eq!((back[0].pass, back[0].reversed), (3, true));
    }
}
