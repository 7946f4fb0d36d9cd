//! A classical pilot as the teacher of a learner on the discrete choices (issue 35): at each
//! decision, from the state the student's own flight is in (DAgger's states, not only the
//! teacher's trajectories), which of the ten choices (`sim::choice`) the teacher would take:
//! - `route`: the route planner's routes, planned at the episode's start with its candidates
//!   each flown by a pupil that takes every answer (the route pilot's own follower is not the
//!   pupil: on the choices every cycle ends over a DP, and a DP once looked at cannot be flown
//!   to again), the quickest kept; planned again from where the fleet is whenever a UAV is not
//!   over the DP the last answer sent it to (the student did not follow, or the claims
//!   overruled it) or who is flying changed; each UAV's next DP mapped into the choices by
//!   [`choice::choice_towards`];
//! - `lawnmower`: the lawnmower's routes as planned at the start (it replans only when who is
//!   flying changes), each UAV led back to its next DP the same way;
//! - `frontier`: the fixed order on the mask, the frontier planner's rule.
//!
//! A UAV whose mask allows nothing gets no answer.

use crate::planner::frontier;
use crate::planner::lawnmower::Lawnmower;
use crate::planner::route::{self, RoutePlanner};
use crate::planner::{Pilot, PlannerKind};
use crate::scenario::VerticalControl;
use crate::sim::Env;
use crate::sim::choice;
use crate::sim::control::Controller;

/// The pilots that can teach.
pub const TEACHERS: [PlannerKind; 3] = [
    PlannerKind::Route,
    PlannerKind::Lawnmower,
    PlannerKind::Frontier,
];

/// One environment's teacher: its plan for the episode being flown.
#[derive(Debug, Clone)]
pub struct Teacher {
    kind: PlannerKind,
    route: RoutePlanner,
    lawnmower: Lawnmower,
    /// The step the last answer was given at: an earlier one means a new episode.
    last_step: Option<u64>,
    /// Per UAV: the DP the last answer sent it to.
    sent_to: Vec<Option<[usize; 2]>>,
}

impl Teacher {
    /// A teacher flying `kind`'s plans; an error naming the teachers for any other pilot.
    pub fn new(kind: PlannerKind) -> Result<Teacher, String> {
        if !TEACHERS.contains(&kind) {
            return Err(format!(
                "{kind} cannot teach: expected {}",
                TEACHERS.map(PlannerKind::name).join(", ")
            ));
        }
        Ok(Teacher {
            kind,
            route: RoutePlanner::default(),
            lawnmower: Lawnmower::default(),
            last_step: None,
            sent_to: Vec::new(),
        })
    }

    /// Forgets the plan: the next answer plans for the episode `env` is in.
    pub fn reset(&mut self) {
        self.route = RoutePlanner::default();
        self.lawnmower = Lawnmower::default();
        self.last_step = None;
        self.sent_to.clear();
    }

    /// Writes every UAV's choice as the teacher would take it from the state `env` is in (at
    /// a decision), None where it has none.
    pub fn choices(&mut self, env: &Env, out: &mut [Option<usize>]) {
        let step = env.step_index();
        if self.last_step.is_none_or(|last| step < last) {
            self.reset();
            match self.kind {
                PlannerKind::Route => {
                    if let Some(plan) = plan_for_pupil(env) {
                        self.route = RoutePlanner::flying(&plan);
                    }
                    self.route.reset(env);
                }
                PlannerKind::Lawnmower => self.lawnmower.reset(env),
                _ => {}
            }
        }
        self.last_step = Some(step);
        let n = env.uav_count();
        self.sent_to.resize(n, None);
        let strayed = (0..n).any(|i| {
            env.uavs()[i].active && self.sent_to[i].is_some_and(|to| to != choice::plot_of(env, i))
        });
        let targets = match self.kind {
            PlannerKind::Route => self.route.targets_at_decision(env, strayed),
            PlannerKind::Lawnmower => self.lawnmower.targets_at_decision(env),
            _ => vec![None; n],
        };
        for (i, slot) in out.iter_mut().enumerate().take(n) {
            let answer = env.uavs()[i]
                .active
                .then(|| choice::choice_towards(env, i, targets[i]))
                .flatten();
            *slot = answer.map(|(k, _)| k);
            self.sent_to[i] = answer.map(|(_, to)| to);
        }
    }

    /// Plans made again this episode because the pupil strayed from the answers.
    pub fn replans(&self) -> usize {
        self.route.off_route_replans()
    }
}

/// The route planner's candidate that a pupil taking every answer completes first.
fn plan_for_pupil(env: &Env) -> Option<route::Plan> {
    route::plan_judged_by(env, |plan, _| {
        let mut sim = env.clone();
        let mut teacher = Teacher {
            kind: PlannerKind::Route,
            route: RoutePlanner::flying(plan),
            lawnmower: Lawnmower::default(),
            last_step: Some(sim.step_index()),
            sent_to: Vec::new(),
        };
        fly_pupil(&mut sim, &mut teacher, |_| None);
        let m = sim.metrics();
        (
            m.completion_or_end_s(sim.scenario().time.end_s),
            m.energy_per_uav_j(),
        )
    })
}

/// Flies `env` to its end on the choices (the map pilots' control: one decision a detection
/// cycle, the best height), each decision the teacher's answers, except where `own(decision)`
/// names a UAV and the choice it takes instead.
pub fn fly_pupil(
    env: &mut Env,
    teacher: &mut Teacher,
    own: impl Fn(u64) -> Option<(usize, usize)>,
) {
    let section = frontier::control_section(env.detection_every(), VerticalControl::Best);
    let mut controller = Controller::flying(section, env.scenario().control.safety_stop);
    let n = env.uav_count();
    let mut answers = vec![None; n];
    let mut actions = vec![[0.0; 3]; n];
    let mut decision = 0;
    while !env.is_done() {
        if controller.decides_now(env) {
            teacher.choices(env, &mut answers);
            let mut ranked: Vec<[f64; 3]> = answers
                .iter()
                .map(|a| a.map_or([f64::NAN; 3], |k| [choice::encode(k), f64::NAN, f64::NAN]))
                .collect();
            if let Some((uav, k)) = own(decision) {
                ranked[uav] = [choice::encode(k), f64::NAN, f64::NAN];
            }
            controller.decide(env, &ranked);
            decision += 1;
        }
        controller.actions(env, &mut actions);
        if env.step(&actions).is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::fly;
    use crate::scenario::{HorizontalControl, Scenario, VerticalControl};
    use crate::sim::Mission;
    use std::path::Path;
    use std::sync::Arc;

    /// The paper's square on Fuji 8 with the map pilots' control: choices, the best height.
    fn choice_mission() -> Arc<Mission> {
        let mut s = Scenario::default();
        s.terrain.source = "fuji:8".into();
        s.control.decision_steps = 10;
        s.control.horizontal = HorizontalControl::Choice;
        s.control.vertical = VerticalControl::Best;
        Arc::new(Mission::new(s, Path::new(".")).unwrap())
    }

    fn fly_taught(
        env: &mut Env,
        teacher: &mut Teacher,
        own: impl Fn(u64) -> Option<(usize, usize)>,
    ) -> Option<f64> {
        fly_pupil(env, teacher, own);
        env.metrics().completion_time_s
    }

    #[test]
    fn each_teacher_flown_by_its_own_answers_completes_the_square() {
        // The rule: a pupil that always takes the teacher's answer completes the mission,
        // without a collision; the route teacher's answers fly it about as fast as the route
        // pilot itself (within 3 %: on the choices every cycle ends over a DP), and faster
        // than the frontier rule. (Over 8 start seeds: route 894 s, the route pilot 890,
        // lawnmower 916, frontier 973.)
        let m = choice_mission();
        let mut times = Vec::new();
        for kind in TEACHERS {
            let mut env = Env::with_seed(m.clone(), 1_000_000);
            let mut teacher = Teacher::new(kind).unwrap();
            let t = fly_taught(&mut env, &mut teacher, |_| None);
            assert!(t.is_some(), "{kind}: {:?}", env.metrics());
            assert_eq!(env.metrics().collisions, 0, "{kind}");
            times.push(t.unwrap());
        }
        let mut env = Env::with_seed(m, 1_000_000);
        fly(&mut env, &mut RoutePlanner::default(), |_| {});
        let route_pilot = env.metrics().completion_time_s.unwrap();
        assert!(
            times[0] <= 1.03 * route_pilot,
            "{times:?}, the route pilot {route_pilot}"
        );
        assert!(times[0] < times[2], "{times:?}");
    }

    #[test]
    fn a_pupil_that_strays_gets_answers_from_where_it_is() {
        // UAV 2 flies its own way for five decisions (east, whatever the teacher says): the
        // route teacher notices, plans again from there, and its answers still complete the
        // mission; a new episode starts a new plan.
        let m = choice_mission();
        let mut env = Env::with_seed(m.clone(), 7);
        let mut teacher = Teacher::new(PlannerKind::Route).unwrap();
        let t = fly_taught(&mut env, &mut teacher, |d| {
            (10..15).contains(&d).then_some((2, 0))
        });
        assert!(t.is_some(), "{:?}", env.metrics());
        assert!(teacher.replans() >= 1);
        let env = Env::with_seed(m, 8);
        let mut answers = vec![None; env.uav_count()];
        teacher.choices(&env, &mut answers);
        assert_eq!(teacher.replans(), 0, "a new episode, a new plan");
        assert!(answers.iter().all(Option::is_some), "{answers:?}");
        assert!(Teacher::new(PlannerKind::Hold).is_err());
    }
}
