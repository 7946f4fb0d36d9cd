//! The error window: the latest error from the files or the worker, until it is dismissed.

use crate::dialogs::Files;
use crate::worker::WorkerStatus;
use bevy::prelude::*;
use bevy_egui::{EguiContexts, egui};

/// The latest error, in a window until OK dismisses it.
pub fn messages_ui(
    mut contexts: EguiContexts,
    mut files: ResMut<Files>,
    mut worker_status: ResMut<WorkerStatus>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let error = files
        .error
        .clone()
        .or_else(|| worker_status.last_error.clone());
    if let Some(error) = error {
        egui::Window::new("Error")
            .collapsible(false)
            .show(ctx, |ui| {
                ui.colored_label(egui::Color32::from_rgb(220, 60, 60), error);
                if ui.button("OK").clicked() {
                    files.error = None;
                    worker_status.last_error = None;
                }
            });
    }
    Ok(())
}
