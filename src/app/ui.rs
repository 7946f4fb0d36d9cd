//! The egui panels: the mission (terrain, fleet, files), flying (planner, fly / pause / step /
//! reset, speed), the reward's penalties and weights as live sliders, the view, recording and
//! the worker on the left; per-UAV telemetry and live plots on the right; a status bar below.

use crate::app::camera::{OrbitCamera, ViewShift};
use crate::app::capture::Capture;
use crate::app::dialogs::{Files, TilePicker, current_scenario};
use crate::app::mission::{Mission, MissionCommand, RewardSettings, SimClock};
use crate::app::overlays::OverlaySettings;
use crate::app::scene::SceneSettings;
use crate::app::worker::{WorkerCommand, WorkerLink, WorkerMode, WorkerStatus};
use crate::app::{UAV_COLOURS, WorldFrame};
use crate::export::ExportFormat;
use crate::planner::{PilotChoice, PlannerKind};
use crate::scenario::RewardSection;
use crate::terrain::fuji;
use bevy::asset::RenderAssetUsages;
use bevy::diagnostic::{DiagnosticsStore, FrameTimeDiagnosticsPlugin};
use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, EguiTextureHandle, egui};
use egui_plot::{Legend, Line, Plot, PlotPoints};

pub struct UiPlugin;

impl Plugin for UiPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins((EguiPlugin::default(), FrameTimeDiagnosticsPlugin::default()))
            .init_resource::<UiState>()
            .add_systems(EguiPrimaryContextPass, panels_ui);
    }
}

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

/// What the panels edit before it is applied.
#[derive(Resource, Debug)]
pub struct UiState {
    terrain: TerrainChoice,
    uavs: usize,
    seed: u64,
    /// Explicit start positions (x, y), or random ones from the seed.
    starts: Option<Vec<[f64; 2]>>,
    export_format: ExportFormat,
    /// The tile picker's preview: for which DEM, and its texture.
    preview: Option<(std::path::PathBuf, Handle<Image>, egui::TextureId)>,
    initialised: bool,
}

impl Default for UiState {
    fn default() -> Self {
        UiState {
            terrain: TerrainChoice::Current,
            uavs: 4,
            seed: 0,
            starts: None,
            export_format: ExportFormat::Qgc,
            preview: None,
            initialised: false,
        }
    }
}

/// Everything the panels read and change.
#[derive(SystemParam)]
struct Panels<'w, 's> {
    state: ResMut<'w, UiState>,
    mission: Res<'w, Mission>,
    clock: ResMut<'w, SimClock>,
    rewards: ResMut<'w, RewardSettings>,
    frame: ResMut<'w, WorldFrame>,
    overlays: ResMut<'w, OverlaySettings>,
    scene: ResMut<'w, SceneSettings>,
    files: ResMut<'w, Files>,
    capture: ResMut<'w, Capture>,
    worker: Res<'w, WorkerLink>,
    worker_status: ResMut<'w, WorkerStatus>,
    commands: MessageWriter<'w, MissionCommand>,
    cameras: Query<'w, 's, &'static mut OrbitCamera>,
    shift: ResMut<'w, ViewShift>,
    diagnostics: Res<'w, DiagnosticsStore>,
    images: ResMut<'w, Assets<Image>>,
}

fn panels_ui(mut contexts: EguiContexts, mut p: Panels) -> Result {
    if !p.state.initialised {
        let s = p.mission.env.scenario();
        p.state.uavs = s.fleet.uavs;
        p.state.seed = s.fleet.seed;
        p.state.initialised = true;
    }
    // The DEM preview texture is registered before the context is borrowed.
    let preview = tile_preview_texture(&mut contexts, &mut p);
    let ctx = contexts.ctx_mut()?.clone();
    let mut root = egui::Ui::new(
        ctx.clone(),
        "terrasweep-root".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    egui::Panel::bottom("status").show(&mut root, |ui| status_ui(ui, &p));
    egui::Panel::left("controls")
        .default_size(290.0)
        .resizable(true)
        .show(&mut root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                mission_ui(ui, &mut p);
                fly_ui(ui, &mut p);
                reward_ui(ui, &mut p);
                view_ui(ui, &mut p);
                output_ui(ui, &mut p);
                worker_ui(ui, &mut p);
            });
        });
    egui::Panel::right("telemetry")
        .default_size(380.0)
        .resizable(true)
        .show(&mut root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                telemetry_ui(ui, &p);
                plots_ui(ui, &p);
            });
        });
    // The scene centres in what the panels leave free.
    let full = ctx.viewport_rect();
    let free = root.available_rect_before_wrap();
    if full.height() > 0.0 && free.width() > 0.0 {
        let d = (free.center() - full.center()) / full.height();
        let wanted = Vec2::new(d.x, d.y);
        if p.shift.0.distance(wanted) > 1e-4 {
            p.shift.0 = wanted;
        }
    }
    if let Some(texture) = preview {
        tile_picker_ui(&ctx, &mut p, texture);
    }
    messages_ui(&ctx, &mut p);
    Ok(())
}

fn mission_ui(ui: &mut egui::Ui, p: &mut Panels) {
    egui::CollapsingHeader::new("Mission")
        .default_open(true)
        .show(ui, |ui| {
            let env = &p.mission.env;
            ui.label(format!(
                "{}: {} over {}",
                env.scenario().name,
                env.uav_count(),
                env.terrain().name
            ))
            .on_hover_text("the scenario, fleet and terrain flying now");
            egui::ComboBox::from_label("terrain")
                .selected_text(p.state.terrain.label())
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
                        ui.selectable_value(&mut p.state.terrain, c, label);
                    }
                });
            ui.horizontal(|ui| {
                ui.add(
                    egui::DragValue::new(&mut p.state.uavs)
                        .range(1..=crate::scenario::MAX_UAVS)
                        .suffix(" UAVs"),
                );
                ui.add(egui::DragValue::new(&mut p.state.seed).prefix("seed "));
            });
            let mut explicit = p.state.starts.is_some();
            if ui.checkbox(&mut explicit, "set start positions").changed() {
                p.state.starts = explicit.then(|| {
                    env.uavs()
                        .iter()
                        .map(|u| [u.position_m[0], u.position_m[1]])
                        .collect()
                });
            }
            let size = env.scenario().terrain.size_m;
            let uavs = p.state.uavs;
            if let Some(starts) = p.state.starts.as_mut() {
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
                    .add_enabled(!p.files.busy(), egui::Button::new("Apply"))
                    .clicked()
                {
                    apply_mission_edits(p);
                }
                if ui.button("Open scenario…").clicked() {
                    p.files.open_scenario_dialog();
                }
                if ui.button("Save scenario…").clicked() {
                    let s = current_scenario(&p.mission, &p.rewards);
                    p.files.save_scenario_dialog(s);
                }
            });
            ui.horizontal(|ui| {
                if ui.button("Open DEM…").clicked() {
                    p.files.open_dem_dialog();
                }
                ui.add(
                    egui::TextEdit::singleline(&mut p.files.typed_path)
                        .hint_text("or a DEM path")
                        .desired_width(120.0),
                );
                if ui.button("Load").clicked() && !p.files.typed_path.trim().is_empty() {
                    let path = std::path::PathBuf::from(p.files.typed_path.trim());
                    p.files.load_dem(path);
                }
            });
            if p.files.busy() {
                ui.label("working…");
            }
        });
}

/// Rebuilds the mission with the edited terrain, fleet and starts.
fn apply_mission_edits(p: &mut Panels) {
    let mut s = current_scenario(&p.mission, &p.rewards);
    if let Some(source) = p.state.terrain.source() {
        s.terrain.source = source;
        s.terrain.centre_lonlat = None;
    }
    s.fleet.uavs = p.state.uavs;
    s.fleet.seed = p.state.seed;
    s.fleet.starts = p
        .state
        .starts
        .as_ref()
        .map(|starts| {
            starts
                .iter()
                .take(p.state.uavs)
                .map(|xy| xy.to_vec())
                .collect()
        })
        .unwrap_or_default();
    match s.validate() {
        Ok(()) => {
            if p.state.terrain == TerrainChoice::Current {
                // Same terrain: no reload.
                match crate::scenario::Mission::with_terrain(
                    s,
                    p.mission.env.mission().terrain.clone(),
                    std::path::Path::new("."),
                ) {
                    Ok(m) => {
                        p.commands
                            .write(MissionCommand::Replace(std::sync::Arc::new(m)));
                    }
                    Err(e) => p.files.error = Some(e.to_string()),
                }
            } else {
                p.files.load_scenario(s, std::path::PathBuf::from("."));
            }
        }
        Err(e) => p.files.error = Some(e.to_string()),
    }
}

fn fly_ui(ui: &mut egui::Ui, p: &mut Panels) {
    egui::CollapsingHeader::new("Fly")
        .default_open(true)
        .show(ui, |ui| {
            let mut planner = p.mission.planner.clone();
            let choices: Vec<PilotChoice> = PlannerKind::ALL
                .into_iter()
                .map(PilotChoice::Planner)
                .chain(p.mission.policy.clone())
                .collect();
            egui::ComboBox::from_label("pilot")
                .selected_text(planner.to_string())
                .show_ui(ui, |ui| {
                    for choice in choices {
                        let label = choice.to_string();
                        ui.selectable_value(&mut planner, choice, label);
                    }
                });
            if planner != p.mission.planner {
                // The worker hands the mission its new pilot.
                p.worker.send(WorkerCommand::SetPlanner(planner));
            }
            ui.horizontal(|ui| {
                let label = if p.clock.paused { "Fly" } else { "Pause" };
                if ui.button(label).clicked() {
                    p.clock.paused = !p.clock.paused;
                }
                if ui.button("Step").clicked() {
                    p.clock.paused = true;
                    p.clock.single_steps += 1;
                }
                if ui.button("Reset").clicked() {
                    p.commands.write(MissionCommand::Restart);
                }
            });
            ui.add(
                egui::Slider::new(&mut p.clock.speed, 1.0..=100.0)
                    .logarithmic(true)
                    .suffix("x")
                    .text("speed"),
            );
        });
}

fn reward_ui(ui: &mut egui::Ui, p: &mut Panels) {
    egui::CollapsingHeader::new("Reward").default_open(true).show(ui, |ui| {
        let mut r: RewardSection = p.rewards.0;
        ui.add(egui::Slider::new(&mut r.pr, 0.0..=50.0).text("PR redundant"));
        ui.add(egui::Slider::new(&mut r.ph, 0.0..=1.0).text("PH height"));
        ui.add(egui::Slider::new(&mut r.po, 0.0..=500.0).text("PO fly-out"));
        ui.add(egui::Slider::new(&mut r.pn, 0.0..=1.0).text("PN near"));
        ui.add(egui::Slider::new(&mut r.pc, 0.0..=500.0).text("PC collision"));
        ui.add(egui::Slider::new(&mut r.a1, 0.0..=100.0).text("a1 coverage"));
        ui.add(egui::Slider::new(&mut r.a2, 0.0..=0.01).text("a2 energy"));
        if ui.small_button("paper's values").clicked() {
            r = RewardSection::default();
        }
        if r != p.rewards.0 {
            p.rewards.0 = r;
        }
        // The episode's terms under the weights in force now.
        let env = &p.mission.env;
        let n = env.uav_count() as f64;
        let steps = env.step_index().max(1) as f64;
        let mut sum = crate::sim::reward::RewardTerms::default();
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
        ui.label(format!("reward under these weights: {:.1} per UAV", p.rewards.0.reward(&sum) / n));
    });
}

fn view_ui(ui: &mut egui::Ui, p: &mut Panels) {
    egui::CollapsingHeader::new("View")
        .default_open(false)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                if ui.button("Top-down (T)").clicked() {
                    for mut c in &mut p.cameras {
                        *c = OrbitCamera::top_down(&p.frame);
                    }
                }
                if ui.button("3D (V)").clicked() {
                    for mut c in &mut p.cameras {
                        *c = OrbitCamera::three_d(&p.frame);
                    }
                }
            });
            let mut exaggeration = p.frame.exaggeration;
            ui.add(egui::Slider::new(&mut exaggeration, 1.0..=5.0).text("vertical exaggeration"));
            if exaggeration != p.frame.exaggeration {
                p.frame.exaggeration = exaggeration;
            }
            let mut o = p.overlays.clone();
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
            if o != *p.overlays {
                *p.overlays = o;
            }
            let mut s = p.scene.clone();
            ui.checkbox(&mut s.show_surroundings, "surrounding terrain");
            ui.add(
                egui::Slider::new(&mut s.uav_size_m, 5.0..=80.0)
                    .suffix(" m")
                    .text("UAV size"),
            );
            if s != *p.scene {
                *p.scene = s;
            }
        });
}

fn output_ui(ui: &mut egui::Ui, p: &mut Panels) {
    egui::CollapsingHeader::new("Export and record")
        .default_open(false)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.radio_value(
                    &mut p.state.export_format,
                    ExportFormat::Qgc,
                    "QGroundControl",
                );
                ui.radio_value(&mut p.state.export_format, ExportFormat::Kml, "KML");
            });
            if ui.button("Export the flown mission…").clicked() {
                let t = p.mission.trajectory.clone();
                p.files.export_dialog(p.state.export_format, t);
            }
            let recording = p
                .capture
                .recording
                .as_ref()
                .map(|r| (r.frames_written(), r.dir.display().to_string()));
            let label = if recording.is_some() {
                "Stop recording"
            } else {
                "Record"
            };
            if ui.button(label).clicked() {
                p.capture.toggle_recording = true;
            }
            match recording {
                Some((frames, dir)) => ui.label(format!("recording: {frames} frames in {dir}")),
                None => ui.label(p.capture.last_recording.clone().unwrap_or_default()),
            };
        });
}

fn worker_ui(ui: &mut egui::Ui, p: &mut Panels) {
    egui::CollapsingHeader::new("Background episodes")
        .default_open(false)
        .show(ui, |ui| {
            let status = &mut p.worker_status;
            let mut running = status.running;
            ui.checkbox(&mut running, "run episodes back to back");
            if running != status.running {
                status.running = running;
                p.worker.send(WorkerCommand::Run(running));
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
                p.worker.send(WorkerCommand::SetMode(mode));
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
                p.worker.send(WorkerCommand::SetRate(rate));
            }
            ui.label(format!("{} episodes flown", status.episodes.len()));
        });
}

fn telemetry_ui(ui: &mut egui::Ui, p: &Panels) {
    ui.heading("Fleet");
    let env = &p.mission.env;
    let battery = env.scenario().energy.battery_j;
    egui::Grid::new("telemetry")
        .striped(true)
        .num_columns(7)
        .show(ui, |ui| {
            for h in [
                "UAV",
                "battery",
                "height",
                "SNR",
                "detections",
                "energy",
                "",
            ] {
                ui.strong(h);
            }
            ui.end_row();
            for (i, u) in env.uavs().iter().enumerate() {
                ui.colored_label(egui_colour(i), format!("{i}"));
                ui.label(format!("{:.1} %", u.battery_j / battery * 100.0));
                ui.label(format!("{:.0} m", u.height_agl_m));
                ui.label(
                    u.last_base_snr_db
                        .map_or("-".into(), |s| format!("{s:.1} dB")),
                );
                ui.label(format!("{} (q {:.2})", u.detections, u.last_quality));
                ui.label(format!("{:.1} kJ", u.energy_used_j / 1000.0));
                ui.label(if u.active { "" } else { "landed" });
                ui.end_row();
            }
        });
}

fn plots_ui(ui: &mut egui::Ui, p: &Panels) {
    let h = &p.mission.history;
    let series = |ys: &[f64]| -> PlotPoints<'static> {
        h.time_s.iter().zip(ys).map(|(&t, &y)| [t, y]).collect()
    };
    ui.heading("This episode");
    Plot::new("coverage over time")
        .height(130.0)
        .include_y(0.0)
        .include_y(1.0)
        .x_axis_label("t (s)")
        .legend(Legend::default())
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.line(
                Line::new("coverage", series(&h.coverage))
                    .color(egui::Color32::from_rgb(33, 145, 140)),
            );
            let th = p.mission.env.scenario().detection.coverage_threshold;
            plot.hline(egui_plot::HLine::new("threshold", th).color(egui::Color32::GRAY));
        });
    Plot::new("reward over time")
        .height(110.0)
        .x_axis_label("t (s)")
        .legend(Legend::default())
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.line(
                Line::new("reward per UAV", series(&h.reward_per_agent))
                    .color(egui::Color32::from_rgb(230, 120, 40)),
            );
        });
    ui.heading("Episodes (background)");
    let eps = &p.worker_status.episodes;
    let per_episode =
        |f: &dyn Fn(&crate::app::worker::EpisodeReport) -> Option<f64>| -> PlotPoints<'static> {
            eps.iter()
                .filter_map(|e| f(e).map(|y| [e.index as f64, y]))
                .collect()
        };
    Plot::new("coverage per episode")
        .height(100.0)
        .include_y(0.0)
        .include_y(1.0)
        .x_axis_label("episode")
        .legend(Legend::default())
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.line(Line::new(
                "final coverage",
                per_episode(&|e| Some(e.coverage)),
            ));
        });
    Plot::new("reward per episode")
        .height(100.0)
        .x_axis_label("episode")
        .legend(Legend::default())
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.line(Line::new(
                "reward per UAV",
                per_episode(&|e| Some(e.reward_per_agent)),
            ));
            plot.line(Line::new(
                "completion (s)",
                per_episode(&|e| e.completion_time_s),
            ));
        });
}

fn status_ui(ui: &mut egui::Ui, p: &Panels) {
    let env = &p.mission.env;
    let fps = p
        .diagnostics
        .get(&FrameTimeDiagnosticsPlugin::FPS)
        .and_then(|d| d.smoothed())
        .unwrap_or(0.0);
    let achieved = p.clock.achieved_speed;
    let state = if env.is_done() {
        "done"
    } else if p.clock.paused {
        "paused"
    } else {
        "flying"
    };
    ui.horizontal(|ui| {
        ui.label(format!("{fps:.1} fps"));
        ui.separator();
        ui.label(format!(
            "speed {:.0}x set, {achieved:.0}x actual",
            p.clock.speed
        ));
        ui.separator();
        ui.label(format!(
            "{state}: t = {:.0} s, coverage {:.3}",
            env.time_s(),
            env.coverage()
        ));
        if let Some(t) = env.completion_time_s() {
            ui.separator();
            ui.label(format!("completed at {t:.0} s"));
        }
        ui.separator();
        ui.label(format!(
            "{} background episodes",
            p.worker_status.episodes.len()
        ));
        if let Some(info) = &p.files.info {
            ui.separator();
            ui.label(info);
        }
    });
}

fn messages_ui(ctx: &egui::Context, p: &mut Panels) {
    let error = p
        .files
        .error
        .clone()
        .or_else(|| p.worker_status.last_error.clone());
    if let Some(error) = error {
        egui::Window::new("Error")
            .collapsible(false)
            .show(ctx, |ui| {
                ui.colored_label(egui::Color32::from_rgb(220, 60, 60), error);
                if ui.button("OK").clicked() {
                    p.files.error = None;
                    p.worker_status.last_error = None;
                }
            });
    }
}

/// The tile picker's preview of the DEM (hillshade), made once per DEM.
fn tile_preview_texture(contexts: &mut EguiContexts, p: &mut Panels) -> Option<egui::TextureId> {
    let picker = p.files.picker.as_ref()?;
    if let Some((path, _, id)) = &p.state.preview
        && *path == picker.path
    {
        return Some(*id);
    }
    let image = hillshade(picker);
    let handle = p.images.add(image);
    let id = contexts.add_image(EguiTextureHandle::Strong(handle.clone()));
    p.state.preview = Some((picker.path.clone(), handle, id));
    Some(id)
}

const PREVIEW_PIXELS: usize = 320;

/// A grey hillshade of the raster, at most PREVIEW_PIXELS on its longer side.
fn hillshade(picker: &TilePicker) -> Image {
    let r = &picker.raster;
    let scale = (r.width.max(r.height) as f64 / PREVIEW_PIXELS as f64).max(1.0);
    let (w, h) = (
        (r.width as f64 / scale) as usize,
        (r.height as f64 / scale) as usize,
    );
    let at = |c: f64, row: f64| {
        let e = r.at(
            (c as usize).min(r.width - 1),
            (row as usize).min(r.height - 1),
        );
        if e.is_nan() { 0.0 } else { e as f64 }
    };
    let m = r
        .crs
        .metres_per_unit(r.transform.xy(r.width as f64 / 2.0, r.height as f64 / 2.0));
    let (dx, dy) = (
        (r.transform.step[0] * m[0]).abs() * scale,
        (r.transform.step[1] * m[1]).abs() * scale,
    );
    let mut data = Vec::with_capacity(w * h * 4);
    for y in 0..h {
        for x in 0..w {
            let (c, row) = (x as f64 * scale, y as f64 * scale);
            let gx = (at(c + scale, row) - at((c - scale).max(0.0), row)) / (2.0 * dx);
            let gy = (at(c, row + scale) - at(c, (row - scale).max(0.0))) / (2.0 * dy);
            // Light from the north-west.
            let shade = ((1.0 - gx + gy) / (1.0 + gx * gx + gy * gy).sqrt()).clamp(0.0, 1.5) / 1.5;
            let v = (40.0 + 200.0 * shade) as u8;
            data.extend([v, v, v, 255]);
        }
    }
    Image::new(
        Extent3d {
            width: w as u32,
            height: h as u32,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        data,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    )
}

fn tile_picker_ui(ctx: &egui::Context, p: &mut Panels, texture: egui::TextureId) {
    let size_m = p.mission.env.scenario().terrain.size_m;
    let mut open = true;
    let mut fly = false;
    egui::Window::new("Pick a task space on the DEM")
        .open(&mut open)
        .show(ctx, |ui| {
            let Some(picker) = p.files.picker.as_mut() else {
                return;
            };
            let (w, h) = (picker.raster.width as f32, picker.raster.height as f32);
            let scale = PREVIEW_PIXELS as f32 / w.max(h);
            let response = ui.add(
                egui::Image::new(egui::load::SizedTexture::new(
                    texture,
                    [w * scale, h * scale],
                ))
                .sense(egui::Sense::click()),
            );
            if response.clicked()
                && let Some(pos) = response.interact_pointer_pos()
            {
                let local = pos - response.rect.min;
                picker.centre = [(local.x / scale) as f64, (local.y / scale) as f64];
            }
            // The task space's square on the preview.
            let half = picker.half_side_posts(size_m);
            let centre = response.rect.min
                + egui::vec2(
                    picker.centre[0] as f32 * scale,
                    picker.centre[1] as f32 * scale,
                );
            let square = egui::Rect::from_center_size(
                centre,
                egui::vec2(2.0 * half[0] as f32 * scale, 2.0 * half[1] as f32 * scale),
            );
            ui.painter().rect_stroke(
                square,
                0.0,
                egui::Stroke::new(2.0, egui::Color32::YELLOW),
                egui::StrokeKind::Middle,
            );
            let centre = picker.raster.crs.lonlat_from_xy(picker.centre_crs());
            let (lon, lat) = (centre.x, centre.y);
            ui.label(format!(
                "{}: centre lon {lon:.5}, lat {lat:.5}",
                picker.path.display()
            ));
            ui.label("click the preview to move the task space");
            fly = ui.button("Fly this task space").clicked();
        });
    if fly {
        let s = current_scenario(&p.mission, &p.rewards);
        p.files.fly_picked_tile(s);
    }
    if !open {
        p.files.picker = None;
    }
}

fn egui_colour(i: usize) -> egui::Color32 {
    let [r, g, b] = UAV_COLOURS[i % UAV_COLOURS.len()];
    egui::Color32::from_rgb(r, g, b)
}
