//! A preset's `[teacher]` table (issue 35): a classical pilot whose choices the map learner
//! imitates while it learns, kickstarting-style (Schmitt et al. 2018): at every decision of the
//! student's own flight the teacher (`planner::teacher`) says which choice it would take from
//! that state (DAgger's states), and the actor's loss adds the cross-entropy to it, weighted by
//! `weight` at the first episode, falling linearly to 0 over `decay_share` of the preset's
//! episodes (then the teacher is no longer asked, and the student learns by reinforcement
//! alone).

use serde::{Deserialize, Serialize};
use terrasweep_core::planner::PlannerKind;
use terrasweep_core::planner::teacher::TEACHERS;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeacherConfig {
    /// `route`, `lawnmower` or `frontier`.
    pub pilot: String,
    /// The imitation term's weight at the first episode.
    pub weight: f64,
    /// The share of the preset's episodes over which the weight falls to 0.
    pub decay_share: f64,
}

impl TeacherConfig {
    /// The pilot that teaches; an error naming the teachers for any other name.
    pub fn kind(&self) -> Result<PlannerKind, String> {
        let kind: PlannerKind = self
            .pilot
            .parse()
            .ok()
            .filter(|k| TEACHERS.contains(k))
            .ok_or_else(|| {
                format!(
                    "teacher.pilot = {:?}: expected {}",
                    self.pilot,
                    TEACHERS.map(PlannerKind::name).join(", ")
                )
            })?;
        Ok(kind)
    }

    /// Why the table is not valid, if it is not.
    pub fn check(&self) -> Result<(), String> {
        self.kind()?;
        if !(self.weight.is_finite() && self.weight >= 0.0) {
            return Err(format!(
                "teacher.weight = {}: must be 0 or more",
                self.weight
            ));
        }
        if !(self.decay_share > 0.0 && self.decay_share <= 1.0) {
            return Err(format!(
                "teacher.decay_share = {}: must be in (0, 1]",
                self.decay_share
            ));
        }
        Ok(())
    }

    /// The weight after `episode` of the preset's `episodes` (over the preset's episodes, not
    /// `--episodes`: a run resumed with a larger target keeps its schedule).
    pub fn weight_at(&self, episode: u64, episodes: u64) -> f64 {
        let span = (self.decay_share * episodes.max(1) as f64).max(1.0);
        self.weight * (1.0 - episode as f64 / span).max(0.0)
    }
}

/// A value of the `[teacher]` table a running training may change (the app's sliders).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TeacherParameter {
    /// The weight at the first episode (the schedule runs from it).
    Weight,
    DecayShare,
}

impl TeacherParameter {
    pub const ALL: [TeacherParameter; 2] = [TeacherParameter::Weight, TeacherParameter::DecayShare];

    /// Its name in `events.csv`.
    pub fn name(self) -> &'static str {
        match self {
            TeacherParameter::Weight => "teacher_weight",
            TeacherParameter::DecayShare => "teacher_decay_share",
        }
    }

    /// The range a slider offers.
    pub fn range(self) -> std::ops::RangeInclusive<f64> {
        match self {
            TeacherParameter::Weight => 0.0..=20.0,
            TeacherParameter::DecayShare => 0.01..=1.0,
        }
    }
}

/// Where a training's teacher stands: its table and the weight in force now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeacherStatus {
    pub pilot: PlannerKind,
    pub weight: f64,
    pub decay_share: f64,
    pub weight_now: f64,
}

impl TeacherStatus {
    pub fn get(&self, p: TeacherParameter) -> f64 {
        match p {
            TeacherParameter::Weight => self.weight,
            TeacherParameter::DecayShare => self.decay_share,
        }
    }

    /// The status with `p` shown at `value` (a slider being dragged).
    pub fn showing(self, p: TeacherParameter, value: f64) -> TeacherStatus {
        match p {
            TeacherParameter::Weight => TeacherStatus {
                weight: value,
                ..self
            },
            TeacherParameter::DecayShare => TeacherStatus {
                decay_share: value,
                ..self
            },
        }
    }
}

impl TeacherConfig {
    pub fn get(&self, p: TeacherParameter) -> f64 {
        match p {
            TeacherParameter::Weight => self.weight,
            TeacherParameter::DecayShare => self.decay_share,
        }
    }

    /// The table with `p` set to `value`, or why that is not a valid table.
    pub fn with(&self, p: TeacherParameter, value: f64) -> Result<TeacherConfig, String> {
        let mut c = self.clone();
        match p {
            TeacherParameter::Weight => c.weight = value,
            TeacherParameter::DecayShare => c.decay_share = value,
        }
        c.check()?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> TeacherConfig {
        TeacherConfig {
            pilot: "route".into(),
            weight: 2.0,
            decay_share: 0.5,
        }
    }

    #[test]
    fn the_weight_falls_linearly_to_zero_over_its_share_of_the_episodes_and_stays_there() {
        let c = config();
        assert_eq!(c.weight_at(0, 1000), 2.0);
        assert_eq!(c.weight_at(250, 1000), 1.0);
        assert_eq!(c.weight_at(500, 1000), 0.0);
        assert_eq!(c.weight_at(900, 1000), 0.0);
        // A schedule depends on the episode alone: a resumed run continues it.
        assert_eq!(c.weight_at(123, 1000), config().weight_at(123, 1000));
    }

    #[test]
    fn a_bad_teacher_table_is_one_clear_message() {
        let bad = |f: &dyn Fn(&mut TeacherConfig)| {
            let mut c = config();
            f(&mut c);
            c.check().unwrap_err()
        };
        assert!(bad(&|c| c.pilot = "hold".into()).contains("route, lawnmower, frontier"));
        assert!(bad(&|c| c.pilot = "nobody".into()).contains("teacher.pilot"));
        assert!(bad(&|c| c.weight = -1.0).contains("teacher.weight"));
        assert!(bad(&|c| c.decay_share = 0.0).contains("teacher.decay_share"));
        assert!(config().check().is_ok());
    }
}
