//! The right panel: per-UAV telemetry, and live plots of this episode and of the episodes the
//! worker flies in the background.

use crate::link::{FleetLinkState, HeardVehicles};
use crate::mission::LiveMission;
use crate::ui::{MOST_POINTS_A_CURVE, RootUi, SelectedUav, egui_colour, thinned_indices};
use crate::worker::{EpisodeReport, WorkerStatus};
use bevy::prelude::*;
use bevy_egui::egui;
use egui_plot::{Legend, Line, Plot, PlotPoints};

/// Shown after the controls: it takes the right of what they and the status bar leave.
pub fn telemetry_panel_ui(
    mut root: ResMut<RootUi>,
    mission: Res<LiveMission>,
    worker_status: Res<WorkerStatus>,
    links: (Res<FleetLinkState>, Res<HeardVehicles>),
    mut selected: ResMut<SelectedUav>,
) {
    let (fleet_link, heard) = links;
    let Some(root_ui) = root.get() else {
        return;
    };
    let shown = egui::Panel::right("telemetry")
        .default_size(380.0)
        .resizable(true)
        .show(root_ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                telemetry_ui(ui, &mission, &mut selected);
                mavlink_ui(ui, &mission, &fleet_link, &heard);
                plots_ui(ui, &mission, &worker_status);
            })
        });
    root.fit_scrolled("telemetry", &shown);
}

/// The Fleet table: a row per UAV, the one picked (its number clicked here or its marker over
/// the scene) highlighted.
fn telemetry_ui(ui: &mut egui::Ui, mission: &LiveMission, selected: &mut SelectedUav) {
    ui.heading("Fleet");
    let env = &mission.env;
    let battery = env.scenario().energy.battery_j;
    let picked_row = selected.0.map(|i| i + 1);
    egui::Grid::new("telemetry")
        .striped(true)
        .num_columns(8)
        .with_row_color(move |row, style| {
            (Some(row) == picked_row).then(|| style.visuals.selection.bg_fill.gamma_multiply(0.6))
        })
        .show(ui, |ui| {
            for h in [
                "UAV",
                "battery",
                "height",
                "SNR",
                "detections",
                "energy",
                "sortie",
                "",
            ] {
                ui.strong(h);
            }
            ui.end_row();
            for (i, u) in env.uavs().iter().enumerate() {
                let number = egui::RichText::new(format!("{i}")).color(egui_colour(i));
                if ui
                    .selectable_label(selected.0 == Some(i), number)
                    .on_hover_text("pick this UAV: its marker over the scene gets a ring")
                    .clicked()
                {
                    selected.toggle(i);
                }
                ui.label(format!("{:.1} %", u.battery_j / battery * 100.0));
                ui.label(format!("{:.0} m", u.height_agl_m));
                ui.label(
                    u.last_base_snr_db
                        .map_or("-".into(), |s| format!("{s:.1} dB")),
                );
                ui.label(format!("{} (q {:.2})", u.detections, u.last_quality));
                ui.label(format!("{:.1} kJ", u.energy_used_j / 1000.0));
                ui.label(format!("{}", u.sorties));
                let state = match (u.failed_at_s, u.active) {
                    (Some(t), _) => format!("lost at {t:.0} s"),
                    (None, false) => "battery empty".into(),
                    (None, true) if env.mission().pads_m.is_empty() => String::new(),
                    (None, true) => u.phase.label().into(),
                };
                ui.label(state);
                ui.end_row();
            }
        });
}

/// The fleet's MAVLink link, and every vehicle heard on `--mavlink-in`.
fn mavlink_ui(
    ui: &mut egui::Ui,
    mission: &LiveMission,
    fleet_link: &FleetLinkState,
    heard: &HeardVehicles,
) {
    if let Some(link) = &fleet_link.link {
        use std::sync::atomic::Ordering::Relaxed;
        let n = mission.env.uav_count();
        ui.label(format!(
            "MAVLink out: UAVs as systems {}-{} on {} ({} messages sent, {} heard, {} \
             missions downloaded)",
            link.sysid_base,
            usize::from(link.sysid_base) + n.max(1) - 1,
            link.address,
            link.counters.messages_sent.load(Relaxed),
            link.counters.messages_heard.load(Relaxed),
            link.counters.missions_served.load(Relaxed),
        ));
    }
    let Some(watch) = &heard.watch else { return };
    ui.separator();
    ui.heading(format!("Vehicles on {}", watch.address));
    if heard.vehicles.is_empty() {
        ui.label("none heard yet");
        return;
    }
    egui::Grid::new("heard-vehicles")
        .striped(true)
        .num_columns(6)
        .show(ui, |ui| {
            for h in ["system", "position", "above DEM", "battery", "mode", ""] {
                ui.strong(h);
            }
            ui.end_row();
            for shown in &heard.vehicles {
                let v = &shown.heard;
                ui.colored_label(egui::Color32::from_rgb(255, 0, 255), format!("{}", v.sysid));
                match v.position {
                    Some([lon, lat, alt]) => {
                        ui.label(format!("{lat:.5}, {lon:.5}, {alt:.0} m"));
                        ui.label(
                            shown
                                .above_dem_m
                                .map_or("off the map".into(), |a| format!("{a:.0} m")),
                        );
                    }
                    None => {
                        ui.label("no position yet");
                        ui.label("-");
                    }
                }
                ui.label(
                    v.battery_percent
                        .map_or("-".into(), |b| format!("{b:.0} %")),
                );
                let armed = if v.armed { ", armed" } else { "" };
                ui.label(format!("{}{armed}", v.mode));
                if shown.lost {
                    ui.colored_label(egui::Color32::LIGHT_RED, "lost");
                } else {
                    ui.label(v.vehicle_type.clone());
                }
                ui.end_row();
            }
        });
}

fn plots_ui(ui: &mut egui::Ui, mission: &LiveMission, worker_status: &WorkerStatus) {
    let h = &mission.history;
    let series = |ys: &[f64]| -> PlotPoints<'static> {
        thinned_indices(h.time_s.len().min(ys.len()), MOST_POINTS_A_CURVE)
            .map(|i| [h.time_s[i], ys[i]])
            .collect()
    };
    ui.heading("This episode");
    super::plot_axes::readable_axes(Plot::new("coverage over time"))
        .height(130.0)
        .include_y(0.0)
        .include_y(1.0)
        .x_axis_label("t (s)")
        .y_axis_label("coverage")
        .legend(Legend::default())
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.line(
                Line::new("coverage", series(&h.coverage))
                    .color(egui::Color32::from_rgb(33, 145, 140)),
            );
            let th = mission.env.scenario().detection.coverage_threshold;
            plot.hline(egui_plot::HLine::new("threshold", th).color(egui::Color32::GRAY));
            // No pilot can reach the threshold before the bound: the gap is the plan's.
            if let Some(b) = mission.bound_s {
                plot.vline(
                    egui_plot::VLine::new("bound", b)
                        .color(egui::Color32::GRAY)
                        .style(egui_plot::LineStyle::dashed_loose()),
                );
            }
            // The timeline: returns, battery swaps and losses, in the UAV's colour.
            for e in &h.events {
                let style = match e.kind {
                    crate::mission::FleetEventKind::Lost => egui_plot::LineStyle::Solid,
                    crate::mission::FleetEventKind::Returns => egui_plot::LineStyle::dashed_dense(),
                    crate::mission::FleetEventKind::BatterySwap => {
                        egui_plot::LineStyle::dotted_dense()
                    }
                };
                plot.vline(
                    egui_plot::VLine::new(e.kind.label(), e.time_s)
                        .color(egui_colour(e.uav))
                        .style(style),
                );
            }
        });
    super::plot_axes::readable_axes(Plot::new("reward over time"))
        .height(110.0)
        .x_axis_label("t (s)")
        .y_axis_label("reward per UAV")
        .legend(Legend::default())
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.line(
                Line::new("reward per UAV", series(&h.reward_per_agent))
                    .color(egui::Color32::from_rgb(230, 120, 40)),
            );
        });
    ui.heading("Episodes (background)");
    let eps = &worker_status.episodes;
    if eps.is_empty() {
        // Empty axes say nothing; this says why they would be empty.
        ui.label(
            "No background episode has finished yet: the worker flies whole episodes beside \
             this mission (or trains, from the Training panel), and each one's coverage and \
             reward appear here.",
        );
        return;
    }
    let per_episode = |f: &dyn Fn(&EpisodeReport) -> Option<f64>| -> PlotPoints<'static> {
        thinned_indices(eps.len(), MOST_POINTS_A_CURVE)
            .filter_map(|i| f(&eps[i]).map(|y| [eps[i].index as f64, y]))
            .collect()
    };
    super::plot_axes::readable_axes(Plot::new("coverage per episode"))
        .height(100.0)
        .include_y(0.0)
        .include_y(1.0)
        .x_axis_label("episode")
        .legend(Legend::default())
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.line(Line::new(
                "final coverage",
                per_episode(&|e| Some(e.coverage)),
            ));
        });
    super::plot_axes::readable_axes(Plot::new("reward per episode"))
        .height(100.0)
        .x_axis_label("episode")
        .legend(Legend::default())
        .allow_scroll(false)
        .show(ui, |plot| {
            plot.line(Line::new(
                "reward per UAV",
                per_episode(&|e| Some(e.reward_per_agent)),
            ));
            plot.line(Line::new(
                "completion (s)",
                per_episode(&|e| e.completion_time_s),
            ));
            // What no pilot can beat on the same episodes: the plan's gap to it in sight.
            plot.line(Line::new("bound (s)", per_episode(&|e| e.bound_s)));
        });
}
