//! Scripted runs: the mission flown to its start time before the first frame, the clock held
//! and nothing counted or recorded until every pipeline has compiled (so the first frame is as
//! whole as any later one: it was once black, the second without its terrain), the snapshot
//! after the wanted frames, and the exit after it.

use crate::capture::recording::stop_recording;
use crate::capture::{Capture, OffscreenTarget, fail, save_png, screenshot};
use crate::mission::LiveMission;
use crate::worker::training::{TrainingPhase, TrainingStatus};
use crate::{AppOptions, DEFAULT_OFFSCREEN_FRAMES, LaunchOptions, RenderMode};
use bevy::prelude::*;
use bevy::render::MainWorld;
use bevy::render::render_resource::PipelineCache;
use bevy::render::view::screenshot::ScreenshotCaptured;
use std::sync::{Arc, Mutex};

/// How many frames in a row the render world has had every pipeline it has seen compiled.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct PipelinesReady(pub u32);

/// Counts in the render world's extract step, the one that may write to the main world.
pub(super) fn report_pipelines(mut main: ResMut<MainWorld>, cache: Res<PipelineCache>) {
    if let Some(mut ready) = main.get_resource_mut::<PipelinesReady>() {
        ready.0 = if cache.waiting_pipelines().count() == 0 {
            ready.0 + 1
        } else {
            0
        };
    }
}

/// Where the scripted run's snapshot is.
#[derive(Debug, Default, Clone, PartialEq)]
pub(super) enum SnapshotState {
    #[default]
    Waiting,
    Requested,
    Saved,
    Failed(String),
}

/// Frames keep coming while pipelines compile; give up waiting after a long while.
const PATIENCE_FRAMES: u32 = 600;

/// A run that is scripted: offscreen, recorded from the command line, or quitting after its
/// frames.
fn scripted(o: &AppOptions) -> bool {
    o.render == RenderMode::Offscreen || o.record.is_some() || o.frames.is_some()
}

/// Where a scripted run is before its first counted frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Warmup {
    /// The clock held this many frames so far, for the pipelines to compile.
    Held(u32),
    /// The clock let go this frame: its frame is not counted, so the first counted frame
    /// follows one drawn in the same state (the frame the clock was let go in once lacked a
    /// glyph of the status bar's changed text).
    LetGo,
}

/// Holds a scripted run's clock before its first frame: its frames count from the first whole
/// one.
pub(super) fn hold_clock(
    options: Res<LaunchOptions>,
    mut clock: ResMut<Time<Virtual>>,
    mut capture: ResMut<Capture>,
) {
    if scripted(&options.0) {
        clock.pause();
        capture.warming_up = Some(Warmup::Held(0));
    }
}

/// Lets the clock go once every pipeline the scene needs has compiled (two frames in a row
/// with none waiting), or after a long wait; the next frame is the first counted.
pub(super) fn release_clock_when_whole(
    ready: Res<PipelinesReady>,
    mut clock: ResMut<Time<Virtual>>,
    mut capture: ResMut<Capture>,
) {
    capture.warming_up = match capture.warming_up {
        Some(Warmup::Held(waited)) if ready.0 >= 2 || waited >= PATIENCE_FRAMES => {
            clock.unpause();
            Some(Warmup::LetGo)
        }
        Some(Warmup::Held(waited)) => Some(Warmup::Held(waited + 1)),
        Some(Warmup::LetGo) | None => None,
    };
}

/// Flies the mission to the requested start time before the first frame.
pub(super) fn fast_forward(options: Res<LaunchOptions>, mut mission: ResMut<LiveMission>) {
    let target = options.0.start_at_s;
    while mission.env.time_s() < target && !mission.is_done() {
        mission.step();
    }
}

/// The frame count a scripted run ends at, if any.
fn frames_wanted(o: &AppOptions) -> Option<u32> {
    match (o.frames, o.render) {
        (Some(n), _) => Some(n.max(1)),
        (None, RenderMode::Offscreen) if o.record.is_none() => Some(DEFAULT_OFFSCREEN_FRAMES),
        _ => None,
    }
}

/// Where the screenshot observer leaves whether the snapshot was written.
type SnapshotSlot = Arc<Mutex<Option<Result<(), String>>>>;

/// Ends scripted runs: the snapshot after the wanted frames (once the pipelines are ready), or
/// the end of a recorded offscreen mission.
// A system's parameters are the resources it uses.
#[allow(clippy::too_many_arguments)]
pub(super) fn finish_scripted_run(
    mut commands: Commands,
    options: Res<LaunchOptions>,
    target: Option<Res<OffscreenTarget>>,
    ready: Res<PipelinesReady>,
    mut capture: ResMut<Capture>,
    mission: Res<LiveMission>,
    training: Res<TrainingStatus>,
    shared: Local<SnapshotSlot>,
    mut clock: ResMut<Time<Virtual>>,
) {
    let o = &options.0;
    if capture.warming_up.is_some() {
        return;
    }
    capture.frames += 1;
    let recording_offscreen =
        o.render == RenderMode::Offscreen && o.record.is_some() && o.frames.is_none();
    if recording_offscreen {
        // record_frame stops the recording with the mission; exit once it is written.
        if mission.is_done() && capture.recording.is_none() {
            commands.write_message(AppExit::Success);
        }
        return;
    }
    let Some(wanted) = frames_wanted(o) else {
        return;
    };
    // With --train the snapshot waits for the first episode, so its curves have data, or for
    // the training's end (a resumed run that had already finished trains no episode).
    let training_shown =
        o.train.is_none() || !training.rows.is_empty() || training.phase == TrainingPhase::Ended;
    if o.train.is_some()
        && training.rows.is_empty()
        && let Some(why) = training.failure()
    {
        fail(
            &mut commands,
            format!("the training ended before its first episode: {why}"),
        );
        return;
    }
    match capture.snapshot.clone() {
        SnapshotState::Waiting
            if capture.frames >= wanted
                && training_shown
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
            // Nothing moves between the frame shot and the exit: what the run leaves its
            // caller (the layout, the vehicles' markers) describes the frame written.
            clock.pause();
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
