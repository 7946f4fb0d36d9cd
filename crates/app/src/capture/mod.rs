//! Rendering set-up, offscreen snapshots, scripted frame counts and recordings.
//!
//! Offscreen, the camera renders into an image with no window and no display server (Vulkan
//! software rendering works); the snapshot is taken once the pipelines have compiled, and the
//! simulation advances a fixed simulated time per frame so a snapshot does not depend on how
//! fast the machine renders. Recordings also advance a fixed simulated time per frame and write
//! numbered PNGs, then an MP4 when ffmpeg is on PATH.
//!
//! - `render_target`: the graphics probe, Bevy's plugins for a window or none, and the
//!   offscreen image.
//! - `frame_stats`: frame times for `terrasweep bench app`, and what a run leaves its caller.
//! - `recording`: numbered PNGs of every frame, then an MP4 with ffmpeg.
//! - `snapshot`: scripted runs: the start time, the snapshot after the wanted frames, the exit.
//!
//! This module wires their systems and holds what they share: the [`Capture`] state and
//! taking a frame as a PNG.

mod frame_stats;
mod recording;
mod render_target;
mod snapshot;

pub use frame_stats::{FrameStats, PanelFit, RunData, RunRecord, VehicleMarker, ViewLayout};
pub(crate) use frame_stats::{heap_in_use_mib, process_status_field};
pub use recording::{Recording, check_ffmpeg, find_on_path};
pub use render_target::{
    AdapterSummary, OffscreenTarget, SoftwareRendering, add_render_plugins, check_display,
    probe_graphics,
};
pub use snapshot::PipelinesReady;

use crate::{AppOptions, RenderMode};
use bevy::prelude::*;
use bevy::render::view::screenshot::Screenshot;
use bevy::render::{ExtractSchedule, RenderApp};
use std::path::Path;

pub struct CapturePlugin;

impl Plugin for CapturePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Capture>()
            .init_resource::<PipelinesReady>()
            .add_systems(
                PreStartup,
                (
                    render_target::create_offscreen_target,
                    recording::start_scripted_recording,
                    snapshot::fast_forward,
                    snapshot::hold_clock,
                ),
            )
            // Before the clock's update, so the first frame let go flies and says so.
            .add_systems(
                First,
                snapshot::release_clock_when_whole.before(bevy::time::TimeSystems),
            )
            .add_systems(
                Last,
                (
                    frame_stats::count_frame,
                    recording::record_frame,
                    snapshot::finish_scripted_run,
                    recording::finish_on_exit,
                )
                    .chain(),
            );
        if let Some(render_app) = app.get_sub_app_mut(RenderApp) {
            render_app.add_systems(ExtractSchedule, snapshot::report_pipelines);
        }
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
    snapshot: snapshot::SnapshotState,
    /// A scripted run's frames counted and recorded: from the first whole one.
    frames: u32,
    /// A scripted run before its first whole frame.
    warming_up: Option<snapshot::Warmup>,
}

/// Ends the run with an error, leaving the reason for the command line to print.
pub(crate) fn fail(commands: &mut Commands, reason: String) {
    commands.queue(move |world: &mut World| {
        if let Some(record) = world.get_resource::<RunRecord>()
            && let Ok(mut data) = record.0.lock()
        {
            data.failure = Some(reason);
        }
        world.write_message(AppExit::error());
    });
}

/// A screenshot of the offscreen image, or of the window.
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
    terrasweep_core::io::write_atomically(path, bytes.get_ref())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}
