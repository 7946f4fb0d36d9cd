//! The status bar below: frame rate, the speed set and achieved, the mission's state, the
//! background episodes and the latest file message.

use crate::dialogs::Files;
use crate::mission::{LiveMission, SimSpeed};
use crate::ui::RootUi;
use crate::worker::WorkerStatus;
use bevy::diagnostic::{DiagnosticsStore, FrameTimeDiagnosticsPlugin};
use bevy::prelude::*;
use bevy_egui::egui;

/// Shown first of the panels, so it spans the whole width below the side panels.
pub fn status_bar_ui(
    mut root: ResMut<RootUi>,
    mission: Res<LiveMission>,
    clock: Res<Time<Virtual>>,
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
            ui.label(format!(
                "speed {:.0}x set, {achieved:.0}x actual",
                clock.relative_speed_f64()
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
