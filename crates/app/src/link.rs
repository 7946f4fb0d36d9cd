//! MAVLink in the app: the simulated fleet sent to a ground station as vehicles (`--mavlink`),
//! the real vehicles heard on `--mavlink-in` drawn over the terrain (a magenta marker, a line
//! down to the ground and the trail flown) and listed, and "Upload to vehicles" (each UAV's
//! plan of the flown mission to its vehicle, in a thread of its own).

use crate::WorldFrame;
use crate::mission::{LiveMission, MissionSet};
use crate::scene::SceneSettings;
use bevy::prelude::*;
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::time::{Duration, Instant};
use terrasweep_core::export::{ExportFormat, MissionOutline};
use terrasweep_core::geometry::{Point2, Point3};
use terrasweep_core::trajectory::Trajectory;
use terrasweep_mavlink::LinkAddress;
use terrasweep_mavlink::fleet::{FleetLink, FleetTracker};
use terrasweep_mavlink::upload::{
    UploadSettings, VehiclePlan, plan_lists, report_line, upload_all,
};
use terrasweep_mavlink::watch::{HeardVehicle, VehicleWatch};

/// The colour real vehicles are drawn in: no UAV's, and not the heatmap's.
pub const HEARD_COLOUR: Color = Color::srgb(1.0, 0.0, 1.0);
/// A vehicle lost for five seconds is drawn grey.
pub const LOST_COLOUR: Color = Color::srgb(0.55, 0.55, 0.55);

/// The links the command line asked for, opened before the app starts (so a link that cannot
/// be opened is the command's error).
pub struct Links {
    pub fleet: Option<FleetLink>,
    pub watch: Option<VehicleWatch>,
}

pub struct LinkPlugin;

impl Plugin for LinkPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<FleetLinkState>()
            .init_resource::<HeardVehicles>()
            .init_resource::<UploadState>()
            .add_systems(FixedUpdate, track_fleet.after(crate::mission::step_mission))
            .add_systems(
                Update,
                (
                    publish_fleet.after(MissionSet::Advance),
                    (
                        refresh_heard,
                        sync_heard_markers,
                        // Gizmos exist with the render plugins only (not in app tests).
                        draw_heard_trails
                            .run_if(resource_exists::<bevy::gizmos::config::GizmoConfigStore>),
                    )
                        .chain(),
                    collect_upload_results,
                ),
            );
    }
}

/// The simulated fleet's link, and what it has sent.
#[derive(Resource, Default)]
pub struct FleetLinkState {
    pub link: Option<FleetLink>,
    tracker: Option<(u64, FleetTracker)>,
}

impl FleetLinkState {
    pub fn new(link: Option<FleetLink>) -> FleetLinkState {
        FleetLinkState {
            link,
            tracker: None,
        }
    }
}

impl HeardVehicles {
    pub fn new(watch: Option<VehicleWatch>) -> HeardVehicles {
        HeardVehicles {
            watch,
            ..Default::default()
        }
    }
}

/// The vehicles heard on `--mavlink-in`, refreshed and placed on the map five times a
/// second (the frames draw what was placed).
#[derive(Resource, Default)]
pub struct HeardVehicles {
    pub watch: Option<VehicleWatch>,
    pub vehicles: Vec<ShownVehicle>,
    refreshed: Option<Instant>,
}

/// A heard vehicle as the last refresh placed it in the local frame.
pub struct ShownVehicle {
    pub heard: HeardVehicle,
    pub lost: bool,
    /// Where it is (none before its first position, or over generated terrain).
    pub at_m: Option<Point3>,
    /// Its height above the DEM, where the task space has ground under it.
    pub above_dem_m: Option<f64>,
    pub trail_m: Vec<Point3>,
}

/// "Upload to vehicles": the link to upload over, the system id of UAV 0, and what the last
/// upload said.
#[derive(Resource)]
pub struct UploadState {
    pub url: String,
    pub sysid_base: u8,
    /// The upload thread's news while it runs (a Mutex: a resource is shared across threads).
    pub running: Option<std::sync::Mutex<Receiver<UploadNews>>>,
    pub lines: Vec<String>,
    pub error: Option<String>,
}

impl Default for UploadState {
    fn default() -> Self {
        UploadState {
            url: "udpin:127.0.0.1:14540".into(),
            sysid_base: 1,
            running: None,
            lines: Vec::new(),
            error: None,
        }
    }
}

/// What the upload thread says.
pub enum UploadNews {
    Line(String),
    Done,
    Failed(String),
}

impl FleetLinkState {
    /// The tracker of the mission flown now: a new one for a new or restarted mission; none
    /// without a link, or over generated terrain (the start checked the terrain lies on
    /// Earth; a mission replaced by generated terrain sends nothing until it does again).
    fn tracker(&mut self, mission: &LiveMission) -> Option<&mut FleetTracker> {
        self.link.as_ref()?;
        if self.tracker.as_ref().map(|(g, _)| *g) != Some(mission.generation) {
            self.tracker = mission
                .env
                .terrain()
                .georef
                .as_ref()
                .map(|g| (mission.generation, FleetTracker::new(&mission.env, g)));
        }
        self.tracker.as_mut().map(|(_, t)| t)
    }
}

/// After every fixed step: where the UAVs went (the plan a ground station sees does not
/// depend on the frame rate).
fn track_fleet(mut state: ResMut<FleetLinkState>, mission: Res<LiveMission>) {
    if let Some(tracker) = state.tracker(&mission) {
        tracker.observe(&mission.env);
    }
}

/// The fleet as it is now, to the link's thread (which sends it on its own clock), when it
/// wants a frame.
fn publish_fleet(mut state: ResMut<FleetLinkState>, mission: Res<LiveMission>) {
    if !state.link.as_ref().is_some_and(FleetLink::publish_due) {
        return;
    }
    let Some(frame) = state
        .tracker(&mission)
        .map(|t| t.frame(&mission.env, mission.pilot()))
    else {
        return;
    };
    if let Some(link) = &state.link {
        link.publish(frame);
    }
}

fn refresh_heard(mut heard: ResMut<HeardVehicles>, mission: Res<LiveMission>) {
    let due = heard
        .refreshed
        .is_none_or(|t| t.elapsed() >= Duration::from_millis(200));
    if !due {
        return;
    }
    let Some(watch) = &heard.watch else { return };
    let now = Instant::now();
    let vehicles: Vec<ShownVehicle> = watch
        .vehicles()
        .into_iter()
        .map(|v| {
            let placed = v.position.and_then(|p| local_of(&mission, p));
            ShownVehicle {
                lost: v.is_lost(now),
                at_m: placed.map(|(at, _)| at),
                above_dem_m: placed.and_then(|(_, above)| above),
                trail_m: v
                    .trail
                    .iter()
                    .filter_map(|&p| local_of(&mission, p))
                    .map(|(at, _)| at)
                    .collect(),
                heard: v,
            }
        })
        .collect();
    for v in vehicles.iter().skip(heard.vehicles.len()) {
        // Said once, on stderr, for whoever watches the log (and the tests).
        eprintln!(
            "MAVLink: heard vehicle {} ({}) on {}",
            v.heard.sysid, v.heard.vehicle_type, watch.address
        );
    }
    heard.vehicles = vehicles;
    heard.refreshed = Some(now);
}

/// A place heard (longitude, latitude, altitude above the datum) in the local frame, and its
/// height above the DEM there (where the task space has ground under it).
fn local_of(mission: &LiveMission, lonlat_alt: [f64; 3]) -> Option<(Point3, Option<f64>)> {
    let terrain = mission.env.terrain();
    let georef = terrain.georef.as_ref()?;
    let p = georef.local_from_lonlat(Point2::new(lonlat_alt[0], lonlat_alt[1]));
    let z = lonlat_alt[2] - terrain.base_elevation_m;
    let size = terrain.size_m;
    let inside = (0.0..=size).contains(&p.x) && (0.0..=size).contains(&p.y);
    let above_dem = inside.then(|| z - terrain.elevation_m(p.x, p.y));
    Some((Point3::new(p.x, p.y, z), above_dem))
}

/// One marker per heard vehicle.
#[derive(Component)]
pub struct HeardMarker {
    pub sysid: u8,
}

#[derive(Resource)]
struct MarkerLook {
    mesh: Handle<Mesh>,
    live: Handle<StandardMaterial>,
    lost: Handle<StandardMaterial>,
}

// A Bevy system: its parameters are what it reads and writes.
#[allow(clippy::too_many_arguments)]
fn sync_heard_markers(
    mut commands: Commands,
    heard: Res<HeardVehicles>,
    frame: Res<WorldFrame>,
    size: Option<Res<SceneSettings>>,
    look: Option<Res<MarkerLook>>,
    mut meshes: Option<ResMut<Assets<Mesh>>>,
    mut materials: Option<ResMut<Assets<StandardMaterial>>>,
    mut markers: Query<(
        Entity,
        &HeardMarker,
        &mut Transform,
        &MeshMaterial3d<StandardMaterial>,
    )>,
) {
    if heard.vehicles.is_empty() {
        return;
    }
    // Meshes exist only with the render plugins (not in headless app tests).
    let (Some(meshes), Some(materials)) = (meshes.as_mut(), materials.as_mut()) else {
        return;
    };
    let Some(look) = look else {
        let unlit = |c: Color| StandardMaterial {
            base_color: c,
            unlit: true,
            ..default()
        };
        commands.insert_resource(MarkerLook {
            mesh: meshes.add(Sphere::new(0.5)),
            live: materials.add(unlit(HEARD_COLOUR)),
            lost: materials.add(unlit(LOST_COLOUR)),
        });
        return;
    };
    let MarkerLook { mesh, live, lost } = &*look;
    let scale = Vec3::splat(0.6 * size.map_or(80.0, |s| s.uav_size_m));
    for v in &heard.vehicles {
        let Some(local) = v.at_m else {
            continue;
        };
        let at = frame.world_from_local(local);
        let wanted = if v.lost { lost } else { live };
        match markers
            .iter_mut()
            .find(|(_, m, _, _)| m.sysid == v.heard.sysid)
        {
            Some((entity, _, mut t, material)) => {
                t.translation = at;
                t.scale = scale;
                if material.0 != *wanted {
                    commands
                        .entity(entity)
                        .insert(MeshMaterial3d(wanted.clone()));
                }
            }
            None => {
                commands.spawn((
                    HeardMarker {
                        sysid: v.heard.sysid,
                    },
                    Mesh3d(mesh.clone()),
                    MeshMaterial3d(wanted.clone()),
                    Transform::from_translation(at).with_scale(scale),
                ));
            }
        }
    }
}

fn draw_heard_trails(mut gizmos: Gizmos, heard: Res<HeardVehicles>, frame: Res<WorldFrame>) {
    for v in &heard.vehicles {
        let colour = if v.lost { LOST_COLOUR } else { HEARD_COLOUR };
        gizmos.linestrip(v.trail_m.iter().map(|&p| frame.world_from_local(p)), colour);
        if let (Some(at), Some(above_m)) = (v.at_m, v.above_dem_m) {
            let ground = Point3::new(at.x, at.y, at.z - above_m);
            gizmos.line(
                frame.world_from_local(at),
                frame.world_from_local(ground),
                colour,
            );
        }
    }
}

/// The flown mission's plans, one per UAV (its first sortie's), numbered from `sysid_base`.
pub fn plans_to_upload(
    trajectory: &Trajectory,
    outline: &MissionOutline,
    sysid_base: u8,
) -> Result<Vec<VehiclePlan>, String> {
    let files = terrasweep_core::export::render(
        trajectory,
        ExportFormat::Qgc,
        std::path::Path::new("upload.plan"),
        outline,
    )
    .map_err(|e| e.to_string())?;
    let mut plans = Vec::new();
    for file in files {
        let Some((uav, 1)) = file.flight else {
            continue;
        };
        let sysid = u8::try_from(usize::from(sysid_base) + uav).map_err(|_| {
            format!(
                "UAV {uav} would be system id {}",
                usize::from(sysid_base) + uav
            )
        })?;
        plans.push(VehiclePlan {
            name: format!("UAV {uav}'s plan"),
            sysid,
            lists: plan_lists(&file.contents)?,
        });
    }
    if plans.is_empty() {
        return Err("nothing flown yet: fly the mission first, then upload its plans".into());
    }
    Ok(plans)
}

/// Starts uploading in a thread of its own; its news comes back through `state.running`.
pub fn start_upload(state: &mut UploadState, trajectory: &Trajectory, outline: &MissionOutline) {
    state.lines.clear();
    state.error = None;
    let address: LinkAddress = match state.url.parse() {
        Ok(a) => a,
        Err(e) => return state.error = Some(e.to_string()),
    };
    let plans = match plans_to_upload(trajectory, outline, state.sysid_base) {
        Ok(p) => p,
        Err(e) => return state.error = Some(e),
    };
    let (send, receive) = channel();
    state.running = Some(std::sync::Mutex::new(receive));
    std::thread::spawn(move || {
        let link = match address.open() {
            Ok(l) => l,
            Err(e) => {
                let _ = send.send(UploadNews::Failed(e.to_string()));
                return;
            }
        };
        let result = upload_all(&link, &plans, UploadSettings::default(), &mut |plan, r| {
            let _ = send.send(UploadNews::Line(report_line(plan, r)));
        });
        let _ = send.send(match result {
            Ok(_) => UploadNews::Done,
            Err(e) => UploadNews::Failed(e),
        });
    });
}

fn collect_upload_results(mut state: ResMut<UploadState>) {
    let Some(receive) = state.running.as_ref().and_then(|r| r.lock().ok()) else {
        return;
    };
    let mut news = Vec::new();
    let mut finished = false;
    loop {
        match receive.try_recv() {
            Ok(n) => news.push(n),
            Err(TryRecvError::Empty) => break,
            Err(TryRecvError::Disconnected) => {
                finished = true;
                break;
            }
        }
    }
    drop(receive);
    for n in news {
        match n {
            UploadNews::Line(line) => state.lines.push(line),
            UploadNews::Done => finished = true,
            UploadNews::Failed(e) => {
                state.error = Some(e);
                finished = true;
            }
        }
    }
    if finished {
        state.running = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::MissionPlugin;
    use bevy::time::TimeUpdateStrategy;
    use std::path::Path;
    use std::sync::Arc;
    use terrasweep_core::planner::PlannerKind;
    use terrasweep_core::scenario::Scenario;
    use terrasweep_core::sim::Mission;
    use terrasweep_mavlink::items::ListKind;
    use terrasweep_mavlink::upload::download_list;

    fn free_port() -> u16 {
        std::net::UdpSocket::bind("127.0.0.1:0")
            .and_then(|s| s.local_addr())
            .map(|a| a.port())
            .unwrap()
    }

    #[test]
    fn the_app_serves_its_fleets_missions_and_shows_an_uploads_refusal() {
        let port = free_port();
        let fleet_url: LinkAddress = format!("udpin:127.0.0.1:{port}").parse().unwrap();
        let spec = Arc::new(Mission::new(Scenario::default(), Path::new(".")).unwrap());
        let mut app = App::new();
        app.add_plugins(MinimalPlugins)
            .add_plugins((
                MissionPlugin::new(spec, PlannerKind::Lawnmower.into()),
                LinkPlugin,
            ))
            .insert_resource(FleetLinkState::new(Some(
                FleetLink::start(&fleet_url, 5, 4).unwrap(),
            )))
            .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(
                500,
            )));
        app.world_mut()
            .resource_mut::<Time<Virtual>>()
            .set_relative_speed_f64(20.0);
        for _ in 0..10 {
            app.update();
        }
        // A ground station downloads UAV 1's mission: the lawnmower's route, from system 6.
        let gcs = format!("udpout:127.0.0.1:{port}")
            .parse::<LinkAddress>()
            .unwrap()
            .open()
            .unwrap();
        let settings = UploadSettings {
            answer_timeout: Duration::from_millis(500),
            ..UploadSettings::default()
        };
        let mission = download_list(&gcs, 6, ListKind::Mission, settings).unwrap();
        let live = app.world().resource::<LiveMission>();
        let route = live.pilot().planned_route_m(&live.env, 1).len();
        assert!(route > 10, "{route} DPs planned");
        assert!(
            mission.len() >= route,
            "{} items for {route} DPs",
            mission.len()
        );
        drop(gcs);
        // "Upload to vehicles" to the simulated fleet itself: each plan is one per UAV from
        // system 5, and the refusal (a simulated vehicle flies its own pilot) is shown.
        let trajectory = live.trajectory.clone();
        let plans = plans_to_upload(&trajectory, &MissionOutline::default(), 5).unwrap();
        let ids: Vec<u8> = plans.iter().map(|p| p.sysid).collect();
        assert_eq!(ids, [5, 6, 7, 8]);
        assert!(plans.iter().all(|p| !p.lists[0].is_empty()));
        {
            let mut state = app.world_mut().resource_mut::<UploadState>();
            state.url = format!("udpout:127.0.0.1:{port}");
            state.sysid_base = 5;
            start_upload(&mut state, &trajectory, &MissionOutline::default());
        }
        for _ in 0..200 {
            app.update();
            if app.world().resource::<UploadState>().running.is_none() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let state = app.world().resource::<UploadState>();
        let error = state.error.clone().unwrap_or_default();
        assert!(
            error.contains("vehicle 5 refused its mission: MAV_MISSION_DENIED"),
            "{error}"
        );
        assert!(state.lines.is_empty(), "nothing reported as uploaded");
    }
}
