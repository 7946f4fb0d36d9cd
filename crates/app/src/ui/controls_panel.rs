//! The controls on the left: the mission (terrain, fleet, files), flying (pilot, fly / pause /
//! step / reset, speed), the reward's penalties and weights as live sliders, the view, export and
//! recording, and the background worker. One panel with a section each.

use crate::WorldFrame;
use crate::area_editor::{AreaEditor, DrawingKind};
use crate::camera::OrbitCamera;
use crate::capture::Capture;
use crate::dialogs::{Files, current_scenario};
use crate::link::{UploadState, start_upload};
use crate::mission::{LiveMission, MissionCommand, RewardSettings, SingleSteps};
use crate::overlays::OverlaySettings;
use crate::scene::{HeatmapView, SceneSettings};
use crate::ui::TrainingForm;
use crate::ui::survey_form::{SurveyForm, survey_ui};
use crate::ui::{RootUi, egui_colour};
use crate::worker::{WorkerCommand, WorkerLink, WorkerMode, WorkerStatus};
use bevy::prelude::*;
use bevy_egui::egui;
use terrasweep_core::export::{ExportFormat, MissionOutline};
use terrasweep_core::planner::{PilotChoice, PlannerKind};
use terrasweep_core::scenario::{RewardSection, RewardWeight};
use terrasweep_core::terrain::fuji;

/// Terrains offered in the mission panel.
#[derive(Debug, Clone, PartialEq)]
enum TerrainChoice {
    Fuji(usize),
    Flat,
    Plane(f64),
    Hills(u64),
    /// Whatever the mission flies now (a DEM or a scenario's terrain).
    Current,
}

impl TerrainChoice {
    fn label(&self) -> String {
        match self {
            TerrainChoice::Fuji(t) => format!("Fuji task space {t}"),
            TerrainChoice::Flat => "flat".into(),
            TerrainChoice::Plane(s) => format!("plane {s} deg"),
            TerrainChoice::Hills(seed) => format!("hills (seed {seed})"),
            TerrainChoice::Current => "as loaded".into(),
        }
    }

    fn source(&self) -> Option<String> {
        match self {
            TerrainChoice::Fuji(t) => Some(format!("fuji:{t}")),
            TerrainChoice::Flat => Some("flat".into()),
            TerrainChoice::Plane(s) => Some(format!("plane:{s}")),
            TerrainChoice::Hills(seed) => Some(format!("procedural:{seed}")),
            TerrainChoice::Current => None,
        }
    }
}

/// What the controls panel edits before it is applied.
#[derive(Resource, Debug)]
pub struct ControlsState {
    terrain: TerrainChoice,
    uavs: usize,
    seed: u64,
    /// Explicit start positions (x, y), or random ones from the seed.
    starts: Option<Vec<[f64; 2]>>,
    export_format: ExportFormat,
    initialised: bool,
}

impl Default for ControlsState {
    fn default() -> Self {
        ControlsState {
            terrain: TerrainChoice::Current,
            uavs: 4,
            seed: 0,
            starts: None,
            export_format: ExportFormat::Qgc,
            initialised: false,
        }
    }
}

/// The left panel. Its sections take `ResMut`s rather than `&mut` resources so that a resource
/// is marked changed only when a section writes to it: other systems react to changes.
// A system's parameters are the resources it uses; this panel edits many of them.
#[allow(clippy::too_many_arguments)]
pub fn controls_panel_ui(
    mut root: ResMut<RootUi>,
    mut state: ResMut<ControlsState>,
    mission: Res<LiveMission>,
    mut clock: ResMut<Time<Virtual>>,
    mut single_steps: ResMut<SingleSteps>,
    mut rewards: ResMut<RewardSettings>,
    mut frame: ResMut<WorldFrame>,
    mut overlays: ResMut<OverlaySettings>,
    mut scene: ResMut<SceneSettings>,
    (mut files, mut editor, mut survey_form): (
        ResMut<Files>,
        ResMut<AreaEditor>,
        ResMut<SurveyForm>,
    ),
    (mut capture, mut upload): (ResMut<Capture>, ResMut<UploadState>),
    worker: Res<WorkerLink>,
    mut worker_status: ResMut<WorkerStatus>,
    mut training: ResMut<TrainingForm>,
    mut commands: MessageWriter<MissionCommand>,
    mut cameras: Query<&mut OrbitCamera>,
) {
    if !state.initialised {
        let s = mission.env.scenario();
        state.uavs = s.fleet.uavs;
        state.seed = s.fleet.seed;
        state.initialised = true;
    }
    let Some(root_ui) = root.get() else {
        return;
    };
    let shown = egui::Panel::left("controls")
        .default_size(290.0)
        .resizable(true)
        .show(root_ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                mission_ui(
                    ui,
                    &mut state,
                    &mission,
                    &rewards,
                    &mut files,
                    &mut editor,
                    &mut commands,
                );
                survey_ui(ui, &mut survey_form, &mission, &rewards);
                fly_ui(
                    ui,
                    &mission,
                    &mut clock,
                    &mut single_steps,
                    &worker,
                    &mut files,
                    &mut commands,
                );
                reward_ui(ui, &mut rewards, &mission);
                view_ui(ui, &mut frame, &mut overlays, &mut scene, &mut cameras);
                output_ui(
                    ui,
                    &mut state,
                    &mission,
                    &mut files,
                    &mut capture,
                    &mut upload,
                );
                worker_ui(ui, &mut worker_status, &worker, &mut training);
            })
        });
    root.fit_scrolled("controls", &shown);
}

fn mission_ui(
    ui: &mut egui::Ui,
    state: &mut ResMut<ControlsState>,
    mission: &LiveMission,
    rewards: &RewardSettings,
    files: &mut ResMut<Files>,
    editor: &mut AreaEditor,
    commands: &mut MessageWriter<MissionCommand>,
) {
    egui::CollapsingHeader::new("Mission")
        .default_open(true)
        .show(ui, |ui| {
            let env = &mission.env;
            ui.label(format!(
                "{}: {} over {}",
                env.scenario().name,
                env.uav_count(),
                env.terrain().name
            ))
            .on_hover_text("the scenario, fleet and terrain flying now");
            egui::ComboBox::from_label("terrain")
                .selected_text(state.terrain.label())
                .show_ui(ui, |ui| {
                    let mut choices: Vec<TerrainChoice> =
                        (0..fuji::TILE_COUNT).map(TerrainChoice::Fuji).collect();
                    choices.extend([
                        TerrainChoice::Flat,
                        TerrainChoice::Plane(15.0),
                        TerrainChoice::Hills(1),
                        TerrainChoice::Current,
                    ]);
                    for c in choices {
                        let label = c.label();
                        ui.selectable_value(&mut state.terrain, c, label);
                    }
                });
            ui.horizontal(|ui| {
                ui.add(
                    egui::DragValue::new(&mut state.uavs)
                        .range(1..=terrasweep_core::scenario::MAX_UAVS)
                        .suffix(" UAVs"),
                );
                ui.add(egui::DragValue::new(&mut state.seed).prefix("seed "));
            });
            let mut explicit = state.starts.is_some();
            if ui.checkbox(&mut explicit, "set start positions").changed() {
                state.starts = explicit.then(|| {
                    env.uavs()
                        .iter()
                        .map(|u| [u.position_m[0], u.position_m[1]])
                        .collect()
                });
            }
            let size = env.scenario().terrain.size_m;
            let uavs = state.uavs;
            if let Some(starts) = state.starts.as_mut() {
                starts.resize(uavs, [size / 2.0, size / 2.0]);
                egui::Grid::new("starts").num_columns(3).show(ui, |ui| {
                    for (i, s) in starts.iter_mut().enumerate() {
                        ui.colored_label(egui_colour(i), format!("UAV {i}"));
                        ui.add(
                            egui::DragValue::new(&mut s[0])
                                .range(0.0..=size)
                                .speed(5.0)
                                .prefix("x "),
                        );
                        ui.add(
                            egui::DragValue::new(&mut s[1])
                                .range(0.0..=size)
                                .speed(5.0)
                                .prefix("y "),
                        );
                        ui.end_row();
                    }
                });
            }
            ui.horizontal(|ui| {
                if ui
                    .add_enabled(!files.busy(), egui::Button::new("Apply"))
                    .clicked()
                {
                    apply_mission_edits(state, mission, rewards, files, commands);
                }
                if ui.button("Open scenario…").clicked() {
                    files.open_scenario_dialog();
                }
                if ui.button("Save scenario…").clicked() {
                    let s = current_scenario(mission, rewards);
                    files.save_scenario_dialog(s);
                }
            });
            ui.horizontal(|ui| {
                if ui.button("Open DEM…").clicked() {
                    files.open_dem_dialog();
                }
                ui.add(
                    egui::TextEdit::singleline(&mut files.typed_path)
                        .hint_text("or a DEM path")
                        .desired_width(120.0),
                );
                if ui.button("Load").clicked() && !files.typed_path.trim().is_empty() {
                    let path = std::path::PathBuf::from(files.typed_path.trim());
                    files.load_dem(path);
                }
            });
            area_ui(ui, mission, rewards, files, editor);
            if files.busy() {
                ui.label("working…");
            }
        });
}

/// The survey area and the no-fly zones of the mission flown: open, add, draw, clear.
fn area_ui(
    ui: &mut egui::Ui,
    mission: &LiveMission,
    rewards: &RewardSettings,
    files: &mut ResMut<Files>,
    editor: &mut AreaEditor,
) {
    let m = mission.env.mission();
    let name = |p: &str| {
        std::path::Path::new(p)
            .file_name()
            .map_or(p.to_string(), |f| f.to_string_lossy().into_owned())
    };
    let s = &m.scenario;
    ui.separator();
    ui.label(if s.area.file.is_empty() {
        "Survey area: the whole task space".to_string()
    } else {
        format!(
            "Survey area: {} ({} of {} DPs)",
            name(&s.area.file),
            m.surveyed_count(),
            m.surveyed_plots().len()
        )
    });
    if !s.area.no_fly.is_empty() {
        let zones: Vec<String> = s.area.no_fly.iter().map(|z| name(z)).collect();
        ui.label(format!(
            "No-fly zones: {} (margin {} m)",
            zones.join(", "),
            s.area.no_fly_margin_m
        ));
    }
    ui.horizontal(|ui| {
        let busy = files.busy();
        if ui
            .add_enabled(!busy, egui::Button::new("Open area…"))
            .clicked()
        {
            files.open_area_dialog(current_scenario(mission, rewards), m);
        }
        if ui
            .add_enabled(!busy, egui::Button::new("Add no-fly zones…"))
            .clicked()
        {
            files.open_no_fly_dialog(current_scenario(mission, rewards), m);
        }
        let any = !s.area.file.is_empty() || !s.area.no_fly.is_empty();
        if ui
            .add_enabled(!busy && any, egui::Button::new("Clear"))
            .clicked()
        {
            files.reload_area(current_scenario(mission, rewards), m, |a| {
                a.file.clear();
                a.no_fly.clear();
            });
        }
    });
    match &editor.drawing {
        None => {
            ui.horizontal(|ui| {
                if ui.button("Draw area").clicked() {
                    // The area flown, to edit, when there is one.
                    let mut ring = m.area.area_rings_m().into_iter().next().unwrap_or_default();
                    if ring.len() > 1 && ring.first() == ring.last() {
                        ring.pop();
                    }
                    editor.start(DrawingKind::Area, ring);
                }
                if ui.button("Draw no-fly zone").clicked() {
                    editor.start(DrawingKind::NoFly, Vec::new());
                }
                if ui.button("Place takeoff").clicked() {
                    editor.start(DrawingKind::Takeoff, Vec::new());
                }
            });
        }
        Some(drawing) => {
            let (kind, as_area) = match drawing.kind {
                DrawingKind::Area => ("the survey area", true),
                DrawingKind::NoFly => ("a no-fly zone", false),
                DrawingKind::Takeoff => ("the takeoff site", false),
            };
            if drawing.kind == DrawingKind::Takeoff {
                ui.label("Placing the takeoff site: click where every UAV takes off");
                let site = drawing.vertices_m.first().copied();
                ui.horizontal(|ui| {
                    if ui
                        .add_enabled(site.is_some(), egui::Button::new("Apply"))
                        .clicked()
                        && let Some(site) = site
                    {
                        files.set_takeoff_site(current_scenario(mission, rewards), m, site);
                        editor.drawing = None;
                    }
                    if ui.button("Cancel").clicked() {
                        editor.drawing = None;
                    }
                });
                return;
            }
            ui.label(format!(
                "Drawing {kind}: click to place a vertex, drag one to move it, right-click to \
                 delete it ({} so far)",
                drawing.vertices_m.len()
            ));
            let vertices = drawing.vertices_m.clone();
            ui.horizontal(|ui| {
                if ui
                    .add_enabled(vertices.len() >= 3, egui::Button::new("Save…"))
                    .clicked()
                {
                    let scenario = current_scenario(mission, rewards);
                    files.save_drawing_dialog(scenario, m, &vertices, as_area);
                    editor.drawing = None;
                }
                if ui.button("Cancel").clicked() {
                    editor.drawing = None;
                }
            });
        }
    }
}

/// Rebuilds the mission with the edited terrain, fleet and starts.
fn apply_mission_edits(
    state: &ControlsState,
    mission: &LiveMission,
    rewards: &RewardSettings,
    files: &mut ResMut<Files>,
    commands: &mut MessageWriter<MissionCommand>,
) {
    let mut s = current_scenario(mission, rewards);
    if let Some(source) = state.terrain.source() {
        s = s.over_terrain(&source);
    }
    s.fleet.uavs = state.uavs;
    s.fleet.seed = state.seed;
    s.fleet.starts = state
        .starts
        .as_ref()
        .map(|starts| {
            starts
                .iter()
                .take(state.uavs)
                .map(|xy| xy.to_vec())
                .collect()
        })
        .unwrap_or_default();
    match s.validate() {
        Ok(()) => {
            if state.terrain == TerrainChoice::Current {
                // Same terrain: no reload.
                match terrasweep_core::sim::Mission::with_terrain(
                    s,
                    mission.env.mission().terrain.clone(),
                    std::path::Path::new("."),
                ) {
                    Ok(m) => {
                        commands.write(MissionCommand::Replace(std::sync::Arc::new(m)));
                    }
                    Err(e) => files.error = Some(e.to_string()),
                }
            } else {
                files.load_scenario(s, std::path::PathBuf::from("."));
            }
        }
        Err(e) => files.error = Some(e.to_string()),
    }
}

fn fly_ui(
    ui: &mut egui::Ui,
    mission: &LiveMission,
    clock: &mut ResMut<Time<Virtual>>,
    single_steps: &mut ResMut<SingleSteps>,
    worker: &WorkerLink,
    files: &mut ResMut<Files>,
    commands: &mut MessageWriter<MissionCommand>,
) {
    egui::CollapsingHeader::new("Fly")
        .default_open(true)
        .show(ui, |ui| {
            let mut planner = mission.planner.clone();
            let choices: Vec<PilotChoice> = PlannerKind::ALL
                .into_iter()
                .map(PilotChoice::Planner)
                .chain(mission.policy.clone())
                .collect();
            egui::ComboBox::from_label("pilot")
                .selected_text(planner.to_string())
                .show_ui(ui, |ui| {
                    for choice in choices {
                        let label = choice.to_string();
                        ui.selectable_value(&mut planner, choice, label);
                    }
                });
            if planner != mission.planner {
                // The worker hands the mission its new pilot.
                worker.send(WorkerCommand::SetPlanner(planner));
            }
            ui.horizontal(|ui| {
                if ui.button("Open policy…").clicked() {
                    files.open_policy_dialog();
                }
                ui.add(
                    egui::TextEdit::singleline(&mut files.typed_policy)
                        .hint_text("or a policy folder")
                        .desired_width(120.0),
                );
                if ui.button("Fly").clicked() && !files.typed_policy.trim().is_empty() {
                    let dir = std::path::PathBuf::from(files.typed_policy.trim());
                    files.load_policy(dir);
                }
            });
            ui.horizontal(|ui| {
                let label = if clock.is_paused() { "Fly" } else { "Pause" };
                if ui.button(label).clicked() {
                    clock.toggle();
                }
                if ui.button("Step").clicked() {
                    clock.pause();
                    single_steps.0 += 1;
                }
                if ui.button("Reset").clicked() {
                    commands.write(MissionCommand::Restart);
                }
            });
            let mut speed = clock.relative_speed_f64();
            ui.add(
                egui::Slider::new(&mut speed, 1.0..=100.0)
                    .logarithmic(true)
                    .suffix("x")
                    .text("speed"),
            );
            if speed != clock.relative_speed_f64() {
                clock.set_relative_speed_f64(speed);
            }
        });
}

fn reward_ui(ui: &mut egui::Ui, rewards: &mut ResMut<RewardSettings>, mission: &LiveMission) {
    egui::CollapsingHeader::new("Reward").default_open(true).show(ui, |ui| {
        let mut r: RewardSection = rewards.0;
        for w in RewardWeight::ALL {
            ui.add(egui::Slider::new(r.weight_mut(w), w.slider_range()).text(w.label()));
        }
        if ui.small_button("paper's values").clicked() {
            r = RewardSection::default();
        }
        if r != rewards.0 {
            rewards.0 = r;
        }
        // The episode's terms under the weights in force now.
        let env = &mission.env;
        let n = env.uav_count() as f64;
        let steps = env.step_index().max(1) as f64;
        let mut sum = terrasweep_core::sim::reward::RewardTerms::default();
        for t in env.episode_terms() {
            sum.accumulate(t);
        }
        ui.label(format!(
            "this episode, per UAV: {:.1} DPs of coverage, {:.0} redundant, {:.1} m mean height offset, {:.0} fly-outs, {:.0} m closing in, {:.0} collisions, {:.1} kJ",
            sum.coverage_gain / n,
            sum.redundant / n,
            sum.height_m / n / steps,
            sum.flyout / n,
            sum.near_m / n,
            sum.collision / n,
            sum.energy_j / n / 1000.0
        ));
        ui.label(format!("reward under these weights: {:.1} per UAV", rewards.0.reward(&sum) / n));
    });
}

fn view_ui(
    ui: &mut egui::Ui,
    frame: &mut ResMut<WorldFrame>,
    overlays: &mut ResMut<OverlaySettings>,
    scene: &mut ResMut<SceneSettings>,
    cameras: &mut Query<&mut OrbitCamera>,
) {
    egui::CollapsingHeader::new("View")
        .default_open(false)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                if ui.button("Top-down (T)").clicked() {
                    for mut c in cameras.iter_mut() {
                        *c = OrbitCamera::top_down(frame);
                    }
                }
                if ui.button("3D (V)").clicked() {
                    for mut c in cameras.iter_mut() {
                        *c = OrbitCamera::three_d(frame);
                    }
                }
            });
            let mut exaggeration = frame.exaggeration;
            ui.add(egui::Slider::new(&mut exaggeration, 1.0..=5.0).text("vertical exaggeration"));
            if exaggeration != frame.exaggeration {
                frame.exaggeration = exaggeration;
            }
            let mut o = (**overlays).clone();
            ui.checkbox(&mut o.trails, "trails");
            ui.add_enabled(
                o.trails,
                egui::Slider::new(&mut o.trail_s, 10.0..=2000.0)
                    .suffix(" s")
                    .text("trail"),
            );
            ui.checkbox(&mut o.footprints, "detection footprints");
            ui.checkbox(&mut o.links, "links (by SNR)");
            ui.add_enabled(
                o.links,
                egui::Checkbox::new(&mut o.down_links, "links that are down"),
            );
            ui.checkbox(&mut o.photos, "survey photos' footprints");
            ui.add_enabled(
                o.photos,
                egui::Slider::new(&mut o.photo_s, 10.0..=3600.0)
                    .suffix(" s")
                    .text("taken in the last"),
            );
            if o != **overlays {
                **overlays = o;
            }
            let mut s = (**scene).clone();
            ui.horizontal(|ui| {
                ui.label("heatmap");
                for v in HeatmapView::ALL {
                    ui.radio_value(&mut s.heatmap, v, v.label());
                }
            });
            if s.heatmap != HeatmapView::Coverage {
                ui.checkbox(
                    &mut s.survey_planned,
                    "the plan's photos (instead of those taken so far)",
                );
            }
            ui.checkbox(&mut s.show_surroundings, "surrounding terrain");
            ui.checkbox(&mut s.show_legend, "legend (colours, vehicles)");
            ui.add(
                egui::Slider::new(&mut s.uav_size_m, 5.0..=80.0)
                    .suffix(" m")
                    .text("UAV size"),
            );
            if s != **scene {
                **scene = s;
            }
        });
}

/// Each UAV's plan of the flown mission (its first sortie) to its vehicle over MAVLink.
fn upload_ui(ui: &mut egui::Ui, mission: &LiveMission, upload: &mut UploadState) {
    ui.horizontal(|ui| {
        ui.label("vehicles on");
        ui.add(egui::TextEdit::singleline(&mut upload.url).desired_width(170.0));
    });
    ui.horizontal(|ui| {
        ui.label("UAV 0 is system");
        ui.add(egui::DragValue::new(&mut upload.sysid_base).range(1..=255));
    });
    let running = upload.running.is_some();
    if ui
        .add_enabled(!running, egui::Button::new("Upload to vehicles"))
        .clicked()
    {
        let m = mission.env.mission();
        let outline = MissionOutline {
            area: m.area.area_lonlat(),
            no_fly: m.area.no_fly_lonlat(),
        };
        start_upload(upload, &mission.trajectory, &outline);
    }
    if running {
        ui.label("uploading…");
    }
    for line in &upload.lines {
        ui.label(line);
    }
    if let Some(e) = &upload.error {
        ui.colored_label(egui::Color32::LIGHT_RED, e);
    }
}

fn output_ui(
    ui: &mut egui::Ui,
    state: &mut ResMut<ControlsState>,
    mission: &LiveMission,
    files: &mut ResMut<Files>,
    capture: &mut ResMut<Capture>,
    upload: &mut UploadState,
) {
    egui::CollapsingHeader::new("Export and record")
        .default_open(false)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.radio_value(
                    &mut state.export_format,
                    ExportFormat::Qgc,
                    "QGroundControl",
                );
                ui.radio_value(&mut state.export_format, ExportFormat::Kml, "KML");
            });
            if ui.button("Export the flown mission…").clicked() {
                let t = mission.trajectory.clone();
                files.export_dialog(state.export_format, t, mission.env.mission());
            }
            upload_ui(ui, mission, upload);
            let recording = capture
                .recording
                .as_ref()
                .map(|r| (r.frames_written(), r.dir.display().to_string()));
            let label = if recording.is_some() {
                "Stop recording"
            } else {
                "Record"
            };
            if ui.button(label).clicked() {
                capture.toggle_recording = true;
            }
            match recording {
                Some((frames, dir)) => ui.label(format!("recording: {frames} frames in {dir}")),
                None => ui.label(capture.last_recording.clone().unwrap_or_default()),
            };
        });
}

fn worker_ui(
    ui: &mut egui::Ui,
    status: &mut ResMut<WorkerStatus>,
    worker: &WorkerLink,
    training: &mut ResMut<TrainingForm>,
) {
    let label = if training.open {
        "Hide the Training panel"
    } else {
        "Training…"
    };
    if ui.button(label).clicked() {
        training.open = !training.open;
    }
    egui::CollapsingHeader::new("Background episodes")
        .default_open(false)
        .show(ui, |ui| {
            let mut running = status.running;
            ui.checkbox(&mut running, "run episodes back to back");
            if running != status.running {
                status.running = running;
                worker.send(WorkerCommand::Run(running));
            }
            let mut mode = status.mode;
            ui.radio_value(&mut mode, WorkerMode::NewSeeds, "this terrain, new seeds");
            ui.radio_value(
                &mut mode,
                WorkerMode::AcrossTiles,
                "across the Fuji task spaces",
            );
            if mode != status.mode {
                status.mode = mode;
                worker.send(WorkerCommand::SetMode(mode));
            }
            let mut rate = status.rate;
            ui.add(
                egui::Slider::new(&mut rate, 0.2..=50.0)
                    .logarithmic(true)
                    .suffix("/s")
                    .text("episodes"),
            );
            if rate != status.rate {
                status.rate = rate;
                worker.send(WorkerCommand::SetRate(rate));
            }
            ui.label(format!("{} episodes flown", status.episodes.len()));
        });
}
