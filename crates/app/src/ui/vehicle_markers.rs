//! Vehicles you can find: each UAV drawn over the scene as ground stations draw vehicles, an
//! arrow of a fixed size on screen whatever the zoom, pointing where it flies, filled with its
//! colour (its trail's and its Fleet row's), outlined in its state's colour and labelled with
//! its number. The selected UAV (a click on its marker or on its number in the Fleet table)
//! gets a ring.
//!
//! The 3D model alone was some twenty pixels of thin cross at the default zoom, lost on the
//! heatmap; markers are drawn in the scene's free part only, so no panel is covered.

use crate::WorldFrame;
use crate::camera::{FreeView, OrbitCamera};
use crate::capture::{RunRecord, VehicleMarker};
use crate::mission::{LiveMission, VehicleState};
use crate::ui::{egui_colour, free_rect_pt};
use bevy::prelude::*;
use bevy_egui::{EguiContexts, egui};

/// The UAV the operator picked, highlighted over the scene and in the Fleet table.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct SelectedUav(pub Option<usize>);

impl SelectedUav {
    /// Picks `uav`, or lets it go when it was the one picked.
    pub fn toggle(&mut self, uav: usize) {
        self.0 = if self.0 == Some(uav) { None } else { Some(uav) };
    }
}

/// The outline's colour of a marker in `state`: white flying, amber returning, grey landed,
/// red lost.
pub fn state_colour(state: VehicleState) -> egui::Color32 {
    match state {
        VehicleState::Flying => egui::Color32::WHITE,
        VehicleState::Returning => egui::Color32::from_rgb(255, 176, 0),
        VehicleState::Landed => egui::Color32::from_rgb(150, 150, 150),
        VehicleState::Lost => egui::Color32::from_rgb(255, 40, 40),
    }
}

/// The arrow's length from tip to tail, points.
pub(super) const ARROW_PT: f32 = 26.0;
/// How near a click must fall to a marker's centre to pick it, points.
const PICK_RADIUS_PT: f32 = 14.0;
/// Below this ground speed the heading is not drawn (a disc instead of an arrow).
const HEADING_MIN_SPEED_MPS: f64 = 0.5;

/// Draws the markers, picks the one clicked, and leaves their positions for the run's caller.
pub fn vehicle_markers_ui(
    mut contexts: EguiContexts,
    mission: Res<LiveMission>,
    frame: Res<WorldFrame>,
    free: Res<FreeView>,
    cameras: Query<(&Camera, &Transform), With<OrbitCamera>>,
    mut selected: ResMut<SelectedUav>,
    record: Option<Res<RunRecord>>,
) -> Result {
    let ctx = contexts.ctx_mut()?.clone();
    let Some((camera, transform)) = cameras.iter().next() else {
        return Ok(());
    };
    let global = GlobalTransform::from(*transform);
    let ppp = ctx.pixels_per_point();
    // world_to_viewport answers in logical pixels; egui draws in points.
    let pt_per_logical = camera.target_scaling_factor().unwrap_or(1.0) / ppp;
    let to_screen = |p: Vec3| {
        camera
            .world_to_viewport(&global, p)
            .ok()
            .map(|v| egui::pos2(v.x * pt_per_logical, v.y * pt_per_logical))
    };
    let free_rect = free_rect_pt(&free, ppp);
    let painter = ctx
        .layer_painter(egui::LayerId::new(
            egui::Order::Background,
            egui::Id::new("vehicle markers"),
        ))
        .with_clip_rect(free_rect);
    let mut markers = Vec::new();
    for (i, uav) in mission.env.uavs().iter().enumerate() {
        let here = frame.world_from_local(uav.position_m);
        let Some(centre) = to_screen(here) else {
            continue;
        };
        if !free_rect.contains(centre) {
            continue;
        }
        let v = uav.velocity_mps;
        let heading = (v.xy().norm() > HEADING_MIN_SPEED_MPS)
            .then(|| {
                let ahead = uav.position_m + v.xy().normalize().push(0.0) * 10.0;
                to_screen(frame.world_from_local(ahead)).map(|a| a - centre)
            })
            .flatten()
            .filter(|d| d.length() > 1e-3)
            .map(|d| d.normalized());
        let state = VehicleState::of(uav);
        draw_marker(
            &painter,
            centre,
            heading,
            egui_colour(i),
            state,
            Some(i),
            selected.0 == Some(i),
        );
        let px = [centre.x * ppp, centre.y * ppp];
        markers.push(VehicleMarker { uav: i, px, state });
    }
    // A click on the scene near a marker picks it (the camera's drag starts the same way,
    // and a drag is not a click).
    if ctx.input(|input| input.pointer.primary_clicked())
        && let Some(at) = ctx.input(|input| input.pointer.interact_pos())
        && free_rect.contains(at)
        && let Some(nearest) = picked(&markers, at, ppp)
    {
        selected.toggle(nearest);
    }
    if let Some(record) = record
        && let Ok(mut data) = record.0.lock()
    {
        data.vehicles = markers;
    }
    Ok(())
}

/// The UAV a click at `at` (points) picks: the nearest marker within [`PICK_RADIUS_PT`] of it,
/// none farther (markers are in physical pixels, `pixels_per_point` of them a point).
fn picked(markers: &[VehicleMarker], at: egui::Pos2, pixels_per_point: f32) -> Option<usize> {
    markers
        .iter()
        .map(|m| {
            let centre = egui::pos2(m.px[0] / pixels_per_point, m.px[1] / pixels_per_point);
            (m.uav, centre.distance(at))
        })
        .filter(|&(_, d)| d <= PICK_RADIUS_PT)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(uav, _)| uav)
}

/// One vehicle: an arrow along `heading` (a disc without one), its number beside it (none for
/// the legend's key).
pub(super) fn draw_marker(
    painter: &egui::Painter,
    centre: egui::Pos2,
    heading: Option<egui::Vec2>,
    fill: egui::Color32,
    state: VehicleState,
    number: Option<usize>,
    selected: bool,
) {
    let outline = egui::Stroke::new(1.5, state_colour(state));
    let dark = egui::Stroke::new(3.5, egui::Color32::from_black_alpha(200));
    if selected {
        painter.circle_stroke(centre, ARROW_PT * 0.85, dark);
        painter.circle_stroke(centre, ARROW_PT * 0.85, egui::Stroke::new(2.5, fill));
    }
    match heading {
        Some(d) => {
            let side = d.rot90();
            let half = ARROW_PT / 2.0;
            let tip = centre + d * half;
            let left = centre - d * half + side * half * 0.9;
            let notch = centre - d * half * 0.65;
            let right = centre - d * half - side * half * 0.9;
            let points = vec![tip, left, notch, right];
            painter.add(egui::Shape::convex_polygon(
                vec![tip, left, notch],
                fill,
                egui::Stroke::NONE,
            ));
            painter.add(egui::Shape::convex_polygon(
                vec![tip, notch, right],
                fill,
                egui::Stroke::NONE,
            ));
            painter.add(egui::Shape::closed_line(points.clone(), dark));
            painter.add(egui::Shape::closed_line(points, outline));
        }
        None => {
            painter.circle(centre, ARROW_PT * 0.35, fill, dark);
            painter.circle_stroke(centre, ARROW_PT * 0.35, outline);
        }
    }
    if state == VehicleState::Lost {
        let r = ARROW_PT * 0.45;
        for (a, b) in [
            (egui::vec2(-r, -r), egui::vec2(r, r)),
            (egui::vec2(-r, r), egui::vec2(r, -r)),
        ] {
            painter.line_segment(
                [centre + a, centre + b],
                egui::Stroke::new(3.0, state_colour(state)),
            );
        }
    }
    let Some(number) = number else {
        return;
    };
    let label_at = centre + egui::vec2(ARROW_PT * 0.6, -ARROW_PT * 0.6);
    let galley = painter.layout_no_wrap(
        number.to_string(),
        egui::FontId::proportional(14.0),
        egui::Color32::WHITE,
    );
    let rect = egui::Rect::from_min_size(label_at, galley.size()).expand(2.0);
    painter.rect_filled(rect, 3.0, egui::Color32::from_black_alpha(170));
    painter.galley(label_at, galley, egui::Color32::WHITE);
}

#[cfg(test)]
mod tests {
    use super::*;
    use terrasweep_core::sim::sortie::Phase;

    #[test]
    fn each_uav_state_is_drawn_by_what_it_is_doing() {
        let mut s = terrasweep_core::scenario::Scenario::default();
        s.terrain.source = "flat".into();
        let mission = terrasweep_core::sim::mission::Mission::new(s, std::path::Path::new("."))
            .expect("a flat mission");
        let env = terrasweep_core::sim::Env::new(std::sync::Arc::new(mission));
        let mut uav = env.uavs()[0];
        uav.phase = Phase::Surveying;
        assert_eq!(VehicleState::of(&uav), VehicleState::Flying);
        uav.phase = Phase::Landing;
        assert_eq!(VehicleState::of(&uav), VehicleState::Returning);
        uav.phase = Phase::Swapping { until_step: 9 };
        assert_eq!(VehicleState::of(&uav), VehicleState::Landed);
        uav.phase = Phase::Surveying;
        uav.active = false;
        assert_eq!(VehicleState::of(&uav), VehicleState::Landed);
        uav.failed_at_s = Some(300.0);
        assert_eq!(VehicleState::of(&uav), VehicleState::Lost);
    }

    #[test]
    fn a_click_picks_the_nearest_marker_within_reach_and_none_beyond() {
        // The rule: a click picks the marker nearest to it if that lies within 14 points,
        // whatever the display's scale, and nothing where every marker is farther.
        let marker = |uav: usize, px: [f32; 2]| VehicleMarker {
            uav,
            px,
            state: VehicleState::Flying,
        };
        for ppp in [1.0f32, 2.0] {
            let markers = [
                marker(0, [100.0 * ppp, 100.0 * ppp]),
                marker(3, [120.0 * ppp, 100.0 * ppp]),
                marker(5, [400.0 * ppp, 300.0 * ppp]),
            ];
            let at = |x: f32, y: f32| egui::pos2(x, y);
            assert_eq!(picked(&markers, at(104.0, 101.0), ppp), Some(0), "{ppp}");
            assert_eq!(picked(&markers, at(113.0, 100.0), ppp), Some(3), "{ppp}");
            assert_eq!(picked(&markers, at(400.0, 313.0), ppp), Some(5), "{ppp}");
            assert_eq!(picked(&markers, at(400.0, 315.0), ppp), None, "{ppp}");
            assert_eq!(picked(&markers, at(250.0, 200.0), ppp), None, "{ppp}");
            assert_eq!(picked(&[], at(100.0, 100.0), ppp), None, "{ppp}");
        }
    }

    #[test]
    fn a_second_pick_of_the_same_uav_lets_it_go() {
        let mut s = SelectedUav::default();
        s.toggle(2);
        assert_eq!(s.0, Some(2));
        s.toggle(1);
        assert_eq!(s.0, Some(1));
        s.toggle(1);
        assert_eq!(s.0, None);
    }
}
