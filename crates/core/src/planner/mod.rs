//! Classical pilots that fly the simulator: a terrain-following boustrophedon (`lawnmower`),
//! the fleet's routes optimised for the makespan (`route`), both flown by `follow` and split
//! over the fleet by `fleet_split` (which mapping surveys share), the
//! nearest-unseen rule on the map pilots' discrete choices (`frontier`), seeded random
//! flight (`random`) and hovering in place (`hold`). Learned policies implement the same
//! [`Pilot`] trait.

pub mod evaluation;
pub mod fleet_split;
pub mod follow;
pub mod frontier;
pub mod lawnmower;
pub mod route;
pub mod teacher;

use crate::sim::Env;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

/// Something that chooses every UAV's action each step.
pub trait Pilot: Send + Sync {
    /// Prepares for the episode `env` has just been reset to.
    fn reset(&mut self, env: &Env);
    /// Writes one action in [-1, 1]^3 per UAV for the next step.
    fn act(&mut self, env: &Env, actions: &mut [[f64; 3]]);
    /// The points UAV `uav` means to fly through from here, in order, where the pilot plans
    /// ahead (the lawnmower's route); none for a pilot that decides step by step. What a
    /// ground station shows as the rest of the vehicle's mission.
    fn planned_route_m(&self, _env: &Env, _uav: usize) -> Vec<crate::geometry::Point3> {
        Vec::new()
    }
    /// What the pilot says of how it planned, one line each (the route planner's search);
    /// none for a pilot that does not plan.
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
    /// The UAVs whose planned sortie ends now (after `act`), for the loop that flies the
    /// pilot to send home before the step ([`step`]); none for a pilot that leaves the
    /// returns to the batteries.
    fn homeward(&mut self, _env: &Env) -> Vec<usize> {
        Vec::new()
    }
}

/// One step of `env` flown by `pilot`: its actions, the UAVs whose planned sortie ends sent
/// home, the step. Every loop that flies a pilot steps through here.
pub fn step(
    env: &mut Env,
    pilot: &mut dyn Pilot,
    actions: &mut [[f64; 3]],
) -> Result<crate::sim::StepOutcome, crate::sim::SimError> {
    pilot.act(env, actions);
    for uav in pilot.homeward(env) {
        env.send_home(uav, false);
    }
    env.step(actions)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlannerKind {
    Lawnmower,
    Route,
    Frontier,
    Random,
    Hold,
}

impl PlannerKind {
    /// Every planner, in the order help texts list them: the one list the command line, the
    /// app and the help read.
    pub const ALL: [PlannerKind; 5] = [
        PlannerKind::Lawnmower,
        PlannerKind::Route,
        PlannerKind::Frontier,
        PlannerKind::Random,
        PlannerKind::Hold,
    ];

    /// Its name on the command line, in scenario scripts and reports.
    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::Lawnmower => "lawnmower",
            PlannerKind::Route => "route",
            PlannerKind::Frontier => "frontier",
            PlannerKind::Random => "random",
            PlannerKind::Hold => "hold",
        }
    }

    /// Every planner's name, joined for a help text or an error: "lawnmower, route, ...".
    pub fn names() -> String {
        let names: Vec<&str> = Self::ALL.iter().map(|k| k.name()).collect();
        names.join(", ")
    }

    /// A pilot of this kind; `seed` drives the random one.
    pub fn pilot(self, seed: u64) -> Box<dyn Pilot> {
        match self {
            PlannerKind::Lawnmower => Box::new(lawnmower::Lawnmower::default()),
            PlannerKind::Route => Box::new(route::RoutePlanner::default()),
            PlannerKind::Frontier => Box::new(frontier::Frontier::default()),
            PlannerKind::Random => Box::new(RandomPilot::new(seed)),
            PlannerKind::Hold => Box::new(Hold),
        }
    }
}

impl FromStr for PlannerKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown planner {s:?}: expected {}", Self::names()))
    }
}

impl fmt::Display for PlannerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How a learned pilot's name begins: `policy:DIR`, the folder a training wrote.
pub const POLICY_PREFIX: &str = "policy:";

/// Something that makes a pilot for each episode, and names it: a trained policy, say (the
/// learners implement it; the core knows only this trait).
pub trait PilotSource: fmt::Display + Send + Sync {
    /// A fresh pilot for one episode.
    fn pilot(&self) -> Box<dyn Pilot>;
    /// What it says of its training, for the reports.
    fn training(&self) -> PilotTraining;
}

/// How a learned pilot was made, as `eval` reports it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PilotTraining {
    /// The algorithm's name (`fa-eimarl`, ...).
    pub algorithm: String,
    pub episodes_trained: u64,
}

/// Who flies a mission: a classical planner, or a learned pilot (a trained policy). Cheap to
/// clone: a learned pilot's source is shared.
#[derive(Clone)]
pub enum PilotChoice {
    Planner(PlannerKind),
    Learned(Arc<dyn PilotSource>),
}

impl PilotChoice {
    pub fn is_learned(&self) -> bool {
        matches!(self, PilotChoice::Learned(_))
    }

    /// A learned pilot's training; None for a classical planner.
    pub fn training(&self) -> Option<PilotTraining> {
        match self {
            PilotChoice::Planner(_) => None,
            PilotChoice::Learned(source) => Some(source.training()),
        }
    }

    /// A pilot for one episode; `seed` drives the random planner.
    pub fn pilot(&self, seed: u64) -> Box<dyn Pilot> {
        match self {
            PilotChoice::Planner(kind) => kind.pilot(seed),
            PilotChoice::Learned(source) => source.pilot(),
        }
    }
}

impl PartialEq for PilotChoice {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (PilotChoice::Planner(a), PilotChoice::Planner(b)) => a == b,
            (PilotChoice::Learned(a), PilotChoice::Learned(b)) => {
                std::ptr::addr_eq(Arc::as_ptr(a), Arc::as_ptr(b))
            }
            _ => false,
        }
    }
}

impl From<PlannerKind> for PilotChoice {
    fn from(kind: PlannerKind) -> Self {
        PilotChoice::Planner(kind)
    }
}

impl fmt::Display for PilotChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PilotChoice::Planner(kind) => kind.fmt(f),
            PilotChoice::Learned(source) => source.fmt(f),
        }
    }
}

impl fmt::Debug for PilotChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

/// Every UAV hovers where it is.
#[derive(Debug, Clone, Copy, Default)]
pub struct Hold;

impl Pilot for Hold {
    fn reset(&mut self, _env: &Env) {}

    fn act(&mut self, _env: &Env, actions: &mut [[f64; 3]]) {
        actions.fill([0.0; 3]);
    }
}

/// Each UAV flies a random action, drawn anew every detection cycle.
#[derive(Debug, Clone)]
pub struct RandomPilot {
    rng: ChaCha8Rng,
    current: Vec<[f64; 3]>,
}

impl RandomPilot {
    pub fn new(seed: u64) -> RandomPilot {
        RandomPilot {
            rng: ChaCha8Rng::seed_from_u64(seed),
            current: Vec::new(),
        }
    }
}

impl Pilot for RandomPilot {
    fn reset(&mut self, env: &Env) {
        self.current = vec![[0.0; 3]; env.uav_count()];
    }

    fn act(&mut self, env: &Env, actions: &mut [[f64; 3]]) {
        // Never reset, or reset for another fleet: start over for this one.
        if self.current.len() != env.uav_count() {
            self.reset(env);
        }
        if env.step_index().is_multiple_of(env.detection_every()) {
            for a in &mut self.current {
                *a = [0; 3].map(|_| self.rng.random_range(-1.0..=1.0));
            }
        }
        actions.copy_from_slice(&self.current[..actions.len()]);
        // The fence: no step into a no-fly zone's keep-out.
        let airspace = &env.mission().area.airspace;
        if !airspace.is_empty() {
            let s = env.scenario();
            let reach_m = s.flight.max_speed_horizontal_mps * s.time.step_s;
            for (a, u) in actions.iter_mut().zip(env.uavs()) {
                let step = crate::geometry::Vector2::new(a[0], a[1]) * reach_m;
                let fenced = airspace.fence(u.position_m.xy(), step) / reach_m;
                (a[0], a[1]) = (fenced.x, fenced.y);
            }
        }
    }
}

/// Runs one episode from the env's current state to its end, calling `each_step` after every
/// step. Returns the number of steps taken.
pub fn fly(env: &mut Env, pilot: &mut dyn Pilot, mut each_step: impl FnMut(&Env)) -> u64 {
    fly_watched(env, pilot, |env, _| each_step(env))
}

/// [`fly`], with the pilot shown to `each_step` too (what it plans, for a ground station).
pub fn fly_watched(
    env: &mut Env,
    pilot: &mut dyn Pilot,
    mut each_step: impl FnMut(&Env, &dyn Pilot),
) -> u64 {
    let mut actions = vec![[0.0; 3]; env.uav_count()];
    pilot.reset(env);
    let start = env.step_index();
    while !env.is_done() {
        // One action per UAV, always: the count cannot be wrong.
        if step(env, pilot, &mut actions).is_err() {
            unreachable!("fly passes one action per UAV");
        }
        each_step(env, &*pilot);
    }
    env.step_index() - start
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::sim::Mission;
    use std::path::Path;
    use std::sync::Arc;

    /// The episode's metrics flattened to (key, value), nested keys joined by dots.
    fn flatten(metrics: &crate::sim::EpisodeMetrics) -> Vec<(String, f64)> {
        fn walk(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, f64)>) {
            match v {
                serde_json::Value::Object(m) => {
                    for (k, v) in m {
                        walk(&format!("{prefix}{k}."), v, out);
                    }
                }
                serde_json::Value::Array(a) => {
                    for (i, v) in a.iter().enumerate() {
                        walk(&format!("{prefix}{i}."), v, out);
                    }
                }
                serde_json::Value::Number(n) => out.push((
                    prefix.trim_end_matches('.').into(),
                    n.as_f64().unwrap_or(f64::NAN),
                )),
                _ => out.push((prefix.trim_end_matches('.').into(), f64::NAN)),
            }
        }
        let mut out = Vec::new();
        walk("", &serde_json::to_value(metrics).unwrap(), &mut out);
        out
    }

    #[test]
    fn a_pilot_acts_before_reset_and_after_a_reset_for_another_fleet() {
        // Acting without a reset, or with one for a smaller fleet, flies; it never panics.
        let env_of = |uavs: usize| {
            let mut s = Scenario::default();
            s.terrain.source = "flat".into();
            s.fleet.uavs = uavs;
            Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()))
        };
        let (small, big) = (env_of(2), env_of(4));
        for kind in PlannerKind::ALL {
            let mut pilot = kind.pilot(0);
            let mut actions = vec![[9.0; 3]; 4];
            pilot.act(&big, &mut actions);
            pilot.reset(&small);
            pilot.act(&big, &mut actions);
            let in_range = actions.iter().flatten().all(|a| (-1.0..=1.0).contains(a));
            assert!(in_range, "{kind:?}: {actions:?}");
        }
    }

    #[test]
    fn golden_metrics_of_every_planner_on_fuji_3() {
        // A change to any model or planner shows up here as a diff someone must explain (and
        // then pin anew). Counts are exact; real values to 1e-9 relative, because libm's
        // transcendental functions may differ in the last bit between CPUs.
        let golden: [(PlannerKind, &[(&str, f64)]); 4] = [
            (
                PlannerKind::Lawnmower,
                &[
                    ("collisions", 0.0),
                    ("comm.broadcasts_received", 1056.0),
                    ("comm.broadcasts_sent", 352.0),
                    ("comm.records_delivered", 352.0),
                    ("comm.records_lost", 0.0),
                    ("comm.records_relayed", 0.0),
                    ("completion_time_s", 880.0),
                    ("coverage", 0.8516347500631809),
                    ("detections", 352.0),
                    ("energy_j.0", 61256.85341730396),
                    ("energy_j.1", 62134.68277852006),
                    ("energy_j.2", 60075.03270476471),
                    ("energy_j.3", 60703.10120734325),
                    ("energy_terms_j.acceleration_j", 578.0978074362413),
                    ("energy_terms_j.climb_j", 27.465547125891344),
                    ("energy_terms_j.communication_j", 99.49719467814268),
                    ("energy_terms_j.computation_j", 17600.0),
                    ("energy_terms_j.drag_j", 41312.1201752895),
                    ("energy_terms_j.floor_j", 0.0),
                    ("energy_terms_j.hover_j", 17.848449466113983),
                    ("energy_terms_j.induced_j", 1407.3883529872435),
                    ("flyouts", 0.0),
                    ("near_events", 0.0),
                    ("nofly_violations_s", 0.0),
                    ("record_latency_mean_s", 0.0),
                    ("redundant", 7.0),
                    ("reward_per_agent", 1450.0766642058693),
                    ("sensed_plots", 341.0),
                    ("sorties.0", 1.0),
                    ("sorties.1", 1.0),
                    ("sorties.2", 1.0),
                    ("sorties.3", 1.0),
                    ("steps", 880.0),
                    ("surveyed_plots", 400.0),
                ],
            ),
            (
                PlannerKind::Frontier,
                &[
                    ("collisions", 0.0),
                    ("comm.broadcasts_received", 1176.0),
                    ("comm.broadcasts_sent", 392.0),
                    ("comm.records_delivered", 392.0),
                    ("comm.records_lost", 0.0),
                    ("comm.records_relayed", 0.0),
                    ("completion_time_s", 980.0),
                    ("coverage", 0.8509785),
                    ("detections", 392.0),
                    ("energy_j.0", 66557.31684148488),
                    ("energy_j.1", 68342.18795762969),
                    ("energy_j.2", 66296.42184263951),
                    ("energy_j.3", 68661.29605828563),
                    ("energy_terms_j.acceleration_j", 765.4795139925056),
                    ("energy_terms_j.climb_j", 30.0731986550524),
                    ("energy_terms_j.communication_j", 110.80369407338614),
                    ("energy_terms_j.computation_j", 19600.0),
                    ("energy_terms_j.drag_j", 45282.40173153963),
                    ("energy_terms_j.floor_j", 0.0),
                    ("energy_terms_j.hover_j", 108.57806758552671),
                    ("energy_terms_j.induced_j", 1566.9694691640057),
                    ("flyouts", 0.0),
                    ("near_events", 6.0),
                    ("nofly_violations_s", 0.0),
                    ("record_latency_mean_s", 0.0),
                    ("redundant", 51.0),
                    ("reward_per_agent", 1371.6765820175196),
                    ("sensed_plots", 341.0),
                    ("sorties.0", 1.0),
                    ("sorties.1", 1.0),
                    ("sorties.2", 1.0),
                    ("sorties.3", 1.0),
                    ("steps", 980.0),
                    ("surveyed_plots", 400.0),
                ],
            ),
            (
                PlannerKind::Random,
                &[
                    ("collisions", 0.0),
                    ("comm.broadcasts_received", 2400.0),
                    ("comm.broadcasts_sent", 800.0),
                    ("comm.records_delivered", 800.0),
                    ("comm.records_lost", 0.0),
                    ("comm.records_relayed", 0.0),
                    ("completion_time_s", f64::NAN),
                    ("coverage", 0.37715800008469796),
                    ("detections", 800.0),
                    ("energy_j.0", 101218.5332539961),
                    ("energy_j.1", 101276.0840546257),
                    ("energy_j.2", 96064.21852431567),
                    ("energy_j.3", 102806.0898114228),
                    ("energy_terms_j.acceleration_j", 2770.185048316136),
                    ("energy_terms_j.climb_j", 82.75540233690094),
                    ("energy_terms_j.communication_j", 226.12998790486947),
                    ("energy_terms_j.computation_j", 40000.0),
                    ("energy_terms_j.drag_j", 51519.10808797194),
                    ("energy_terms_j.floor_j", 9.913403471136437),
                    ("energy_terms_j.hover_j", 148.73707888428316),
                    ("energy_terms_j.induced_j", 5584.402402204689),
                    ("flyouts", 3376.0),
                    ("near_events", 72.0),
                    ("nofly_violations_s", 0.0),
                    ("record_latency_mean_s", 0.0),
                    ("redundant", 487.0),
                    ("reward_per_agent", -42847.251942914605),
                    ("sensed_plots", 138.0),
                    ("sorties.0", 1.0),
                    ("sorties.1", 1.0),
                    ("sorties.2", 1.0),
                    ("sorties.3", 1.0),
                    ("steps", 2000.0),
                    ("surveyed_plots", 400.0),
                ],
            ),
            (
                PlannerKind::Hold,
                &[
                    ("collisions", 0.0),
                    ("comm.broadcasts_received", 2400.0),
                    ("comm.broadcasts_sent", 800.0),
                    ("comm.records_delivered", 800.0),
                    ("comm.records_lost", 0.0),
                    ("comm.records_relayed", 0.0),
                    ("completion_time_s", f64::NAN),
                    ("coverage", 0.00800175),
                    ("detections", 800.0),
                    ("energy_j.0", 52125.09629864869),
                    ("energy_j.1", 52125.09629864869),
                    ("energy_j.2", 52125.09629864869),
                    ("energy_j.3", 52125.09629864869),
                    ("energy_terms_j.acceleration_j", 0.0),
                    ("energy_terms_j.climb_j", 0.0),
                    ("energy_terms_j.communication_j", 226.12998790486947),
                    ("energy_terms_j.computation_j", 40000.0),
                    ("energy_terms_j.drag_j", 0.0),
                    ("energy_terms_j.floor_j", 0.0),
                    ("energy_terms_j.hover_j", 11898.966310742331),
                    ("energy_terms_j.induced_j", 0.0),
                    ("flyouts", 0.0),
                    ("near_events", 0.0),
                    ("nofly_violations_s", 0.0),
                    ("record_latency_mean_s", 0.0),
                    ("redundant", 398.0),
                    ("reward_per_agent", -533.6215612840006),
                    ("sensed_plots", 2.0),
                    ("sorties.0", 1.0),
                    ("sorties.1", 1.0),
                    ("sorties.2", 1.0),
                    ("sorties.3", 1.0),
                    ("steps", 2000.0),
                    ("surveyed_plots", 400.0),
                ],
            ),
        ];
        let mut s = Scenario::default();
        s.terrain.source = "fuji:3".into();
        let mission = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        for (kind, expected) in golden {
            let mut env = Env::with_seed(mission.clone(), 11);
            fly(&mut env, kind.pilot(11).as_mut(), |_| {});
            let got = flatten(&env.metrics());
            let text: Vec<String> = got
                .iter()
                .map(|(k, v)| format!("(\"{k}\", {v:?})").replace("NaN", "f64::NAN"))
                .collect();
            assert_eq!(got.len(), expected.len(), "{kind:?}: {}", text.join(", "));
            for ((k, v), (ek, ev)) in got.iter().zip(expected) {
                assert_eq!(k, ek);
                // None (not reached) is NaN on both sides.
                let close =
                    (v.is_nan() && ev.is_nan()) || (v - ev).abs() <= 1e-9 * ev.abs().max(1.0);
                assert!(
                    close,
                    "{kind:?} {k}: {v:?}, pinned {ev:?}: {}",
                    text.join(", ")
                );
            }
        }
    }
}
