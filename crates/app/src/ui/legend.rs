//! The legend in the upper left corner of the scene (the sky, in the 3D view): what the heatmap's colours mean, with
//! values and units, for the heatmap shown (detection quality, photos per cell, best GSD);
//! the links' SNR colours while links are drawn; the vehicles' state colours. Drawn by egui
//! into the frame, so snapshots and recordings carry it.

use crate::camera::FreeView;
use crate::mission::LiveMission;
use crate::mission::VehicleState;
use crate::overlays::{OverlaySettings, snr_colour};
use crate::scene::{
    HeatmapView, OUTSIDE_RGB, SHORT_RGB, SceneSettings, UNSEEN_RGB, gsd_rgb, photos_rgb,
    quality_rgb,
};
use crate::ui::free_rect_pt;
use crate::ui::vehicle_markers::{ARROW_PT, draw_marker};
use bevy::prelude::*;
use bevy_egui::{EguiContexts, egui};

/// The colour bars' size, points.
const BAR_WIDTH_PT: f32 = 170.0;
const BAR_HEIGHT_PT: f32 = 10.0;
/// Slices a colour bar is painted in.
const BAR_SLICES: usize = 48;

/// One colour bar: its title (with the unit), colours along it, and ticks (position in
/// [0, 1], text).
struct ColourBar {
    title: String,
    colour_at: Box<dyn Fn(f32) -> egui::Color32>,
    ticks: Vec<(f32, String)>,
    /// Colours off the bar: a swatch and what it means.
    swatches: Vec<(egui::Color32, String)>,
}

fn rgb([r, g, b]: [u8; 3]) -> egui::Color32 {
    egui::Color32::from_rgb(r, g, b)
}

/// The bar of the heatmap shown (a survey's heatmaps only with a survey flown: the terrain
/// shows the DPs' coverage otherwise).
fn heatmap_bar(view: HeatmapView, planned: bool, mission: &LiveMission) -> ColourBar {
    let whose = if planned { "planned" } else { "taken so far" };
    match (view, mission.survey()) {
        (HeatmapView::Photos, Some(s)) => {
            let min = s.start.verification.min_photos.max(1);
            ColourBar {
                title: format!("photos per cell ({whose})"),
                colour_at: Box::new(move |t| {
                    rgb(photos_rgb(min + (t * 2.0 * min as f32).round() as u32, min))
                }),
                ticks: vec![
                    (0.0, format!("{min}")),
                    (0.5, format!("{}", 2 * min)),
                    (1.0, format!("{}+", 3 * min)),
                ],
                swatches: vec![
                    (rgb(SHORT_RGB), format!("fewer than {min}")),
                    (rgb(OUTSIDE_RGB), "outside the area".into()),
                ],
            }
        }
        (HeatmapView::Gsd, Some(s)) => {
            let target = s.start.targets.gsd_cm as f32;
            ColourBar {
                title: format!("best GSD, cm ({whose})"),
                colour_at: Box::new(move |t| rgb(gsd_rgb(target * (0.5 + 0.6 * t), target))),
                ticks: vec![
                    (0.0, format!("{:.2}", 0.5 * target)),
                    (5.0 / 6.0, format!("{target:.2}")),
                    (1.0, format!("{:.2}", 1.1 * target)),
                ],
                swatches: vec![
                    (rgb(SHORT_RGB), format!("coarser than {:.2}", 1.1 * target)),
                    (rgb(UNSEEN_RGB), "no photo".into()),
                    (rgb(OUTSIDE_RGB), "outside the area".into()),
                ],
            }
        }
        _ => ColourBar {
            title: "DP detection quality".into(),
            colour_at: Box::new(|t| rgb(quality_rgb(t))),
            ticks: vec![(0.0, "0".into()), (0.5, "0.5".into()), (1.0, "1".into())],
            swatches: vec![
                (rgb(UNSEEN_RGB), "not yet detected".into()),
                (rgb(OUTSIDE_RGB), "not surveyed".into()),
            ],
        },
    }
}

/// The links' bar: red at the threshold, green 30 dB above it (overlays::snr_colour).
fn snr_bar(threshold_db: f64, down_links: bool) -> ColourBar {
    ColourBar {
        title: "link SNR, dB".into(),
        colour_at: Box::new(move |t| {
            let c = snr_colour(threshold_db + 30.0 * t as f64, threshold_db).to_srgba();
            egui::Color32::from_rgb(
                (c.red * 255.0) as u8,
                (c.green * 255.0) as u8,
                (c.blue * 255.0) as u8,
            )
        }),
        ticks: vec![
            (0.0, format!("{threshold_db:.0}")),
            (0.5, format!("{:.0}", threshold_db + 15.0)),
            (1.0, format!("{:.0}+", threshold_db + 30.0)),
        ],
        swatches: if down_links {
            vec![(egui::Color32::from_rgb(102, 0, 0), "down".into())]
        } else {
            Vec::new()
        },
    }
}

/// Below this free height (points) the legend shows its bars alone: with the Training panel
/// open at 1280 x 720 the whole legend covered half the scene.
const COMPACT_BELOW_PT: f32 = 480.0;

fn colour_bar_ui(ui: &mut egui::Ui, bar: &ColourBar, swatches: bool) {
    ui.label(egui::RichText::new(&bar.title).strong());
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(BAR_WIDTH_PT, BAR_HEIGHT_PT + 14.0),
        egui::Sense::hover(),
    );
    let painter = ui.painter();
    let slice = BAR_WIDTH_PT / BAR_SLICES as f32;
    for k in 0..BAR_SLICES {
        let t = (k as f32 + 0.5) / BAR_SLICES as f32;
        let x = rect.left() + k as f32 * slice;
        painter.rect_filled(
            egui::Rect::from_min_size(
                egui::pos2(x, rect.top()),
                egui::vec2(slice + 0.5, BAR_HEIGHT_PT),
            ),
            0.0,
            (bar.colour_at)(t),
        );
    }
    let text = ui.visuals().strong_text_color();
    for (t, label) in &bar.ticks {
        let x = rect.left() + t * BAR_WIDTH_PT;
        painter.line_segment(
            [
                egui::pos2(x, rect.top() + BAR_HEIGHT_PT),
                egui::pos2(x, rect.top() + BAR_HEIGHT_PT + 3.0),
            ],
            egui::Stroke::new(1.0, text),
        );
        let align = match *t {
            t if t <= 0.0 => egui::Align2::LEFT_TOP,
            t if t >= 1.0 => egui::Align2::RIGHT_TOP,
            _ => egui::Align2::CENTER_TOP,
        };
        painter.text(
            egui::pos2(x, rect.top() + BAR_HEIGHT_PT + 2.0),
            align,
            label,
            egui::FontId::proportional(12.0),
            text,
        );
    }
    for (colour, meaning) in bar.swatches.iter().filter(|_| swatches) {
        ui.horizontal(|ui| {
            let (r, _) = ui.allocate_exact_size(egui::vec2(14.0, 10.0), egui::Sense::hover());
            ui.painter().rect_filled(r, 1.0, *colour);
            ui.label(egui::RichText::new(meaning).size(12.0).strong());
        });
    }
}

/// The vehicles' key: a marker in each state's outline.
fn vehicles_key_ui(ui: &mut egui::Ui) {
    ui.label(egui::RichText::new("vehicles").strong());
    ui.horizontal_wrapped(|ui| {
        for state in VehicleState::ALL {
            let (r, _) =
                ui.allocate_exact_size(egui::vec2(ARROW_PT, ARROW_PT), egui::Sense::hover());
            draw_marker(
                ui.painter(),
                r.center(),
                Some(egui::vec2(0.0, -1.0)),
                egui::Color32::from_gray(90),
                state,
                None,
                false,
            );
            ui.label(egui::RichText::new(state.label()).size(12.0).strong());
        }
    });
}

/// Shows the legend in the upper left corner of the scene's free part.
pub fn legend_ui(
    mut contexts: EguiContexts,
    mission: Res<LiveMission>,
    scene: Res<SceneSettings>,
    overlays: Res<OverlaySettings>,
    free: Res<FreeView>,
) -> Result {
    if !scene.show_legend {
        return Ok(());
    }
    let ctx = contexts.ctx_mut()?.clone();
    let ppp = ctx.pixels_per_point();
    let free_rect = free_rect_pt(&free, ppp);
    let corner = free_rect.left_top() + egui::vec2(8.0, 8.0);
    let whole = free_rect.height() >= COMPACT_BELOW_PT;
    let heatmap = heatmap_bar(scene.heatmap, scene.survey_planned, &mission);
    let links = overlays.links.then(|| {
        snr_bar(
            mission.env.network().model().snr_threshold_db,
            overlays.down_links,
        )
    });
    egui::Area::new(egui::Id::new("legend"))
        .fixed_pos(corner)
        .pivot(egui::Align2::LEFT_TOP)
        .order(egui::Order::Middle)
        .interactable(false)
        .show(&ctx, |ui| {
            egui::Frame::popup(ui.style())
                .fill(egui::Color32::from_black_alpha(225))
                .show(ui, |ui| {
                    ui.spacing_mut().item_spacing.y = 2.0;
                    colour_bar_ui(ui, &heatmap, whole);
                    if let Some(links) = &links {
                        ui.add_space(4.0);
                        colour_bar_ui(ui, links, whole);
                    }
                    if whole {
                        ui.add_space(4.0);
                        vehicles_key_ui(ui);
                    }
                });
        });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_snr_bar_runs_from_red_at_the_threshold_to_green_30_db_above() {
        let bar = snr_bar(5.0, false);
        assert_eq!((bar.colour_at)(0.0), egui::Color32::from_rgb(255, 0, 0));
        assert_eq!((bar.colour_at)(1.0), egui::Color32::from_rgb(0, 255, 0));
        assert_eq!(bar.ticks[0].1, "5");
        assert_eq!(bar.ticks[2].1, "35+");
    }
}
