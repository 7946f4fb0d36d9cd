//! The simulator flying a survey plan: `sim::Env` (energy, sorties, communication, losses as
//! every mission flies them) with [`SurveyPilot`] at the controls, photos taken where the
//! plan puts them.
//!
//! The pilot flies each sortie by its clock: every step it asks for the route's point one
//! step on (the plan's legs keep the speed limits, so the UAV gets there), and the photos
//! planned inside that step are taken where the UAV flew through their time, once the step
//! shows it did. At a sortie's end it sends its UAV home (`Env::send_home`): the simulator's
//! autopilot lands it, swaps its battery and climbs it again, and the next sortie starts at
//! the top of that climb. Should the simulator call a UAV home first (its battery), or a UAV
//! be lost (`[fleet] failures`), what is left is planned again from where each UAV is: a lost
//! UAV's share goes to the others by the fleet's rule.

use crate::geometry::Point3;
use crate::planner::Pilot;
use crate::sim::{Env, Mission, Phase};
use crate::survey::camera::Camera;
use crate::survey::lines::Pass;
use crate::survey::pose::Pose;
use crate::survey::route::{Builder, PassPart, PlannedPhoto, Sortie};
use crate::survey::targets::Targets;
use crate::survey::{Context, SurveyPlan, fleet};
use std::collections::HashSet;
use std::sync::Arc;

/// How near the point asked for a UAV must be after a step for its photos to count, metres.
const REACHED_M: f64 = 0.5;

/// A photo the simulated camera took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakenPhoto {
    pub uav: usize,
    /// Which of its sorties, from 1.
    pub sortie: u32,
    /// Seconds from the mission's start.
    pub time_s: f64,
    /// Where it was taken (the flown position) and the camera's attitude.
    pub pose: Pose,
    pub pass: usize,
    pub index: usize,
}

/// One UAV's progress through its plan.
#[derive(Debug, Clone)]
struct Progress {
    sorties: Vec<Sortie>,
    at: usize,
    /// Seconds along the current sortie; None before it starts.
    clock_s: Option<f64>,
    /// Its last sortie is flown and it has been sent home for good (or hovers, without a pad).
    done: bool,
    /// Plan again at the next chance: the simulator took over, or it has a lost UAV's share.
    replan: bool,
    extra: Vec<PassPart>,
    was_active: bool,
}

/// A photo planned inside the step being flown.
#[derive(Debug, Clone, Copy)]
struct Pending {
    uav: usize,
    photo: PlannedPhoto,
    from: Point3,
    to: Point3,
    fraction: f64,
    step: u64,
}

/// The pilot that flies a survey plan.
pub struct SurveyPilot {
    mission: Arc<Mission>,
    camera: Camera,
    targets: Targets,
    passes: Arc<Vec<Pass>>,
    planned: Vec<Vec<Sortie>>,
    progress: Vec<Progress>,
    taken: Vec<TakenPhoto>,
    taken_set: HashSet<(usize, usize)>,
    pending: Vec<Pending>,
    /// (UAV, for good) for the driver to send home after the step.
    home: Vec<(usize, bool)>,
}

impl SurveyPilot {
    pub fn new(
        mission: Arc<Mission>,
        camera: Camera,
        targets: Targets,
        plan: &SurveyPlan,
    ) -> SurveyPilot {
        let mut planned = vec![Vec::new(); mission.scenario.fleet.uavs];
        for r in &plan.routes {
            if let Some(slot) = planned.get_mut(r.uav) {
                *slot = r.sorties.clone();
            }
        }
        let mut pilot = SurveyPilot {
            mission,
            camera,
            targets,
            passes: Arc::new(plan.layout.passes.clone()),
            planned,
            progress: Vec::new(),
            taken: Vec::new(),
            taken_set: HashSet::new(),
            pending: Vec::new(),
            home: Vec::new(),
        };
        pilot.restart();
        pilot
    }

    fn restart(&mut self) {
        self.progress = self
            .planned
            .iter()
            .map(|s| Progress {
                sorties: s.clone(),
                at: 0,
                clock_s: None,
                done: s.is_empty(),
                replan: false,
                extra: Vec::new(),
                was_active: true,
            })
            .collect();
        self.taken.clear();
        self.taken_set.clear();
        self.pending.clear();
        self.home.clear();
    }

    /// The photos taken so far, in the order taken.
    pub fn photos(&self) -> &[TakenPhoto] {
        &self.taken
    }

    /// Whether every UAV has flown its plan (and, with a pad, landed), or is lost.
    pub fn is_finished(&self, env: &Env) -> bool {
        env.uavs()
            .iter()
            .zip(&self.progress)
            .enumerate()
            .all(|(i, (u, p))| {
                !u.active
                    || (p.done
                        && (env.mission().pads_m.get(i).is_none() || u.phase == Phase::Landed))
            })
    }

    /// After each step: the photos of the step counted where the UAV got there, and the
    /// UAVs whose sortie ended sent home.
    pub fn after_step(&mut self, env: &mut Env) {
        let dt = env.scenario().time.step_s;
        for p in std::mem::take(&mut self.pending) {
            let u = &env.uavs()[p.uav];
            if !u.active || (u.position_m - p.to).norm() > REACHED_M {
                continue;
            }
            let at = p.from + (u.position_m - p.from) * p.fraction;
            if self.taken_set.insert((p.photo.pass, p.photo.index)) {
                self.taken.push(TakenPhoto {
                    uav: p.uav,
                    sortie: u.sorties,
                    time_s: (p.step as f64 + p.fraction) * dt,
                    pose: Pose {
                        position_m: at,
                        ..p.photo.pose
                    },
                    pass: p.photo.pass,
                    index: p.photo.index,
                });
            }
        }
        for (uav, for_good) in std::mem::take(&mut self.home) {
            env.send_home(uav, for_good);
        }
    }

    /// What UAV `uav` has still to photograph: every part of its current and later sorties,
    /// less the photos taken.
    fn remaining(&self, uav: usize) -> Vec<PassPart> {
        let p = &self.progress[uav];
        let mut out = Vec::new();
        for s in p.sorties.iter().skip(p.at) {
            for part in &s.parts {
                let order = part.order();
                let first_left = order
                    .iter()
                    .position(|&k| !self.taken_set.contains(&(part.pass, k)));
                if let Some(k) = first_left {
                    out.push(part.split(k).1);
                }
            }
        }
        out.extend(p.extra.iter().copied());
        out
    }

    /// Seconds of its own plan UAV `uav` has left.
    fn busy_s(&self, uav: usize) -> f64 {
        let p = &self.progress[uav];
        let current = p.clock_s.unwrap_or(0.0);
        p.sorties
            .iter()
            .skip(p.at)
            .map(Sortie::duration_s)
            .sum::<f64>()
            - current
    }

    /// Plans UAV `uav`'s remaining work again from where it is.
    fn replan(&mut self, env: &Env, uav: usize) {
        let parts = self.remaining(uav);
        let u = &env.uavs()[uav];
        let ctx = Context::new(&self.mission, &self.camera, self.targets);
        let builder = Builder::new(&self.mission, &ctx, &self.passes, uav);
        let sorties = if parts.is_empty() {
            Vec::new()
        } else {
            builder.build(u.position_m, u.battery_j, &parts)
        };
        let p = &mut self.progress[uav];
        p.done = sorties.is_empty();
        p.sorties = sorties;
        p.at = 0;
        p.clock_s = None;
        p.replan = false;
        p.extra.clear();
        if p.done {
            self.home.push((uav, true));
        }
    }

    /// A UAV lost: its share to the UAVs still at work.
    fn share_out(&mut self, env: &Env, lost: usize) {
        let left = self.remaining(lost);
        self.progress[lost].done = true;
        self.progress[lost].extra.clear();
        if left.is_empty() {
            return;
        }
        let survivors: Vec<(usize, Point3, f64)> = (0..self.progress.len())
            .filter(|&i| i != lost && env.uavs()[i].active && !self.progress[i].done)
            .map(|i| (i, env.uavs()[i].position_m, self.busy_s(i)))
            .collect();
        if survivors.is_empty() {
            return;
        }
        let ctx = Context::new(&self.mission, &self.camera, self.targets);
        let shares = fleet::share(&self.mission, &ctx, &self.passes, &left, &survivors);
        for ((uav, _, _), share) in survivors.iter().zip(shares) {
            if !share.is_empty() {
                let p = &mut self.progress[*uav];
                p.extra.extend(share);
                p.replan = true;
            }
        }
    }
}

impl Pilot for SurveyPilot {
    fn reset(&mut self, _env: &Env) {
        self.restart();
    }

    fn act(&mut self, env: &Env, actions: &mut [[f64; 3]]) {
        if self.progress.len() != env.uav_count() {
            self.planned.resize(env.uav_count(), Vec::new());
            self.restart();
        }
        let s = env.scenario();
        let (dt, vh, vz) = (
            s.time.step_s,
            s.flight.max_speed_horizontal_mps,
            s.flight.max_speed_vertical_mps,
        );
        for i in 0..env.uav_count() {
            let active = env.uavs()[i].active;
            if self.progress[i].was_active && !active && !self.progress[i].done {
                self.share_out(env, i);
            }
            self.progress[i].was_active = active;
        }
        for (i, action) in actions.iter_mut().enumerate() {
            *action = [0.0; 3];
            let u = env.uavs()[i];
            if !u.active || self.progress[i].done {
                continue;
            }
            if u.phase != Phase::Surveying {
                // The simulator flies it (a climb, or a return it called itself).
                let p = &mut self.progress[i];
                if p.clock_s.is_some() {
                    p.clock_s = None;
                    p.replan = true;
                }
                continue;
            }
            let starts_here = {
                let p = &self.progress[i];
                p.clock_s.is_none()
                    && p.sorties
                        .get(p.at)
                        .and_then(|s| s.points.first())
                        .is_some_and(|q| (q.position_m - u.position_m).norm() <= 1.0)
            };
            if self.progress[i].replan || (self.progress[i].clock_s.is_none() && !starts_here) {
                self.replan(env, i);
                if self.progress[i].done {
                    continue;
                }
            }
            let p = &mut self.progress[i];
            let Some(sortie) = p.sorties.get(p.at) else {
                p.done = true;
                self.home.push((i, true));
                continue;
            };
            let t0 = p.clock_s.unwrap_or(0.0);
            let t1 = t0 + dt;
            let target = sortie.at(t1);
            let from = u.position_m;
            let d = target - from;
            *action = [
                (d.x / (vh * dt)).clamp(-1.0, 1.0),
                (d.y / (vh * dt)).clamp(-1.0, 1.0),
                (d.z / (vz * dt)).clamp(-1.0, 1.0),
            ];
            let opening = p.clock_s.is_none();
            for photo in &sortie.photos {
                let inside =
                    (photo.time_s > t0 || (opening && photo.time_s >= t0)) && photo.time_s <= t1;
                if inside {
                    self.pending.push(Pending {
                        uav: i,
                        photo: *photo,
                        from,
                        to: target,
                        fraction: (photo.time_s - t0) / dt,
                        step: env.step_index(),
                    });
                }
            }
            p.clock_s = Some(t1);
            if t1 >= sortie.duration_s() - 1e-9 {
                p.at += 1;
                p.clock_s = None;
                let last = p.at >= p.sorties.len();
                if last {
                    p.done = true;
                }
                if env.mission().pads_m.get(i).is_some() {
                    self.home.push((i, last));
                }
            }
        }
    }

    fn planned_route_m(&self, env: &Env, uav: usize) -> Vec<Point3> {
        let Some(p) = self.progress.get(uav) else {
            return Vec::new();
        };
        let _ = env;
        let t = p.clock_s.unwrap_or(0.0);
        p.sorties
            .iter()
            .skip(p.at)
            .enumerate()
            .flat_map(|(k, s)| {
                s.points
                    .iter()
                    .filter(move |q| k > 0 || q.time_s >= t)
                    .map(|q| q.position_m)
            })
            .collect()
    }
}

/// A plan flown in the simulator.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    pub photos: Vec<TakenPhoto>,
    /// From the first takeoff to the last landing (or the last photo without takeoff sites).
    pub completion_time_s: Option<f64>,
    pub sorties: Vec<u32>,
    pub energy_j: Vec<f64>,
    /// The fastest any UAV climbed or sank in one step, and the fastest along either
    /// horizontal axis (what the flight limits bound).
    pub max_vertical_speed_mps: f64,
    pub max_horizontal_speed_mps: f64,
    pub nofly_violations_s: f64,
    pub steps: u64,
}

/// Flies `plan` on `mission` until every UAV has flown it (or is lost), or the mission's
/// clock ends.
pub fn fly(mission: &Arc<Mission>, camera: &Camera, targets: Targets, plan: &SurveyPlan) -> Flight {
    let mut env = Env::new(mission.clone());
    let mut pilot = SurveyPilot::new(mission.clone(), camera.clone(), targets, plan);
    pilot.reset(&env);
    let mut actions = vec![[0.0; 3]; env.uav_count()];
    let dt = env.scenario().time.step_s;
    let (mut vz_max, mut vh_max) = (0.0f64, 0.0f64);
    let mut completion = None;
    while !env.is_done() {
        let before: Vec<(Point3, bool)> = env
            .uavs()
            .iter()
            .map(|u| (u.position_m, u.active))
            .collect();
        pilot.act(&env, &mut actions);
        if env.step(&actions).is_err() {
            break;
        }
        pilot.after_step(&mut env);
        for (u, (p, was)) in env.uavs().iter().zip(&before) {
            if *was {
                let d = u.position_m - p;
                vz_max = vz_max.max(d.z.abs() / dt);
                vh_max = vh_max.max(d.x.abs().max(d.y.abs()) / dt);
            }
        }
        if pilot.is_finished(&env) {
            completion = Some(env.time_s());
            break;
        }
    }
    let metrics = env.metrics();
    Flight {
        photos: pilot.photos().to_vec(),
        completion_time_s: completion,
        sorties: metrics.sorties,
        energy_j: metrics.energy_j,
        max_vertical_speed_mps: vz_max,
        max_horizontal_speed_mps: vh_max,
        nofly_violations_s: metrics.nofly_violations_s,
        steps: env.step_index(),
    }
}
