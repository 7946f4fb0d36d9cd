//! Lines drawn over the scene each frame: UAV trails, each UAV's detection footprint (the DP it
//! evaluates), a drop line to the ground, the communication links coloured by SNR, the
//! mission's survey area (green), no-fly zones (red, their keep-outs darker) and takeoff pads,
//! and a mapping survey's camera footprints as the photos are taken.

use crate::mission::{LiveMission, MissionSet};
use crate::{WorldFrame, uav_colour};
use bevy::prelude::*;
use terrasweep_core::geometry::{Point2, Point3};
use terrasweep_core::sim::comm::{Link, Node};

pub struct OverlaysPlugin;

impl Plugin for OverlaysPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<OverlaySettings>()
            .init_resource::<LinkSnapshot>()
            .add_systems(
                Update,
                (
                    update_links,
                    draw_trails,
                    draw_footprints,
                    draw_links,
                    draw_area,
                    draw_photo_footprints,
                )
                    .chain()
                    .after(MissionSet::Sync),
            );
    }
}

#[derive(Resource, Debug, Clone, PartialEq)]
pub struct OverlaySettings {
    pub trails: bool,
    /// How much of each trail to draw, simulated seconds.
    pub trail_s: f64,
    pub footprints: bool,
    pub links: bool,
    /// Also draw links that are down.
    pub down_links: bool,
    /// A mapping survey's photos: their footprints on the ground, taken in the last
    /// `photo_s` simulated seconds.
    pub photos: bool,
    pub photo_s: f64,
}

impl Default for OverlaySettings {
    fn default() -> Self {
        OverlaySettings {
            trails: true,
            trail_s: 600.0,
            footprints: true,
            links: true,
            down_links: false,
            photos: true,
            photo_s: 120.0,
        }
    }
}

/// The links of the current simulator step: UAV pairs, and each UAV to the base station.
#[derive(Resource, Debug, Clone, Default)]
pub struct LinkSnapshot {
    pub pairs: Vec<(usize, usize, Link)>,
    pub base: Vec<(usize, Link)>,
    taken_at: Option<(u64, u64)>,
}

/// Evaluates every link with the simulator's own link model, once per simulated step.
fn update_links(
    mission: Res<LiveMission>,
    settings: Res<OverlaySettings>,
    mut snapshot: ResMut<LinkSnapshot>,
) {
    let env = &mission.env;
    let stamp = (mission.generation, env.step_index());
    if !settings.links || snapshot.taken_at == Some(stamp) {
        return;
    }
    let terrain = env.terrain();
    let model = env.network().model();
    let base = env.network().base_station_m();
    let uavs = env.uavs();
    snapshot.pairs.clear();
    snapshot.base.clear();
    for (i, a) in uavs.iter().enumerate().filter(|(_, u)| u.active) {
        for (j, b) in uavs
            .iter()
            .enumerate()
            .skip(i + 1)
            .filter(|(_, u)| u.active)
        {
            let link = model.uav_pair_link(terrain, &Node::from(a), &Node::from(b));
            snapshot.pairs.push((i, j, link));
        }
        snapshot
            .base
            .push((i, model.base_link(terrain, &Node::from(a), base)));
    }
    snapshot.taken_at = Some(stamp);
}

/// Red at the SNR threshold, through yellow, to green 30 dB above it.
pub fn snr_colour(snr_db: f64, threshold_db: f64) -> Color {
    let t = ((snr_db - threshold_db) / 30.0).clamp(0.0, 1.0) as f32;
    if t < 0.5 {
        Color::srgb(1.0, 2.0 * t, 0.0)
    } else {
        Color::srgb(2.0 - 2.0 * t, 1.0, 0.0)
    }
}

fn draw_trails(
    mut gizmos: Gizmos,
    mission: Res<LiveMission>,
    settings: Res<OverlaySettings>,
    frame: Res<WorldFrame>,
) {
    if !settings.trails {
        return;
    }
    let step_s = mission.env.scenario().time.step_s;
    let keep = (settings.trail_s / step_s).ceil() as usize;
    for (i, track) in mission.trajectory.tracks.iter().enumerate() {
        let from = track.len().saturating_sub(keep);
        gizmos.linestrip(
            track[from..]
                .iter()
                .map(|p| frame.world_from_local(p.position_m)),
            uav_colour(i),
        );
    }
}

fn draw_footprints(
    mut gizmos: Gizmos,
    mission: Res<LiveMission>,
    settings: Res<OverlaySettings>,
    frame: Res<WorldFrame>,
) {
    if !settings.footprints {
        return;
    }
    let env = &mission.env;
    let terrain = env.terrain();
    let plots = env.plot_grid();
    let plot_m = plots.plot_size_m();
    const SAMPLES_PER_EDGE: usize = 10;
    for (i, u) in env.uavs().iter().enumerate().filter(|(_, u)| u.active) {
        let (x, y) = (u.position_m.x, u.position_m.y);
        let ground = terrain.elevation_m(x, y);
        gizmos.line(
            frame.world_from_local(u.position_m),
            frame.world_from_local(Point3::new(x, y, ground)),
            Color::srgba(0.1, 0.1, 0.1, 0.6),
        );
        // The DP this UAV evaluates at the next detection, draped on the ground.
        let corner = plots.corner_m(plots.plot_at(x, y));
        let (x0, y0) = (corner.x, corner.y);
        let corners = [
            (x0, y0),
            (x0 + plot_m, y0),
            (x0 + plot_m, y0 + plot_m),
            (x0, y0 + plot_m),
            (x0, y0),
        ];
        let outline = corners.windows(2).flat_map(|w| {
            let ((ax, ay), (bx, by)) = (w[0], w[1]);
            (0..SAMPLES_PER_EDGE).map(move |k| {
                let t = k as f64 / SAMPLES_PER_EDGE as f64;
                (ax + t * (bx - ax), ay + t * (by - ay))
            })
        });
        let points: Vec<Vec3> = outline
            .chain(std::iter::once((x0, y0)))
            .map(|(px, py)| {
                frame.world_from_local(Point3::new(px, py, terrain.elevation_m(px, py) + 2.0))
            })
            .collect();
        gizmos.linestrip(points, uav_colour(i));
    }
}

fn draw_links(
    mut gizmos: Gizmos,
    mission: Res<LiveMission>,
    settings: Res<OverlaySettings>,
    snapshot: Res<LinkSnapshot>,
    frame: Res<WorldFrame>,
) {
    if !settings.links {
        return;
    }
    let env = &mission.env;
    let threshold = env.network().model().snr_threshold_db;
    let uavs = env.uavs();
    let colour = |l: &Link| {
        if l.up {
            Some(snr_colour(l.snr_db, threshold))
        } else if settings.down_links {
            Some(Color::srgba(0.4, 0.0, 0.0, 0.5))
        } else {
            None
        }
    };
    for (i, j, link) in &snapshot.pairs {
        let (Some(a), Some(b)) = (uavs.get(*i), uavs.get(*j)) else {
            continue;
        };
        if let Some(c) = colour(link) {
            gizmos.line(
                frame.world_from_local(a.position_m),
                frame.world_from_local(b.position_m),
                c,
            );
        }
    }
    let base = frame.world_from_local(env.network().base_station_m());
    for (i, link) in &snapshot.base {
        let Some(a) = uavs.get(*i) else { continue };
        if let Some(c) = colour(link) {
            gizmos.line(frame.world_from_local(a.position_m), base, c);
        }
    }
}

/// Metres between the points a ring is draped on the ground with.
const DRAPE_STEP_M: f64 = 20.0;

/// A closed ring of local points draped on the terrain a little above the ground.
fn draped(
    ring: &[Point2],
    terrain: &terrasweep_core::terrain::TaskTerrain,
    frame: &WorldFrame,
) -> Vec<Vec3> {
    let mut points = Vec::new();
    for (k, &a) in ring.iter().enumerate() {
        let b = ring[(k + 1) % ring.len()];
        let steps = ((b - a).norm() / DRAPE_STEP_M).ceil().max(1.0) as usize;
        for j in 0..steps {
            let q = a + (b - a) * (j as f64 / steps as f64);
            points.push(frame.world_from_local(Point3::new(
                q.x,
                q.y,
                terrain.elevation_m(q.x, q.y) + 3.0,
            )));
        }
    }
    if let Some(&first) = points.first() {
        points.push(first);
    }
    points
}

fn draw_area(mut gizmos: Gizmos, mission: Res<LiveMission>, frame: Res<WorldFrame>) {
    let m = mission.env.mission();
    let terrain = &*m.terrain;
    for ring in m.area.area_rings_m() {
        gizmos.linestrip(draped(&ring, terrain, &frame), Color::srgb(0.1, 0.9, 0.2));
    }
    for ring in m.area.zone_rings_m() {
        gizmos.linestrip(draped(&ring, terrain, &frame), Color::srgb(0.95, 0.1, 0.1));
    }
    for keep_out in m.area.airspace.keep_outs() {
        gizmos.linestrip(
            draped(keep_out.vertices(), terrain, &frame),
            Color::srgba(0.6, 0.0, 0.0, 0.7),
        );
    }
    for pad in &m.pads_m {
        let ground = terrain.elevation_m(pad.x, pad.y);
        let at = |dx: f64, dy: f64, dz: f64| {
            frame.world_from_local(Point3::new(pad.x + dx, pad.y + dy, ground + dz))
        };
        let colour = Color::srgb(1.0, 1.0, 1.0);
        gizmos.line(at(-15.0, 0.0, 2.0), at(15.0, 0.0, 2.0), colour);
        gizmos.line(at(0.0, -15.0, 2.0), at(0.0, 15.0, 2.0), colour);
        gizmos.line(at(0.0, 0.0, 0.0), at(0.0, 0.0, 40.0), colour);
    }
}

/// The footprints of the photos a survey's pilot has taken, cast onto the terrain once each:
/// (UAV, when, corners in local metres).
#[derive(Default)]
struct Footprints {
    generation: u64,
    shots: Vec<(usize, f64, [Point3; 4])>,
}

/// Points an edge of a footprint is draped on the ground with.
const FOOTPRINT_EDGE_POINTS: usize = 8;

fn draw_photo_footprints(
    mut gizmos: Gizmos,
    mission: Res<LiveMission>,
    settings: Res<OverlaySettings>,
    frame: Res<WorldFrame>,
    mut cache: Local<Footprints>,
) {
    let Some(survey) = mission.survey() else {
        return;
    };
    let terrain = mission.env.terrain();
    let taken = survey.pilot.photos();
    if cache.generation != mission.generation || cache.shots.len() > taken.len() {
        *cache = Footprints {
            generation: mission.generation,
            shots: Vec::new(),
        };
    }
    for p in &taken[cache.shots.len()..] {
        let corners = p
            .pose
            .footprint(&survey.start.camera, terrain)
            .unwrap_or([p.pose.position_m; 4]);
        cache.shots.push((p.uav, p.time_s, corners));
    }
    if !settings.photos {
        return;
    }
    let since = mission.env.time_s() - settings.photo_s;
    for (uav, time_s, corners) in cache.shots.iter().rev() {
        if *time_s < since {
            break;
        }
        let mut points = Vec::with_capacity(4 * FOOTPRINT_EDGE_POINTS + 1);
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            for j in 0..FOOTPRINT_EDGE_POINTS {
                let q = a + (b - a) * (j as f64 / FOOTPRINT_EDGE_POINTS as f64);
                let z = terrain.elevation_m(q.x, q.y) + 2.0;
                points.push(frame.world_from_local(Point3::new(q.x, q.y, z)));
            }
        }
        if let Some(&first) = points.first() {
            points.push(first);
        }
        gizmos.linestrip(points, uav_colour(*uav).with_alpha(0.8));
    }
}
