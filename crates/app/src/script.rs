//! A scripted session (`app --script FILE`): what an operator does, at wall-clock moments —
//! reward weights and elite-imitation values changed, imitation now, the training paused and
//! resumed, the mission paused, sped up, reset, another pilot opened — for soak runs and demo
//! recordings; `--stats FILE` samples the app's health every few seconds into a CSV (frame
//! times, the simulator's speed, training episodes, resident memory, open files, threads);
//! `--quit-after SECONDS` ends the session, and `--quit-when-trained` ends it with the training
//! (with the training's error when it failed).

use crate::capture::{fail, heap_in_use_mib, process_status_field};
use crate::mission::{LiveMission, MissionCommand, RewardSettings, SimSpeed};
use crate::worker::training::{TrainingCommand, TrainingPhase, TrainingStatus};
use bevy::prelude::*;
use serde::Deserialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use terrasweep_core::planner::{PilotChoice, PlannerKind};
use terrasweep_core::scenario::RewardWeight;
use terrasweep_learn::elite::EliteParameter;
use terrasweep_learn::steering::Adjustment;

/// One step of a script: at `at_s` wall seconds after the app started, do `action`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ScriptStep {
    pub at_s: f64,
    #[serde(flatten)]
    pub action: ScriptAction,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "do", rename_all = "kebab-case")]
pub enum ScriptAction {
    /// A reward weight (`pr`, `ph`, `po`, `pn`, `pc`, `a1`, `a2`), as its slider sets it.
    Reward {
        name: String,
        value: f64,
    },
    /// An elite-imitation value (`ei_vartheta`, `ei_delta`, ...), as the Training panel sets it.
    Elite {
        name: String,
        value: f64,
    },
    ImitateNow,
    PauseTraining,
    ResumeTraining,
    /// The mission's clock.
    Pause,
    Resume,
    /// Simulated seconds per wall-clock second.
    Speed {
        times: f64,
    },
    /// Fly the mission from its start again.
    Reset,
    /// A planner's name (`PlannerKind::ALL`: lawnmower, route, ...) or `policy:DIR`.
    Pilot {
        name: String,
    },
}

/// A script as its file holds it: `[[step]]` tables in time order.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Script {
    #[serde(default)]
    pub step: Vec<ScriptStep>,
}

impl Script {
    /// Reads and checks a script: known names, values in range, times in order.
    pub fn load(path: &Path) -> anyhow::Result<Script> {
        let text = terrasweep_core::io::read_text(path)?;
        let not_a_script = |e: String| anyhow::anyhow!("{}: not a script: {e}", path.display());
        // serde lets a key a step's action does not take pass unseen: say so instead.
        let table: toml::Table = toml::from_str(&text).map_err(|e| not_a_script(e.to_string()))?;
        let steps = table.get("step").and_then(|s| s.as_array());
        for (i, step) in steps.into_iter().flatten().enumerate() {
            let Some(step) = step.as_table() else {
                continue;
            };
            let action = step.get("do").and_then(|d| d.as_str()).unwrap_or_default();
            let takes: &[&str] = match action {
                "reward" | "elite" => &["name", "value"],
                "speed" => &["times"],
                "pilot" => &["name"],
                _ => &[],
            };
            if let Some(k) = step
                .keys()
                .find(|k| !["at_s", "do"].contains(&k.as_str()) && !takes.contains(&k.as_str()))
            {
                return Err(not_a_script(format!(
                    "step {}: `do = \"{action}\"` takes no `{k}`",
                    i + 1
                )));
            }
        }
        let script: Script = toml::from_str(&text).map_err(|e| not_a_script(e.to_string()))?;
        let mut last = 0.0;
        for (i, s) in script.step.iter().enumerate() {
            let at = |m: String| anyhow::anyhow!("{} step {}: {m}", path.display(), i + 1);
            if !(s.at_s.is_finite() && s.at_s >= last) {
                return Err(at(format!("at_s {} is before the step above it", s.at_s)));
            }
            last = s.at_s;
            match &s.action {
                ScriptAction::Reward { name, value } => {
                    let w = reward_weight(name).ok_or_else(|| at(format!("no weight {name}")))?;
                    w.check(*value).map_err(|e| at(e.to_string()))?;
                }
                ScriptAction::Elite { name, value } => {
                    let p = elite_parameter(name)
                        .ok_or_else(|| at(format!("no elite-imitation value {name}")))?;
                    if !p.range().contains(value) {
                        return Err(at(format!("{name} = {value} is outside {:?}", p.range())));
                    }
                }
                ScriptAction::Speed { times } if !(1.0..=100.0).contains(times) => {
                    return Err(at(format!("speed {times} is outside 1-100")));
                }
                _ => {}
            }
        }
        Ok(script)
    }
}

fn reward_weight(name: &str) -> Option<RewardWeight> {
    RewardWeight::ALL.into_iter().find(|w| w.name() == name)
}

fn elite_parameter(name: &str) -> Option<EliteParameter> {
    EliteParameter::ALL.into_iter().find(|p| p.name() == name)
}

/// What the session was told to do: the script, where to sample, when to stop.
#[derive(Resource, Debug, Clone, Default)]
pub struct Session {
    pub script: Vec<ScriptStep>,
    pub stats: Option<PathBuf>,
    pub stats_every_s: f64,
    pub quit_after_s: Option<f64>,
    /// Quit once the background training has ended.
    pub quit_when_trained: bool,
    /// How a `policy:DIR` pilot is opened (the command line's parser: the app cannot tell a
    /// planner from a folder by itself).
    pub pilot_of: Option<fn(&str) -> anyhow::Result<PilotChoice>>,
}

pub struct ScriptPlugin(pub Session);

impl Plugin for ScriptPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.0.clone())
            .init_resource::<SessionState>()
            .add_systems(Update, (run_script, sample_health));
    }
}

#[derive(Resource, Debug, Default)]
struct SessionState {
    started: Option<std::time::Instant>,
    next_step: usize,
    /// Frame times since the last sample.
    frames: Vec<f64>,
    last_frame: Option<std::time::Instant>,
    last_sample_s: f64,
    header_written: bool,
}

#[allow(clippy::too_many_arguments)]
fn run_script(
    session: Res<Session>,
    mut state: ResMut<SessionState>,
    mut rewards: ResMut<RewardSettings>,
    mut clock: ResMut<Time<Virtual>>,
    mut training: MessageWriter<TrainingCommand>,
    mut mission: MessageWriter<MissionCommand>,
    mut exit: MessageWriter<AppExit>,
    trained: Option<Res<TrainingStatus>>,
    mut commands: Commands,
) {
    let started = *state.started.get_or_insert_with(std::time::Instant::now);
    let now_s = started.elapsed().as_secs_f64();
    while let Some(step) = session.script.get(state.next_step) {
        if step.at_s > now_s {
            break;
        }
        state.next_step += 1;
        info!("script at {:.0} s: {:?}", now_s, step.action);
        match &step.action {
            ScriptAction::Reward { name, value } => {
                if let Some(w) = reward_weight(name) {
                    *rewards.0.weight_mut(w) = *value;
                }
            }
            ScriptAction::Elite { name, value } => {
                if let Some(p) = elite_parameter(name) {
                    training.write(TrainingCommand::Adjust(Adjustment::Elite(p, *value)));
                }
            }
            ScriptAction::ImitateNow => {
                training.write(TrainingCommand::Adjust(Adjustment::ImitateNow));
            }
            ScriptAction::PauseTraining => {
                training.write(TrainingCommand::Pause(true));
            }
            ScriptAction::ResumeTraining => {
                training.write(TrainingCommand::Pause(false));
            }
            ScriptAction::Pause => clock.pause(),
            ScriptAction::Resume => clock.unpause(),
            ScriptAction::Speed { times } => clock.set_relative_speed_f64(*times),
            ScriptAction::Reset => {
                mission.write(MissionCommand::Restart);
            }
            ScriptAction::Pilot { name } => {
                let pilot = match name.parse::<PlannerKind>() {
                    Ok(kind) => Ok(PilotChoice::Planner(kind)),
                    Err(_) => match session.pilot_of {
                        Some(open) => open(name),
                        None => Err(anyhow::anyhow!("cannot open pilot {name} here")),
                    },
                };
                match pilot {
                    Ok(p) => {
                        mission.write(MissionCommand::SetPilot(p));
                    }
                    Err(e) => error!("script: pilot {name}: {e:#}"),
                }
            }
        }
    }
    if session.quit_after_s.is_some_and(|q| now_s >= q) {
        exit.write(AppExit::Success);
    }
    if let Some(status) =
        trained.filter(|t| session.quit_when_trained && t.phase == TrainingPhase::Ended)
    {
        match status.failure() {
            Some(why) => fail(&mut commands, format!("the training failed: {why}")),
            None => {
                exit.write(AppExit::Success);
            }
        }
    }
}

/// The CSV's columns.
pub const STATS_COLUMNS: &str = "wall_s,frames,mean_frame_s,max_frame_s,frames_over_0_5_s,\
                                 sim_speed,sim_time_s,training_episodes,rss_mib,open_files,threads,\
                                 track_points,heap_mib";

/// One row per `stats_every_s`: this process's figures since the row before.
fn sample_health(
    session: Res<Session>,
    mut state: ResMut<SessionState>,
    speed: Res<SimSpeed>,
    mission: Res<LiveMission>,
    training: Option<Res<TrainingStatus>>,
) {
    let Some(path) = &session.stats else { return };
    let now = std::time::Instant::now();
    if let Some(last) = state.last_frame.replace(now) {
        state.frames.push(now.duration_since(last).as_secs_f64());
    }
    let Some(started) = state.started else { return };
    let wall_s = started.elapsed().as_secs_f64();
    if wall_s - state.last_sample_s < session.stats_every_s {
        return;
    }
    state.last_sample_s = wall_s;
    let frames = std::mem::take(&mut state.frames);
    let n = frames.len();
    let mean = if n > 0 {
        frames.iter().sum::<f64>() / n as f64
    } else {
        0.0
    };
    let max = frames.iter().copied().fold(0.0, f64::max);
    let slow = frames.iter().filter(|f| **f > 0.5).count();
    let field = |name: &str| process_status_field(name).unwrap_or(f64::NAN);
    let open_files = std::fs::read_dir("/proc/self/fd").map_or(0, |d| d.count());
    let episodes = training.map_or(0, |t| t.rows.len());
    // The live flight's recorded points: it keeps every step until a reset (issue 21's leak
    // hunt measures it beside the resident memory).
    let track_points: usize = mission.trajectory.tracks.iter().map(Vec::len).sum();
    let row = format!(
        "{wall_s:.1},{n},{mean:.4},{max:.4},{slow},{:.2},{:.1},{episodes},{:.1},{open_files},{},\
         {track_points},{:.1}\n",
        speed.achieved,
        mission.env.time_s(),
        field("VmRSS:") / 1024.0,
        field("Threads:"),
        heap_in_use_mib().unwrap_or(f64::NAN)
    );
    let written = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .and_then(|mut f| {
            if !state.header_written {
                writeln!(f, "{STATS_COLUMNS}")?;
            }
            f.write_all(row.as_bytes())
        });
    match written {
        Ok(()) => state.header_written = true,
        Err(e) => error!("cannot write {}: {e}", path.display()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn script(text: &str) -> anyhow::Result<Script> {
        let path =
            std::env::temp_dir().join(format!("terrasweep-script-{}.toml", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let s = Script::load(&path);
        let _ = std::fs::remove_file(&path);
        s
    }

    #[test]
    fn a_script_reads_every_action_and_refuses_what_an_operator_could_not_do() {
        let s = script(
            r#"
            [[step]]
            at_s = 10
            do = "reward"
            name = "pr"
            value = 8.0
            [[step]]
            at_s = 20
            do = "elite"
            name = "ei_vartheta"
            value = 0.5
            [[step]]
            at_s = 30
            do = "speed"
            times = 50
            [[step]]
            at_s = 40
            do = "pilot"
            name = "lawnmower"
            [[step]]
            at_s = 50
            do = "reset"
            "#,
        )
        .unwrap();
        assert_eq!(s.step.len(), 5);
        assert_eq!(
            s.step[0].action,
            ScriptAction::Reward {
                name: "pr".into(),
                value: 8.0
            }
        );
        assert_eq!(s.step[4].action, ScriptAction::Reset);
        for (bad, why) in [
            (
                "[[step]]\nat_s = 1\ndo = \"reward\"\nname = \"px\"\nvalue = 1",
                "no weight px",
            ),
            (
                "[[step]]\nat_s = 1\ndo = \"reward\"\nname = \"pr\"\nvalue = -1",
                "pr",
            ),
            (
                "[[step]]\nat_s = 1\ndo = \"elite\"\nname = \"ei_vartheta\"\nvalue = 2",
                "outside",
            ),
            (
                "[[step]]\nat_s = 1\ndo = \"speed\"\ntimes = 500",
                "outside 1-100",
            ),
            (
                "[[step]]\nat_s = 5\ndo = \"reset\"\n[[step]]\nat_s = 1\ndo = \"reset\"",
                "before",
            ),
            ("[[step]]\nat_s = 1\ndo = \"dance\"", "not a script"),
            (
                "[[step]]\nat_s = 1\ndo = \"reset\"\nvalue = 3",
                "not a script",
            ),
        ] {
            let err = format!("{:#}", script(bad).unwrap_err());
            assert!(err.contains(why), "{bad}: {err}");
        }
    }
}
