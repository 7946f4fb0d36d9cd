//! Recordings: a screenshot of every frame as a numbered PNG, at a fixed simulated time per
//! frame, then an MP4 with ffmpeg (`--record` refuses to start without it; the UI's Record
//! button says so). Started from the command line or the UI.
//!
//! What a failure leaves: a folder that already holds a recording is refused, so an earlier
//! recording is never overwritten; each frame is written atomically, so no half-written PNG
//! stands under a frame's name; the first frame that cannot be written (a full disk, a folder
//! made read-only) ends the recording with the frames written so far and no MP4, and that
//! error is the run's (`--record`: one `error:` line, exit 1) or the UI's (the app goes on).

use crate::capture::{Capture, OffscreenTarget, fail, save_png, screenshot};
use crate::mission::LiveMission;
use crate::{LaunchOptions, RECORDING_FPS, RenderMode};
use bevy::prelude::*;
use bevy::render::view::screenshot::ScreenshotCaptured;
use bevy::time::TimeUpdateStrategy;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use terrasweep_core::lock::FolderLock;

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
    /// Started by `--record`: its failure is the run's.
    from_command_line: bool,
    /// `dir`, held for this recording alone.
    _lock: FolderLock,
}

impl Recording {
    pub fn start(dir: &Path, from_command_line: bool) -> anyhow::Result<Recording> {
        // One writer per folder: held from before the folder is looked at until the
        // recording is dropped.
        let lock = FolderLock::acquire(dir)?;
        if let Some(earlier) = earlier_recording(dir) {
            anyhow::bail!(
                "{} already holds a recording ({earlier}): record into another folder, or \
                 remove that one first",
                dir.display()
            );
        }
        Ok(Recording {
            dir: dir.to_path_buf(),
            frames_requested: 0,
            stopping: false,
            written: Arc::new(AtomicUsize::new(0)),
            pending: Arc::new(AtomicUsize::new(0)),
            errors: Arc::new(Mutex::new(Vec::new())),
            from_command_line,
            _lock: lock,
        })
    }

    pub fn frames_written(&self) -> usize {
        self.written.load(Ordering::SeqCst)
    }

    fn busy(&self) -> bool {
        self.pending.load(Ordering::SeqCst) > 0
    }

    /// The first frame that could not be written, and how many could not.
    fn failure(&self) -> Option<(String, usize)> {
        let errors = self.errors.lock().unwrap_or_else(|e| e.into_inner());
        errors.first().map(|first| (first.clone(), errors.len()))
    }
}

/// A file of an earlier recording in `dir` (its first frame or its MP4), if there is one.
fn earlier_recording(dir: &Path) -> Option<String> {
    std::fs::read_dir(dir).ok()?.flatten().find_map(|entry| {
        let name = entry.file_name().to_string_lossy().into_owned();
        let ours = name == "mission.mp4" || (name.starts_with("frame_") && name.ends_with(".png"));
        ours.then_some(name)
    })
}

/// Bevy's time advanced by one frame at the recording's frame rate, whatever the frames take:
/// at speed s each frame flies s / RECORDING_FPS simulated seconds.
fn one_recorded_frame() -> TimeUpdateStrategy {
    TimeUpdateStrategy::ManualDuration(std::time::Duration::from_secs_f64(1.0 / RECORDING_FPS))
}

/// The command line's speed; offscreen snapshots and recordings fly at a fixed simulated time
/// per frame.
pub(super) fn start_scripted_recording(
    options: Res<LaunchOptions>,
    mut capture: ResMut<Capture>,
    mut clock: ResMut<Time<Virtual>>,
    mut strategy: ResMut<TimeUpdateStrategy>,
    mut commands: Commands,
) {
    let o = &options.0;
    clock.set_relative_speed_f64(o.speed);
    if let Some(dir) = &o.record {
        match Recording::start(dir, true) {
            Ok(r) => capture.recording = Some(r),
            Err(e) => fail(&mut commands, format!("{e:#}")),
        }
    }
    if o.render == RenderMode::Offscreen || o.record.is_some() {
        *strategy = one_recorded_frame();
    }
}

/// Screenshots a frame into the recording; starts and stops recordings the UI asks for, and
/// finishes a stopped one once its last frames are written.
pub(super) fn record_frame(
    mut commands: Commands,
    options: Res<LaunchOptions>,
    target: Option<Res<OffscreenTarget>>,
    mut capture: ResMut<Capture>,
    mut strategy: ResMut<TimeUpdateStrategy>,
    mission: Res<LiveMission>,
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
                let dir = format!("terrasweep-recording-{stamp}");
                match Recording::start(Path::new(&dir), false) {
                    Ok(r) => {
                        capture.recording = Some(r);
                        *strategy = one_recorded_frame();
                    }
                    Err(e) => capture.last_recording = Some(format!("{e:#}")),
                }
            }
        }
    }
    // Until the scene is whole on the GPU its frames are not the recording's.
    let warming_up = capture.warming_up.is_some();
    let Some(recording) = capture.recording.as_mut() else {
        return;
    };
    // A frame that could not be written ends the recording: the next would fail the same way.
    if recording.failure().is_some() {
        recording.stopping = true;
    }
    if recording.stopping {
        if !recording.busy() {
            finish_recording(&mut commands, &mut capture, &mut strategy, options.0.render);
        }
        return;
    }
    if warming_up {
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
    // A recording ends with its mission, or after the frames asked for: the scripted run's
    // exit waits for its snapshot, and the frames rendered meanwhile are not the recording's.
    let done = match options.0.frames {
        Some(n) => recording.frames_requested >= n.max(1) as usize,
        None => mission.is_done(),
    };
    if done {
        recording.stopping = true;
    }
}

/// Asks a recording to stop; true once there is none left.
pub(super) fn stop_recording(capture: &mut Capture) -> bool {
    match capture.recording.as_mut() {
        Some(r) => {
            r.stopping = true;
            false
        }
        None => true,
    }
}

/// A window closed mid-recording: make the MP4 of what was written.
pub(super) fn finish_on_exit(
    mut exits: MessageReader<AppExit>,
    options: Res<LaunchOptions>,
    mut capture: ResMut<Capture>,
    mut strategy: ResMut<TimeUpdateStrategy>,
    mut commands: Commands,
) {
    if exits.read().next().is_some() && capture.recording.is_some() {
        finish_recording(&mut commands, &mut capture, &mut strategy, options.0.render);
    }
}

/// Makes the MP4 and leaves a summary for the UI; a recording that lost a frame gets no MP4,
/// and its error ends a `--record` run.
fn finish_recording(
    commands: &mut Commands,
    capture: &mut Capture,
    strategy: &mut TimeUpdateStrategy,
    render: RenderMode,
) {
    let Some(recording) = capture.recording.take() else {
        return;
    };
    if render == RenderMode::Window {
        *strategy = TimeUpdateStrategy::Automatic;
    }
    let written = format!(
        "{} frames in {}",
        recording.frames_written(),
        recording.dir.display()
    );
    if let Some((first, failed)) = recording.failure() {
        let reason = format!("the recording stopped: {first} ({written} kept, no MP4)");
        let reason = match failed {
            1 => reason,
            n => format!("{reason}; {} more frames in flight failed too", n - 1),
        };
        if recording.from_command_line {
            fail(commands, reason.clone());
        }
        capture.last_recording = Some(reason);
        return;
    }
    let mut summary = written;
    match encode_mp4(&recording.dir) {
        Ok(Some(mp4)) => summary.push_str(&format!(", {}", mp4.display())),
        Ok(None) => {
            summary.push_str(" (no MP4: ffmpeg is not on PATH; `bash scripts/setup` installs it)")
        }
        Err(e) if recording.from_command_line => {
            fail(
                commands,
                format!("the recording's MP4: {e} ({summary} kept)"),
            );
            summary.push_str(&format!(" (MP4 failed: {e})"));
        }
        Err(e) => summary.push_str(&format!(" (MP4 failed: {e})")),
    }
    capture.last_recording = Some(summary);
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
    let mut why = String::new();
    for codec in [
        &["-c:v", "libx264", "-pix_fmt", "yuv420p"][..],
        &["-c:v", "mpeg4", "-q:v", "3"][..],
    ] {
        let run = std::process::Command::new(&ffmpeg)
            .args(["-y", "-loglevel", "error", "-framerate"])
            .arg(format!("{RECORDING_FPS}"))
            .arg("-i")
            .arg(&input)
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
            .args(codec)
            .args(["-f", "mp4"])
            .arg(&tmp)
            .output()
            .map_err(|e| format!("cannot run ffmpeg: {e}"))?;
        if run.status.success() {
            std::fs::rename(&tmp, &out)
                .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
            return Ok(Some(out));
        }
        // ffmpeg's own last words (a missing encoder, a full disk) say why.
        why = String::from_utf8_lossy(&run.stderr)
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("no message")
            .trim()
            .to_string();
    }
    let _ = std::fs::remove_file(&tmp);
    Err(format!("ffmpeg could not encode the frames: {why}"))
}

/// The first file called `program` in the PATH's folders.
/// `--record` makes a video: without ffmpeg that is an error before anything runs, not a
/// recording that silently lacks its MP4.
pub fn check_ffmpeg() -> anyhow::Result<()> {
    match find_on_path("ffmpeg") {
        Some(_) => Ok(()),
        None => anyhow::bail!(
            "--record encodes an MP4 with ffmpeg, which is not on PATH: `bash scripts/setup` \
             installs it (Debian's ffmpeg)"
        ),
    }
}

pub fn find_on_path(program: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|dir| dir.join(program))
        .find(|p| p.is_file())
}
