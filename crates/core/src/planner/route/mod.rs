//! The route planner (`--planner route`, issue 34): the fleet's routes optimised before take-off
//! for the makespan (the last UAV done, landed where there are pads), in stages as
//! Fields2Cover builds coverage plans, each its own module:
//! - `model`: the simulator's rules as the planner counts them (cycles, flights round the
//!   zones, climbs, sorties and swaps, returns), and where each sortie ends: at the DP nearest
//!   the pads the battery allows, the pilot sending the UAV home there ([`SortieEnd`]);
//! - `split`: which DPs to fly (a gain per DP, the quality the best height sees it with, less
//!   what is already believed covered) as one snake (lanes, or with pads petals round them
//!   through the DPs nearest the pads), cut into a run per UAV with gaps left out,
//!   runs assigned by the bottleneck rule (two runs per UAV with pads, a far one then a near
//!   one, were measured as candidates and never chosen, so they are not offered);
//! - `planner::fleet_split` (shared with the lawnmower and mapping surveys): the bottleneck
//!   assignment and local search on the cuts, the slowest UAV judging.
//!
//! Candidates (lanes east-west and north-south, with pads petals two and three per UAV; the
//! coverage target with no margin, or one of 2, 6 or 12 % of the surveyed DPs) are each
//! planned, then flown in the simulator itself
//! from the episode's state, and the
//! one that completes first is flown: the plan is judged by the models it will meet (the
//! best-height autopilot and its slow-downs on steep ground, the real qualities, the returns
//! on energy), not only by the planner's counts. A UAV lost, or any change of who is flying,
//! plans the survivors' routes again from the state they are in, the candidates flown from
//! there; [`plan_from`] does it by the counts alone (a UAV flown off its route, and "what would
//! the planner do from here" for a learner's teacher).
//!
//! Routes are flown by `planner::follow` (as the lawnmower's): on detection steps at the best
//! height, skipping what the belief shows sensed, helping at the end. Each candidate is flown
//! twice, over the DPs' centres and from their sightings (`Mission::sightings`: a point off the
//! centre often sees more, and the plan then counts those qualities); neither wins everywhere
//! (survey-fuji's sightings cost a third sortie), so the quicker is kept ([`PlanReport::sightings`]).

pub mod model;
pub mod split;

use crate::planner::Pilot;
use crate::planner::fleet_split;
use crate::planner::follow::RouteFollower;
use crate::sim::Env;
use model::Model;
use split::{Lanes, Snake};
use std::collections::VecDeque;
use std::time::Duration;

/// Evaluations a search may spend (deterministic), and the wall clock that stops it anyway.
pub const BUDGET_EVALUATIONS: u64 = 100_000;
pub const CLOCK_CAP: Duration = Duration::from_secs(30);
/// The kinds of lanes flown: those whose plain candidate counts within this share of the
/// best plain one's makespan.
const PLANNED_SHARE: f64 = 1.1;
/// Coverage the candidates plan beyond the threshold, as a share of the surveyed DPs (flown
/// qualities fall short of the best ones where the autopilot cannot hold the best height).
const MARGINS: [f64; 3] = [0.02, 0.06, 0.12];

/// Every UAV's route, row-major DP columns and rows.
pub type Routes = Vec<VecDeque<[usize; 2]>>;

/// Where a UAV's planned sortie ends: once its route has `dps_left` DPs left while it flies
/// sortie number `sortie` (`UavState::sorties`), it is sent home for a battery swap. The
/// planner ends a sortie where the way home is short, not only where the battery runs low.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SortieEnd {
    pub sortie: u32,
    pub dps_left: usize,
}

/// Every UAV's planned sortie ends, in order.
pub type SortieEnds = Vec<VecDeque<SortieEnd>>;

/// What the last plan was, for a report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlanReport {
    /// The makespan the planner counted, seconds from the mission's start.
    pub planned_makespan_s: f64,
    pub lanes: String,
    pub margin_dp: f64,
    pub evaluations: u64,
    pub cut_by_clock: bool,
    /// Candidates flown in the simulator to choose among (0 for a replanning).
    pub candidates_flown: usize,
    /// Whether its DPs are detected from their best sightings (`Mission::sightings`) instead
    /// of from over their centres.
    pub sightings: bool,
}

/// A plan: the routes and how it was found.
#[derive(Debug, Clone)]
pub struct Plan {
    pub routes: Routes,
    pub sortie_ends: SortieEnds,
    pub report: PlanReport,
}

/// What is still to cover, as the fleet believes (each DP's most any flying UAV believes it
/// has): per DP (row-major) the coverage a detection there can still add (its best quality
/// less the belief; 0 for DPs not surveyed, in a keep-out, or believed sensed already: the
/// follower skips those), and the coverage in DP units the threshold still needs.
struct Wanted {
    gains: Vec<f64>,
    needed: f64,
    /// Whether the gains are the best sightings' (else the centres' at their best height).
    sightings: bool,
}

impl Wanted {
    fn of(env: &Env, fleet: &[usize], sightings: bool) -> Wanted {
        let m = env.mission();
        let surveyed = m.surveyed_plots();
        let passable = m.passable_plots();
        let plots = env.plot_grid();
        let best: Vec<f64> = if sightings {
            (0..m.best_qualities().len())
                .map(|j| m.sightings(plots.plot(j))[0].quality)
                .collect()
        } else {
            m.best_qualities().to_vec()
        };
        let q_th = env.scenario().detection.quality_threshold;
        let believed: Vec<f64> = (0..best.len())
            .map(|j| {
                fleet
                    .iter()
                    .map(|&i| env.network().belief_map(i)[j] as f64)
                    .fold(0.0, f64::max)
            })
            .collect();
        let gains = (0..best.len())
            .map(|j| {
                if !surveyed[j] || !passable[j] || believed[j] >= q_th {
                    return 0.0;
                }
                let g = best[j] - believed[j];
                if g > 0.02 { g } else { 0.0 }
            })
            .collect();
        let covered: f64 = (0..best.len())
            .filter(|&j| surveyed[j])
            .map(|j| believed[j])
            .sum();
        let needed =
            env.scenario().detection.coverage_threshold * m.surveyed_count() as f64 - covered;
        Wanted {
            gains,
            needed,
            sightings,
        }
    }

    /// The snake `lanes` lay through what is wanted, for a plan that flies `target` of gain:
    /// petals through only the DPs nearest the pads that hold it (a DP left out far away
    /// saves its way there and back; lanes leave theirs in the gaps between runs).
    fn snake(&self, model: &Model, lanes: Lanes, target: f64) -> Snake {
        let (Lanes::Petals { .. }, Some(pad)) = (lanes, model.pads_centre_m()) else {
            return Snake::new(model, &self.gains, lanes);
        };
        let plots = model.plots;
        let mut by_distance: Vec<(f64, usize)> = (0..self.gains.len())
            .filter(|&j| self.gains[j] > 0.0)
            .map(|j| (model.path_m(pad, plots.centre_m(plots.plot(j))), j))
            .collect();
        by_distance.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut kept = vec![0.0; self.gains.len()];
        let mut sum = 0.0;
        for (_, j) in by_distance {
            if sum >= target {
                break;
            }
            kept[j] = self.gains[j];
            sum += self.gains[j];
        }
        Snake::new(model, &kept, lanes)
    }
}

/// One candidate over `snake` (its `lanes`): `margin_dp` beyond the threshold,
/// counted by `model`, its DPs detected as `wanted` counts them.
fn plan_one(
    env: &Env,
    model: &Model,
    snake: &Snake,
    wanted: &Wanted,
    lanes: Lanes,
    margin_dp: f64,
) -> Option<Plan> {
    let needed = wanted.needed;
    let available = snake.run_gain(0, snake.len());
    let target = (needed + margin_dp).min(available).max(0.0);
    if model.vehicles.is_empty() || snake.is_empty() {
        return None;
    }
    let initial = split::initial_cuts(snake, model.vehicles.len(), target);
    let mut memo = split::PieceTimes::new();
    let (split, report) = fleet_split::search(
        initial,
        snake.len(),
        BUDGET_EVALUATIONS,
        CLOCK_CAP,
        |cuts| split::evaluate(model, snake, cuts, target, &mut memo),
    )?;
    let mut routes: Routes = vec![VecDeque::new(); env.uav_count()];
    let mut sortie_ends: SortieEnds = vec![VecDeque::new(); env.uav_count()];
    for (v, &p) in split.pieces.iter().enumerate() {
        let slice = &snake.plots[p.a..p.b];
        let uav = model.vehicles[v].uav;
        let route = &mut routes[uav];
        if p.reverse {
            route.extend(slice.iter().rev());
        } else {
            route.extend(slice.iter());
        }
        let sortie = env.uavs()[uav].sorties;
        sortie_ends[uav] = split::piece_sortie_ends(model, snake, v, p)
            .into_iter()
            .enumerate()
            .map(|(k, dps_left)| SortieEnd {
                sortie: sortie + k as u32,
                dps_left,
            })
            .collect();
    }
    Some(Plan {
        routes,
        sortie_ends,
        report: PlanReport {
            planned_makespan_s: split.makespan * env.scenario().time.step_s,
            lanes: lanes.label(),
            margin_dp,
            evaluations: report.evaluations,
            cut_by_clock: report.cut_by_clock,
            candidates_flown: 0,
            sightings: wanted.sightings,
        },
    })
}

/// The UAVs flying now (active, not landed for good).
fn flying_now(env: &Env) -> Vec<bool> {
    env.uavs().iter().map(|u| u.active).collect()
}

/// The indices of the UAVs flying now.
fn fleet_now(env: &Env) -> Vec<usize> {
    (0..env.uav_count())
        .filter(|&i| env.uavs()[i].active)
        .collect()
}

/// What the planner would fly from the state `env` is in, by its counts alone (no candidate
/// flown), its DPs detected from their best sightings or (`sightings` false) from over their
/// centres: the survivors' routes after a loss, or a teacher's answer for any mid-mission state.
pub fn plan_from(env: &Env, sightings: bool) -> Option<Plan> {
    let fleet = fleet_now(env);
    let model = Model::new(env, &fleet);
    let wanted = Wanted::of(env, &fleet, sightings);
    Lanes::candidates(&model)
        .into_iter()
        .filter_map(|lanes| {
            let snake = wanted.snake(&model, lanes, wanted.needed);
            plan_one(env, &model, &snake, &wanted, lanes, 0.0)
        })
        .min_by(|a, b| {
            a.report
                .planned_makespan_s
                .total_cmp(&b.report.planned_makespan_s)
        })
}

/// The best of the candidates for `env`'s episode as `judge` ranks them (completion time, then
/// energy per UAV; lower first): per orientation of the lanes, the plain candidate is planned
/// and flown by the route follower, and the power its UAVs drew while surveying (slopes and
/// turns cost more than level flight: the sorties end sooner) plans the others. `judge` gets
/// the follower's flight where one was flown (the plain candidate's), so it need not fly it
/// again; a teacher judges by its pupil's own flight instead.
pub fn plan_judged_by(
    env: &Env,
    mut judge: impl FnMut(&Plan, Option<&Flight>) -> (f64, f64),
) -> Option<Plan> {
    let fleet = fleet_now(env);
    let model = Model::new(env, &fleet);
    let surveyed = env.mission().surveyed_count() as f64;
    let mut judged: Vec<((f64, f64), Plan)> = Vec::new();
    // Detected from over the centres, and from the best sightings: neither wins everywhere
    // (sightings gain a cycle in ten on the paper's square; on survey-fuji their wider
    // moves cost a third sortie), so both are flown.
    for sightings in [false, true] {
        let wanted = Wanted::of(env, &fleet, sightings);
        // Each kind of lanes' plain candidate, by the counts (the snake's tables do not depend
        // on the power: lanes serve every candidate with one snake, petals keep what each
        // margin needs).
        let plains: Vec<(Lanes, Snake, Plan)> = Lanes::candidates(&model)
            .into_iter()
            .filter_map(|lanes| {
                let snake = wanted.snake(&model, lanes, wanted.needed);
                let plain = plan_one(env, &model, &snake, &wanted, lanes, 0.0)?;
                Some((lanes, snake, plain))
            })
            .collect();
        let best_planned_s = plains
            .iter()
            .map(|p| p.2.report.planned_makespan_s)
            .fold(f64::INFINITY, f64::min);
        for (lanes, snake, plain) in plains {
            // A kind whose count is far behind the best is not flown (survey areas' lanes
            // behind the petals: 2668-3300 s counted against 1980 on survey-fuji, flown
            // 2603-3043 against 1876).
            if plain.report.planned_makespan_s > PLANNED_SHARE * best_planned_s {
                continue;
            }
            // One flight of the plain candidate measures the power; the rest plan with it.
            let flight = Flight::of(env, &plain);
            let measured = model.clone().with_survey_power_w(flight.survey_w);
            judged.push((judge(&plain, Some(&flight)), plain));
            for margin in MARGINS.map(|share| share * surveyed) {
                let snake = match lanes {
                    Lanes::Petals { .. } => &wanted.snake(&model, lanes, wanted.needed + margin),
                    _ => &snake,
                };
                if let Some(plan) = plan_one(env, &measured, snake, &wanted, lanes, margin) {
                    judged.push((judge(&plan, None), plan));
                }
            }
        }
    }
    let count = judged.len();
    judged
        .into_iter()
        .min_by(|a, b| (a.0.0.total_cmp(&b.0.0)).then(a.0.1.total_cmp(&b.0.1)))
        .map(|(_, mut plan)| {
            plan.report.candidates_flown = count;
            plan
        })
}

/// A candidate's flight in the simulator, from the episode's state.
pub struct Flight {
    /// Completion time (T_end where the threshold was not reached).
    pub completion_s: f64,
    pub energy_per_uav_j: f64,
    /// Mean power drawn by a surveying UAV, W.
    pub survey_w: f64,
}

impl Flight {
    fn of(env: &Env, plan: &Plan) -> Flight {
        let mut sim = env.clone();
        let mut pilot = RoutePlanner::flying(plan);
        let mut before: Vec<(f64, bool)> = sim
            .uavs()
            .iter()
            .map(|u| (u.energy_used_j, u.phase.surveys()))
            .collect();
        let (mut joules, mut steps) = (0.0, 0u64);
        crate::planner::fly(&mut sim, &mut pilot, |env| {
            for (b, u) in before.iter_mut().zip(env.uavs()) {
                if b.1 && u.phase.surveys() && u.active {
                    joules += u.energy_used_j - b.0;
                    steps += 1;
                }
                *b = (u.energy_used_j, u.phase.surveys());
            }
        });
        let m = sim.metrics();
        let step_s = env.scenario().time.step_s;
        Flight {
            completion_s: m.completion_or_end_s(env.scenario().time.end_s),
            energy_per_uav_j: m.energy_per_uav_j(),
            survey_w: if steps > 0 {
                joules / (steps as f64 * step_s)
            } else {
                f64::NAN
            },
        }
    }
}

/// The route planner as a pilot.
#[derive(Debug, Clone, Default)]
pub struct RoutePlanner {
    follower: RouteFollower,
    flying: Vec<bool>,
    /// Routes to fly as they are at the next reset (a candidate being judged), with their
    /// sortie ends and whether to detect from the sightings.
    fixed: Option<(Routes, SortieEnds, bool)>,
    /// A candidate's flight being judged: a loss in it is planned for by the counts alone
    /// (judging those plans by flights of their own would nest flights without end).
    judging: bool,
    /// Per UAV, the sortie ends still ahead on the routes flown now.
    sortie_ends: SortieEnds,
    report: Option<PlanReport>,
    /// Per UAV while it surveys: the DP it flies to and the nearest it has come to it, to
    /// tell when it was flown away from its route by another hand (a learner the planner
    /// teaches, an operator's stick, a live vehicle).
    legs: Vec<Option<([usize; 2], f64)>>,
    /// Plans made again this episode because a UAV was flown off its route.
    off_route_replans: usize,
}

/// A UAV this much farther from the DP it flies to than it has been is off its route: the
/// follower only ever closes on it, and one step at full speed moves 10 m a component.
const OFF_ROUTE_M: f64 = 15.0;

impl RoutePlanner {
    /// A pilot that flies `plan`'s routes and sortie ends (replanning when who is flying
    /// changes or a UAV is flown off its route).
    pub fn flying(plan: &Plan) -> RoutePlanner {
        RoutePlanner {
            fixed: Some((
                plan.routes.clone(),
                plan.sortie_ends.clone(),
                plan.report.sightings,
            )),
            judging: true,
            ..RoutePlanner::default()
        }
    }

    /// How the routes flown now were planned.
    pub fn report(&self) -> Option<&PlanReport> {
        self.report.as_ref()
    }

    /// Plans made again this episode because a UAV was flown off its route.
    pub fn off_route_replans(&self) -> usize {
        self.off_route_replans
    }

    /// What the planner's routes lead each UAV to from the state `env` is in, at a decision
    /// of a pilot that is not this one (a learner it teaches): planned at the episode's start
    /// (its candidates flown), planned again from here when who is flying changed or, with
    /// `strayed`, because the pupil did not fly what it was told; None for a UAV not flying
    /// or with nothing left on its route.
    pub fn targets_at_decision(&mut self, env: &Env, strayed: bool) -> Vec<Option<[usize; 2]>> {
        if self.follower.routes.len() != env.uav_count() {
            self.reset(env);
        }
        let flying = flying_now(env);
        if flying != self.flying || strayed {
            self.off_route_replans += usize::from(strayed);
            let plan = plan_from(env, self.follower.sightings);
            self.take(env, plan);
        }
        (0..env.uav_count())
            .map(|i| {
                if !flying[i] {
                    return None;
                }
                self.follower.next_at_decision(env, i)
            })
            .collect()
    }

    /// Whether a surveying UAV has been flown away from the DP its route leads it to since
    /// the last step (the legs updated either way).
    fn flown_off_route(&mut self, env: &Env) -> bool {
        let plots = env.plot_grid();
        let airspace = &env.mission().area.airspace;
        self.legs.resize(env.uav_count(), None);
        let mut off = false;
        for (i, leg) in self.legs.iter_mut().enumerate() {
            let u = &env.uavs()[i];
            let next = self.follower.route(i).next();
            let (true, Some(next)) = (u.active && u.phase.surveys(), next) else {
                *leg = None;
                continue;
            };
            // Along the way round the keep-outs the follower flies (the straight line to the
            // DP can grow while it goes round one); on a clear line, to the nearest point of
            // the DP, as it flies to a sighting anywhere over it (the way to the DP's square
            // only shrinks on a straight line to a point in it; the way to its centre can
            // grow).
            let p = u.position_m.xy();
            let centre = plots.centre_m(next);
            let d = if airspace.is_clear(p, centre) {
                let corner = plots.corner_m(next);
                let side = crate::geometry::Vector2::repeat(plots.plot_size_m());
                crate::geometry::distance_to_rect_m(p, corner, corner + side)
            } else {
                airspace.along_path(p, centre, |a, b| crate::geometry::distance(&a, &b))
            };
            *leg = match *leg {
                Some((to, nearest)) if to == next => {
                    off |= d > nearest + OFF_ROUTE_M;
                    Some((to, nearest.min(d)))
                }
                _ => Some((next, d)),
            };
        }
        off
    }

    /// The best candidate for `env`'s episode, judged by flying each in the simulator: per
    /// orientation of the lanes, the plain candidate is planned and flown, and the power its
    /// UAVs drew while surveying (slopes and turns cost more than level flight: the sorties
    /// end sooner) plans the others, each flown too.
    pub fn plan_judged(env: &Env) -> Option<Plan> {
        plan_judged_by(env, |plan, flight| match flight {
            Some(f) => (f.completion_s, f.energy_per_uav_j),
            None => {
                let f = Flight::of(env, plan);
                (f.completion_s, f.energy_per_uav_j)
            }
        })
    }

    fn take(&mut self, env: &Env, plan: Option<Plan>) {
        let sightings = self.follower.sightings;
        let (routes, ends, report) = match plan {
            Some(p) => (p.routes, p.sortie_ends, Some(p.report)),
            None => (vec![VecDeque::new(); env.uav_count()], Vec::new(), None),
        };
        let sightings = report.as_ref().map_or(sightings, |r| r.sightings);
        self.fly(env, routes, ends, sightings);
        self.report = report;
    }

    /// Flies `routes` from now, ending sorties at `ends`, keeping the UAVs apart, for the
    /// fleet flying now, detecting from the sightings or over the centres.
    fn fly(&mut self, env: &Env, routes: Routes, mut ends: SortieEnds, sightings: bool) {
        ends.resize(env.uav_count(), VecDeque::new());
        self.sortie_ends = ends;
        self.follower = RouteFollower::new(env, routes);
        self.follower.keep_apart = true;
        self.follower.sightings = sightings;
        self.flying = flying_now(env);
        // The legs were those of the old routes.
        self.legs.clear();
    }
}

impl Pilot for RoutePlanner {
    fn reset(&mut self, env: &Env) {
        self.off_route_replans = 0;
        match self.fixed.take() {
            Some((routes, ends, sightings)) => self.fly(env, routes, ends, sightings),
            None => {
                let plan = Self::plan_judged(env);
                self.take(env, plan);
            }
        }
    }

    fn act(&mut self, env: &Env, actions: &mut [[f64; 3]]) {
        if self.follower.routes.len() != env.uav_count() {
            self.reset(env);
        }
        let flying = flying_now(env);
        // Who is flying changed, or a UAV was flown off its route: the routes from here. A
        // loss is planned for as the start is (candidates flown from the state the fleet is
        // in); a UAV flown off its route, which another hand may do every few steps, by the
        // counts alone.
        let off_route = self.flown_off_route(env);
        if flying != self.flying || off_route {
            self.off_route_replans += usize::from(off_route);
            let plan = if off_route || self.judging {
                plan_from(env, self.follower.sightings)
            } else {
                Self::plan_judged(env)
            };
            self.take(env, plan);
        }
        self.follower.act(env, &flying, actions);
    }

    fn homeward(&mut self, env: &Env) -> Vec<usize> {
        let mut home = Vec::new();
        for (i, ends) in self.sortie_ends.iter_mut().enumerate() {
            let u = &env.uavs()[i];
            // A sortie the battery ended before its planned end has no end left to plan.
            while ends.front().is_some_and(|e| e.sortie < u.sorties) {
                ends.pop_front();
            }
            let left = self.follower.routes.get(i).map_or(0, VecDeque::len);
            if let Some(e) = ends.front()
                && e.sortie == u.sorties
                && u.active
                && u.phase.surveys()
                && left <= e.dps_left
            {
                ends.pop_front();
                home.push(i);
            }
        }
        home
    }

    fn planned_route_m(&self, env: &Env, uav: usize) -> Vec<crate::geometry::Point3> {
        self.follower.planned_route_m(env, uav)
    }

    fn notes(&self) -> Vec<String> {
        let Some(r) = &self.report else {
            return vec!["no plan: nothing left to fly".into()];
        };
        let mut line = format!(
            "planned makespan {:.0} s ({}, {:.0} DP margin, detected {}), {} evaluations, best \
             of {} candidates flown",
            r.planned_makespan_s,
            r.lanes,
            r.margin_dp,
            if r.sightings {
                "from the best sightings"
            } else {
                "over the centres"
            },
            r.evaluations,
            r.candidates_flown
        );
        if r.cut_by_clock {
            line.push_str(&format!(
                "; the search was cut by its {} s wall-clock cap",
                CLOCK_CAP.as_secs()
            ));
        }
        if self.off_route_replans > 0 {
            line.push_str(&format!(
                "; planned again {} times after a UAV was flown off its route",
                self.off_route_replans
            ));
        }
        vec![line]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point2;
    use crate::planner::fly;
    use crate::scenario::{Failure, Scenario};
    use crate::sim::Mission;
    use std::path::Path;
    use std::sync::Arc;

    fn mission(s: Scenario) -> Arc<Mission> {
        Arc::new(Mission::new(s, Path::new(".")).unwrap())
    }

    /// `scenarios/survey-fuji.toml`: an area with a pond left out, a hut's no-fly zone, one
    /// takeoff site and two sorties per UAV.
    fn survey_fuji() -> (Scenario, Arc<Mission>) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let s = Scenario::load(&dir.join("survey-fuji.toml")).unwrap();
        (s.clone(), Arc::new(Mission::new(s, &dir).unwrap()))
    }

    /// Flies `env` with the route planner, checking that no DP is in two UAVs' routes (no
    /// two UAVs are planned over one DP in one cycle); returns the pilot and the lowest
    /// battery seen.
    fn fly_checked(env: &mut Env) -> (RoutePlanner, f64) {
        let plan = RoutePlanner::plan_judged(env).unwrap();
        let mut all: Vec<[usize; 2]> = plan.routes.iter().flatten().copied().collect();
        let n = all.len();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), n, "a DP in two routes");
        let mut pilot = RoutePlanner::flying(&plan);
        let mut lowest_j = f64::INFINITY;
        fly(env, &mut pilot, |env| {
            for u in env.uavs().iter().filter(|u| u.active) {
                lowest_j = lowest_j.min(u.battery_j);
            }
        });
        assert_eq!(pilot.follower.routes.len(), env.uav_count());
        assert_eq!(
            pilot.off_route_replans(),
            0,
            "no UAV was flown off its route"
        );
        (pilot, lowest_j)
    }

    #[test]
    fn detecting_from_the_sightings_finishes_sooner_than_from_the_centres_on_the_same_routes() {
        // The rule: the same routes flown from the DPs' best sightings hold the routes' timing
        // (as many detections by each step) and see more of the DPs than from over their
        // centres (Fuji 8: 389 of 400 DPs' worth at best from the centres), so the fleet
        // reaches the threshold sooner over a few episodes.
        let mut s = Scenario::default();
        s.terrain.source = "fuji:8".into();
        let m = mission(s);
        let mut total_s = [0.0; 2];
        for seed in 1_000_000..1_000_005 {
            let start = Env::with_seed(m.clone(), seed);
            let plan = plan_from(&start, true).unwrap();
            let mut detections_by_600_s = [0; 2];
            for (k, sightings) in [false, true].into_iter().enumerate() {
                let mut plan = plan.clone();
                plan.report.sightings = sightings;
                let mut pilot = RoutePlanner::flying(&plan);
                let mut env = start.clone();
                fly(&mut env, &mut pilot, |env| {
                    if env.step_index() == 600 {
                        detections_by_600_s[k] = env.metrics().detections;
                    }
                });
                total_s[k] += env.metrics().completion_time_s.unwrap();
            }
            assert_eq!(
                detections_by_600_s[0], detections_by_600_s[1],
                "seed {seed}"
            );
        }
        assert!(total_s[1] < total_s[0], "{total_s:?}");
    }

    #[test]
    fn helpers_never_circle_a_dp_that_no_detection_can_add_to() {
        // The bug: a plan counted with the sightings' qualities, flown over the centres, left
        // the fleet short of the threshold with only DPs whose best from the centre is below
        // Q_th unsensed; the helpers went back to the nearest of them for ever, and the
        // episode ran to its end at coverage 0.8387 (Fuji 8, seed 1,000,001).
        let mut s = Scenario::default();
        s.terrain.source = "fuji:8".into();
        let mut env = Env::with_seed(mission(s), 1_000_001);
        let mut plan = plan_from(&env, true).unwrap();
        plan.report.sightings = false;
        fly(&mut env, &mut RoutePlanner::flying(&plan), |_| {});
        let m = env.metrics();
        assert!(m.completion_time_s.is_some_and(|t| t < 1000.0), "{m:?}");
    }

    #[test]
    fn route_plans_reach_the_target_in_the_simulator_on_the_paper_square() {
        // The rule: on real terrain the planned routes complete the mission, no UAV leaves
        // the task space, none collides, and no DP is planned for two UAVs.
        for (tile, uavs, seed) in [(8, 4, 1_000_000), (9, 4, 1_000_003), (8, 2, 5), (3, 15, 7)] {
            let mut s = Scenario::default();
            s.terrain.source = format!("fuji:{tile}");
            s.fleet.uavs = uavs;
            let mut env = Env::with_seed(mission(s), seed);
            fly_checked(&mut env);
            let m = env.metrics();
            assert!(m.completion_time_s.is_some(), "fuji:{tile} {uavs}: {m:?}");
            assert_eq!((m.flyouts, m.collisions), (0, 0), "fuji:{tile} {uavs}");
        }
    }

    #[test]
    fn route_plans_keep_out_of_zones_and_keep_the_battery_reserve() {
        // The rule: over a survey area with a no-fly zone and two sorties per UAV, the route
        // planner's flight spends no second inside a zone, never leaves the task space, keeps
        // every battery above its reserve (the returns come in time) and completes.
        let (s, m) = survey_fuji();
        let reserve_j = s.fleet.battery_reserve * s.energy.battery_j;
        let mut env = Env::with_seed(m, 0);
        let (_, lowest_j) = fly_checked(&mut env);
        let m = env.metrics();
        assert!(m.completion_time_s.is_some(), "{m:?}");
        assert_eq!(m.nofly_violations_s, 0.0);
        assert_eq!(m.flyouts, 0);
        assert!(
            lowest_j >= 0.9 * reserve_j,
            "{lowest_j} J left, reserve {reserve_j} J"
        );
        assert!(m.sorties.iter().all(|&n| n >= 2), "{:?}", m.sorties);
    }

    #[test]
    fn issue_34_sorties_end_near_the_pads_on_a_survey_area() {
        // The rule: with a takeoff site, the planner ends each sortie where the way home is
        // short and the simulator flies it so. On survey-fuji (the pads at the area's corner,
        // 3 km across, two sorties each) every planned sortie end is within 1 km of the pads,
        // every UAV is sent home by its plan (no battery forces a third sortie), and the
        // mission completes below 2000 s (2289 s with lanes cut where the battery ran low).
        let (_, m) = survey_fuji();
        let mut env = Env::with_seed(m, 0);
        let plan = RoutePlanner::plan_judged(&env).unwrap();
        assert!(plan.report.lanes.contains("petals"), "{:?}", plan.report);
        let pads = env.mission().pads_m.clone();
        let plots = env.plot_grid();
        for (i, (route, ends)) in plan.routes.iter().zip(&plan.sortie_ends).enumerate() {
            assert_eq!(ends.len(), 1, "UAV {i}: {ends:?}");
            for e in ends {
                let last = route[route.len() - 1 - e.dps_left];
                let d = (plots.centre_m(last) - pads[i]).abs().max();
                assert!(d <= 1000.0, "UAV {i} ends a sortie {d:.0} m from its pad");
            }
        }
        let mut pilot = RoutePlanner::flying(&plan);
        fly(&mut env, &mut pilot, |_| {});
        let m = env.metrics();
        assert_eq!(m.sorties, vec![2, 2, 2, 2]);
        assert!(pilot.sortie_ends.iter().all(VecDeque::is_empty));
        let t = m.completion_time_s.unwrap();
        assert!(t < 2000.0, "{t} s");
        assert_eq!((m.nofly_violations_s, m.flyouts, m.collisions), (0.0, 0, 0));
    }

    #[test]
    fn replanning_after_a_loss_covers_what_the_lost_uav_had_left() {
        // UAV 0 lost at 300 s: the survivors' new routes still reach the threshold, and its
        // share is not simply dropped (they fly longer than without the loss).
        let mut s = Scenario::default();
        s.terrain.source = "fuji:8".into();
        let whole = {
            let mut env = Env::with_seed(mission(s.clone()), 1_000_000);
            fly(&mut env, &mut RoutePlanner::default(), |_| {});
            env.metrics()
        };
        s.fleet.failures = vec![Failure {
            uav: 0,
            at_s: 300.0,
        }];
        let mut env = Env::with_seed(mission(s), 1_000_000);
        let mut pilot = RoutePlanner::default();
        fly(&mut env, &mut pilot, |_| {});
        let m = env.metrics();
        let (t, t0) = (
            m.completion_time_s.unwrap(),
            whole.completion_time_s.unwrap(),
        );
        assert!(t > t0, "{t} after the loss, {t0} without");
        // The survivors' plan was made after the loss (three UAVs need longer than the four
        // did), its candidates flown from the state they were in.
        let report = pilot.report().unwrap();
        assert!(report.candidates_flown > 0, "{report:?}");
        assert!(
            report.planned_makespan_s > t0,
            "{report:?}, {t0} s without the loss"
        );
        assert!(plan_from(&env, true).is_none() || env.is_done());
    }

    #[test]
    fn a_uav_flown_off_its_route_gets_a_new_plan_from_where_it_is() {
        // Issue 34: another hand flies UAV 1 away from its route for 20 s (an operator's
        // stick, a learner the planner teaches); the planner notices at once, plans every
        // route again from the state it is in, and the mission still completes without a
        // collision or a fly-out. Flown undisturbed, it never replans.
        let mut s = Scenario::default();
        s.terrain.source = "fuji:8".into();
        let m = mission(s);
        let mut env = Env::with_seed(m.clone(), 3);
        let mut pilot = RoutePlanner::default();
        pilot.reset(&env);
        let centre = Point2::new(1000.0, 1000.0);
        let mut actions = vec![[0.0; 3]; env.uav_count()];
        let mut replans_when_released = None;
        while !env.is_done() {
            pilot.act(&env, &mut actions);
            let t = env.step_index();
            if (200..220).contains(&t) {
                // Towards the task space's centre, away from wherever its route goes.
                let p = env.uavs()[1].position_m.xy();
                let next = pilot
                    .follower
                    .route(1)
                    .next()
                    .map(|d| env.plot_grid().centre_m(d));
                let away = next.map_or(centre - p, |n| p - n);
                let inwards = centre - p;
                let dir = if away.dot(&inwards) >= 0.0 {
                    away
                } else {
                    inwards
                };
                let dir = dir / dir.norm().max(1e-9);
                // Holding mid-band over the ground ahead, as a pilot on the stick would (the
                // hand's own fly-outs are not the planner's).
                let f = &env.scenario().flight;
                let ahead = p + dir * f.max_speed_horizontal_mps;
                let ground = env.terrain().elevation_m(ahead.x, ahead.y);
                let z = env.uavs()[1].position_m.z;
                let climb =
                    ((ground + f.band().mid_m() - z) / f.max_speed_vertical_mps).clamp(-1.0, 1.0);
                actions[1] = [dir.x, dir.y, climb];
            }
            if t == 220 {
                replans_when_released = Some(pilot.off_route_replans());
            }
            env.step(&actions).unwrap();
        }
        let replans = replans_when_released.unwrap();
        assert!(replans >= 1, "never noticed");
        assert!(
            pilot.notes()[0].contains("flown off its route"),
            "{:?}",
            pilot.notes()
        );
        let metrics = env.metrics();
        assert!(metrics.completion_time_s.is_some(), "{metrics:?}");
        assert_eq!((metrics.flyouts, metrics.collisions), (0, 0));
        let mut undisturbed = Env::with_seed(m, 3);
        let mut pilot = RoutePlanner::default();
        fly(&mut undisturbed, &mut pilot, |_| {});
        assert_eq!(pilot.off_route_replans(), 0);
    }

    #[test]
    fn a_replanning_takes_the_state_it_is_in() {
        // Mid-mission, the plan from here covers only what is still unsensed: no route holds
        // a DP the fleet believes sensed.
        let mut s = Scenario::default();
        s.terrain.source = "fuji:8".into();
        let mut env = Env::with_seed(mission(s), 4);
        let mut pilot = RoutePlanner::default();
        pilot.reset(&env);
        let mut actions = vec![[0.0; 3]; env.uav_count()];
        for _ in 0..300 {
            pilot.act(&env, &mut actions);
            env.step(&actions).unwrap();
        }
        let plan = plan_from(&env, true).unwrap();
        let q_th = env.scenario().detection.quality_threshold as f32;
        let plots = env.plot_grid();
        for p in plan.routes.iter().flatten() {
            assert!(
                env.visitation_map()[plots.index(*p)] < q_th,
                "{p:?} is sensed"
            );
        }
        assert!(plan.routes.iter().map(VecDeque::len).sum::<usize>() > 0);
    }

    #[test]
    fn one_seed_one_plan() {
        let mut s = Scenario::default();
        s.terrain.source = "fuji:9".into();
        let m = mission(s);
        let plan = || {
            let env = Env::with_seed(m.clone(), 12);
            RoutePlanner::plan_judged(&env).unwrap().routes
        };
        assert_eq!(plan(), plan());
    }

    #[test]
    fn an_impossible_mission_is_refused_with_its_shortfall() {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.time.end_s = 600.0;
        let env = Env::with_seed(mission(s), 1);
        let e = crate::sim::bound::completion_bound(&env)
            .shortfall(env.scenario().time.end_s)
            .unwrap();
        assert!(e.contains("at least 340 detections"), "{e}");
        assert!(e.contains("most 240"), "{e}");
    }
}
