//! The status bar below: frame rate, the speed set and achieved, the mission's state, the
//! background episodes and the latest file message.

use crate::dialogs::Files;
use crate::mission::{LiveMission, SimSpeed};
use crate::ui::RootUi;
use crate::worker::WorkerStatus;
use bevy::diagnostic::{DiagnosticsStore, FrameTimeDiagnosticsPlugin};
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_egui::egui;

/// Shown first of the panels, so it spans the whole width below the side panels.
pub fn status_bar_ui(
    mut root: ResMut<RootUi>,
    mission: Res<LiveMission>,
    // The clock and how it advances (a fixed step a frame offscreen), as one parameter.
    (clock, strategy): (Res<Time<Virtual>>, Option<Res<TimeUpdateStrategy>>),
    speed: Res<SimSpeed>,
    worker_status: Res<WorkerStatus>,
    files: Res<Files>,
    diagnostics: Res<DiagnosticsStore>,
) {
    let Some(root) = root.get() else {
        return;
    };
    egui::Panel::bottom("status").show(root, |ui| {
        let env = &mission.env;
        let fps = diagnostics
            .get(&FrameTimeDiagnosticsPlugin::FPS)
            .and_then(|d| d.smoothed())
            .unwrap_or(0.0);
        let achieved = speed.achieved;
        let state = if mission.is_done() {
            "done"
        } else if clock.is_paused() {
            "paused"
        } else {
            "flying"
        };
        ui.horizontal(|ui| {
            ui.label(format!("{fps:.1} fps"));
            ui.separator();
            ui.label(speed_label(
                clock.relative_speed_f64(),
                strategy.as_deref(),
                achieved,
            ));
            ui.separator();
            ui.label(format!(
                "{state}: t = {:.0} s, coverage {:.3}",
                env.time_s(),
                env.coverage()
            ));
            match (env.completion_time_s(), mission.bound_s) {
                (Some(t), Some(b)) => {
                    ui.separator();
                    ui.label(format!(
                        "completed at {t:.0} s, {:+.1} % over the bound of {b:.0} s",
                        100.0 * (t / b - 1.0)
                    ));
                }
                (Some(t), None) => {
                    ui.separator();
                    ui.label(format!("completed at {t:.0} s"));
                }
                (None, Some(b)) => {
                    ui.separator();
                    ui.label(format!("bound {b:.0} s"));
                }
                (None, None) => {}
            }
            ui.separator();
            ui.label(format!(
                "{} background episodes",
                worker_status.episodes.len()
            ));
            if let Some(info) = &files.info {
                ui.separator();
                ui.label(info);
            }
        });
    });
}

/// The speed as the status bar says it: set and achieved; where Bevy's time advances a fixed
/// step a frame (offscreen snapshots and recordings), the simulated time each frame flies
/// instead, since the wall clock then says nothing of the speed.
fn speed_label(set: f64, strategy: Option<&TimeUpdateStrategy>, achieved: f64) -> String {
    match strategy {
        Some(TimeUpdateStrategy::ManualDuration(step)) => format!(
            "speed {set:.0}x set: {:.1} s simulated a frame (a fixed step a frame)",
            set * step.as_secs_f64()
        ),
        _ => format!("speed {set:.0}x set, {achieved:.0}x actual"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_fixed_step_a_frame_is_said_as_the_time_a_frame_flies() {
        // Offscreen runs advance a fixed step a frame: the label says what a frame flies, not
        // a wall-clock speed ("0x actual" before); a live window says set and achieved.
        let fixed = TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(1.0 / 30.0));
        assert_eq!(
            speed_label(30.0, Some(&fixed), 0.0),
            "speed 30x set: 1.0 s simulated a frame (a fixed step a frame)"
        );
        assert_eq!(
            speed_label(10.0, Some(&TimeUpdateStrategy::Automatic), 9.6),
            "speed 10x set, 10x actual"
        );
        assert_eq!(speed_label(10.0, None, 0.0), "speed 10x set, 0x actual");
    }
}
