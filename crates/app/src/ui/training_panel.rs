//! The Training panel, along the bottom: what to train (algorithm, preset, task spaces, seed,
//! folder, resume), Start / Pause / Stop, how often the mission gets the latest actor, the
//! elite-imitation schedule's live sliders and "imitate now", and live curves of every episode
//! (reward, coverage, completion time, losses, the schedule) with each change marked where it
//! was made. The reward's sliders are the controls panel's: they steer a running training too.

use crate::dialogs::{Files, current_scenario};
use crate::mission::{LiveMission, RewardSettings};
use crate::ui::{MOST_POINTS_A_CURVE, RootUi, thinned_indices};
use crate::worker::training::{
    FramePacing, TrainingCommand, TrainingPhase, TrainingRequest, TrainingStatus,
};
use bevy::prelude::*;
use bevy_egui::egui;
use egui_plot::{Legend, Line, Plot, PlotPoints, VLine};
use std::path::PathBuf;
use terrasweep_learn::config::Algorithm;
use terrasweep_learn::elite::{EliteParameter, EliteSchedule};
use terrasweep_learn::metrics::EpisodeRow;
use terrasweep_learn::steering::Adjustment;
use terrasweep_learn::teacher::{TeacherParameter, TeacherStatus};
use terrasweep_learn::train::TRAINING_DIR;

/// What the panel edits before "Start".
#[derive(Resource, Debug, Clone)]
pub struct TrainingForm {
    pub open: bool,
    pub algorithm: Algorithm,
    pub preset: String,
    /// Comma-separated Fuji task spaces; empty: the preset's.
    pub tiles: String,
    pub seed: u64,
    /// Empty: a new folder under runs/training for each run (with resume, the latest there).
    pub out: String,
    pub resume: bool,
    /// Episodes in all; 0: the preset's.
    pub episodes: u64,
    /// The schedule as the sliders show it, while they are dragged.
    elite: Option<EliteSchedule>,
    /// The teacher's table as its sliders show it, while they are dragged.
    teacher: Option<TeacherStatus>,
    /// The preset last named and the episodes it trains.
    preset_episodes: Option<(String, Option<u64>)>,
}

impl Default for TrainingForm {
    fn default() -> Self {
        TrainingForm {
            open: false,
            // What `train` trains without --algo and --preset.
            algorithm: terrasweep_learn::preset::best_algorithm(),
            preset: "best".into(),
            tiles: String::new(),
            seed: 0,
            out: String::new(),
            resume: false,
            episodes: 0,
            elite: None,
            teacher: None,
            preset_episodes: None,
        }
    }
}

impl TrainingForm {
    /// The form as it would have been filled in to send `r` (a training started from the
    /// command line shows what it runs).
    pub fn showing(r: &TrainingRequest) -> TrainingForm {
        TrainingForm {
            open: true,
            algorithm: r.algorithm,
            preset: r.preset.clone(),
            tiles: r
                .tiles
                .as_ref()
                .map(|t| {
                    t.iter()
                        .map(|t| t.to_string())
                        .collect::<Vec<_>>()
                        .join(",")
                })
                .unwrap_or_default(),
            seed: r.seed,
            out: r
                .out
                .as_ref()
                .map(|o| o.display().to_string())
                .unwrap_or_default(),
            resume: r.resume,
            episodes: r.episodes.unwrap_or(0),
            elite: None,
            teacher: None,
            preset_episodes: None,
        }
    }

    /// The episodes the preset named trains when the form leaves them at 0 (None where the
    /// preset does not read), read once per preset name.
    fn preset_episodes(&mut self) -> Option<u64> {
        let name = self.preset.trim().to_string();
        if self
            .preset_episodes
            .as_ref()
            .is_none_or(|(n, _)| *n != name)
        {
            let episodes = terrasweep_learn::preset::Preset::named(&name)
                .ok()
                .map(|p| p.episodes);
            self.preset_episodes = Some((name, episodes));
        }
        self.preset_episodes.as_ref().and_then(|(_, e)| *e)
    }

    /// The request "Start" sends, or what is wrong with the form.
    pub fn request(
        &self,
        scenario: terrasweep_core::scenario::Scenario,
    ) -> Result<TrainingRequest, String> {
        let tiles = if self.tiles.trim().is_empty() {
            None
        } else {
            Some(
                self.tiles
                    .split(',')
                    .map(|t| {
                        t.trim()
                            .parse::<usize>()
                            .map_err(|_| format!("task spaces: {:?} is not a number", t.trim()))
                    })
                    .collect::<Result<Vec<_>, _>>()?,
            )
        };
        Ok(TrainingRequest {
            algorithm: self.algorithm,
            preset: self.preset.trim().to_string(),
            tiles,
            seed: self.seed,
            out: (!self.out.trim().is_empty()).then(|| PathBuf::from(self.out.trim())),
            resume: self.resume,
            episodes: (self.episodes > 0).then_some(self.episodes),
            scenario,
        })
    }
}

/// Shown after the status bar, so it spans the window's width above it.
// A system's parameters are the resources it uses.
#[allow(clippy::too_many_arguments)]
pub fn training_panel_ui(
    mut root: ResMut<RootUi>,
    mut form: ResMut<TrainingForm>,
    mut status: ResMut<TrainingStatus>,
    mut files: ResMut<Files>,
    mission: Res<LiveMission>,
    rewards: Res<RewardSettings>,
    pacing: Option<ResMut<FramePacing>>,
    mut commands: MessageWriter<TrainingCommand>,
) {
    if let Some(folder) = files.training_folder.take() {
        form.out = folder.display().to_string();
    }
    if !form.open {
        return;
    }
    let Some(root_ui) = root.get() else {
        return;
    };
    let shown = egui::Panel::bottom("training")
        .default_size(300.0)
        .resizable(true)
        .show(root_ui, |ui| {
            ui.horizontal_top(|ui| {
                let settings = ui
                    .vertical(|ui| {
                        ui.set_width(300.0);
                        egui::ScrollArea::vertical().show(ui, |ui| {
                            run_ui(
                                ui,
                                &mut form,
                                &mut status,
                                &mut files,
                                &mission,
                                &rewards,
                                &mut commands,
                            );
                            elite_ui(ui, &mut form, &status, &mut commands);
                            teacher_ui(ui, &mut form, &status, &mut commands);
                            if let Some(mut pacing) = pacing {
                                pacing_ui(ui, &mut pacing);
                            }
                        })
                    })
                    .inner;
                ui.separator();
                let curves = ui.scope(|ui| curves_ui(ui, &status)).response.rect;
                (settings.inner_rect, settings.content_size.y, curves)
            })
            .inner
        });
    let ppp = shown.response.ctx.pixels_per_point();
    let (view, content_height, curves) = shown.inner;
    let panel = shown.response.rect;
    root.fit("training", panel, view, content_height, ppp);
    root.fit("training curves", panel, curves, curves.height(), ppp);
}

fn run_ui(
    ui: &mut egui::Ui,
    form: &mut TrainingForm,
    status: &mut TrainingStatus,
    files: &mut Files,
    mission: &LiveMission,
    rewards: &RewardSettings,
    commands: &mut MessageWriter<TrainingCommand>,
) {
    ui.heading("Training");
    let active = status.is_active();
    ui.add_enabled_ui(!active, |ui| {
        egui::ComboBox::from_label("algorithm")
            .selected_text(form.algorithm.to_string())
            .show_ui(ui, |ui| {
                for a in Algorithm::ALL {
                    ui.selectable_value(&mut form.algorithm, a, a.to_string());
                }
            });
        ui.horizontal(|ui| {
            ui.label("preset");
            ui.add(
                egui::TextEdit::singleline(&mut form.preset)
                    .hint_text("best, quick, paper, sweep, map-ppo, map-dqn or a file")
                    .desired_width(110.0),
            );
            ui.add(egui::DragValue::new(&mut form.seed).prefix("seed "));
        });
        ui.horizontal(|ui| {
            ui.label("task spaces");
            ui.add(
                egui::TextEdit::singleline(&mut form.tiles)
                    .hint_text("the preset's")
                    .desired_width(90.0),
            );
            ui.add(
                egui::DragValue::new(&mut form.episodes)
                    .range(0..=1_000_000)
                    .prefix("episodes "),
            )
            .on_hover_text("0: the preset's number");
            if form.episodes == 0 {
                // Issue 36: what 0 will train, not a bare 0.
                match form.preset_episodes() {
                    Some(n) => ui.label(format!("(the preset's {n})")),
                    None => ui.label("(the preset's)"),
                };
            }
        });
        ui.horizontal(|ui| {
            ui.label("folder");
            ui.add(
                egui::TextEdit::singleline(&mut form.out)
                    .hint_text(format!("a new one in {TRAINING_DIR}"))
                    .desired_width(140.0),
            )
            .on_hover_text(format!(
                "empty: a new folder in {TRAINING_DIR} for each run (with resume, the latest \
                 there)"
            ));
            if ui.button("Choose…").clicked() {
                files.training_folder_dialog();
            }
        });
        ui.checkbox(&mut form.resume, "resume from its checkpoint");
    });
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!active, egui::Button::new("Start"))
            .clicked()
        {
            match form.request(current_scenario(mission, rewards)) {
                Ok(r) => {
                    commands.write(TrainingCommand::Start(Box::new(r)));
                }
                Err(e) => status.message = Some(e),
            }
        }
        let paused = status.phase == TrainingPhase::Paused;
        let running = status.is_running();
        if ui
            .add_enabled(
                running,
                egui::Button::new(if paused { "Go on" } else { "Pause" }),
            )
            .clicked()
        {
            commands.write(TrainingCommand::Pause(!paused));
        }
        if ui.add_enabled(running, egui::Button::new("Stop")).clicked() {
            commands.write(TrainingCommand::Stop);
        }
    });
    let mut every = status.hand_over_every;
    ui.horizontal(|ui| {
        ui.checkbox(&mut status.fly_latest, "fly the latest actor, every");
        ui.add(
            egui::DragValue::new(&mut every)
                .range(1..=1000)
                .suffix(" episodes"),
        );
    });
    if every != status.hand_over_every {
        commands.write(TrainingCommand::HandOverEvery(every));
    }
    ui.label(phase_line(status));
    if let Some(out) = &status.out {
        ui.label(format!("folder {}", out.display()));
    }
    if let Some(m) = &status.message {
        ui.label(m);
    }
}

/// Only windows pace their frames (offscreen runs have no `FramePacing`).
fn pacing_ui(ui: &mut egui::Ui, pacing: &mut FramePacing) {
    let mut period = pacing.period_s;
    ui.add(
        egui::Slider::new(&mut period, 0.0..=3.0)
            .suffix(" s")
            .text("a frame every"),
    )
    .on_hover_text("while training: longer leaves the trainer more of the CPU");
    if period != pacing.period_s {
        pacing.period_s = period;
    }
}

fn phase_line(status: &TrainingStatus) -> String {
    let progress = status
        .progress
        .as_ref()
        .map(|p| format!("episode {} of {}", p.episode, p.target_episodes))
        .unwrap_or_default();
    let saved = status
        .last_checkpoint
        .map(|e| format!(", checkpoint after {e}"))
        .unwrap_or_default();
    match &status.phase {
        TrainingPhase::Idle => "not training".into(),
        TrainingPhase::Preparing(m) => format!("preparing: {m}"),
        TrainingPhase::Running => format!("training: {progress}{saved}"),
        TrainingPhase::Paused => format!("paused: {progress}{saved}"),
        TrainingPhase::Ended => format!("ended: {progress}{saved}"),
    }
}

fn elite_ui(
    ui: &mut egui::Ui,
    form: &mut TrainingForm,
    status: &TrainingStatus,
    commands: &mut MessageWriter<TrainingCommand>,
) {
    let Some(trainer) = status.progress.as_ref().and_then(|p| p.elite) else {
        return;
    };
    ui.separator();
    ui.strong("Elite imitation");
    let running = status.is_running();
    // The sliders follow the trainer's schedule, except while one is being dragged.
    let mut shown = form.elite.unwrap_or(trainer);
    let mut released = false;
    ui.add_enabled_ui(running, |ui| {
        for p in EliteParameter::ALL {
            let mut v = shown.get(p);
            let range = p.range();
            let logarithmic = matches!(p, EliteParameter::Delta | EliteParameter::Delta0);
            let slider = egui::Slider::new(&mut v, range)
                .logarithmic(logarithmic)
                .text(label(p));
            let response = ui.add(slider);
            if response.changed() {
                let _ = shown.set(p, v);
                form.elite = Some(shown);
            }
            if let_go(&response) {
                released = true;
                if v != trainer.get(p) {
                    commands.write(TrainingCommand::Adjust(Adjustment::Elite(p, v)));
                }
            }
        }
        ui.horizontal(|ui| {
            if ui.button("Imitate now").clicked() {
                commands.write(TrainingCommand::Adjust(Adjustment::ImitateNow));
            }
            ui.label(format!("{} imitations", trainer.imitations));
        });
    });
    if released {
        form.elite = None;
    }
}

/// The teacher (a `[teacher]` preset): the weight its imitation term has now, and sliders for
/// the schedule (the weight at the first episode, the share of the episodes it falls to 0
/// over), each change reaching the trainer before its next decision.
fn teacher_ui(
    ui: &mut egui::Ui,
    form: &mut TrainingForm,
    status: &TrainingStatus,
    commands: &mut MessageWriter<TrainingCommand>,
) {
    let Some(trainer) = status.progress.as_ref().and_then(|p| p.teacher) else {
        return;
    };
    ui.separator();
    ui.strong(format!("Teacher: {}", trainer.pilot));
    ui.label(format!("imitation weight now {:.3}", trainer.weight_now));
    let running = status.is_running();
    // The sliders follow the trainer's table, except while one is being dragged.
    let mut shown = form.teacher.unwrap_or(trainer);
    let mut released = false;
    ui.add_enabled_ui(running, |ui| {
        for p in TeacherParameter::ALL {
            let mut v = shown.get(p);
            let text = match p {
                TeacherParameter::Weight => "weight initial",
                TeacherParameter::DecayShare => "falls to 0 over (share of episodes)",
            };
            let response = ui.add(egui::Slider::new(&mut v, p.range()).text(text));
            if response.changed() {
                shown = shown.showing(p, v);
                form.teacher = Some(shown);
            }
            if let_go(&response) {
                released = true;
                if v != trainer.get(p) {
                    commands.write(TrainingCommand::Adjust(Adjustment::Teacher(p, v)));
                }
            }
        }
    });
    if released {
        form.teacher = None;
    }
}

/// Whether a slider's value was let go this frame (a drag ended, or a click or a key changed
/// it): the moment its change is sent to the trainer.
fn let_go(response: &egui::Response) -> bool {
    response.drag_stopped() || (response.changed() && !response.dragged())
}

fn label(p: EliteParameter) -> &'static str {
    match p {
        EliteParameter::Vartheta => "vartheta now",
        EliteParameter::Vartheta0 => "vartheta initial",
        EliteParameter::Delta => "delta now (episode)",
        EliteParameter::Delta0 => "delta initial",
        EliteParameter::VarthetaFactor => "vartheta factor",
        EliteParameter::DeltaFactor => "delta factor",
        EliteParameter::B1 => "b1 (mean)",
        EliteParameter::B2 => "b2 (variance)",
    }
}

/// The curves: a plot each, side by side, with a vertical line where each change was made.
fn curves_ui(ui: &mut egui::Ui, status: &TrainingStatus) {
    let rows = &status.rows;
    let series = |f: &dyn Fn(&EpisodeRow) -> Option<f64>| -> PlotPoints<'static> {
        thinned_indices(rows.len(), MOST_POINTS_A_CURVE)
            .filter_map(|i| f(&rows[i]).map(|y| [rows[i].episode as f64, y]))
            .collect()
    };
    let plot_width = ((ui.available_width() - 24.0) / 4.0).max(120.0);
    let height = ui.available_height().clamp(120.0, 400.0);
    let changes = |plot: &mut egui_plot::PlotUi| {
        for e in &status.events {
            plot.vline(
                VLine::new(
                    format!("{} {} → {}", e.parameter, e.old, e.new),
                    e.episode as f64,
                )
                .color(egui::Color32::from_gray(150)),
            );
        }
    };
    let plot = |id: &str| {
        super::plot_axes::readable_axes(Plot::new(id.to_string()))
            .width(plot_width)
            .height(height)
            .x_axis_label("episode")
            .legend(Legend::default())
            .allow_scroll(false)
    };
    ui.horizontal_top(|ui| {
        plot("training reward").show(ui, |p| {
            p.line(Line::new("reward per UAV", series(&|r| Some(r.reward))));
            changes(p);
        });
        plot("training coverage")
            .include_y(0.0)
            .include_y(1.0)
            .show(ui, |p| {
                p.line(Line::new("coverage", series(&|r| Some(r.coverage))));
                changes(p);
            });
        plot("training completion")
            .y_axis_label("completion (s)")
            .show(ui, |p| {
                p.line(Line::new(
                    "completion (s)",
                    series(&|r| r.completion_time_s),
                ));
                changes(p);
            });
        plot("training losses").show(ui, |p| {
            p.line(Line::new("critic loss", series(&|r| r.critic_loss)));
            p.line(Line::new("actor loss", series(&|r| r.actor_loss)));
            p.line(Line::new("EI vartheta", series(&|r| r.ei_vartheta)));
            p.line(Line::new("teacher weight", series(&|r| r.teacher_weight)));
            p.line(Line::new(
                "agrees with the teacher",
                series(&|r| r.teacher_agreement),
            ));
            changes(p);
        });
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_form_showing_a_request_sends_that_request() {
        let request = TrainingRequest {
            algorithm: Algorithm::Eimarl,
            preset: concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../tests/data/tiny-preset.toml"
            )
            .into(),
            tiles: Some(vec![2, 5]),
            seed: 9,
            out: Some(PathBuf::from("runs/x")),
            resume: true,
            episodes: Some(40),
            scenario: terrasweep_core::scenario::Scenario::default(),
        };
        let form = TrainingForm::showing(&request);
        assert_eq!(form.request(request.scenario.clone()), Ok(request));
        let bad = TrainingForm {
            tiles: "1, x".into(),
            ..TrainingForm::default()
        };
        let e = bad
            .request(terrasweep_core::scenario::Scenario::default())
            .unwrap_err();
        assert!(e.contains("\"x\""), "{e}");
    }
}
