//! Mapping surveys (issue 29; beyond the paper): a camera, a GSD and front and side overlaps
//! that hold on the actual ground, for the whole fleet. One module per step:
//!
//! - [`camera`]: the camera's figures (a `[camera]` section, a file, built-in models) and
//!   the flat-ground formulas; [`pose`]: a photo's place and attitude, its rays, the image
//!   point of a place, the GSD on sloped ground, its footprint cast onto the DEM;
//! - [`targets`]: GSD, overlaps and height tolerance, and the height and spacings they ask;
//! - [`lines`]: the lines' bearing and layout, spacings from the real footprint, the passes
//!   between the no-fly zones; [`profile`]: heights along a path under the vertical speed
//!   limit, and the waypoints that keep them;
//! - [`route`]: a UAV's timed route (transits, turns, passes, photos) cut into sorties by
//!   its battery; [`fleet`]: the passes split over the fleet, and shared again after a loss;
//! - [`verify`]: every planned photo projected onto the DEM, per cell of the area the photos
//!   that see it and the best GSD, and where the plan falls short;
//! - [`fly`]: the simulator flying the plan, photos taken at their places;
//! - [`report`] and [`output`]: `report.json` and the files an operator flies and checks.
//!
//! [`plan`] runs the planning steps for one style (on the terrain, or the flat way the usual
//! tools plan); `verify::verify` checks a plan; `fly::fly` flies one.

pub mod camera;
pub mod fleet;
pub mod fly;
pub mod lines;
pub mod output;
pub mod pose;
pub mod profile;
pub mod report;
pub mod route;
pub mod targets;
pub mod verify;

use crate::area::{self, AreaError, SurveyArea};
use crate::geometry::Point2;
use crate::scenario::{FlightBand, Scenario};
use crate::sim::{Env, Mission, MissionError};
use crate::survey::camera::Camera;
use crate::survey::lines::{Layout, Style};
use crate::survey::route::UavRoute;
use crate::survey::targets::{HeightWindow, Targets};
use crate::terrain::{TaskTerrain, TerrainError};
use std::path::Path;
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum SurveyError {
    #[error(transparent)]
    Camera(#[from] camera::CameraError),
    #[error("{0}")]
    Target(String),
    #[error(transparent)]
    Mission(#[from] MissionError),
    #[error("{0}")]
    Plan(String),
    #[error("cannot write {path}: {source}")]
    Write {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Terrain(#[from] TerrainError),
}

/// What every planning step reads: the terrain, the area and zones, the camera and targets,
/// the heights allowed and the speeds.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    pub terrain: &'a TaskTerrain,
    pub area: &'a SurveyArea,
    pub camera: &'a Camera,
    pub targets: Targets,
    pub window: HeightWindow,
    pub band: FlightBand,
    /// The horizontal speed flown on the lines (`[flight] max_speed_horizontal_mps`).
    pub cruise_mps: f64,
    pub vertical_mps: f64,
    /// `[survey] line_bearing_deg`.
    pub line_bearing_deg: Option<f64>,
}

impl<'a> Context<'a> {
    pub fn new(mission: &'a Mission, camera: &'a Camera, targets: Targets) -> Context<'a> {
        let s = &mission.scenario;
        let band = s.flight.band();
        Context {
            terrain: &mission.terrain,
            area: &mission.area,
            camera,
            targets,
            window: targets.window(camera, band),
            band,
            cruise_mps: s.flight.max_speed_horizontal_mps,
            vertical_mps: s.flight.max_speed_vertical_mps,
            line_bearing_deg: s.survey.line_bearing_deg,
        }
    }
}

/// A survey planned one way: its lines and passes, and every UAV's route.
#[derive(Debug, Clone)]
pub struct SurveyPlan {
    pub style: Style,
    pub layout: Layout,
    pub routes: Vec<UavRoute>,
    /// How the fleet's split was found (the equal-time cuts beside the searched ones).
    pub split: fleet::SplitReport,
}

impl SurveyPlan {
    /// Every planned photo, UAV by UAV, sortie by sortie.
    pub fn photo_count(&self) -> usize {
        self.routes
            .iter()
            .flat_map(|r| &r.sorties)
            .map(|s| s.photos.len())
            .sum()
    }
}

/// The mission a survey flies: the scenario's, over the square about the area grown so the
/// lines and their footprints beyond the area's edges (a footprint and a half) lie in it,
/// with the clock long enough for the survey and no early end on coverage.
pub fn mission_for(
    mut scenario: Scenario,
    base_dir: &Path,
    camera: &Camera,
    gsd_cm: f64,
) -> Result<Mission, SurveyError> {
    scenario.validate().map_err(MissionError::from)?;
    let spec = scenario.terrain_spec().map_err(MissionError::from)?;
    let a = &scenario.area;
    let area_file = (!a.file.trim().is_empty()).then(|| base_dir.join(&a.file));
    let zone_files: Vec<_> = a.no_fly.iter().map(|f| base_dir.join(f)).collect();
    let Some(area_file) = area_file else {
        return Err(SurveyError::Plan(
            "a survey needs an area: give --area FILE (a KML, GeoJSON or .plan polygon)".into(),
        ));
    };
    let (polygons, _) = area::read(Some(&area_file), &zone_files).map_err(MissionError::from)?;
    let height_m = camera.height_for_gsd_m(gsd_cm).clamp(1.0, 2000.0);
    let [across, along] = camera.footprint_m(height_m);
    let margin = scenario.area.no_fly_margin_m.max(1.5 * across.max(along));
    // The takeoff sites, and the last pad of a site every UAV shares (pads in a row eastwards,
    // `sim::sortie::pads`): the task space holds them all.
    let mut sites: Vec<Point2> = scenario.fleet.takeoff.iter().map(|&ll| ll.into()).collect();
    if let [site] = sites[..] {
        let spacing_m = scenario.reward.safety_distance_m.max(1.0);
        let east_m = spacing_m * scenario.fleet.uavs.saturating_sub(1) as f64;
        let frame = crate::terrain::Georef::new(crate::terrain::crs::Crs::wgs84(), site, 0.0);
        sites.push(frame.lonlat_from_local(Point2::new(east_m, 0.0)));
    }
    let (centre, side) = area::locate(&polygons, &sites, scenario.detection.plot_size_m, margin)
        .map_err(MissionError::from)?;
    scenario.terrain.size_m = side;
    // Long enough for any survey the fleet can fly; coverage of the DPs never ends it (the
    // plan does).
    scenario.time.end_s = 1e6 - (1e6 % scenario.time.step_s);
    scenario.detection.coverage_threshold = 1.0;
    scenario.validate().map_err(MissionError::from)?;
    let terrain = TaskTerrain::load_centred(&spec, centre, side, base_dir).map_err(|e| {
        MissionError::from(AreaError::Invalid {
            path: area_file.clone(),
            message: format!(
                "the survey's {:.1} km task space (lon {:.5}, lat {:.5}) cannot be cut from the \
                 terrain: {e}",
                side / 1000.0,
                centre.x,
                centre.y
            ),
        })
    })?;
    Ok(Mission::with_terrain(
        scenario,
        Arc::new(terrain),
        base_dir,
    )?)
}

/// The flat way's altitude: the target height above the ground at the first UAV's takeoff
/// (its start, without takeoff sites), as the usual tools fly by default.
pub fn flat_altitude_m(mission: &Arc<Mission>, window: &HeightWindow) -> f64 {
    let env = Env::new(mission.clone());
    let p = env.uavs()[0].position_m;
    mission.terrain.elevation_m(p.x, p.y) + window.target_m
}

/// Plans the survey of `style` on `mission`: the lines (their bearing chosen once for both
/// styles by `bearing_deg`), the passes, the fleet's routes and sorties.
pub fn plan(
    mission: &Arc<Mission>,
    camera: &Camera,
    targets: Targets,
    bearing_deg: f64,
    style: Style,
) -> SurveyPlan {
    let ctx = Context::new(mission, camera, targets);
    let layout = lines::lay_out(&ctx, bearing_deg, style);
    let altitude = match style {
        Style::Flat { altitude_m } => Some(altitude_m),
        Style::Terrain => None,
    };
    let (routes, split) = fleet::assign(mission, &ctx, &layout.passes, altitude);
    SurveyPlan {
        style,
        layout,
        routes,
        split,
    }
}

/// A survey planned both ways, checked, and the chosen plan flown.
pub struct Outcome {
    pub mission: Arc<Mission>,
    pub camera: Camera,
    pub targets: Targets,
    /// The plan following the terrain (none with `flat_only`).
    pub terrain: Option<(SurveyPlan, verify::Verification)>,
    pub flat: (SurveyPlan, verify::Verification),
    /// The terrain plan's flight in the simulator.
    pub flight: Option<fly::Flight>,
    pub report: report::Report,
}

impl Outcome {
    /// The plan exported, its verification, and its flight.
    pub fn chosen(&self) -> (&SurveyPlan, &verify::Verification, Option<&fly::Flight>) {
        match &self.terrain {
            Some((p, v)) => (p, v, self.flight.as_ref()),
            None => (&self.flat.0, &self.flat.1, None),
        }
    }
}

/// A sortie from the pad, not a UAV's last, must take at least this many photos.
const MIN_SORTIE_PHOTOS: usize = 5;

/// A plan whose batteries reach hardly anything from the pad (a sortie that flies out,
/// takes a photo or two and flies home) is refused: the area lies too far from the takeoff
/// for the battery, and flying it would take hundreds of sorties.
fn check_sorties(mission: &Mission, plan: &SurveyPlan) -> Result<(), SurveyError> {
    for r in &plan.routes {
        let n = r.sorties.len();
        for (k, s) in r.sorties.iter().enumerate().take(n.saturating_sub(1)) {
            if s.pad_m.is_some() && s.photos.len() < MIN_SORTIE_PHOTOS {
                return Err(SurveyError::Plan(format!(
                    "UAV {}'s sortie {} reaches only {} photos of its share before its battery \
                     needs the way home ([energy] battery_j = {} J, [fleet] battery_reserve = \
                     {}): its part of the area lies too far from the takeoff for the battery; \
                     give a takeoff site nearer the area, more UAVs or a larger battery",
                    r.uav,
                    k + 1,
                    s.photos.len(),
                    mission.scenario.energy.battery_j,
                    mission.scenario.fleet.battery_reserve
                )));
            }
        }
    }
    Ok(())
}

/// Plans `mission`'s survey on the terrain (unless `flat_only`) and the flat way, verifies
/// both on the area's cells, and flies the terrain plan in the simulator.
pub fn survey(
    mission: Arc<Mission>,
    camera: Camera,
    targets: Targets,
    flat_only: bool,
) -> Result<Outcome, SurveyError> {
    let s = &mission.scenario;
    targets.check_interval(&camera, s.flight.max_speed_horizontal_mps)?;
    let clearance_m = s.detection.occlusion_clearance_m;
    let ctx = Context::new(&mission, &camera, targets);
    let window = ctx.window;
    let started = std::time::Instant::now();
    let bearing = lines::choose_bearing(&ctx);
    let flat_style = Style::Flat {
        altitude_m: flat_altitude_m(&mission, &window),
    };
    let flat_plan = plan(&mission, &camera, targets, bearing, flat_style);
    let terrain_plan =
        (!flat_only).then(|| plan(&mission, &camera, targets, bearing, Style::Terrain));
    if let Some(p) = &terrain_plan {
        check_sorties(&mission, p)?;
    }
    let plan_s = started.elapsed().as_secs_f64();
    let started = std::time::Instant::now();
    let grid = verify::CellGrid::new(&mission.terrain, &mission.area, s.survey.cell_size_m)?;
    let check = |p: &SurveyPlan| {
        let poses: Vec<pose::Pose> = p
            .routes
            .iter()
            .flat_map(|r| &r.sorties)
            .flat_map(|s| &s.photos)
            .map(|ph| ph.pose)
            .collect();
        verify::verify(
            grid.clone(),
            &mission.terrain,
            &mission.area,
            &camera,
            &targets,
            &poses,
            clearance_m,
        )
    };
    let flat_check = check(&flat_plan);
    let terrain = terrain_plan.map(|p| {
        let v = check(&p);
        (p, v)
    });
    let verify_s = started.elapsed().as_secs_f64();
    let started = std::time::Instant::now();
    let flight = terrain
        .as_ref()
        .map(|(p, _)| fly::fly(&mission, &camera, targets, p));
    let fly_s = started.elapsed().as_secs_f64();
    let planned_s = |p: &SurveyPlan| route::makespan_s(&p.routes, s);
    let flat_report = report::plan_report(
        &flat_plan,
        &flat_check,
        None,
        &mission.terrain,
        &window,
        planned_s(&flat_plan),
    );
    let figures = match &terrain {
        Some((p, v)) => report::plan_report(
            p,
            v,
            flight.as_ref(),
            &mission.terrain,
            &window,
            planned_s(p),
        ),
        None => flat_report.clone(),
    };
    let chosen_check = terrain.as_ref().map_or(&flat_check, |(_, v)| v);
    let report = report::Report {
        plan: if terrain.is_some() { "terrain" } else { "flat" },
        figures,
        flat: flat_report,
        camera: camera.section(),
        targets: report::targets_report(&targets, &window),
        ground: report::ground_report(&mission.terrain, chosen_check),
        cell_size_m: s.survey.cell_size_m,
        uavs: s.fleet.uavs,
        seed: s.fleet.seed,
        photos_taken: flight.as_ref().map_or(0, |f| f.photos.len()),
        nofly_violations_s: flight.as_ref().map_or(0.0, |f| f.nofly_violations_s),
        timings_s: report::Timings {
            plan_s,
            verify_s,
            fly_s,
        },
    };
    Ok(Outcome {
        mission,
        camera,
        targets,
        terrain,
        flat: (flat_plan, flat_check),
        flight,
        report,
    })
}
