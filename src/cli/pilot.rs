//! `--planner NAME`: a classical planner's name, or `policy:DIR` (a policy `terrasweep train`
//! wrote). The command line parses it once, here; loading a policy is the learners' job
//! (`terrasweep_learn::policy::load_pilot`), in `terrasweep-full`.

use std::fmt;
use std::path::Path;
use std::str::FromStr;
use terrasweep_core::planner::{POLICY_PREFIX, PilotChoice, PlannerKind};

/// The `--planner` help, from the one list of planners (`PlannerKind::ALL`).
pub fn planner_help() -> String {
    format!(
        "{}, or {POLICY_PREFIX}DIR (a policy `terrasweep train` wrote)",
        PlannerKind::names()
    )
}

/// A `--planner` value, checked for its form: a planner's name, or `policy:DIR`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PilotName(String);

impl PilotName {
    pub fn lawnmower() -> PilotName {
        PilotName(PlannerKind::Lawnmower.to_string())
    }

    /// The route planner: the app's pilot when none is named (the fastest on the paper's
    /// square, results/route).
    pub fn route() -> PilotName {
        PilotName(PlannerKind::Route.to_string())
    }

    /// The learned policy in `dir`.
    pub fn policy(dir: &Path) -> PilotName {
        PilotName(format!("{POLICY_PREFIX}{}", dir.display()))
    }

    /// Whether it names a learned policy (which only `terrasweep-full` can fly).
    pub fn is_learned(&self) -> bool {
        self.0.starts_with(POLICY_PREFIX)
    }

    /// Whether its autopilot has a safety stop to switch off: a learned policy's, and the
    /// frontier planner's (it flies the same autopilot).
    pub fn has_safety_stop(&self) -> bool {
        self.is_learned() || self.0 == terrasweep_core::planner::PlannerKind::Frontier.to_string()
    }

    /// The folder of the learned policy it names.
    pub fn policy_dir(&self) -> Option<&Path> {
        self.0.strip_prefix(POLICY_PREFIX).map(Path::new)
    }

    /// The classical planner it names; a policy needs the learners.
    pub fn classical(&self) -> anyhow::Result<PilotChoice> {
        match self.0.parse::<PlannerKind>() {
            Ok(kind) => Ok(PilotChoice::Planner(kind)),
            Err(_) => anyhow::bail!(
                "--planner {}: flying a learned policy needs terrasweep-full (the learners)",
                self.0
            ),
        }
    }
}

impl FromStr for PilotName {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.strip_prefix(POLICY_PREFIX) {
            Some("") => Err(format!(
                "{s:?} names no folder: expected {POLICY_PREFIX}DIR, a policy `terrasweep \
                 train` wrote"
            )),
            Some(_) => Ok(PilotName(s.to_string())),
            None => s
                .parse::<PlannerKind>()
                .map(|_| PilotName(s.to_string()))
                .map_err(|e| {
                    format!("{e} (or {POLICY_PREFIX}DIR, a policy `terrasweep train` wrote)")
                }),
        }
    }
}

impl fmt::Display for PilotName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
