//! Sharing the CPU with the renderer while a training runs: the trainer's thread first, and
//! a window's frames paced.

use super::TrainingStatus;
use bevy::prelude::*;

/// The niceness the rest of the app gets while a training runs on this thread. Measured with
/// `scripts/bench-app-training` (1280x720, 15 UAVs, quick preset): at 5 the window drew a
/// frame every 0.78 s on average and the training ran as fast as `terrasweep train`; at 10
/// frames took 0.95 s and at 0 (the renderer's threads on both cores) the training ran at 76%.
const OTHERS_NICE: i32 = 5;

/// Gives the calling thread (the trainer) the CPU before every other thread of the process:
/// the renderer (on a CPU-only machine lavapipe's threads take both cores for each frame), the
/// UI and Bevy's task pools are made nicer. Rendering only waits where the trainer would have
/// waited for it; without a training running, niceness changes nothing. Threads started later
/// (the trainer's own) keep the nice value of their creator. Linux only; elsewhere nothing.
pub(super) fn put_trainer_first() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: gettid has no preconditions.
        let me = unsafe { libc::gettid() };
        let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
            return;
        };
        for task in tasks.flatten() {
            let Some(tid) = task
                .file_name()
                .to_str()
                .and_then(|t| t.parse::<i32>().ok())
            else {
                continue;
            };
            if tid == me {
                continue;
            }
            // SAFETY: get/setpriority on a thread id of this process; a thread that has
            // ended in between makes them fail, which is harmless.
            unsafe {
                let now = libc::getpriority(libc::PRIO_PROCESS, tid as libc::id_t);
                if now < OTHERS_NICE {
                    libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, OTHERS_NICE);
                }
            }
        }
    }
}

/// While a training runs, a window draws a frame at most every `period_s` seconds (0: as fast
/// as it can), for an operator who wants still more of the CPU for the trainer than its
/// priority gives it ([`put_trainer_first`]). The main thread sleeps out the rest of the
/// period (input waits for the next frame; the mission's clock is wall-clock time, so it keeps
/// its speed). Only windowed runs have it (`AppOptions::training_frame_period_s`); offscreen
/// frames are counted, not timed.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct FramePacing {
    pub period_s: f64,
    /// Frames that waited, for tests and the curious.
    pub paced_frames: u64,
}

impl FramePacing {
    pub fn new(period_s: f64) -> FramePacing {
        FramePacing {
            period_s,
            paced_frames: 0,
        }
    }
}

/// At the start of a frame: while training, wait until a period has passed since the last.
// (Bevy's reactive winit modes were tried first: its own wake-ups redraw at once regardless.)
pub(in crate::worker) fn pace_frames_while_training(
    status: Res<TrainingStatus>,
    pacing: Option<ResMut<FramePacing>>,
    mut last_frame: Local<Option<std::time::Instant>>,
) {
    let Some(mut pacing) = pacing else {
        return;
    };
    if status.is_active()
        && pacing.period_s > 0.0
        && let Some(last) = *last_frame
    {
        let period = std::time::Duration::from_secs_f64(pacing.period_s.min(10.0));
        let left = period.saturating_sub(last.elapsed());
        if !left.is_zero() {
            std::thread::sleep(left);
            pacing.paced_frames += 1;
        }
    }
    *last_frame = Some(std::time::Instant::now());
}
