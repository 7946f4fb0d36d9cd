//! A mapping survey in the Mission panel: the camera (a built-in model or the scenario's
//! `[camera]`), the targets (GSD, front and side overlap), "Plan and fly" (planned in a
//! thread of its own, then flown from the start), and the plan's figures beside the flat
//! plan's. The heatmap switch is the View section's.

use crate::dialogs::current_scenario;
use crate::mission::{LiveMission, MissionCommand, RewardSettings, SurveyStart};
use bevy::prelude::*;
use bevy_egui::egui;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, TryRecvError};
use terrasweep_core::survey::camera::{Camera, CameraError};
use terrasweep_core::survey::targets;

/// The scenario's own camera, in the camera list.
const SCENARIO_CAMERA: &str = "the scenario's [camera]";

/// What the survey section edits, and a planning under way.
#[derive(Resource)]
pub struct SurveyForm {
    pub camera: String,
    pub gsd_cm: f64,
    pub front_overlap: f64,
    pub side_overlap: f64,
    /// The planning thread's answer, when it comes (behind a lock: a resource is shared).
    planning: Option<Mutex<Receiver<anyhow::Result<SurveyStart>>>>,
    /// The last planning's failure.
    pub failed: Option<String>,
}

impl Default for SurveyForm {
    fn default() -> Self {
        SurveyForm {
            camera: "mavic3e".into(),
            gsd_cm: targets::SUGGESTED_GSD_CM,
            front_overlap: targets::SUGGESTED_FRONT_OVERLAP,
            side_overlap: targets::SUGGESTED_SIDE_OVERLAP,
            planning: None,
            failed: None,
        }
    }
}

impl SurveyForm {
    pub fn busy(&self) -> bool {
        self.planning.is_some()
    }
}

/// The survey section, inside the Mission panel's.
pub fn survey_ui(
    ui: &mut egui::Ui,
    form: &mut SurveyForm,
    mission: &LiveMission,
    rewards: &RewardSettings,
) {
    ui.separator();
    ui.label("Mapping survey");
    let scenario = current_scenario(mission, rewards);
    egui::ComboBox::from_label("camera")
        .selected_text(form.camera.clone())
        .show_ui(ui, |ui| {
            for name in Camera::built_in_names() {
                ui.selectable_value(&mut form.camera, name.to_string(), name);
            }
            if scenario.camera.is_some() {
                ui.selectable_value(
                    &mut form.camera,
                    SCENARIO_CAMERA.to_string(),
                    SCENARIO_CAMERA,
                );
            }
        });
    ui.horizontal(|ui| {
        ui.add(
            egui::DragValue::new(&mut form.gsd_cm)
                .range(0.1..=20.0)
                .speed(0.05)
                .suffix(" cm GSD"),
        );
        ui.add(
            egui::DragValue::new(&mut form.front_overlap)
                .range(0.0..=0.95)
                .speed(0.01)
                .prefix("front "),
        );
        ui.add(
            egui::DragValue::new(&mut form.side_overlap)
                .range(0.0..=0.95)
                .speed(0.01)
                .prefix("side "),
        );
    });
    let has_area = !scenario.area.file.trim().is_empty();
    let plan = ui
        .add_enabled(
            has_area && !form.busy(),
            egui::Button::new("Plan and fly the survey"),
        )
        .on_disabled_hover_text("a survey needs an area: open or draw one above");
    if plan.clicked() {
        start_planning(form, scenario, mission);
    }
    if form.busy() {
        ui.label("planning the survey and checking it on the ground…");
    }
    if let Some(e) = &form.failed {
        ui.colored_label(egui::Color32::from_rgb(220, 60, 60), e);
    }
    let Some(s) = mission.survey() else {
        return;
    };
    let r = &s.start.report;
    let t = &r.targets;
    ui.label(format!(
        "{}: {} cm at {:.1} m above the ground ({:.1}-{:.1} m), {:.0} % front, {:.0} % side",
        s.start.camera.name,
        t.gsd_cm,
        r.figures.height_agl_m,
        t.height_window_m[0],
        t.height_window_m[1],
        100.0 * t.front_overlap,
        100.0 * t.side_overlap
    ));
    egui::Grid::new("survey-figures")
        .num_columns(3)
        .striped(true)
        .show(ui, |ui| {
            ui.label("");
            ui.label("on the terrain");
            ui.label("flat");
            ui.end_row();
            let row = |ui: &mut egui::Ui, label: &str, a: String, b: String| {
                ui.label(label);
                ui.label(a);
                ui.label(b);
                ui.end_row();
            };
            let (a, b) = (&r.figures, &r.flat);
            row(ui, "photos", a.images.to_string(), b.images.to_string());
            row(
                ui,
                &format!("area meeting targets (>= {})", t.min_photos),
                format!("{:.1} %", 100.0 * a.area_meeting_targets),
                format!("{:.1} %", 100.0 * b.area_meeting_targets),
            );
            row(
                ui,
                "photos per cell, p5",
                format!("{:.0}", a.overlap_count.p5),
                format!("{:.0}", b.overlap_count.p5),
            );
            row(
                ui,
                "best GSD, median",
                format!("{:.2} cm", a.gsd_cm.p50),
                format!("{:.2} cm", b.gsd_cm.p50),
            );
            row(
                ui,
                "waypoints",
                a.waypoints.to_string(),
                b.waypoints.to_string(),
            );
        });
    ui.label(format!(
        "taken so far: {} of {} photos",
        s.pilot.photos().len(),
        r.figures.images
    ));
    ui.label(format!(
        "heatmaps (View): photos per cell red under {}, purple {} to yellow {} or more; best \
         GSD purple {:.2} to yellow {:.2} cm, red coarser",
        t.min_photos,
        t.min_photos,
        3 * t.min_photos,
        0.5 * t.gsd_cm,
        t.max_gsd_cm
    ));
}

/// The camera the form names: the command line's rule (`Camera::chosen`: a named camera,
/// else the scenario's `[camera]`), in the form's words where the scenario has none.
fn form_camera(
    choice: &str,
    scenario: &terrasweep_core::scenario::Scenario,
) -> anyhow::Result<Camera> {
    let named = (choice != SCENARIO_CAMERA).then_some(choice);
    Camera::chosen(named, scenario.camera.as_ref()).map_err(|e| match e {
        CameraError::Missing => anyhow::anyhow!("the scenario has no [camera]"),
        e => anyhow::Error::from(e),
    })
}

/// Plans in a thread of its own (seconds to a minute), over the mission's scenario as it is.
fn start_planning(
    form: &mut SurveyForm,
    scenario: terrasweep_core::scenario::Scenario,
    mission: &LiveMission,
) {
    let camera = form_camera(&form.camera, &scenario);
    let camera = match camera {
        Ok(c) => c,
        Err(e) => {
            form.failed = Some(e.to_string());
            return;
        }
    };
    let base_dir = mission.env.mission().base_dir.clone();
    let (gsd, front, side) = (form.gsd_cm, form.front_overlap, form.side_overlap);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(SurveyStart::plan(
            scenario, &base_dir, camera, gsd, front, side,
        ));
    });
    form.planning = Some(Mutex::new(rx));
    form.failed = None;
}

/// A planning done: its survey flown, or its failure shown.
pub fn poll_survey_planning(
    mut form: ResMut<SurveyForm>,
    mut commands: MessageWriter<MissionCommand>,
) {
    let answer = match &form.planning {
        None => return,
        Some(rx) => match rx.lock() {
            Ok(rx) => rx.try_recv(),
            Err(_) => Err(TryRecvError::Disconnected),
        },
    };
    match answer {
        Err(TryRecvError::Empty) => {}
        Err(TryRecvError::Disconnected) => {
            form.planning = None;
            form.failed = Some("the survey's planning stopped without a result".into());
        }
        Ok(result) => {
            form.planning = None;
            match result {
                Ok(start) => {
                    commands.write(MissionCommand::Survey(Box::new(start)));
                }
                Err(e) => form.failed = Some(format!("{e:#}")),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use terrasweep_core::scenario::Scenario;

    #[test]
    fn the_form_chooses_its_camera_by_the_command_lines_rule() {
        // A built-in name is that camera; the scenario's [camera] is asked for by its entry
        // and, where the scenario has none, the form says so in its own words.
        let plain = Scenario::default();
        let named = form_camera("mavic3e", &plain).unwrap();
        assert_eq!(named, Camera::named("mavic3e").unwrap());
        let err = form_camera(SCENARIO_CAMERA, &plain)
            .unwrap_err()
            .to_string();
        assert_eq!(err, "the scenario has no [camera]");
        assert!(form_camera("no-such-camera", &plain).is_err());
    }
}
