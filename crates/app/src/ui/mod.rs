//! The egui panels, one system each, chained in the order egui lays them out: the status bar
//! below, the Training panel above it when open, the controls on the left, per-UAV telemetry and live plots on the right; then the
//! scene centres in the space they leave free; then the tile picker's and the messages' windows
//! float above.
//!
//! - `status_bar`: frame rate, speed, the mission's state and the latest file message.
//! - `controls_panel`: the mission (terrain, fleet, files), flying (pilot, fly / pause / step /
//!   reset, speed), the reward's penalties and weights as live sliders, the view, export and
//!   recording, and the background worker.
//! - `telemetry_panel`: the fleet's telemetry and plots of this episode and of the worker's.
//! - `survey_form`: a mapping survey in the Mission panel: camera, targets, "Plan and fly",
//!   the plan's figures beside the flat plan's.
//! - `training_panel`: a training in the background: its settings, Start / Pause / Stop, the
//!   elite-imitation sliders and live curves (along the bottom, when open).
//! - `tile_picker`: the window that places a task space on a DEM's hillshade.
//! - `messages`: the error window.
//! - `legend`: the heatmap's and the links' colour bars and the vehicles' states, in the
//!   scene's upper left corner.
//! - `vehicle_markers`: each UAV drawn over the scene at a fixed size, with its heading, number
//!   and state; the one picked highlighted.
//! - `plot_axes`: plot axes with 1-2-5 ticks, labelled at any range.

mod controls_panel;
mod legend;
mod messages;
mod plot_axes;
mod status_bar;
pub mod survey_form;
mod telemetry_panel;
mod tile_picker;
mod training_panel;
mod vehicle_markers;
pub use training_panel::TrainingForm;
pub use vehicle_markers::SelectedUav;

use crate::UAV_COLOURS;
use crate::camera::FreeView;
use crate::capture::{PanelFit, RunRecord};
use bevy::diagnostic::FrameTimeDiagnosticsPlugin;
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiGlobalSettings, EguiPlugin, EguiPrimaryContextPass, egui};

pub struct UiPlugin;

impl Plugin for UiPlugin {
    fn build(&self, app: &mut App) {
        // The panels' camera (spawned with the scene's, camera.rs) holds the egui context:
        // the first camera, the scene's, draws only the part the panels leave free.
        app.insert_resource(EguiGlobalSettings {
            auto_create_primary_context: false,
            ..default()
        })
        .add_plugins((EguiPlugin::default(), FrameTimeDiagnosticsPlugin::default()))
        .init_resource::<controls_panel::ControlsState>()
        .init_resource::<RootUi>()
        .init_resource::<training_panel::TrainingForm>()
        .init_resource::<survey_form::SurveyForm>()
        .init_resource::<vehicle_markers::SelectedUav>()
        .add_systems(Update, survey_form::poll_survey_planning)
        .add_systems(
            EguiPrimaryContextPass,
            (
                open_root_ui,
                status_bar::status_bar_ui,
                training_panel::training_panel_ui,
                controls_panel::controls_panel_ui,
                telemetry_panel::telemetry_panel_ui,
                shift_view_into_free_space,
                vehicle_markers::vehicle_markers_ui,
                legend::legend_ui,
                tile_picker::tile_picker_ui,
                messages::messages_ui,
            )
                .chain(),
        );
    }
}

/// The viewport-wide `Ui` the side panels are shown in, open from [`open_root_ui`] to
/// [`shift_view_into_free_space`] in each egui pass. It is shared because each panel takes its
/// side of what the panels shown before it left, and egui knows what is left only in this `Ui`.
#[derive(Resource, Default)]
struct RootUi {
    ui: Option<egui::Ui>,
    /// How each panel shown in this pass fits the window, for the run's report.
    fits: Vec<PanelFit>,
}

impl RootUi {
    /// The open root `Ui`; none outside the panels' part of the pass.
    fn get(&mut self) -> Option<&mut egui::Ui> {
        self.ui.as_mut()
    }

    /// [`RootUi::fit`] for a panel that shows one scroll area.
    fn fit_scrolled<R>(
        &mut self,
        name: &str,
        shown: &egui::InnerResponse<egui::scroll_area::ScrollAreaOutput<R>>,
    ) {
        let scroll = &shown.inner;
        self.fit(
            name,
            shown.response.rect,
            scroll.inner_rect,
            scroll.content_size.y,
            shown.response.ctx.pixels_per_point(),
        );
    }

    /// Keeps how panel `name` fits: the panel's rectangle, and the part of it where its
    /// scrolling content shows and that content's height (egui's points, reported in pixels).
    fn fit(
        &mut self,
        name: &str,
        panel: egui::Rect,
        view: egui::Rect,
        content_height: f32,
        pixels_per_point: f32,
    ) {
        let px = |r: egui::Rect| [r.min.x, r.min.y, r.max.x, r.max.y].map(|v| v * pixels_per_point);
        self.fits.push(PanelFit {
            panel: name.to_string(),
            panel_px: px(panel),
            view_px: px(view),
            content_height_px: content_height * pixels_per_point,
        });
    }
}

fn open_root_ui(
    mut contexts: EguiContexts,
    mut root: ResMut<RootUi>,
    mut passes: Local<u32>,
) -> Result {
    let ctx = contexts.ctx_mut()?.clone();
    if *passes < GLYPH_WARMUP_PASSES {
        *passes += 1;
        fill_glyph_atlas(&ctx);
    }
    root.fits.clear();
    root.ui = Some(egui::Ui::new(
        ctx.clone(),
        "terrasweep-root".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    ));
    Ok(())
}

/// Passes in which every printable ASCII glyph is laid out in every text style (fonts are
/// rebuilt for new text options the pass after they are set).
const GLYPH_WARMUP_PASSES: u32 = 3;

/// Puts each glyph the panels write into egui's atlas once, before the first frame a scripted
/// run counts. bevy_egui uploads a change to the atlas a frame after the text that needed it
/// is drawn, so a glyph first used in a frame was missing from that frame: a digit gone from
/// a snapshot's Fleet table ("40. kJ"), the "=" of the status bar. Sub-pixel binning (four
/// bitmaps of a glyph, one per fractional position) would keep adding glyphs as the numbers
/// move; without it the atlas is complete after these passes.
fn fill_glyph_atlas(ctx: &egui::Context) {
    ctx.all_styles_mut(|style| style.visuals.text_options.subpixel_binning = false);
    let ascii: String = (' '..='~').collect();
    let fonts: Vec<egui::FontId> = ctx.global_style().text_styles.values().cloned().collect();
    ctx.fonts_mut(|f| {
        for font in fonts {
            f.layout_no_wrap(ascii.clone(), font, egui::Color32::WHITE);
        }
    });
}

/// The scene centres in, and fits, what the panels leave free. Closes the root `Ui`: the
/// panels are done.
fn shift_view_into_free_space(
    mut root: ResMut<RootUi>,
    mut view: ResMut<FreeView>,
    record: Option<Res<RunRecord>>,
) {
    if let Some(record) = record
        && let Ok(mut data) = record.0.lock()
    {
        data.panels = std::mem::take(&mut root.fits);
    }
    let Some(root) = root.ui.take() else {
        return;
    };
    let full = root.ctx().viewport_rect();
    let free = root.available_rect_before_wrap();
    if full.height() > 0.0 && free.width() > 0.0 && free.height() > 0.0 {
        let d = (free.center() - full.center()) / full.height();
        let ppp = root.ctx().pixels_per_point();
        let wanted = FreeView {
            centre_shift: Vec2::new(d.x, d.y),
            size: Vec2::new(free.width(), free.height()) / full.height(),
            rect_px: [free.min.x, free.min.y, free.max.x, free.max.y].map(|v| v * ppp),
        };
        if *view != wanted {
            *view = wanted;
        }
    }
}

/// The part of the picture the panels leave to the scene, in egui's points (FreeView keeps it
/// in physical pixels, as the camera's viewport wants it).
fn free_rect_pt(free: &FreeView, pixels_per_point: f32) -> egui::Rect {
    let [x0, y0, x1, y1] = free.rect_px.map(|v| v / pixels_per_point);
    egui::Rect::from_min_max(egui::pos2(x0, y0), egui::pos2(x1, y1))
}

/// A UAV's colour, as egui wants it.
fn egui_colour(i: usize) -> egui::Color32 {
    let [r, g, b] = UAV_COLOURS[i % UAV_COLOURS.len()];
    egui::Color32::from_rgb(r, g, b)
}

/// At most this many points a curve: a plot a few hundred pixels wide shows no more, and a
/// point for every step of the episode (15,000 after 150 s at 100x) or every episode of the
/// training (about 5,000 in an hour) had egui build and tessellate curves that long every
/// frame, a little longer each time (the hour's soak drew slower frames and gained resident
/// memory as they grew).
const MOST_POINTS_A_CURVE: usize = 500;

/// Which of `len` points a curve draws: every k-th, so that there are at most `most` (at least
/// two), always the first and the last (the curve ends where its series does).
fn thinned_indices(len: usize, most: usize) -> impl Iterator<Item = usize> {
    let stride = if len <= most {
        1
    } else {
        len.div_ceil(most.max(2) - 1)
    };
    let last = len.checked_sub(1).filter(|last| last % stride != 0);
    (0..len).step_by(stride).chain(last)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_curve_of_any_length_keeps_at_most_the_most_points_its_first_and_its_last() {
        for len in [0, 1, 2, 499, 500, 501, 998, 999, 15_000, 123_457] {
            let kept: Vec<usize> = thinned_indices(len, 500).collect();
            assert!(kept.len() <= 500, "{len} points became {}", kept.len());
            if len <= 500 {
                assert_eq!(kept, (0..len).collect::<Vec<_>>());
            } else {
                assert!(kept.len() >= 250, "{len} points became only {}", kept.len());
            }
            if len > 0 {
                assert_eq!((kept[0], kept[kept.len() - 1]), (0, len - 1));
            }
            assert!(kept.windows(2).all(|w| w[0] < w[1]));
        }
    }
}
