//! Rendering set-up, offscreen snapshots, scripted frame counts and recordings.
//!
//! Offscreen, the camera renders into an image with no window and no display server (Vulkan
//! software rendering works); the snapshot is taken once the pipelines have compiled, and the
//! simulation advances a fixed simulated time per frame so a snapshot does not depend on how
//! fast the machine renders. Recordings also advance a fixed simulated time per frame and write
//! numbered PNGs, then an MP4 when ffmpeg is on PATH.

use crate::app::mission::{Mission, SimClock};
use crate::app::{AppOptions, DEFAULT_OFFSCREEN_FRAMES, LaunchOptions, RECORDING_FPS, RenderMode};
use anyhow::Context;
use bevy::app::ScheduleRunnerPlugin;
use bevy::log::LogPlugin;
use bevy::prelude::*;
use bevy::render::render_resource::{PipelineCache, TextureFormat};
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use bevy::render::{ExtractSchedule, MainWorld, RenderApp, RenderPlugin};
use bevy::window::{ExitCondition, WindowResolution};
use bevy::winit::WinitPlugin;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What the graphics probe found.
#[derive(Debug, Clone)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    /// A CPU rasteriser such as lavapipe: cheaper settings (no MSAA, no shadows).
    pub software: bool,
}

/// Looks for a graphics adapter before Bevy does, so a machine without one gets a clear error
/// instead of a panic deep in the renderer.
pub fn probe_graphics() -> anyhow::Result<AdapterSummary> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = bevy::tasks::block_on(
        instance.request_adapter(&wgpu::RequestAdapterOptions::default()),
    )
    .map_err(|e| {
        anyhow::anyhow!(
            "no graphics adapter found ({e}): install a GPU driver, or Mesa's Vulkan software \
                 renderer (Debian: apt-get install libvulkan1 mesa-vulkan-drivers; \
                 `bash scripts/run` installs it)"
        )
    })?;
    let info = adapter.get_info();
    Ok(AdapterSummary {
        name: info.name,
        backend: format!("{:?}", info.backend),
        software: info.device_type == wgpu::DeviceType::Cpu,
    })
}

/// A window needs a display server.
pub fn check_display() -> anyhow::Result<()> {
    let has = |var: &str| std::env::var_os(var).is_some_and(|v| !v.is_empty());
    if has("DISPLAY") || has("WAYLAND_DISPLAY") {
        return Ok(());
    }
    anyhow::bail!(
        "no display to open a window on (neither DISPLAY nor WAYLAND_DISPLAY is set); run it under \
         a desktop or xvfb-run, or take a headless snapshot: terrasweep app --render offscreen \
         --out shot.png"
    )
}

/// Bevy's plugins for a windowed or an offscreen run.
pub fn add_render_plugins(app: &mut App, options: &AppOptions, adapter: &AdapterSummary) {
    let offscreen = options.render == RenderMode::Offscreen;
    // Scripted runs want complete frames at once; interactive ones compile in the background.
    let synchronous = offscreen || options.frames.is_some() || options.record.is_some();
    let window = (!offscreen).then(|| Window {
        title: "terrasweep".into(),
        resolution: WindowResolution::new(options.size.x, options.size.y),
        ..default()
    });
    let plugins = DefaultPlugins
        .set(WindowPlugin {
            primary_window: window,
            exit_condition: if offscreen {
                ExitCondition::DontExit
            } else {
                ExitCondition::OnPrimaryClosed
            },
            ..default()
        })
        .set(RenderPlugin {
            synchronous_pipeline_compilation: synchronous,
            ..default()
        })
        .set(LogPlugin {
            filter: "warn,wgpu=error,naga=warn,bevy_render=error,bevy_egui=error".into(),
            ..default()
        });
    if offscreen {
        app.add_plugins(plugins.disable::<WinitPlugin>())
            .add_plugins(ScheduleRunnerPlugin::run_loop(Duration::ZERO));
    } else {
        app.add_plugins(plugins);
    }
    app.insert_resource(ClearColor(Color::srgb(0.53, 0.68, 0.82)));
    if adapter.software {
        app.insert_resource(SoftwareRendering);
    }
}

/// Rendering on the CPU: the scene keeps to cheap settings.
#[derive(Resource, Debug, Clone, Copy)]
pub struct SoftwareRendering;

/// The image the offscreen camera renders into.
#[derive(Resource, Debug, Clone)]
pub struct OffscreenTarget(pub Handle<Image>);

/// What the run leaves for its caller: the app itself is gone once it has run (the window's
/// event loop consumes it), so this is shared rather than read back from the world.
#[derive(Resource, Debug, Clone, Default)]
pub struct RunRecord(pub Arc<Mutex<RunData>>);

#[derive(Debug, Clone, Default)]
pub struct RunData {
    /// Why the app exited with an error, for the command line to print.
    pub failure: Option<String>,
    pub stats: Option<FrameStats>,
}

/// How many frames in a row the render world has had every pipeline it has seen compiled.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct PipelinesReady(pub u32);

/// A recording in progress.
#[derive(Debug)]
pub struct Recording {
    pub dir: PathBuf,
    pub frames_requested: usize,
    /// No new frames; finish once the ones in flight are written.
    stopping: bool,
    written: Arc<AtomicUsize>,
    pending: Arc<AtomicUsize>,
    errors: Arc<Mutex<Vec<String>>>,
}

impl Recording {
    pub fn start(dir: &Path) -> anyhow::Result<Recording> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Recording {
            dir: dir.to_path_buf(),
            frames_requested: 0,
            stopping: false,
            written: Arc::new(AtomicUsize::new(0)),
            pending: Arc::new(AtomicUsize::new(0)),
            errors: Arc::new(Mutex::new(Vec::new())),
        })
    }

    pub fn frames_written(&self) -> usize {
        self.written.load(Ordering::SeqCst)
    }

    fn busy(&self) -> bool {
        self.pending.load(Ordering::SeqCst) > 0
    }
}

/// The capture state: recording, and what a scripted run is waiting for.
#[derive(Resource, Debug, Default)]
pub struct Capture {
    pub recording: Option<Recording>,
    /// Set by the UI to start or stop a recording.
    pub toggle_recording: bool,
    /// The last finished recording's summary, for the UI.
    pub last_recording: Option<String>,
    snapshot: SnapshotState,
    frames: u32,
}

#[derive(Debug, Default, Clone, PartialEq)]
enum SnapshotState {
    #[default]
    Waiting,
    Requested,
    Saved,
    Failed(String),
}

/// Frame times and simulated time, for `terrasweep bench app`.
#[derive(Debug, Clone)]
pub struct FrameStats {
    started: std::time::Instant,
    first_frame_s: Option<f64>,
    /// Wall-clock time of each frame after the first.
    frame_s: Vec<f64>,
    /// Simulated and wall-clock seconds over the frames in which the mission was flying.
    sim_s: f64,
    flying_wall_s: f64,
}

/// Frames after the first that are left out of the frame-time figures: pipelines for what
/// appears in the first frames are still compiling then.
const WARM_UP_FRAMES: usize = 3;

impl FrameStats {
    pub fn new(started: std::time::Instant) -> FrameStats {
        FrameStats {
            started,
            first_frame_s: None,
            frame_s: Vec::new(),
            sim_s: 0.0,
            flying_wall_s: 0.0,
        }
    }

    pub fn report(&self, adapter: &AdapterSummary) -> crate::app::RunReport {
        let steady = &self.frame_s[self.frame_s.len().min(WARM_UP_FRAMES)..];
        let mut sorted = steady.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let wall: f64 = sorted.iter().sum();
        crate::app::RunReport {
            adapter: format!("{} ({})", adapter.name, adapter.backend),
            frames: self.frame_s.len() + usize::from(self.first_frame_s.is_some()),
            startup_s: self.first_frame_s.unwrap_or(0.0),
            mean_frame_s: if n > 0 { wall / n as f64 } else { 0.0 },
            p95_frame_s: sorted
                .get((n * 95 / 100).min(n.saturating_sub(1)))
                .copied()
                .unwrap_or(0.0),
            max_frame_s: sorted.last().copied().unwrap_or(0.0),
            sim_speed: if self.flying_wall_s > 0.0 {
                self.sim_s / self.flying_wall_s
            } else {
                0.0
            },
            peak_rss_mib: peak_rss_mib(),
        }
    }
}

/// VmHWM from /proc/self/status.
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn count_frame(
    real: Res<Time<Real>>,
    clock: Res<SimClock>,
    mission: Res<Mission>,
    record: Res<RunRecord>,
) {
    let Ok(mut data) = record.0.lock() else {
        return;
    };
    let Some(stats) = data.stats.as_mut() else {
        return;
    };
    match stats.first_frame_s {
        None => stats.first_frame_s = Some(stats.started.elapsed().as_secs_f64()),
        Some(_) => {
            stats.frame_s.push(real.delta_secs_f64());
            // A finished mission stands still: only flying frames say how fast it flies.
            if !mission.env.is_done() {
                stats.sim_s += clock.advanced_s;
                stats.flying_wall_s += real.delta_secs_f64();
            }
        }
    }
}

pub struct CapturePlugin;

impl Plugin for CapturePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Capture>()
            .init_resource::<PipelinesReady>()
            .add_systems(
                PreStartup,
                (
                    create_offscreen_target,
                    start_scripted_recording,
                    fast_forward,
                ),
            )
            .add_systems(
                Last,
                (
                    count_frame,
                    record_frame,
                    finish_scripted_run,
                    finish_on_exit,
                )
                    .chain(),
            );
        if let Some(render_app) = app.get_sub_app_mut(RenderApp) {
            render_app.add_systems(ExtractSchedule, report_pipelines);
        }
    }
}

fn report_pipelines(mut main: ResMut<MainWorld>, cache: Res<PipelineCache>) {
    if let Some(mut ready) = main.get_resource_mut::<PipelinesReady>() {
        ready.0 = if cache.waiting_pipelines().count() == 0 {
            ready.0 + 1
        } else {
            0
        };
    }
}

fn create_offscreen_target(
    mut commands: Commands,
    options: Res<LaunchOptions>,
    mut images: ResMut<Assets<Image>>,
) {
    if options.0.render != RenderMode::Offscreen {
        return;
    }
    let size = options.0.size;
    let image = Image::new_target_texture(size.x, size.y, TextureFormat::Rgba8UnormSrgb, None);
    commands.insert_resource(OffscreenTarget(images.add(image)));
}

/// Offscreen snapshots and recordings fly at a fixed simulated time per frame.
fn start_scripted_recording(
    options: Res<LaunchOptions>,
    mut capture: ResMut<Capture>,
    mut clock: ResMut<SimClock>,
    mut commands: Commands,
) {
    let o = &options.0;
    clock.speed = o.speed;
    if let Some(dir) = &o.record {
        match Recording::start(dir) {
            Ok(r) => capture.recording = Some(r),
            Err(e) => fail(&mut commands, format!("{e:#}")),
        }
    }
    if o.render == RenderMode::Offscreen || o.record.is_some() {
        clock.fixed_seconds_per_frame = Some(o.speed / RECORDING_FPS);
    }
}

/// Flies the mission to the requested start time before the first frame.
fn fast_forward(options: Res<LaunchOptions>, mut mission: ResMut<Mission>) {
    let target = options.0.start_at_s;
    while mission.env.time_s() < target && !mission.env.is_done() {
        mission.step();
    }
}

fn fail(commands: &mut Commands, reason: String) {
    commands.queue(move |world: &mut World| {
        if let Some(record) = world.get_resource::<RunRecord>()
            && let Ok(mut data) = record.0.lock()
        {
            data.failure = Some(reason);
        }
        world.write_message(AppExit::error());
    });
}

/// The frame count a scripted run ends at, if any.
fn frames_wanted(o: &AppOptions) -> Option<u32> {
    match (o.frames, o.render) {
        (Some(n), _) => Some(n.max(1)),
        (None, RenderMode::Offscreen) if o.record.is_none() => Some(DEFAULT_OFFSCREEN_FRAMES),
        _ => None,
    }
}

fn screenshot(options: &AppOptions, target: Option<&OffscreenTarget>) -> Screenshot {
    match target {
        Some(t) if options.render == RenderMode::Offscreen => Screenshot::image(t.0.clone()),
        _ => Screenshot::primary_window(),
    }
}

/// Encodes a captured frame as PNG and writes it atomically.
fn save_png(image: &Image, path: &Path) -> Result<(), String> {
    let rgb = image
        .clone()
        .try_into_dynamic()
        .map_err(|e| format!("cannot convert the frame to an image: {e}"))?
        .to_rgb8();
    let mut bytes = std::io::Cursor::new(Vec::new());
    rgb.write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|e| format!("cannot encode {}: {e}", path.display()))?;
    crate::io::write_atomically(path, bytes.get_ref())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Screenshots a frame into the recording; starts and stops recordings the UI asks for, and
/// finishes a stopped one once its last frames are written.
fn record_frame(
    mut commands: Commands,
    options: Res<LaunchOptions>,
    target: Option<Res<OffscreenTarget>>,
    mut capture: ResMut<Capture>,
    mut clock: ResMut<SimClock>,
    mission: Res<Mission>,
) {
    if capture.toggle_recording {
        capture.toggle_recording = false;
        match capture.recording.as_mut() {
            Some(r) => r.stopping = true,
            None => {
                let stamp = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_secs())
                    .unwrap_or(0);
                match Recording::start(Path::new(&format!("terrasweep-recording-{stamp}"))) {
                    Ok(r) => {
                        capture.recording = Some(r);
                        clock.fixed_seconds_per_frame = Some(clock.speed / RECORDING_FPS);
                    }
                    Err(e) => capture.last_recording = Some(format!("{e:#}")),
                }
            }
        }
    }
    let Some(recording) = capture.recording.as_mut() else {
        return;
    };
    if recording.stopping {
        if !recording.busy() {
            finish_recording(&mut capture, &mut clock, options.0.render);
        }
        return;
    }
    recording.frames_requested += 1;
    let path = recording
        .dir
        .join(format!("frame_{:05}.png", recording.frames_requested));
    let (written, pending, errors) = (
        recording.written.clone(),
        recording.pending.clone(),
        recording.errors.clone(),
    );
    pending.fetch_add(1, Ordering::SeqCst);
    commands
        .spawn(screenshot(&options.0, target.as_deref()))
        .observe(move |captured: On<ScreenshotCaptured>| {
            match save_png(&captured.image, &path) {
                Ok(()) => {
                    written.fetch_add(1, Ordering::SeqCst);
                }
                Err(e) => {
                    if let Ok(mut errors) = errors.lock() {
                        errors.push(e);
                    }
                }
            }
            pending.fetch_sub(1, Ordering::SeqCst);
        });
    // A recording ends with its mission, unless a frame count ends it.
    if mission.env.is_done() && options.0.frames.is_none() {
        recording.stopping = true;
    }
}

/// Asks a recording to stop; true once there is none left.
fn stop_recording(capture: &mut Capture) -> bool {
    match capture.recording.as_mut() {
        Some(r) => {
            r.stopping = true;
            false
        }
        None => true,
    }
}

/// A window closed mid-recording: make the MP4 of what was written.
fn finish_on_exit(
    mut exits: MessageReader<AppExit>,
    options: Res<LaunchOptions>,
    mut capture: ResMut<Capture>,
    mut clock: ResMut<SimClock>,
) {
    if exits.read().next().is_some() && capture.recording.is_some() {
        finish_recording(&mut capture, &mut clock, options.0.render);
    }
}

fn finish_recording(capture: &mut Capture, clock: &mut SimClock, render: RenderMode) {
    let Some(recording) = capture.recording.take() else {
        return;
    };
    let mut summary = format!(
        "{} frames in {}",
        recording.frames_written(),
        recording.dir.display()
    );
    match encode_mp4(&recording.dir) {
        Ok(Some(mp4)) => summary.push_str(&format!(", {}", mp4.display())),
        Ok(None) => summary.push_str(" (ffmpeg is not on PATH: no MP4)"),
        Err(e) => summary.push_str(&format!(" (MP4 failed: {e})")),
    }
    if let Ok(errors) = recording.errors.lock()
        && let Some(first) = errors.first()
    {
        summary.push_str(&format!("; {} frames failed: {first}", errors.len()));
    }
    capture.last_recording = Some(summary);
    if render == RenderMode::Window {
        clock.fixed_seconds_per_frame = None;
    }
}

/// Joins the recording's PNGs into `mission.mp4` with ffmpeg, when ffmpeg is on PATH.
fn encode_mp4(dir: &Path) -> Result<Option<PathBuf>, String> {
    let Some(ffmpeg) = find_on_path("ffmpeg") else {
        return Ok(None);
    };
    let out = dir.join("mission.mp4");
    let tmp = dir.join(".mission.tmp.mp4");
    let input = dir.join("frame_%05d.png");
    // H.264 where ffmpeg has it, MPEG-4 Part 2 otherwise; even dimensions either way.
    for codec in [
        &["-c:v", "libx264", "-pix_fmt", "yuv420p"][..],
        &["-c:v", "mpeg4", "-q:v", "3"][..],
    ] {
        let status = std::process::Command::new(&ffmpeg)
            .args(["-y", "-loglevel", "error", "-framerate"])
            .arg(format!("{RECORDING_FPS}"))
            .arg("-i")
            .arg(&input)
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
            .args(codec)
            .args(["-f", "mp4"])
            .arg(&tmp)
            .status()
            .map_err(|e| format!("cannot run ffmpeg: {e}"))?;
        if status.success() {
            std::fs::rename(&tmp, &out)
                .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
            return Ok(Some(out));
        }
    }
    let _ = std::fs::remove_file(&tmp);
    Err("ffmpeg could not encode the frames".into())
}

pub fn find_on_path(program: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|dir| dir.join(program))
        .find(|p| p.is_file())
}

/// Where the screenshot observer leaves whether the snapshot was written.
type SnapshotSlot = Arc<Mutex<Option<Result<(), String>>>>;

/// Ends scripted runs: the snapshot after the wanted frames (once the pipelines are ready), or
/// the end of a recorded offscreen mission.
fn finish_scripted_run(
    mut commands: Commands,
    options: Res<LaunchOptions>,
    target: Option<Res<OffscreenTarget>>,
    ready: Res<PipelinesReady>,
    mut capture: ResMut<Capture>,
    mission: Res<Mission>,
    shared: Local<SnapshotSlot>,
) {
    let o = &options.0;
    capture.frames += 1;
    let recording_offscreen =
        o.render == RenderMode::Offscreen && o.record.is_some() && o.frames.is_none();
    if recording_offscreen {
        // record_frame stops the recording with the mission; exit once it is written.
        if mission.env.is_done() && capture.recording.is_none() {
            commands.write_message(AppExit::Success);
        }
        return;
    }
    let Some(wanted) = frames_wanted(o) else {
        return;
    };
    // Frames keep coming while pipelines compile; give up waiting after a long while.
    const PATIENCE_FRAMES: u32 = 600;
    match capture.snapshot.clone() {
        SnapshotState::Waiting
            if capture.frames >= wanted
                && (ready.0 >= 2 || capture.frames >= wanted + PATIENCE_FRAMES) =>
        {
            match &o.out {
                Some(path) => {
                    let path = path.clone();
                    let result = shared.clone();
                    commands.spawn(screenshot(o, target.as_deref())).observe(
                        move |captured: On<ScreenshotCaptured>| {
                            if let Ok(mut slot) = result.lock() {
                                *slot = Some(save_png(&captured.image, &path));
                            }
                        },
                    );
                    capture.snapshot = SnapshotState::Requested;
                }
                None => capture.snapshot = SnapshotState::Saved,
            }
        }
        SnapshotState::Requested => {
            let outcome = shared.lock().ok().and_then(|mut s| s.take());
            match outcome {
                Some(Ok(())) => capture.snapshot = SnapshotState::Saved,
                Some(Err(e)) => capture.snapshot = SnapshotState::Failed(e),
                None => {}
            }
        }
        SnapshotState::Saved => {
            if stop_recording(&mut capture) {
                commands.write_message(AppExit::Success);
            }
        }
        SnapshotState::Failed(e) => {
            if stop_recording(&mut capture) {
                fail(&mut commands, e);
            }
        }
        SnapshotState::Waiting => {}
    }
}
