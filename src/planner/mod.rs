//! Classical pilots that fly the simulator: a terrain-following boustrophedon (`lawnmower`),
//! seeded random flight (`random`) and hovering in place (`hold`). Learned policies implement the
//! same [`Pilot`] trait.

pub mod lawnmower;

use crate::sim::Env;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;
#[cfg(feature = "learn")]
use std::sync::Arc;

/// Something that chooses every UAV's action each step.
pub trait Pilot: Send + Sync {
    /// Prepares for the episode `env` has just been reset to.
    fn reset(&mut self, env: &Env);
    /// Writes one action in [-1, 1]^3 per UAV for the next step.
    fn act(&mut self, env: &Env, actions: &mut [[f64; 3]]);
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlannerKind {
    Lawnmower,
    Random,
    Hold,
}

impl PlannerKind {
    pub const ALL: [PlannerKind; 3] = [
        PlannerKind::Lawnmower,
        PlannerKind::Random,
        PlannerKind::Hold,
    ];

    /// A pilot of this kind; `seed` drives the random one.
    pub fn pilot(self, seed: u64) -> Box<dyn Pilot> {
        match self {
            PlannerKind::Lawnmower => Box::new(lawnmower::Lawnmower::default()),
            PlannerKind::Random => Box::new(RandomPilot::new(seed)),
            PlannerKind::Hold => Box::new(Hold),
        }
    }
}

impl FromStr for PlannerKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "lawnmower" => Ok(PlannerKind::Lawnmower),
            "random" => Ok(PlannerKind::Random),
            "hold" => Ok(PlannerKind::Hold),
            _ => Err(format!(
                "unknown planner {s:?}: expected lawnmower, random or hold"
            )),
        }
    }
}

impl fmt::Display for PlannerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PlannerKind::Lawnmower => "lawnmower",
            PlannerKind::Random => "random",
            PlannerKind::Hold => "hold",
        })
    }
}

/// Who flies a mission: a classical planner, or a trained policy loaded from its folder
/// (`policy:DIR`, with the `learn` feature). Cheap to clone: a policy is shared.
#[derive(Clone)]
pub enum PilotChoice {
    Planner(PlannerKind),
    #[cfg(feature = "learn")]
    Policy(Arc<crate::learn::policy::LoadedPolicy>),
}

impl PilotChoice {
    /// A `--planner` value: a planner's name, or `policy:DIR` (loaded now).
    pub fn load(text: &str) -> Result<PilotChoice, String> {
        match text.strip_prefix("policy:") {
            Some(dir) => Self::load_policy(std::path::Path::new(dir)),
            None => text
                .parse::<PlannerKind>()
                .map(PilotChoice::Planner)
                .map_err(|e| format!("{e} (or policy:DIR, a policy `terrasweep train` wrote)")),
        }
    }

    #[cfg(feature = "learn")]
    fn load_policy(dir: &std::path::Path) -> Result<PilotChoice, String> {
        crate::learn::policy::LoadedPolicy::load(dir)
            .map(|p| PilotChoice::Policy(Arc::new(p)))
            .map_err(|e| e.to_string())
    }

    #[cfg(not(feature = "learn"))]
    fn load_policy(dir: &std::path::Path) -> Result<PilotChoice, String> {
        Err(format!(
            "cannot fly the policy in {}: this terrasweep was built without the `learn` \
             feature (libtorch)",
            dir.display()
        ))
    }

    pub fn is_policy(&self) -> bool {
        !matches!(self, PilotChoice::Planner(_))
    }

    /// A pilot for one episode; `seed` drives the random planner.
    pub fn pilot(&self, seed: u64) -> Box<dyn Pilot> {
        match self {
            PilotChoice::Planner(kind) => kind.pilot(seed),
            #[cfg(feature = "learn")]
            PilotChoice::Policy(p) => Box::new(p.pilot()),
        }
    }
}

impl PartialEq for PilotChoice {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (PilotChoice::Planner(a), PilotChoice::Planner(b)) => a == b,
            #[cfg(feature = "learn")]
            (PilotChoice::Policy(a), PilotChoice::Policy(b)) => Arc::ptr_eq(a, b),
            #[cfg(feature = "learn")]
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
            #[cfg(feature = "learn")]
            PilotChoice::Policy(p) => write!(f, "policy:{}", p.dir.display()),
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
        if env.step_index().is_multiple_of(env.detection_every()) {
            for a in &mut self.current {
                *a = [0; 3].map(|_| self.rng.random_range(-1.0..=1.0));
            }
        }
        actions.copy_from_slice(&self.current[..actions.len()]);
    }
}

/// Runs one episode from the env's current state to its end, calling `each_step` after every
/// step. Returns the number of steps taken.
pub fn fly(env: &mut Env, pilot: &mut dyn Pilot, mut each_step: impl FnMut(&Env)) -> u64 {
    let mut actions = vec![[0.0; 3]; env.uav_count()];
    pilot.reset(env);
    let start = env.step_index();
    while !env.is_done() {
        pilot.act(env, &mut actions);
        // One action per UAV, always: the count cannot be wrong.
        if env.step(&actions).is_err() {
            unreachable!("fly passes one action per UAV");
        }
        each_step(env);
    }
    env.step_index() - start
}
