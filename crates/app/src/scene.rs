//! The 3D scene: the task space's terrain as a lit mesh with the coverage heatmap draped on it
//! (the DPs' quality, or a mapping survey's photos per cell or best GSD: a view switch), the
//! surrounding terrain, UAV models, the base station and the lights.
//!
//! Meshes are built once per terrain; vertical exaggeration is the terrain's transform, and the
//! heatmap is a texture rewritten when the visitation map changes, so no frame rebuilds geometry.

use crate::capture::SoftwareRendering;
use crate::mission::{LiveMission, MissionSet, Uav};
use crate::{WorldFrame, uav_colour};
use bevy::asset::RenderAssetUsages;
use bevy::image::ImageSampler;
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use std::sync::Arc;
use terrasweep_core::geometry::Point3;
use terrasweep_core::terrain::TaskTerrain;

/// Cells of the task-space mesh along a side (20 m at 2 km: DP edges fall on grid lines).
const TILE_CELLS: usize = 100;
/// The surroundings are drawn this many times coarser.
const SURROUNDINGS_COARSENING: usize = 4;
/// Heatmap pixels along one DP, the last one a darker border.
const HEATMAP_PIXELS_PER_PLOT: usize = 8;
/// Colour of a DP nobody has looked at.
pub const UNSEEN_RGB: [u8; 3] = [206, 196, 170];
/// A DP that is not surveyed (outside the area, or in a no-fly zone's margin): darker ground.
pub const OUTSIDE_RGB: [u8; 3] = [120, 116, 108];

pub struct ScenePlugin;

impl Plugin for ScenePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<SceneSettings>()
            .add_systems(Startup, (load_uav_model, spawn_lights))
            .add_observer(dress_uav)
            .add_systems(
                Update,
                (
                    rebuild_terrain,
                    paint_heatmap,
                    count_survey_photos,
                    show_heatmap,
                    scale_uavs,
                    apply_exaggeration,
                    toggle_surroundings,
                )
                    .chain()
                    .after(MissionSet::Sync),
            );
    }
}

/// What the heatmap on the terrain shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeatmapView {
    /// Each DP's detection quality (the simulator's visitation map).
    #[default]
    Coverage,
    /// A mapping survey's plan: the photos that see each cell of the area.
    Photos,
    /// A mapping survey's plan: each cell's best GSD.
    Gsd,
}

impl HeatmapView {
    pub const ALL: [HeatmapView; 3] =
        [HeatmapView::Coverage, HeatmapView::Photos, HeatmapView::Gsd];

    pub fn label(self) -> &'static str {
        match self {
            HeatmapView::Coverage => "DP coverage",
            HeatmapView::Photos => "photos per cell",
            HeatmapView::Gsd => "best GSD",
        }
    }
}

/// View settings the UI edits.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct SceneSettings {
    /// Drawn size of a UAV, metres across.
    pub uav_size_m: f32,
    pub show_surroundings: bool,
    pub heatmap: HeatmapView,
    /// A survey's heatmaps show every photo its plan has instead of the photos taken so far.
    pub survey_planned: bool,
    /// The legend in the scene's upper left corner.
    pub show_legend: bool,
}

impl Default for SceneSettings {
    fn default() -> Self {
        SceneSettings {
            uav_size_m: 80.0,
            show_surroundings: true,
            heatmap: HeatmapView::Coverage,
            survey_planned: false,
            show_legend: true,
        }
    }
}

/// Texels along a side of a survey heatmap over the task space.
const SURVEY_TEXELS: usize = 512;
/// Cells seen by fewer photos than the targets ask for: red.
pub const SHORT_RGB: [u8; 3] = [215, 48, 39];

/// The terrain's entities, and which terrain they show.
#[derive(Resource)]
struct TerrainView {
    terrain: Arc<TaskTerrain>,
    root: Entity,
    surroundings: Entity,
    heatmap: Handle<Image>,
    painted: Option<(u64, u64)>,
    /// The tile's material, whose texture is the heatmap shown.
    tile_material: Handle<StandardMaterial>,
    /// A survey heatmap, what it shows, and the simulated time it was painted at.
    survey_heatmap: Option<(Handle<Image>, SurveyHeatmapKey, f64)>,
    /// The photos a survey has taken so far, counted per cell.
    survey_progress: Option<SurveyProgress>,
}

/// What a survey heatmap shows: its plan's verification (by address), the view, and the
/// photos taken it counts (None: every photo the plan has).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct SurveyHeatmapKey {
    verification: usize,
    view: HeatmapView,
    taken: Option<usize>,
}

/// A survey's photos counted per cell as they are taken (on its plan's cells).
struct SurveyProgress {
    /// The plan's verification (by address) and the mission's generation it counts for.
    counts_for: (usize, u64),
    coverage: terrasweep_core::survey::verify::Coverage,
    counted: usize,
}

/// A survey heatmap of the photos taken so far is painted again at most this often
/// (simulated seconds), and once the survey is done: a 512 x 512 texture a frame would cost
/// more than the rest of the frame.
const PROGRESS_REPAINT_S: f64 = 5.0;

/// The UAV model and one material per colour.
#[derive(Resource)]
struct UavModel {
    mesh: Handle<Mesh>,
    materials: Vec<Handle<StandardMaterial>>,
}

#[derive(Component)]
struct TerrainRoot;

#[derive(Component)]
struct BaseStationMast;

/// Where the sun stands, as a direction from the ground (Bevy's world: Y up, north -Z).
const TOWARDS_SUN: Vec3 = Vec3::new(-1.0, 1.2, 0.8);
/// The baked shade of ground facing away from the sun (software rendering's hillshade).
const SHADE_AMBIENT: f32 = 0.35;

fn spawn_lights(mut commands: Commands, software: Option<Res<SoftwareRendering>>) {
    commands.spawn((
        DirectionalLight {
            illuminance: 2_500.0,
            shadow_maps_enabled: software.is_none(),
            ..default()
        },
        Transform::from_translation(TOWARDS_SUN).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    commands.insert_resource(GlobalAmbientLight {
        color: Color::WHITE,
        brightness: 250.0,
        ..default()
    });
}

/// Parses `assets/uav.obj` (compiled in): vertices, normals and polygon faces.
pub fn parse_obj(text: &str) -> Result<Mesh, String> {
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut normals: Vec<[f32; 3]> = Vec::new();
    let (mut out_p, mut out_n) = (Vec::new(), Vec::new());
    for (line_no, line) in text.lines().enumerate() {
        let mut parts = line.split_whitespace();
        let bad = |what: &str| format!("uav.obj line {}: {what}", line_no + 1);
        let triple = |parts: &mut std::str::SplitWhitespace| -> Result<[f32; 3], String> {
            let v: Vec<f32> = parts.take(3).filter_map(|p| p.parse().ok()).collect();
            v.try_into().map_err(|_| bad("expected three numbers"))
        };
        match parts.next() {
            Some("v") => positions.push(triple(&mut parts)?),
            Some("vn") => normals.push(triple(&mut parts)?),
            Some("f") => {
                let corners: Vec<(usize, usize)> = parts
                    .map(|c| {
                        let mut ids = c.split('/');
                        let v = ids.next().and_then(|i| i.parse::<usize>().ok());
                        let n = ids.nth(1).and_then(|i| i.parse::<usize>().ok());
                        match (v, n) {
                            (Some(v), Some(n))
                                if v >= 1
                                    && n >= 1
                                    && v <= positions.len()
                                    && n <= normals.len() =>
                            {
                                Ok((v - 1, n - 1))
                            }
                            _ => Err(bad("a face corner must be v//vn with known indices")),
                        }
                    })
                    .collect::<Result<_, _>>()?;
                // A fan of triangles over the polygon.
                for k in 1..corners.len().saturating_sub(1) {
                    for &(v, n) in [corners[0], corners[k], corners[k + 1]].iter() {
                        out_p.push(positions[v]);
                        out_n.push(normals[n]);
                    }
                }
            }
            _ => {}
        }
    }
    if out_p.is_empty() {
        return Err("uav.obj has no faces".into());
    }
    Ok(Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, out_p)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, out_n))
}

fn load_uav_model(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let mesh = parse_obj(include_str!("../../../assets/uav.obj")).unwrap_or_else(|e| {
        warn!("{e}; drawing UAVs as boxes");
        Cuboid::new(1.9, 0.3, 1.9).into()
    });
    let materials = (0..crate::UAV_COLOURS.len())
        .map(|i| {
            materials.add(StandardMaterial {
                base_color: uav_colour(i),
                unlit: true,
                cull_mode: None,
                ..default()
            })
        })
        .collect();
    commands.insert_resource(UavModel {
        mesh: meshes.add(mesh),
        materials,
    });
}

/// Sim local (x, y, z) to the terrain root's frame (before exaggeration).
fn local_to_root(size: f64, x: f64, y: f64, z: f64) -> [f32; 3] {
    let c = size / 2.0;
    [(x - c) as f32, z as f32, (c - y) as f32]
}

/// How the terrain is lit: by the renderer (a GPU), or with the sun's shading baked into its
/// vertex colours and drawn unlit (a CPU rasteriser such as lavapipe, where the lit material's
/// per-pixel shading is most of a frame; `bench app` measures it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shading {
    Lit,
    Baked,
}

/// The sun's light on ground with this (world) normal, as a factor of its colour.
fn hillshade(normal: [f32; 3]) -> f32 {
    let lambert = Vec3::from(normal).dot(TOWARDS_SUN.normalize()).max(0.0);
    SHADE_AMBIENT + (1.0 - SHADE_AMBIENT) * lambert
}

/// A grid mesh over `[x0, x1] x [y0, y1]` with `nx` x `ny` cells sampling the terrain; cells
/// `keep` rejects are left out. UVs span the task space.
fn terrain_grid(
    t: &TaskTerrain,
    (x0, x1, nx): (f64, f64, usize),
    (y0, y1, ny): (f64, f64, usize),
    colour: impl Fn(f64) -> [f32; 4],
    keep: impl Fn(f64, f64) -> bool,
    shading: Shading,
) -> Mesh {
    let size = t.size_m;
    let mut positions = Vec::with_capacity((nx + 1) * (ny + 1));
    let mut normals = Vec::with_capacity(positions.capacity());
    let mut uvs = Vec::with_capacity(positions.capacity());
    let mut colours = Vec::with_capacity(positions.capacity());
    for j in 0..=ny {
        for i in 0..=nx {
            let x = x0 + (x1 - x0) * i as f64 / nx as f64;
            let y = y0 + (y1 - y0) * j as f64 / ny as f64;
            let z = t.elevation_m(x, y);
            positions.push(local_to_root(size, x, y, z));
            let n = t.heightfield.normal(x, y);
            let normal = [n.x as f32, n.z as f32, -n.y as f32];
            normals.push(normal);
            uvs.push([(x / size) as f32, (1.0 - y / size) as f32]);
            let [r, g, b, a] = colour(z);
            let k = match shading {
                Shading::Lit => 1.0,
                Shading::Baked => hillshade(normal),
            };
            colours.push([r * k, g * k, b * k, a]);
        }
    }
    let mut indices = Vec::with_capacity(nx * ny * 6);
    let row = (nx + 1) as u32;
    for j in 0..ny {
        for i in 0..nx {
            let cx = x0 + (x1 - x0) * (i as f64 + 0.5) / nx as f64;
            let cy = y0 + (y1 - y0) * (j as f64 + 0.5) / ny as f64;
            if !keep(cx, cy) {
                continue;
            }
            let a = j as u32 * row + i as u32;
            // Counter-clockwise seen from above (+Y), with north towards -Z.
            indices.extend([a, a + 1, a + row, a + 1, a + row + 1, a + row]);
        }
    }
    Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, normals)
    .with_inserted_attribute(Mesh::ATTRIBUTE_UV_0, uvs)
    .with_inserted_attribute(Mesh::ATTRIBUTE_COLOR, colours)
    .with_inserted_indices(Indices::U32(indices))
}

/// Hypsometric tint of the surroundings, from the task space's lowest point.
fn surroundings_colour(z: f64) -> [f32; 4] {
    let stops: [(f64, [f32; 3]); 4] = [
        (-500.0, [0.36, 0.50, 0.30]),
        (0.0, [0.45, 0.56, 0.34]),
        (800.0, [0.55, 0.47, 0.36]),
        (2500.0, [0.92, 0.92, 0.94]),
    ];
    let z = z.clamp(stops[0].0, stops[3].0);
    let k = stops.windows(2).position(|w| z <= w[1].0).unwrap_or(2);
    let ((z0, c0), (z1, c1)) = (stops[k], stops[k + 1]);
    let t = ((z - z0) / (z1 - z0)) as f32;
    [
        c0[0] + t * (c1[0] - c0[0]),
        c0[1] + t * (c1[1] - c0[1]),
        c0[2] + t * (c1[2] - c0[2]),
        1.0,
    ]
}

/// Builds the terrain's entities when the mission's terrain changes.
#[allow(clippy::too_many_arguments)]
fn rebuild_terrain(
    mut commands: Commands,
    mission: Res<LiveMission>,
    view: Option<ResMut<TerrainView>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut images: ResMut<Assets<Image>>,
    frame: Res<WorldFrame>,
    masts: Query<Entity, With<BaseStationMast>>,
    software: Option<Res<SoftwareRendering>>,
) {
    let terrain = mission.env.mission().terrain.clone();
    if let Some(view) = &view
        && Arc::ptr_eq(&view.terrain, &terrain)
    {
        return;
    }
    if let Some(view) = view {
        commands.entity(view.root).despawn();
    }
    for mast in &masts {
        commands.entity(mast).despawn();
    }
    let shading = if software.is_some() {
        Shading::Baked
    } else {
        Shading::Lit
    };
    let size = terrain.size_m;
    let tile = terrain_grid(
        &terrain,
        (0.0, size, TILE_CELLS),
        (0.0, size, TILE_CELLS),
        |_| [1.0; 4],
        |_, _| true,
        shading,
    );
    let (min, max) = terrain.heightfield.extent_m();
    let step = size / TILE_CELLS as f64 * SURROUNDINGS_COARSENING as f64;
    // Aligned with the task space's edges so the two meshes meet along them.
    let x0 = (min[0] / step).ceil() * step;
    let y0 = (min[1] / step).ceil() * step;
    let x1 = size + ((max[0] - size) / step).floor() * step;
    let y1 = size + ((max[1] - size) / step).floor() * step;
    let cells = |a: f64, b: f64| ((b - a) / step).round().max(1.0) as usize;
    let surroundings = terrain_grid(
        &terrain,
        (x0, x1, cells(x0, x1)),
        (y0, y1, cells(y0, y1)),
        surroundings_colour,
        |x, y| !(0.0..=size).contains(&x) || !(0.0..=size).contains(&y),
        shading,
    );
    let n = mission.env.plot_grid().per_side() * HEATMAP_PIXELS_PER_PLOT;
    let mut heatmap = Image::new_fill(
        Extent3d {
            width: n as u32,
            height: n as u32,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        &[UNSEEN_RGB[0], UNSEEN_RGB[1], UNSEEN_RGB[2], 255],
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    );
    heatmap.sampler = ImageSampler::nearest();
    let heatmap = images.add(heatmap);
    let tile_material = materials.add(StandardMaterial {
        base_color_texture: Some(heatmap.clone()),
        perceptual_roughness: 0.95,
        unlit: shading == Shading::Baked,
        ..default()
    });
    let surroundings_material = materials.add(StandardMaterial {
        perceptual_roughness: 1.0,
        unlit: shading == Shading::Baked,
        ..default()
    });
    let root = commands
        .spawn((
            TerrainRoot,
            Transform::from_scale(Vec3::new(1.0, frame.exaggeration, 1.0)),
            Visibility::default(),
        ))
        .id();
    let surroundings = commands
        .spawn((
            Mesh3d(meshes.add(surroundings)),
            MeshMaterial3d(surroundings_material),
            ChildOf(root),
        ))
        .id();
    commands.spawn((
        Mesh3d(meshes.add(tile)),
        MeshMaterial3d(tile_material.clone()),
        ChildOf(root),
    ));
    // The base station: a red mast standing on the ground (not scaled with the terrain).
    let bs = mission.env.network().base_station_m();
    let foot = frame.world_from_local(Point3::new(bs.x, bs.y, terrain.elevation_m(bs.x, bs.y)));
    commands.spawn((
        BaseStationMast,
        Mesh3d(meshes.add(Cylinder::new(6.0, 60.0))),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgb(0.9, 0.1, 0.1),
            unlit: true,
            ..default()
        })),
        Transform::from_translation(foot + Vec3::Y * 30.0),
    ));
    commands.insert_resource(TerrainView {
        terrain,
        root,
        surroundings,
        heatmap,
        painted: None,
        tile_material,
        survey_heatmap: None,
        survey_progress: None,
    });
}

/// Viridis at a few stops: the quality of a DP from 0 (purple) to 1 (yellow).
pub fn quality_rgb(q: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = q.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let k = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - k as f32;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    [0, 1, 2].map(|c| (a[c] + f * (b[c] - a[c])).round() as u8)
}

/// The colour of a cell seen by `count` photos when the targets ask for `min_photos`: red
/// short of it, then viridis from it (purple) to three times it (yellow).
pub fn photos_rgb(count: u32, min_photos: u32) -> [u8; 3] {
    if count < min_photos {
        return SHORT_RGB;
    }
    let over = (count - min_photos) as f32 / (2 * min_photos.max(1)) as f32;
    quality_rgb(over)
}

/// The colour of a cell's best GSD against the target: viridis from half the target (purple)
/// to the target and 10 % over it (yellow), red beyond.
pub fn gsd_rgb(gsd_cm: f32, target_cm: f32) -> [u8; 3] {
    if !gsd_cm.is_finite() {
        return UNSEEN_RGB;
    }
    if gsd_cm > 1.1 * target_cm {
        return SHORT_RGB;
    }
    quality_rgb((gsd_cm - 0.5 * target_cm) / (0.6 * target_cm))
}

/// Counts the photos a survey has taken since the last frame into its progress.
fn count_survey_photos(mission: Res<LiveMission>, view: Option<ResMut<TerrainView>>) {
    let (Some(mut view), Some(survey)) = (view, mission.survey()) else {
        return;
    };
    let v = &survey.start.verification;
    let counts_for = (Arc::as_ptr(v) as usize, mission.generation);
    let taken = survey.pilot.photos();
    let stale = view
        .survey_progress
        .as_ref()
        .is_none_or(|p| p.counts_for != counts_for || p.counted > taken.len());
    if stale {
        view.survey_progress = Some(SurveyProgress {
            counts_for,
            coverage: terrasweep_core::survey::verify::Coverage::none(v.grid.len()),
            counted: 0,
        });
    }
    let Some(progress) = view.survey_progress.as_mut() else {
        return;
    };
    let terrain = mission.env.terrain();
    let clearance_m = mission.env.scenario().detection.occlusion_clearance_m;
    for photo in &taken[progress.counted..] {
        progress.coverage.add_photo(
            &v.grid,
            terrain,
            &survey.start.camera,
            &photo.pose,
            clearance_m,
        );
    }
    progress.counted = taken.len();
}

/// Shows the heatmap the view asks for on the tile: the DPs' (painted by [`paint_heatmap`]),
/// or a survey's: the photos taken so far (painted again as they are taken), or its plan's.
fn show_heatmap(
    mission: Res<LiveMission>,
    settings: Res<SceneSettings>,
    view: Option<ResMut<TerrainView>>,
    mut images: ResMut<Assets<Image>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let Some(mut view) = view else { return };
    let survey = mission.survey();
    let now_s = mission.env.time_s();
    let current = view.survey_heatmap.as_ref().map(|(_, k, at)| (*k, *at));
    let wanted = match (settings.heatmap, survey) {
        (HeatmapView::Coverage, _) | (_, None) => None,
        (v, Some(s)) => {
            let key = SurveyHeatmapKey {
                verification: Arc::as_ptr(&s.start.verification) as usize,
                view: v,
                taken: (!settings.survey_planned)
                    .then(|| view.survey_progress.as_ref().map_or(0, |p| p.counted)),
            };
            // Photos taken since the last paint wait for the next repaint, unless the survey
            // is done (or time went back: a reset).
            let painted_lately = current.filter(|(c, at)| {
                c.verification == key.verification
                    && c.view == key.view
                    && c.taken.is_some()
                    && key.taken.is_some()
                    && (0.0..PROGRESS_REPAINT_S).contains(&(now_s - at))
                    && !s.pilot.is_finished(&mission.env)
            });
            Some(painted_lately.map_or(key, |(c, _)| c))
        }
    };
    let texture = match (wanted, survey) {
        (Some(key), Some(s)) if current.map(|(c, _)| c) != Some(key) => {
            let v = &s.start.verification;
            let coverage = match (key.taken, &view.survey_progress) {
                (Some(_), Some(p)) => &p.coverage,
                _ => &v.coverage,
            };
            let image = survey_image(
                &view.terrain,
                &v.grid,
                coverage,
                v.min_photos,
                s.start.targets.gsd_cm as f32,
                key.view,
            );
            let handle = images.add(image);
            view.survey_heatmap = Some((handle.clone(), key, now_s));
            Some(handle)
        }
        (Some(_), _) => return,
        (None, _) if current.is_some() => {
            view.survey_heatmap = None;
            Some(view.heatmap.clone())
        }
        (None, _) => return,
    };
    if let (Some(t), Some(mut m)) = (texture, materials.get_mut(&view.tile_material)) {
        m.base_color_texture = Some(t);
    }
}

/// A survey's heatmap over the task space: each texel the colour of the cell it lies in, by
/// `coverage` (the plan's, or the photos taken so far).
fn survey_image(
    terrain: &TaskTerrain,
    grid: &terrasweep_core::survey::verify::CellGrid,
    coverage: &terrasweep_core::survey::verify::Coverage,
    min_photos: u32,
    target_gsd_cm: f32,
    what: HeatmapView,
) -> Image {
    let n = SURVEY_TEXELS;
    let size = terrain.size_m;
    let georef = terrain.georef.as_ref();
    let mut data = vec![0u8; n * n * 4];
    for row in 0..n {
        for col in 0..n {
            // Image rows run from the north.
            let p = terrasweep_core::geometry::Point2::new(
                (col as f64 + 0.5) / n as f64 * size,
                (1.0 - (row as f64 + 0.5) / n as f64) * size,
            );
            let rgb = match grid.cell_at(georef, p) {
                Some(c) if grid.is_surveyed(c) => match what {
                    HeatmapView::Gsd => gsd_rgb(coverage.best_gsd_cm[c], target_gsd_cm),
                    _ => photos_rgb(coverage.count[c], min_photos),
                },
                _ => OUTSIDE_RGB,
            };
            let i = (row * n + col) * 4;
            data[i..i + 3].copy_from_slice(&rgb);
            data[i + 3] = 255;
        }
    }
    let mut image = Image::new(
        Extent3d {
            width: n as u32,
            height: n as u32,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        data,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    );
    image.sampler = ImageSampler::nearest();
    image
}

/// Rewrites the heatmap when the visitation map may have changed (a detection step, a new
/// episode or mission).
fn paint_heatmap(
    mission: Res<LiveMission>,
    view: Option<ResMut<TerrainView>>,
    mut images: ResMut<Assets<Image>>,
) {
    let Some(mut view) = view else { return };
    let env = &mission.env;
    let stamp = (mission.generation, env.step_index() / env.detection_every());
    if view.painted == Some(stamp) {
        return;
    }
    let Some(mut image) = images.get_mut(&view.heatmap) else {
        return;
    };
    let plots = env.plot_grid();
    let n = plots.per_side();
    let px = HEATMAP_PIXELS_PER_PLOT;
    let side = n * px;
    let Some(data) = image.data.as_mut() else {
        return;
    };
    if data.len() != side * side * 4 {
        return;
    }
    let map = env.visitation_map();
    let surveyed = env.mission().surveyed_plots();
    for row in 0..side {
        // Image rows run from the north; DP rows from the south.
        let (plot_row, within_y) = (n - 1 - row / px, row % px);
        for col in 0..side {
            let (plot_col, within_x) = (col / px, col % px);
            let k = plots.index([plot_col, plot_row]);
            let m = map[k];
            // Outside the area or in a no-fly zone's margin: not surveyed, so no heatmap.
            let mut rgb = if !surveyed[k] {
                OUTSIDE_RGB
            } else if m > 0.0 {
                quality_rgb(m)
            } else {
                UNSEEN_RGB
            };
            if within_x == px - 1 || within_y == px - 1 {
                rgb = rgb.map(|c| (c as f32 * 0.7) as u8);
            }
            let i = (row * side + col) * 4;
            data[i..i + 3].copy_from_slice(&rgb);
        }
    }
    view.painted = Some(stamp);
}

/// Gives a UAV entity its model and colour as soon as it is spawned.
fn dress_uav(
    added: On<Add, Uav>,
    mut commands: Commands,
    model: Option<Res<UavModel>>,
    uavs: Query<&Uav>,
) {
    let (Some(model), Ok(uav)) = (model, uavs.get(added.entity)) else {
        return;
    };
    commands.entity(added.entity).insert((
        Mesh3d(model.mesh.clone()),
        MeshMaterial3d(model.materials[uav.index % model.materials.len()].clone()),
    ));
}

/// UAV models are drawn at the size the view asks for.
fn scale_uavs(settings: Res<SceneSettings>, mut uavs: Query<&mut Transform, With<Uav>>) {
    let scale = Vec3::splat(settings.uav_size_m / 1.96);
    for mut t in &mut uavs {
        t.scale = scale;
    }
}

/// The terrain (and the base station on it) follow the vertical exaggeration.
fn apply_exaggeration(
    frame: Res<WorldFrame>,
    view: Option<Res<TerrainView>>,
    mission: Res<LiveMission>,
    mut roots: Query<&mut Transform, (With<TerrainRoot>, Without<BaseStationMast>)>,
    mut masts: Query<&mut Transform, (With<BaseStationMast>, Without<TerrainRoot>)>,
) {
    let Some(view) = view else { return };
    if !(frame.is_changed() || view.is_changed()) {
        return;
    }
    for mut t in &mut roots {
        t.scale.y = frame.exaggeration;
    }
    let bs = mission.env.network().base_station_m();
    let foot = frame.world_from_local(Point3::new(
        bs.x,
        bs.y,
        view.terrain.elevation_m(bs.x, bs.y),
    ));
    for mut t in &mut masts {
        t.translation = foot + Vec3::Y * 30.0;
    }
}

fn toggle_surroundings(
    settings: Res<SceneSettings>,
    view: Option<Res<TerrainView>>,
    mut visibility: Query<&mut Visibility>,
) {
    let Some(view) = view else { return };
    if (settings.is_changed() || view.is_changed())
        && let Ok(mut v) = visibility.get_mut(view.surroundings)
    {
        *v = if settings.show_surroundings {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_uav_model_parses() {
        let mesh = parse_obj(include_str!("../../../assets/uav.obj")).unwrap();
        let count = mesh.count_vertices();
        assert!(count > 300 && count.is_multiple_of(3), "{count}");
        assert!(parse_obj("v 0 0 0\nf 1//1 2//1 3//1\n").is_err());
        assert!(parse_obj("# nothing\n").is_err());
    }

    #[test]
    fn survey_colours_mark_what_falls_short_in_red() {
        assert_eq!(photos_rgb(11, 12), SHORT_RGB);
        assert_eq!(photos_rgb(12, 12), quality_rgb(0.0));
        assert_eq!(photos_rgb(36, 12), quality_rgb(1.0));
        assert_eq!(photos_rgb(24, 12), quality_rgb(0.5));
        assert_eq!(gsd_rgb(2.8, 2.5), SHORT_RGB);
        assert_eq!(gsd_rgb(2.75, 2.5), quality_rgb(1.0));
        assert_eq!(gsd_rgb(f32::NAN, 2.5), UNSEEN_RGB);
    }

    #[test]
    fn quality_colours_run_from_purple_to_yellow() {
        assert_eq!(quality_rgb(0.0), [68, 1, 84]);
        assert_eq!(quality_rgb(1.0), [253, 231, 37]);
        assert_eq!(quality_rgb(2.0), [253, 231, 37]);
        assert_eq!(quality_rgb(0.5), [33, 145, 140]);
    }
}
