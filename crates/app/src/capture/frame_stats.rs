//! Frame times, simulated time and peak memory for `terrasweep bench app`, and what a run leaves
//! for its caller.

use crate::capture::AdapterSummary;
use crate::mission::{LiveMission, SimSpeed};
use bevy::prelude::*;
use std::sync::{Arc, Mutex};

/// What the run leaves for its caller: the app itself is gone once it has run (the window's
/// event loop consumes it), so this is shared rather than read back from the world.
#[derive(Resource, Debug, Clone, Default)]
pub struct RunRecord(pub Arc<Mutex<RunData>>);

#[derive(Debug, Clone, Default)]
pub struct RunData {
    /// Why the app exited with an error, for the command line to print.
    pub failure: Option<String>,
    pub stats: Option<FrameStats>,
    /// Where the scene lay in the last frame (the camera measures it).
    pub layout: Option<ViewLayout>,
    /// The vehicles' markers as the last frame drew them.
    pub vehicles: Vec<VehicleMarker>,
    /// How each panel shown in the last frame fitted the picture.
    pub panels: Vec<PanelFit>,
}

/// A panel as the last frame laid it out, in physical pixels `[x0, y0, x1, y1]`: the panel,
/// the part of it its scrolling content shows (everything it holds is reached by scrolling
/// there), and that content's whole height.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PanelFit {
    pub panel: String,
    pub panel_px: [f32; 4],
    pub view_px: [f32; 4],
    pub content_height_px: f32,
}

/// A UAV's marker over the scene: its centre in physical pixels and the state it shows.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VehicleMarker {
    pub uav: usize,
    pub px: [f32; 2],
    pub state: crate::mission::VehicleState,
}

/// Where the scene lies in the picture: the part the panels leave free and the task space's
/// box as drawn, in physical pixels `[x0, y0, x1, y1]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ViewLayout {
    pub free_px: [f32; 4],
    pub terrain_px: [f32; 4],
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

    pub fn report(&self, adapter: &AdapterSummary) -> crate::RunReport {
        let steady = &self.frame_s[self.frame_s.len().min(WARM_UP_FRAMES)..];
        let mut sorted = steady.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let wall: f64 = sorted.iter().sum();
        crate::RunReport {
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
            layout: None,
            vehicles: Vec::new(),
            panels: Vec::new(),
        }
    }
}

/// VmHWM from /proc/self/status.
fn peak_rss_mib() -> Option<f64> {
    Some(process_status_field("VmHWM:")? / 1024.0)
}

/// A number field of /proc/self/status (`VmRSS:` and `VmHWM:` in KiB, `Threads:`).
pub(crate) fn process_status_field(field: &str) -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// What the C allocator (glibc's malloc, which Rust, libtorch and Mesa all allocate through)
/// holds for the program, MiB: beside the resident memory it tells a leak (both grow) from
/// memory the allocator keeps but does not use, or mappings it never saw (only RSS grows).
pub(crate) fn heap_in_use_mib() -> Option<f64> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallinfo2 only reads the allocator's statistics.
        let info = unsafe { libc::mallinfo2() };
        Some((info.uordblks + info.hblkhd) as f64 / (1024.0 * 1024.0))
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        None
    }
}

/// Times each frame, and the simulated time it flew.
// Wall-clock, whatever Bevy's time is told: offscreen runs advance it by a fixed amount per frame.
pub(super) fn count_frame(
    speed: Res<SimSpeed>,
    mission: Res<LiveMission>,
    record: Res<RunRecord>,
    mut last_frame: Local<Option<std::time::Instant>>,
) {
    let now = std::time::Instant::now();
    let frame_s = last_frame.map_or(0.0, |t| now.duration_since(t).as_secs_f64());
    *last_frame = Some(now);
    let Ok(mut data) = record.0.lock() else {
        return;
    };
    let Some(stats) = data.stats.as_mut() else {
        return;
    };
    match stats.first_frame_s {
        None => stats.first_frame_s = Some(stats.started.elapsed().as_secs_f64()),
        Some(_) => {
            stats.frame_s.push(frame_s);
            // A finished mission stands still: only flying frames say how fast it flies.
            if !mission.is_done() {
                stats.sim_s += speed.advanced_s;
                stats.flying_wall_s += frame_s;
            }
        }
    }
}
