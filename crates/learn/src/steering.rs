//! Steering a training while it runs: changes to its reward, its elite-imitation schedule and
//! its teacher's, "imitate now", pausing and stopping, asked for between two decisions (the app's sliders and
//! buttons, through its background worker). Every change is logged in the run's `events.csv`
//! (the episode it came after, the decision, the parameter, its old and new value), so a run
//! can be explained afterwards; the checkpoint carries the values in force, so a resumed run
//! goes on with them.

use crate::elite::{EliteParameter, EliteSchedule};
use crate::teacher::{TeacherParameter, TeacherStatus};
use anyhow::Context;
use std::io::Write;
use std::path::Path;
use terrasweep_core::scenario::{RewardSection, RewardWeight};

pub const EVENTS: &str = "events.csv";
const COLUMNS: &str = "episode,decision,parameter,old,new";

/// A change to a running training.
#[derive(Debug, Clone, PartialEq)]
pub enum Adjustment {
    /// One reward weight, for every training environment from its next step.
    Reward(RewardWeight, f64),
    /// One value of the elite-imitation schedule.
    Elite(EliteParameter, f64),
    /// Elite imitation now, whatever the schedule says (the schedule still advances).
    ImitateNow,
    /// One value of the teacher's schedule (`[teacher]`), from the next decision.
    Teacher(TeacherParameter, f64),
}

/// What the training is asked to do between two decisions.
#[derive(Debug, Clone, PartialEq)]
pub enum Steer {
    Adjust(Adjustment),
    /// Give up the round in progress: its episodes are flown again after a resume, the
    /// learning it did so far is kept.
    Abandon,
}

/// Where a training stands, as the steering sees it before each decision.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    /// Episodes finished.
    pub episode: u64,
    pub target_episodes: u64,
    pub decision: u64,
    /// The reward in force in the training environments.
    pub reward: RewardSection,
    pub elite: Option<EliteSchedule>,
    /// The teacher's table and the weight in force (a `[teacher]` preset only).
    pub teacher: Option<TeacherStatus>,
    /// What the changes asked for since the last report did, and those refused (with why).
    pub changes: &'a [ChangeEvent],
    pub refused: &'a [String],
}

/// A logged change: after `episode` episodes, at decision `decision` of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct ChangeEvent {
    pub episode: u64,
    pub decision: u64,
    pub parameter: String,
    pub old: f64,
    pub new: f64,
}

impl ChangeEvent {
    fn csv(&self) -> String {
        format!(
            "{},{},{},{},{}",
            self.episode, self.decision, self.parameter, self.old, self.new
        )
    }

    fn parse(line: &str) -> Option<ChangeEvent> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != COLUMNS.split(',').count() {
            return None;
        }
        Some(ChangeEvent {
            episode: f[0].parse().ok()?,
            decision: f[1].parse().ok()?,
            parameter: f[2].to_string(),
            old: f[3].parse().ok()?,
            new: f[4].parse().ok()?,
        })
    }
}

/// `events.csv`, open for appending.
pub struct EventLog {
    file: std::fs::File,
    path: std::path::PathBuf,
}

impl EventLog {
    /// Opens the run's event log: a fresh one, or on resume the events up to the checkpoint's
    /// decision (later ones belong to work the checkpoint does not hold).
    pub fn open(dir: &Path, resume_after_decision: Option<u64>) -> anyhow::Result<EventLog> {
        let path = dir.join(EVENTS);
        let mut text = format!("{COLUMNS}\n");
        if let Some(decision) = resume_after_decision
            && path.is_file()
        {
            for event in read_events(&path)? {
                if event.decision <= decision {
                    text.push_str(&event.csv());
                    text.push('\n');
                }
            }
        }
        terrasweep_core::io::write_atomically(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .with_context(|| format!("cannot append to {}", path.display()))?;
        Ok(EventLog { file, path })
    }

    pub fn write(&mut self, events: &[ChangeEvent]) -> anyhow::Result<()> {
        for e in events {
            writeln!(self.file, "{}", e.csv())
                .with_context(|| format!("cannot write {}", self.path.display()))?;
        }
        self.file
            .flush()
            .with_context(|| format!("cannot write {}", self.path.display()))
    }
}

/// The events of a run's `events.csv` (lines that do not parse are skipped).
pub fn read_events(path: &Path) -> anyhow::Result<Vec<ChangeEvent>> {
    let text = terrasweep_core::io::read_text(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    Ok(text
        .lines()
        .skip(1)
        .filter_map(ChangeEvent::parse)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_log_keeps_the_events_its_checkpoint_holds() {
        let dir = std::env::temp_dir().join(format!("terrasweep-events-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let event = |episode, decision| ChangeEvent {
            episode,
            decision,
            parameter: "pr".into(),
            old: 5.0,
            new: 7.5,
        };
        let mut log = EventLog::open(&dir, None).unwrap();
        log.write(&[event(0, 3), event(2, 40), event(3, 61)])
            .unwrap();
        drop(log);
        EventLog::open(&dir, Some(40)).unwrap();
        let kept = read_events(&dir.join(EVENTS)).unwrap();
        assert_eq!(kept, vec![event(0, 3), event(2, 40)]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
