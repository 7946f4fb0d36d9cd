//! Files: open a DEM and pick a task space on it, open and save scenarios, open a trained
//! policy to fly, choose a training's folder, export the mission.
//! Dialogs (rfd) and loading run as background tasks, so a frame never waits on them; a bad file
//! shows an error and changes nothing.

use crate::mission::{LiveMission, MissionCommand, RewardSettings};
use bevy::prelude::*;
use bevy::tasks::{AsyncComputeTaskPool, Task, block_on, poll_once};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use terrasweep_core::export::{self, ExportFormat, MissionOutline};
use terrasweep_core::formats::LonLatPolygon;
use terrasweep_core::geometry::Point2;
use terrasweep_core::planner::PilotChoice;
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::{Mission, MissionError};
use terrasweep_core::terrain::raster::Raster;
use terrasweep_core::terrain::{self, TaskTerrain, TerrainSpec, read_dem};
use terrasweep_core::trajectory::Trajectory;

pub struct DialogsPlugin;

impl Plugin for DialogsPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Files>().add_systems(
            Update,
            poll_tasks.in_set(crate::mission::MissionSet::Commands),
        );
    }
}

/// What a background task finished with.
enum Outcome {
    /// A file chosen in a dialog, and what to do with it.
    Picked(Option<PathBuf>, Purpose),
    /// A DEM read for the tile picker.
    Dem(PathBuf, Arc<Raster>),
    /// A mission ready to fly.
    Mission(Arc<Mission>),
    /// A trained policy, loaded, to fly.
    Policy(PilotChoice),
    /// Something written; the message says what.
    Done(String),
    Failed(String),
}

#[derive(Debug, Clone)]
enum Purpose {
    OpenDem,
    OpenScenario,
    SaveScenario(Box<Scenario>),
    Export(ExportFormat, Box<(Trajectory, MissionOutline)>),
    /// A folder `terrasweep train` (or the Training panel) wrote.
    OpenPolicy,
    /// The Training panel's output folder.
    TrainingFolder,
    /// A survey area for the scenario flown (with the folder its relative paths resolve
    /// against).
    OpenArea(Box<(Scenario, PathBuf)>),
    /// No-fly zones to add to the scenario flown.
    OpenNoFly(Box<(Scenario, PathBuf)>),
    /// Where to save a drawn polygon (GeoJSON), the mission then flown with it as its area
    /// (true) or as one more no-fly zone.
    SaveDrawing(Box<(Scenario, PathBuf, LonLatPolygon, bool)>),
}

/// A DEM waiting for the user to pick a task space on it.
#[derive(Debug, Clone)]
pub struct TilePicker {
    pub path: PathBuf,
    pub raster: Arc<Raster>,
    /// Chosen centre, fractional (col, row) of the raster.
    pub centre: [f64; 2],
}

impl TilePicker {
    /// The chosen centre in the raster's CRS.
    pub fn centre_crs(&self) -> Point2 {
        self.raster.transform.xy(self.centre[0], self.centre[1])
    }

    /// The task space's corners (south-west, south-east, north-east, north-west) as fractional
    /// (col, row) of the raster; None where the DEM's CRS cannot project them.
    pub fn outline_posts(&self, size_m: f64) -> Option<[[f64; 2]; 4]> {
        let corners =
            terrain::task_space_corners_crs(&self.raster.crs, self.centre_crs(), size_m).ok()?;
        Some(corners.map(|xy| self.raster.transform.col_row(xy).into()))
    }
}

/// The file state the UI shows and drives.
#[derive(Resource, Default)]
pub struct Files {
    tasks: Vec<Task<Outcome>>,
    pub picker: Option<TilePicker>,
    /// A path typed in by hand, for machines without a file dialog.
    pub typed_path: String,
    /// A policy folder typed in by hand.
    pub typed_policy: String,
    /// A folder chosen for the Training panel, until it takes it.
    pub training_folder: Option<PathBuf>,
    pub error: Option<String>,
    pub info: Option<String>,
}

impl Files {
    pub fn busy(&self) -> bool {
        !self.tasks.is_empty()
    }

    fn spawn(&mut self, work: impl Future<Output = Outcome> + Send + 'static) {
        self.tasks.push(AsyncComputeTaskPool::get().spawn(work));
    }

    fn pick(&mut self, purpose: Purpose) {
        let dialog = rfd::AsyncFileDialog::new();
        let dialog = match &purpose {
            Purpose::OpenDem => dialog
                .set_title("Open a DEM")
                .add_filter("DEM", &["tif", "tiff", "hgt", "zip", "gz", "asc"]),
            Purpose::OpenScenario => dialog
                .set_title("Open a scenario")
                .add_filter("Scenario", &["toml"]),
            Purpose::SaveScenario(s) => dialog
                .set_title("Save the scenario")
                .add_filter("Scenario", &["toml"])
                .set_file_name(format!("{}.toml", s.name)),
            Purpose::Export(ExportFormat::Qgc, _) => dialog
                .set_title("Export for QGroundControl")
                .add_filter("QGroundControl plan", &["plan"])
                .set_file_name("mission.plan"),
            Purpose::Export(ExportFormat::Kml, _) => dialog
                .set_title("Export as KML")
                .add_filter("KML", &["kml"])
                .set_file_name("mission.kml"),
            Purpose::OpenArea(_) => dialog
                .set_title("Open a survey area")
                .add_filter("Polygons", &["kml", "geojson", "json", "plan"]),
            Purpose::OpenNoFly(_) => dialog
                .set_title("Add no-fly zones")
                .add_filter("Polygons", &["kml", "geojson", "json", "plan"]),
            Purpose::SaveDrawing(d) => dialog
                .set_title(if d.3 {
                    "Save the survey area"
                } else {
                    "Save the no-fly zone"
                })
                .add_filter("GeoJSON", &["geojson"])
                .set_file_name(if d.3 {
                    "area.geojson"
                } else {
                    "no-fly.geojson"
                }),
            Purpose::OpenPolicy => dialog.set_title("Open a trained policy (its folder)"),
            Purpose::TrainingFolder => dialog.set_title("The training's folder"),
        };
        let opening = matches!(
            purpose,
            Purpose::OpenDem | Purpose::OpenScenario | Purpose::OpenArea(_) | Purpose::OpenNoFly(_)
        );
        let folder = matches!(purpose, Purpose::OpenPolicy | Purpose::TrainingFolder);
        self.spawn(async move {
            let file = if folder {
                dialog.pick_folder().await
            } else if opening {
                dialog.pick_file().await
            } else {
                dialog.save_file().await
            };
            Outcome::Picked(file.map(|f| f.path().to_path_buf()), purpose)
        });
    }

    pub fn open_dem_dialog(&mut self) {
        self.pick(Purpose::OpenDem);
    }

    pub fn open_scenario_dialog(&mut self) {
        self.pick(Purpose::OpenScenario);
    }

    pub fn save_scenario_dialog(&mut self, scenario: Scenario) {
        self.pick(Purpose::SaveScenario(Box::new(scenario)));
    }

    /// Picks where to export the flight, with the mission's area and zones as its geofence.
    pub fn export_dialog(
        &mut self,
        format: ExportFormat,
        trajectory: Trajectory,
        mission: &Mission,
    ) {
        let outline = MissionOutline {
            area: mission.area.area_lonlat(),
            no_fly: mission.area.no_fly_lonlat(),
        };
        self.pick(Purpose::Export(format, Box::new((trajectory, outline))));
    }

    /// Picks a survey area (KML, GeoJSON or .plan) for the mission flown; it is then flown
    /// over the task space about that area.
    pub fn open_area_dialog(&mut self, scenario: Scenario, mission: &Mission) {
        self.pick(Purpose::OpenArea(Box::new((
            scenario,
            mission.base_dir.clone(),
        ))));
    }

    /// Picks a file of no-fly zones to add to the mission flown.
    pub fn open_no_fly_dialog(&mut self, scenario: Scenario, mission: &Mission) {
        self.pick(Purpose::OpenNoFly(Box::new((
            scenario,
            mission.base_dir.clone(),
        ))));
    }

    /// Saves a polygon drawn on the terrain (local metres) as GeoJSON where the operator picks,
    /// and flies the mission with it: as its area, or as one more no-fly zone.
    pub fn save_drawing_dialog(
        &mut self,
        scenario: Scenario,
        mission: &Mission,
        vertices_m: &[Point2],
        as_area: bool,
    ) {
        let georef = match mission.terrain.georef_for("drawn areas and zones") {
            Ok(g) => g,
            Err(e) => return self.error = Some(e.to_string()),
        };
        let polygon = lonlat_polygon(georef, vertices_m);
        self.pick(Purpose::SaveDrawing(Box::new((
            scenario,
            mission.base_dir.clone(),
            polygon,
            as_area,
        ))));
    }

    /// Writes a drawn polygon as GeoJSON at `path` (atomically) and flies the scenario with it
    /// as its area or one more no-fly zone; a file that cannot be written is an error shown,
    /// and the mission flies on as it was.
    pub fn save_drawing(
        &mut self,
        mut scenario: Scenario,
        base_dir: PathBuf,
        polygon: LonLatPolygon,
        as_area: bool,
        path: PathBuf,
    ) {
        let name = if as_area {
            "survey area"
        } else {
            "no-fly zone"
        };
        let text = terrasweep_core::formats::geojson::write_polygons(&[polygon], name);
        match terrasweep_core::io::write_atomically(&path, text.as_bytes()) {
            Ok(()) => {
                let file = path.display().to_string();
                if as_area {
                    scenario.area.file = file;
                } else {
                    scenario.area.no_fly.push(file);
                }
                self.load_scenario(scenario, base_dir);
            }
            Err(e) => self.error = Some(format!("cannot write {}: {e}", path.display())),
        }
    }

    /// Flies the mission again with every UAV taking off from `site_m` (local metres).
    pub fn set_takeoff_site(&mut self, mut scenario: Scenario, mission: &Mission, site_m: Point2) {
        let georef = match mission.terrain.georef_for("takeoff sites") {
            Ok(g) => g,
            Err(e) => return self.error = Some(e.to_string()),
        };
        let ll = georef.lonlat_from_local(site_m);
        scenario.fleet.takeoff = vec![[ll.x, ll.y]];
        scenario.fleet.starts.clear();
        self.load_scenario(scenario, mission.base_dir.clone());
    }

    /// Flies the mission again with its area and zones as `edit` leaves them.
    pub fn reload_area(
        &mut self,
        mut scenario: Scenario,
        mission: &Mission,
        edit: impl FnOnce(&mut terrasweep_core::scenario::AreaSection),
    ) {
        edit(&mut scenario.area);
        self.load_scenario(scenario, mission.base_dir.clone());
    }

    pub fn open_policy_dialog(&mut self) {
        self.pick(Purpose::OpenPolicy);
    }

    pub fn training_folder_dialog(&mut self) {
        self.pick(Purpose::TrainingFolder);
    }

    /// Loads a trained policy in the background; the mission then flies it.
    pub fn load_policy(&mut self, dir: PathBuf) {
        self.spawn(async move {
            match terrasweep_learn::policy::load_pilot(&dir) {
                Ok(choice) => Outcome::Policy(choice),
                Err(e) => Outcome::Failed(e),
            }
        });
    }

    /// Reads a DEM in the background and opens the tile picker on it.
    pub fn load_dem(&mut self, path: PathBuf) {
        self.spawn(async move {
            match read_dem(&path) {
                Ok(raster) => Outcome::Dem(path, Arc::new(raster)),
                Err(e) => Outcome::Failed(e.to_string()),
            }
        });
    }

    /// Flies the current scenario over the picked task space.
    pub fn fly_picked_tile(&mut self, scenario: Scenario) {
        let Some(picker) = self.picker.clone() else {
            return;
        };
        self.spawn(async move {
            let mut scenario = scenario;
            let centre = match picker.raster.crs.lonlat_from_xy(picker.centre_crs()) {
                Ok(c) => c,
                Err(e) => return Outcome::Failed(format!("{}: {e}", picker.path.display())),
            };
            scenario.terrain.source = TerrainSpec::Dem {
                path: picker.path.clone(),
                centre_lonlat: None,
            }
            .to_string();
            scenario.terrain.centre_lonlat = Some(centre.into());
            let name = scenario.terrain.source.clone();
            let result = TaskTerrain::from_raster(
                name,
                &picker.raster,
                picker.centre_crs(),
                scenario.terrain.size_m,
            )
            .map_err(|e| e.to_string())
            .and_then(|t| {
                Mission::with_terrain(scenario, Arc::new(t), std::path::Path::new("."))
                    .map_err(|e| e.to_string())
            });
            match result {
                Ok(m) => Outcome::Mission(Arc::new(m)),
                Err(e) => Outcome::Failed(format!("{}: {e}", picker.path.display())),
            }
        });
    }

    /// Loads a scenario (its terrain too) in the background and flies it.
    pub fn load_scenario(&mut self, scenario: Scenario, base_dir: PathBuf) {
        self.spawn(async move {
            match Mission::new(scenario, &base_dir) {
                Ok(m) => Outcome::Mission(Arc::new(m)),
                Err(e) => Outcome::Failed(e.to_string()),
            }
        });
    }

    /// Writes the scenario to `path` in the background, atomically: a full disk or a folder
    /// that cannot be written is an error shown in the UI, and the file there stays as it was.
    pub fn save_scenario(&mut self, scenario: Scenario, path: PathBuf) {
        self.spawn(async move {
            // A scenario TOML cannot hold is reported and the old file stays.
            let text = match scenario.to_toml() {
                Ok(text) => text,
                Err(e) => return Outcome::Failed(e.to_string()),
            };
            match terrasweep_core::io::write_atomically(&path, text.as_bytes()) {
                Ok(()) => Outcome::Done(format!("saved {}", path.display())),
                Err(e) => Outcome::Failed(format!("cannot write {}: {e}", path.display())),
            }
        });
    }

    /// Exports the flight to `path` in the background (the export writes atomically too).
    pub fn export(
        &mut self,
        format: ExportFormat,
        flight: (Trajectory, MissionOutline),
        path: PathBuf,
    ) {
        self.spawn(async move {
            let (trajectory, outline) = flight;
            match export::export(&trajectory, format, &path, &outline) {
                Ok(paths) => Outcome::Done(format!(
                    "exported {}",
                    paths
                        .iter()
                        .map(|p| p.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                )),
                Err(e) => Outcome::Failed(e.to_string()),
            }
        });
    }

    fn load_scenario_file(&mut self, path: PathBuf) {
        self.spawn(async move {
            let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
            match Scenario::load(&path)
                .map_err(MissionError::from)
                .and_then(|s| Mission::new(s, &base))
            {
                Ok(m) => Outcome::Mission(Arc::new(m)),
                Err(e) => Outcome::Failed(e.to_string()),
            }
        });
    }
}

/// A polygon of local points as longitude and latitude, closed.
pub fn lonlat_polygon(
    georef: &terrasweep_core::terrain::Georef,
    vertices_m: &[Point2],
) -> LonLatPolygon {
    let mut ring: Vec<geo::Coord<f64>> = vertices_m
        .iter()
        .map(|&v| {
            let ll = georef.lonlat_from_local(v);
            geo::coord! { x: ll.x, y: ll.y }
        })
        .collect();
    if let Some(&first) = ring.first() {
        ring.push(first);
    }
    geo::Polygon::new(geo::LineString::new(ring), vec![])
}

/// The scenario being flown, with the reward as the sliders set it: what "save" writes.
pub fn current_scenario(mission: &LiveMission, rewards: &RewardSettings) -> Scenario {
    let mut s = mission.env.scenario().clone();
    s.reward = rewards.0;
    s
}

fn poll_tasks(mut files: ResMut<Files>, mut commands: MessageWriter<MissionCommand>) {
    let mut finished = Vec::new();
    files
        .tasks
        .retain_mut(|task| match block_on(poll_once(task)) {
            Some(outcome) => {
                finished.push(outcome);
                false
            }
            None => true,
        });
    for outcome in finished {
        match outcome {
            Outcome::Picked(None, _) => {}
            Outcome::Picked(Some(path), purpose) => match purpose {
                Purpose::OpenDem => files.load_dem(path),
                Purpose::OpenScenario => files.load_scenario_file(path),
                Purpose::OpenPolicy => files.load_policy(path),
                Purpose::TrainingFolder => files.training_folder = Some(path),
                Purpose::SaveScenario(scenario) => files.save_scenario(*scenario, path),
                Purpose::Export(format, trajectory) => files.export(format, *trajectory, path),
                Purpose::OpenArea(picked) => {
                    let (mut scenario, base_dir) = *picked;
                    scenario.area.file = path.display().to_string();
                    files.load_scenario(scenario, base_dir);
                }
                Purpose::SaveDrawing(drawn) => {
                    let (scenario, base_dir, polygon, as_area) = *drawn;
                    files.save_drawing(scenario, base_dir, polygon, as_area, path);
                }
                Purpose::OpenNoFly(picked) => {
                    let (mut scenario, base_dir) = *picked;
                    scenario.area.no_fly.push(path.display().to_string());
                    files.load_scenario(scenario, base_dir);
                }
            },
            Outcome::Dem(path, raster) => {
                let centre = [
                    (raster.width as f64 - 1.0) / 2.0,
                    (raster.height as f64 - 1.0) / 2.0,
                ];
                files.picker = Some(TilePicker {
                    path,
                    raster,
                    centre,
                });
                files.error = None;
            }
            Outcome::Mission(m) => {
                files.info = Some(format!(
                    "flying {} over {}",
                    m.scenario.name, m.terrain.name
                ));
                files.error = None;
                files.picker = None;
                commands.write(MissionCommand::Replace(m));
            }
            Outcome::Policy(choice) => {
                files.info = Some(format!("flying {choice}"));
                files.error = None;
                commands.write(MissionCommand::SetPilot(choice));
            }
            Outcome::Done(message) => {
                files.info = Some(message);
                files.error = None;
            }
            Outcome::Failed(e) => files.error = Some(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::MissionPlugin;
    use bevy::time::TimeUpdateStrategy;
    use std::time::Duration;
    use terrasweep_core::planner::PlannerKind;

    fn app() -> App {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        let spec = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        let mut app = App::new();
        app.add_plugins(MinimalPlugins)
            .add_plugins((
                MissionPlugin::new(spec, PlannerKind::Hold.into()),
                DialogsPlugin,
            ))
            .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
                10,
            )));
        app.update();
        app
    }

    /// The app flying the paper's mission over Fuji task space 0 (which lies on Earth).
    fn app_over_fuji() -> (App, Arc<Mission>) {
        let mut s = Scenario::default();
        s.terrain.source = "fuji:0".into();
        let mut app = app();
        let fuji = Arc::new(Mission::new(s, Path::new(".")).unwrap());
        app.world_mut()
            .write_message(MissionCommand::Replace(fuji.clone()));
        app.update();
        (app, fuji)
    }

    /// Updates until `done` holds (background tasks finish on their own threads).
    fn run_until(app: &mut App, done: impl Fn(&World) -> bool) {
        for _ in 0..3000 {
            app.update();
            if done(app.world()) {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!(
            "never happened; files: error {:?}",
            app.world().resource::<Files>().error
        );
    }

    /// An SRTM tile whose elevation rises 1 m per post eastwards.
    fn write_hgt(dir: &Path) -> PathBuf {
        let side = 1201usize;
        let bytes: Vec<u8> = (0..side * side)
            .flat_map(|i| ((i % side) as i16).to_be_bytes())
            .collect();
        let path = dir.join("N35E138.hgt");
        std::fs::write(&path, bytes).unwrap();
        path
    }

    #[test]
    fn a_dem_opens_in_the_picker_and_its_task_space_flies() {
        let dir = std::env::temp_dir().join(format!("terrasweep-picker-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = write_hgt(&dir);
        let mut app = app();
        app.world_mut()
            .resource_mut::<Files>()
            .load_dem(path.clone());
        run_until(&mut app, |w| w.resource::<Files>().picker.is_some());
        {
            let mut files = app.world_mut().resource_mut::<Files>();
            let picker = files.picker.as_mut().unwrap();
            assert_eq!(picker.centre, [600.0, 600.0]);
            // A 2 km square on 3 arc-second posts: about 26 posts east-west, 22 north-south,
            // rows running south.
            let [sw, _, ne, _] = picker.outline_posts(2000.0).unwrap();
            let span = [ne[0] - sw[0], sw[1] - ne[1]];
            assert!(
                (span[0] - 26.4).abs() < 0.6 && (span[1] - 21.6).abs() < 0.6,
                "{span:?}"
            );
            picker.centre = [300.0, 900.0];
        }
        let scenario = {
            let w = app.world();
            current_scenario(w.resource::<LiveMission>(), w.resource::<RewardSettings>())
        };
        app.world_mut()
            .resource_mut::<Files>()
            .fly_picked_tile(scenario);
        run_until(&mut app, |w| {
            w.resource::<LiveMission>()
                .env
                .terrain()
                .name
                .starts_with("dem:")
        });
        let world = app.world();
        let s = world.resource::<LiveMission>().env.scenario();
        let [lon, lat] = s.terrain.centre_lonlat.unwrap();
        assert!(
            (lon - 138.25).abs() < 1e-6 && (lat - 35.25).abs() < 1e-6,
            "{lon}, {lat}"
        );
        assert!(world.resource::<Files>().picker.is_none());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_dem_shows_an_error_and_changes_nothing() {
        let dir = std::env::temp_dir().join(format!("terrasweep-bad-dem-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("broken.tif");
        std::fs::write(&path, b"II*\0 not really a tiff").unwrap();
        let mut app = app();
        let generation = app.world().resource::<LiveMission>().generation;
        app.world_mut().resource_mut::<Files>().load_dem(path);
        run_until(&mut app, |w| w.resource::<Files>().error.is_some());
        let world = app.world();
        let error = world.resource::<Files>().error.clone().unwrap();
        assert!(error.contains("broken.tif"), "{error}");
        assert_eq!(world.resource::<LiveMission>().generation, generation);
        assert_eq!(world.resource::<LiveMission>().env.terrain().name, "flat");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_scenario_that_cannot_be_written_is_an_error_shown_and_the_app_flies_on() {
        // Saving where the file system refuses (here a folder that is gone) shows the system's
        // reason, writes nothing, and the mission keeps flying; saving again where it can
        // works and says where.
        let dir = std::env::temp_dir().join(format!("terrasweep-save-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut app = app();
        let scenario = {
            let w = app.world();
            current_scenario(w.resource::<LiveMission>(), w.resource::<RewardSettings>())
        };
        let gone = dir.join("unplugged").join("mission.toml");
        app.world_mut()
            .resource_mut::<Files>()
            .save_scenario(scenario.clone(), gone.clone());
        run_until(&mut app, |w| w.resource::<Files>().error.is_some());
        let error = app.world().resource::<Files>().error.clone().unwrap();
        assert!(
            error.contains("cannot write")
                && error.contains("mission.toml")
                && error.contains("os error"),
            "{error}"
        );
        assert!(!dir.join("unplugged").exists());
        let start_s = app.world().resource::<LiveMission>().env.time_s();
        app.world_mut()
            .resource_mut::<Time<Virtual>>()
            .set_relative_speed(100.0);
        for _ in 0..20 {
            app.update();
        }
        assert!(app.world().resource::<LiveMission>().env.time_s() > start_s);
        let here = dir.join("mission.toml");
        app.world_mut()
            .resource_mut::<Files>()
            .save_scenario(scenario, here.clone());
        run_until(&mut app, |w| w.resource::<Files>().info.is_some());
        assert!(app.world().resource::<Files>().error.is_none());
        let saved = Scenario::load(&here).unwrap();
        assert_eq!(saved.terrain.source, "flat");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_drawn_area_is_saved_as_geojson_and_flown_and_an_unwritable_one_is_an_error() {
        // Rule: a polygon drawn on the terrain becomes a GeoJSON file and the mission's area
        // (only its DPs surveyed); where the file cannot be written the app says so and flies
        // on as it was.
        let dir = std::env::temp_dir().join(format!("terrasweep-drawn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (mut app, fuji) = app_over_fuji();
        let georef = fuji.terrain.georef.clone().unwrap();
        let triangle = [
            Point2::new(400.0, 400.0),
            Point2::new(1600.0, 500.0),
            Point2::new(900.0, 1500.0),
        ];
        let polygon = lonlat_polygon(&georef, &triangle);
        let scenario = fuji.scenario.clone();
        let generation = app.world().resource::<LiveMission>().generation;
        let gone = dir.join("unplugged").join("area.geojson");
        app.world_mut().resource_mut::<Files>().save_drawing(
            scenario.clone(),
            PathBuf::from("."),
            polygon.clone(),
            true,
            gone,
        );
        let error = app.world().resource::<Files>().error.clone().unwrap();
        assert!(
            error.contains("cannot write") && error.contains("area.geojson"),
            "{error}"
        );
        app.update();
        assert_eq!(app.world().resource::<LiveMission>().generation, generation);
        let path = dir.join("area.geojson");
        app.world_mut().resource_mut::<Files>().error = None;
        app.world_mut().resource_mut::<Files>().save_drawing(
            scenario,
            PathBuf::from("."),
            polygon,
            true,
            path.clone(),
        );
        run_until(&mut app, |w| {
            !w.resource::<LiveMission>()
                .env
                .scenario()
                .area
                .file
                .is_empty()
        });
        let m = app.world().resource::<LiveMission>().env.mission().clone();
        assert_eq!(m.scenario.area.file, path.display().to_string());
        let total = m.surveyed_plots().len();
        assert!(
            m.surveyed_count() > 50 && m.surveyed_count() < total / 2,
            "{} of {total}",
            m.surveyed_count()
        );
        let back = terrasweep_core::formats::read_polygons(
            &path,
            terrasweep_core::formats::PolygonRole::Area,
        )
        .unwrap();
        assert_eq!(back[0].exterior().0.len(), 4);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_takeoff_site_placed_on_the_terrain_makes_every_uav_start_from_it() {
        // Rule: the site placed becomes the scenario's takeoff site and the UAVs start on their
        // pads there, the first on the site itself.
        let (mut app, fuji) = app_over_fuji();
        let site = Point2::new(1000.0, 700.0);
        app.world_mut().resource_mut::<Files>().set_takeoff_site(
            fuji.scenario.clone(),
            &fuji,
            site,
        );
        run_until(&mut app, |w| {
            !w.resource::<LiveMission>().env.mission().pads_m.is_empty()
        });
        let env = &app.world().resource::<LiveMission>().env;
        let pads = &env.mission().pads_m;
        assert_eq!(pads.len(), 4);
        assert!((pads[0] - site).norm() < 0.01, "{}", pads[0]);
        assert!(env.scenario().fleet.starts.is_empty());
        assert_eq!(env.uavs()[0].height_agl_m, 0.0);
    }
}
