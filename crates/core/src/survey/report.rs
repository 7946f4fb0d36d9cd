//! `report.json`: a survey's figures, the terrain-following plan's and the flat plan's side by
//! side. The keys `images`, `completion_time_s`, `sorties`, `height_agl_m`, `gsd_cm` and
//! `overlap_count` (each `{min, p5, p50, max}` over the area's cells), `area_meeting_targets`
//! and `flat` (the same for the flat plan) are the interface; the rest say how the
//! plan got there and where it falls short.

use crate::geometry::Point2;
use crate::scenario::CameraSection;
use crate::survey::SurveyPlan;
use crate::survey::fly::Flight;
use crate::survey::lines::Style;
use crate::survey::targets::{HeightWindow, Targets};
use crate::survey::verify::{Shortfall, Summary, Verification};
use crate::terrain::TaskTerrain;
use serde::Serialize;

/// One plan's figures.
#[derive(Debug, Clone, Serialize)]
pub struct PlanReport {
    /// Photos planned (and, for the plan flown, taken).
    pub images: usize,
    /// From the first takeoff to the last landing.
    pub completion_time_s: Option<f64>,
    /// Whether the completion time and sorties are the simulator's flight (the plan
    /// exported), or the plan's own timing (the flat plan beside it: its one altitude leaves
    /// the flight band, which the simulator keeps, wherever the ground rises or falls).
    pub flown: bool,
    /// Flights per UAV.
    pub sorties: Vec<u32>,
    /// The height above the ground the GSD asks for.
    pub height_agl_m: f64,
    /// Best GSD per cell, over the cells seen at all.
    pub gsd_cm: Summary,
    /// Photos that see each cell.
    pub overlap_count: Summary,
    /// The share of the area's cells seen by at least `targets.min_photos` photos with a
    /// best GSD at most `targets.max_gsd_cm`.
    pub area_meeting_targets: f64,
    pub cells: usize,
    pub unseen_cells: usize,
    pub line_bearing_deg: f64,
    pub lines: usize,
    pub passes: usize,
    /// Waypoints in all its routes (transits and turns too), after thinning.
    pub waypoints: usize,
    /// Points its heights were worked out on along the passes, before thinning.
    pub dense_points: usize,
    /// Each photo's height above the ground straight below the camera.
    pub photo_height_agl_m: Summary,
    pub photos_outside_height_tolerance: usize,
    /// Photos whose camera would be under the ground (a flat plan over rising ground).
    pub photos_below_ground: usize,
    /// The fastest climb or descent: of a step flown, or of a leg planned.
    pub max_vertical_speed_mps: f64,
    pub shortfalls: Vec<Shortfall>,
    /// How the fleet's split was found: the equal-time cuts' planned makespan beside the
    /// searched cuts' (`planner::fleet_split`); the plan flies the quicker.
    pub split: crate::survey::fleet::SplitReport,
}

#[derive(Debug, Clone, Serialize)]
pub struct TargetsReport {
    pub gsd_cm: f64,
    pub front_overlap: f64,
    pub side_overlap: f64,
    pub height_tolerance: f64,
    /// The heights above the ground a line may fly at (the tolerance inside the band).
    pub height_window_m: [f64; 2],
    pub min_photos: u32,
    pub max_gsd_cm: f64,
}

/// The ground under the area's cells.
#[derive(Debug, Clone, Serialize)]
pub struct GroundReport {
    pub terrain: String,
    pub relief_m: f64,
    pub max_slope_deg: f64,
    /// The share of the area's cells on slopes of 20 degrees and more.
    pub share_over_20_deg: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The plan exported and flown: `terrain` (following the DEM) or `flat` (`--flat`).
    pub plan: &'static str,
    #[serde(flatten)]
    pub figures: PlanReport,
    pub flat: PlanReport,
    pub camera: CameraSection,
    pub targets: TargetsReport,
    pub ground: GroundReport,
    pub cell_size_m: f64,
    pub uavs: usize,
    pub seed: u64,
    /// Photos the simulated flight took (the plan's, where nothing went wrong).
    pub photos_taken: usize,
    pub nofly_violations_s: f64,
    /// Wall-clock seconds of each step, on the machine that ran it.
    pub timings_s: Timings,
}

#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timings {
    pub plan_s: f64,
    pub verify_s: f64,
    pub fly_s: f64,
}

/// A plan's figures from its verification and, for the plan flown, its flight.
pub fn plan_report(
    plan: &SurveyPlan,
    verification: &Verification,
    flight: Option<&Flight>,
    terrain: &TaskTerrain,
    window: &HeightWindow,
    planned_s: f64,
) -> PlanReport {
    let photos: Vec<Point2Z> = match flight {
        Some(f) => f.photos.iter().map(|p| p.pose.position_m.into()).collect(),
        None => plan
            .routes
            .iter()
            .flat_map(|r| &r.sorties)
            .flat_map(|s| &s.photos)
            .map(|p| p.pose.position_m.into())
            .collect(),
    };
    let agl: Vec<f64> = photos
        .iter()
        .map(|p| p.z - terrain.elevation_m(p.xy.x, p.xy.y))
        .collect();
    let outside = agl
        .iter()
        .filter(|&&h| h < window.min_m - 1e-6 || h > window.max_m + 1e-6)
        .count();
    let below = agl.iter().filter(|&&h| h <= 0.0).count();
    let planned_vz = plan
        .routes
        .iter()
        .flat_map(|r| &r.sorties)
        .flat_map(|s| s.points.windows(2))
        .map(|w| {
            let dt = w[1].time_s - w[0].time_s;
            if dt > 0.0 {
                (w[1].position_m.z - w[0].position_m.z).abs() / dt
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max);
    let empty = Summary {
        min: 0.0,
        p5: 0.0,
        p50: 0.0,
        max: 0.0,
    };
    PlanReport {
        images: plan.photo_count(),
        completion_time_s: match flight {
            Some(f) => f.completion_time_s,
            None => Some(planned_s),
        },
        flown: flight.is_some(),
        sorties: match flight {
            Some(f) => f.sorties.clone(),
            None => plan.routes.iter().map(|r| r.sorties.len() as u32).collect(),
        },
        height_agl_m: window.target_m,
        gsd_cm: verification.gsd_cm,
        overlap_count: verification.overlap_count,
        area_meeting_targets: verification.area_meeting_targets,
        cells: verification.cells,
        unseen_cells: verification.unseen_cells,
        line_bearing_deg: plan.layout.frame.bearing_deg,
        lines: plan.layout.lines,
        passes: plan.layout.passes.len(),
        waypoints: plan.routes.iter().map(|r| r.waypoint_count()).sum(),
        dense_points: plan.layout.dense_points,
        photo_height_agl_m: Summary::of(agl.iter().copied()).unwrap_or(empty),
        photos_outside_height_tolerance: outside,
        photos_below_ground: below,
        max_vertical_speed_mps: match flight {
            Some(f) => f.max_vertical_speed_mps,
            None => planned_vz,
        },
        shortfalls: verification.shortfalls.clone(),
        split: plan.split,
    }
}

/// A position split into its horizontal place and height.
struct Point2Z {
    xy: Point2,
    z: f64,
}

impl From<crate::geometry::Point3> for Point2Z {
    fn from(p: crate::geometry::Point3) -> Point2Z {
        Point2Z { xy: p.xy(), z: p.z }
    }
}

pub fn targets_report(targets: &Targets, window: &HeightWindow) -> TargetsReport {
    TargetsReport {
        gsd_cm: targets.gsd_cm,
        front_overlap: targets.front_overlap,
        side_overlap: targets.side_overlap,
        height_tolerance: targets.height_tolerance,
        height_window_m: [window.min_m, window.max_m],
        min_photos: targets.min_photos(),
        max_gsd_cm: targets.max_gsd_cm(),
    }
}

/// Relief and slopes under the area's cells.
pub fn ground_report(terrain: &TaskTerrain, verification: &Verification) -> GroundReport {
    let g = &verification.grid;
    let (mut lo, mut hi, mut steepest, mut steep, mut n) =
        (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, 0usize, 0usize);
    for c in (0..g.len()).filter(|&c| g.is_surveyed(c)) {
        let p = g.centre_m(c);
        let z = terrain.elevation_m(p.x, p.y);
        lo = lo.min(z);
        hi = hi.max(z);
        let grad = terrain.heightfield.gradient(p.x, p.y);
        let slope = grad.norm().atan().to_degrees();
        steepest = steepest.max(slope);
        steep += (slope >= 20.0) as usize;
        n += 1;
    }
    GroundReport {
        terrain: terrain.name.clone(),
        relief_m: if n > 0 { hi - lo } else { 0.0 },
        max_slope_deg: steepest,
        share_over_20_deg: steep as f64 / n.max(1) as f64,
    }
}

/// Which style a plan is.
pub fn style_name(style: Style) -> &'static str {
    match style {
        Style::Terrain => "terrain",
        Style::Flat { .. } => "flat",
    }
}
