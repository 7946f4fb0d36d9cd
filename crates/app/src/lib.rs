//! The desktop app: a Bevy + egui mission planner over the terrain.
//!
//! One plugin per concern, each in its own file:
//! - [`mission::MissionPlugin`]: the simulated mission as ECS state; systems advance the core
//!   simulator (`sim::Env::step`, never a copy of its models) at the speed the user sets and
//!   sync UAV entities from it.
//! - [`scene::ScenePlugin`]: the terrain mesh with the coverage heatmap (or a mapping survey's
//!   photos per cell or best GSD), UAV models, the base station and lights.
//! - [`overlays::OverlaysPlugin`]: trails, detection footprints, communication links and a
//!   survey's camera footprints as the photos are taken.
//! - [`camera::CameraPlugin`]: orbit, pan and zoom; top-down and 3D views; the scene's camera
//!   draws only the part the panels leave free, the panels' camera (egui's) the whole picture.
//! - [`worker::WorkerPlugin`]: a background thread behind channels: episodes of its own, or a
//!   training ([`worker::training`]) that hands the mission its latest actor.
//! - [`ui::UiPlugin`]: the egui panels, a system each: the status bar, the controls, telemetry
//!   and plots, the tile picker and messages; [`dialogs`] for files.
//! - [`capture::CapturePlugin`]: the render target, frame statistics, recordings, and the
//!   snapshots and exits of scripted runs.

pub mod area_editor;
pub mod camera;
pub mod capture;
pub mod dialogs;
pub mod link;
pub mod mission;
pub mod overlays;
pub mod scene;
pub mod script;
pub mod ui;
pub mod worker;

use bevy::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;
use terrasweep_core::geometry::Point3;
use terrasweep_core::planner::PilotChoice;
use terrasweep_core::sim::Mission;

/// How the app renders.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderMode {
    /// An interactive window.
    Window,
    /// No window and no display server: the frames go to an image in memory.
    Offscreen,
}

/// Everything the command line decides about a run of the app.
#[derive(Debug, Clone)]
pub struct AppOptions {
    pub mission: Arc<Mission>,
    pub planner: PilotChoice,
    pub render: RenderMode,
    /// Physical size of the window or offscreen image.
    pub size: UVec2,
    /// Quit after this many frames (offscreen: capture then).
    pub frames: Option<u32>,
    /// Write the last frame here as PNG.
    pub out: Option<PathBuf>,
    /// Write every frame here as numbered PNGs (and an MP4 when ffmpeg is on PATH).
    pub record: Option<PathBuf>,
    /// Simulated seconds per wall-clock second.
    pub speed: f64,
    /// Fly the mission this far (simulated seconds) before the first frame.
    pub start_at_s: f64,
    /// The view the camera starts in.
    pub view: camera::ViewMode,
    /// Start this training in the background at once (the Training panel open).
    pub train: Option<worker::training::TrainingRequest>,
    /// While a training runs, a window draws a frame at most this often (seconds).
    pub training_frame_period_s: f64,
    /// A scripted session: timed actions, health samples, when to quit.
    pub session: script::Session,
    /// Sends the simulated fleet to a ground station on this MAVLink link, the first UAV as
    /// this system id.
    pub mavlink: Option<(terrasweep_mavlink::LinkAddress, u8)>,
    /// Draws and lists the vehicles heard on this MAVLink link.
    pub mavlink_in: Option<terrasweep_mavlink::LinkAddress>,
    /// A mapping survey flown from the start (its mission in place of `mission`).
    pub survey: Option<mission::SurveyStart>,
    /// The heatmap the terrain shows first.
    pub heatmap: scene::HeatmapView,
    /// A survey's heatmap shows its plan instead of the photos taken so far.
    pub heatmap_planned: bool,
}

/// Default offscreen frames: enough for the scene to settle.
pub const DEFAULT_OFFSCREEN_FRAMES: u32 = 3;
/// Frames per second of recordings (and the simulated time per frame they imply).
pub const RECORDING_FPS: f64 = 30.0;

/// What a run of the app measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunReport {
    pub adapter: String,
    pub frames: usize,
    /// From the start of `run` to the end of the first frame.
    pub startup_s: f64,
    /// Frame times after the first few (while the first frames' pipelines compile).
    pub mean_frame_s: f64,
    pub p95_frame_s: f64,
    pub max_frame_s: f64,
    /// Simulated seconds per wall-clock second over the frames after the first.
    pub sim_speed: f64,
    /// Peak resident memory of the process (Linux), MiB.
    pub peak_rss_mib: Option<f64>,
    /// Where the scene lay in the last frame: the part the panels leave free and the task
    /// space's box as drawn.
    pub layout: Option<capture::ViewLayout>,
    /// The UAVs' markers in the last frame: where each was drawn and the state it showed.
    pub vehicles: Vec<capture::VehicleMarker>,
    /// How each panel of the last frame fitted: its rectangle, where its content scrolls and
    /// that content's height.
    pub panels: Vec<capture::PanelFit>,
}

/// Builds and runs the app until it exits.
pub fn run(options: AppOptions) -> anyhow::Result<RunReport> {
    let started = std::time::Instant::now();
    let adapter = capture::probe_graphics()?;
    if options.render == RenderMode::Window {
        capture::check_display()?;
    }
    let links = open_links(&options)?;
    let mut app = App::new();
    capture::add_render_plugins(&mut app, &options, &adapter);
    let record = capture::RunRecord::default();
    if let Ok(mut data) = record.0.lock() {
        data.stats = Some(capture::FrameStats::new(started));
    }
    app.insert_resource(LaunchOptions(options.clone()))
        .insert_resource(record.clone())
        .insert_resource(GraphicsAdapter(adapter.clone()))
        .add_plugins((
            mission::MissionPlugin::new(options.mission.clone(), options.planner.clone())
                .with_survey(options.survey.clone()),
            scene::ScenePlugin,
            overlays::OverlaysPlugin,
            area_editor::AreaEditorPlugin,
            camera::CameraPlugin,
            worker::WorkerPlugin,
            ui::UiPlugin,
            dialogs::DialogsPlugin,
            capture::CapturePlugin,
            script::ScriptPlugin(options.session.clone()),
            link::LinkPlugin,
        ));
    app.insert_resource(scene::SceneSettings {
        heatmap: options.heatmap,
        survey_planned: options.heatmap_planned,
        ..default()
    });
    app.insert_resource(link::FleetLinkState::new(links.fleet))
        .insert_resource(link::HeardVehicles::new(links.watch));
    if options.render == RenderMode::Window {
        app.insert_resource(worker::training::FramePacing::new(
            options.training_frame_period_s,
        ));
    }
    if let Some(request) = options.train.clone() {
        app.insert_resource(ui::TrainingForm::showing(&request));
        app.world_mut()
            .write_message(worker::training::TrainingCommand::Start(Box::new(request)));
    }
    let exit = app.run();
    let data = record.0.lock().map(|d| d.clone()).unwrap_or_default();
    match exit {
        AppExit::Success => Ok(RunReport {
            layout: data.layout,
            vehicles: data.vehicles,
            panels: data.panels,
            ..data
                .stats
                .map(|s| s.report(&adapter))
                .unwrap_or_else(|| capture::FrameStats::new(started).report(&adapter))
        }),
        AppExit::Error(code) => Err(anyhow::anyhow!(
            "{}",
            data.failure.unwrap_or_else(|| match code.get() {
                // Bevy's Ctrl-C handler; the worker stopped first, so a training is saved.
                130 => "interrupted (Ctrl-C); a training in progress wrote its checkpoint".into(),
                _ => format!("the app exited with code {code}"),
            })
        )),
    }
}

/// The MAVLink links the options ask for, opened (or the error that says why not).
fn open_links(options: &AppOptions) -> anyhow::Result<link::Links> {
    let fleet = match &options.mavlink {
        Some((address, sysid_base)) => {
            options.mission.terrain.georef_for("MAVLink vehicles")?;
            let uavs = options.mission.scenario.fleet.uavs;
            let link = terrasweep_mavlink::fleet::FleetLink::start(address, *sysid_base, uavs)?;
            eprintln!("MAVLink: {link}");
            Some(link)
        }
        None => None,
    };
    let watch = match &options.mavlink_in {
        Some(address) => {
            let watch = terrasweep_mavlink::watch::VehicleWatch::start(address)?;
            eprintln!("MAVLink: listening for vehicles on {address}");
            Some(watch)
        }
        None => None,
    };
    Ok(link::Links { fleet, watch })
}

/// The options the app was started with.
#[derive(Resource, Debug, Clone)]
pub struct LaunchOptions(pub AppOptions);

/// What the graphics probe found.
#[derive(Resource, Debug, Clone)]
pub struct GraphicsAdapter(pub capture::AdapterSummary);

/// Maps the simulator's local frame (x east, y north, z up, metres, task space `[0, size]^2`)
/// to Bevy's world (Y up), the task space centred on the origin and heights exaggerated.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct WorldFrame {
    pub size_m: f32,
    pub exaggeration: f32,
}

impl Default for WorldFrame {
    fn default() -> Self {
        WorldFrame {
            size_m: 2000.0,
            exaggeration: 1.5,
        }
    }
}

impl WorldFrame {
    pub fn world_from_local(&self, p: Point3) -> Vec3 {
        let c = self.size_m / 2.0;
        Vec3::new(
            p.x as f32 - c,
            p.z as f32 * self.exaggeration,
            c - p.y as f32,
        )
    }
}

/// Distinct, bright colours for UAVs, in order.
pub const UAV_COLOURS: [[u8; 3]; 12] = [
    [230, 25, 75],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [240, 50, 230],
    [0, 128, 128],
    [220, 190, 255],
    [170, 110, 40],
    [128, 0, 0],
    [0, 0, 128],
    [255, 215, 180],
    [70, 240, 240],
];

pub fn uav_colour(index: usize) -> Color {
    let [r, g, b] = UAV_COLOURS[index % UAV_COLOURS.len()];
    Color::srgb_u8(r, g, b)
}
