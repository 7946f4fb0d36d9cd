//! The camera: orbit (left drag), pan (right or middle drag), zoom (wheel); a top-down map view
//! (the paper's Figure 12, `T`) and a 3D view (Figure 13, `V`).

use crate::capture::{OffscreenTarget, RunRecord, SoftwareRendering, ViewLayout};
use crate::mission::LiveMission;
use crate::{LaunchOptions, WorldFrame};
use bevy::camera::Viewport;
use bevy::camera::{RenderTarget, ScalingMode};
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll, MouseScrollUnit};
use bevy::prelude::*;
use bevy_egui::PrimaryEguiContext;
use bevy_egui::input::EguiWantsInput;

pub struct CameraPlugin;

/// The part of the picture the panels leave free, as the UI found it this frame: the camera
/// centres the scene there and, until the operator zooms or pans, sizes it to fit.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct FreeView {
    /// Its centre from the picture's, as a fraction of the picture's height (x right, y down).
    pub centre_shift: Vec2,
    /// Its width and height as fractions of the picture's height.
    pub size: Vec2,
    /// Its corners in physical pixels of the picture, `[x0, y0, x1, y1]`.
    pub rect_px: [f32; 4],
}

impl Default for FreeView {
    fn default() -> Self {
        FreeView {
            centre_shift: Vec2::ZERO,
            size: Vec2::new(16.0 / 9.0, 1.0),
            rect_px: [0.0; 4],
        }
    }
}

impl Plugin for CameraPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<FreeView>()
            .add_systems(Startup, spawn_camera)
            .add_systems(
                Update,
                (view_keys, orbit_controls, place_camera, measure_layout).chain(),
            );
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewMode {
    /// Looking straight down, north up, orthographic.
    TopDown,
    /// Orbiting in perspective.
    Perspective,
}

/// Where the camera looks from.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    pub mode: ViewMode,
    pub focus: Vec3,
    /// Radians about the vertical, 0 looking north.
    pub yaw: f32,
    /// Radians above the horizon.
    pub pitch: f32,
    pub distance: f32,
    /// The distance is chosen each frame so the whole task space fits the free part of the
    /// picture (a view as opened); zooming or panning ends it.
    pub fit: bool,
}

impl OrbitCamera {
    pub fn three_d(frame: &WorldFrame) -> OrbitCamera {
        OrbitCamera {
            mode: ViewMode::Perspective,
            focus: Vec3::ZERO,
            yaw: 0.6,
            pitch: 0.62,
            distance: frame.size_m * 1.9,
            fit: true,
        }
    }

    pub fn top_down(frame: &WorldFrame) -> OrbitCamera {
        OrbitCamera {
            mode: ViewMode::TopDown,
            focus: Vec3::ZERO,
            yaw: 0.0,
            pitch: std::f32::consts::FRAC_PI_2,
            distance: frame.size_m * 1.2,
            fit: true,
        }
    }
}

fn spawn_camera(
    mut commands: Commands,
    frame: Res<WorldFrame>,
    options: Option<Res<LaunchOptions>>,
    target: Option<Res<OffscreenTarget>>,
    software: Option<Res<SoftwareRendering>>,
) {
    let orbit = match options.map(|o| o.0.view) {
        Some(ViewMode::TopDown) => OrbitCamera::top_down(&frame),
        _ => OrbitCamera::three_d(&frame),
    };
    let msaa = if software.is_some() {
        Msaa::Off
    } else {
        Msaa::default()
    };
    let mut scene = commands.spawn((
        Camera3d::default(),
        orbit,
        // Colours on screen are the scene's own (the snapshot test looks for them).
        Tonemapping::None,
        Transform::default(),
        msaa,
    ));
    if let Some(target) = &target {
        scene.insert(RenderTarget::Image(target.0.clone().into()));
    }
    // The panels have a camera of their own over the whole picture, drawn after the scene's:
    // the scene's camera draws only what the panels leave free (its viewport, set by
    // `place_camera`), so no pixel is shaded under a panel (on a CPU rasteriser such as
    // lavapipe, most of a frame's time), and egui draws within its camera's viewport.
    let mut panels = commands.spawn((
        Camera2d,
        Camera {
            order: 1,
            clear_color: ClearColorConfig::None,
            ..default()
        },
        Tonemapping::None,
        msaa,
        PrimaryEguiContext,
    ));
    if let Some(target) = target {
        panels.insert(RenderTarget::Image(target.0.clone().into()));
    }
}

fn view_keys(
    keys: Option<Res<ButtonInput<KeyCode>>>,
    wants: Option<Res<EguiWantsInput>>,
    frame: Res<WorldFrame>,
    mut cameras: Query<&mut OrbitCamera>,
) {
    let Some(keys) = keys else { return };
    if wants.is_some_and(|w| w.wants_any_keyboard_input()) {
        return;
    }
    for mut orbit in &mut cameras {
        if keys.just_pressed(KeyCode::KeyT) {
            *orbit = OrbitCamera::top_down(&frame);
        }
        if keys.just_pressed(KeyCode::KeyV) {
            *orbit = OrbitCamera::three_d(&frame);
        }
    }
}

fn orbit_controls(
    mouse: Option<Res<ButtonInput<MouseButton>>>,
    motion: Option<Res<AccumulatedMouseMotion>>,
    scroll: Option<Res<AccumulatedMouseScroll>>,
    wants: Option<Res<EguiWantsInput>>,
    editor: Option<Res<crate::area_editor::AreaEditor>>,
    mut cameras: Query<&mut OrbitCamera>,
) {
    let (Some(mouse), Some(motion), Some(scroll)) = (mouse, motion, scroll) else {
        return;
    };
    if wants.is_some_and(|w| w.wants_any_pointer_input()) {
        return;
    }
    let wheel = match scroll.unit {
        MouseScrollUnit::Line => scroll.delta.y,
        MouseScrollUnit::Pixel => scroll.delta.y / 40.0,
    };
    for mut orbit in &mut cameras {
        let d = motion.delta;
        // While a polygon is drawn the left button places and drags its vertices.
        let drawing = editor.as_ref().is_some_and(|e| e.is_drawing());
        if mouse.pressed(MouseButton::Left) && orbit.mode == ViewMode::Perspective && !drawing {
            orbit.yaw -= d.x * 0.005;
            orbit.pitch = (orbit.pitch + d.y * 0.005).clamp(0.05, 1.55);
        }
        if mouse.pressed(MouseButton::Right) || mouse.pressed(MouseButton::Middle) {
            // Pan in the ground plane, scaled so the ground follows the pointer roughly.
            let k = orbit.distance * 0.0012;
            let (s, c) = orbit.yaw.sin_cos();
            let right = Vec3::new(c, 0.0, -s);
            let forward = Vec3::new(-s, 0.0, -c);
            orbit.focus += (-d.x * right + d.y * forward) * k;
            orbit.fit &= d == Vec2::ZERO;
        }
        if wheel != 0.0 {
            orbit.distance = (orbit.distance * 0.9f32.powf(wheel)).clamp(50.0, 20_000.0);
            orbit.fit = false;
        }
    }
}

/// The camera distance at which the task space (its ground square and its relief, drawn
/// exaggerated) fits a free part of `free` picture heights: for a perspective view its
/// bounding sphere (with a margin) inside the free part's smaller side; for the top-down view (the distance
/// is the picture's height in metres there) the square with a 5 % margin.
pub fn fitting_distance(mode: ViewMode, frame: &WorldFrame, relief_m: f32, free: Vec2) -> f32 {
    let side = free.x.min(free.y).max(0.05);
    match mode {
        ViewMode::TopDown => 1.1 * frame.size_m / side,
        ViewMode::Perspective => {
            let half_fov = PerspectiveProjection::default().fov / 2.0;
            // 15 % more: seen off-axis (the view shifted into the free part), a sphere
            // draws a little wider than its angular radius says.
            let radius = (0.5 * std::f32::consts::SQRT_2 * frame.size_m)
                .hypot(0.5 * relief_m * frame.exaggeration)
                * 1.15;
            (radius / (side * half_fov.tan())).max(radius * 1.05)
        }
    }
}

fn place_camera(
    frame: Res<WorldFrame>,
    mission: Res<LiveMission>,
    free: Res<FreeView>,
    mut cameras: Query<(
        &mut OrbitCamera,
        &mut Transform,
        &mut Projection,
        Option<&mut Camera>,
    )>,
    mut relief_of: Local<Option<(u64, f32)>>,
) {
    // Look at the middle of the task space's height range (worked out once per mission).
    let relief = match *relief_of {
        Some((generation, relief)) if generation == mission.generation => relief,
        _ => {
            let relief = mission.env.terrain().relief_m() as f32;
            *relief_of = Some((mission.generation, relief));
            relief
        }
    };
    for (mut orbit, mut transform, mut projection, camera) in &mut cameras {
        // The scene is drawn into the free part alone where the picture's size is known
        // (with the render plugins); the picture is then that part, centred there already.
        let viewport = camera
            .as_ref()
            .and_then(|c| free_viewport(&free, c.physical_target_size()?));
        let (fit_size, shift) = match &viewport {
            Some(v) => (
                Vec2::new(v.physical_size.x as f32 / v.physical_size.y as f32, 1.0),
                Vec2::ZERO,
            ),
            None => (free.size, free.centre_shift),
        };
        if let Some(mut camera) = camera
            && !same_viewport(camera.viewport.as_ref(), viewport.as_ref())
        {
            camera.viewport = viewport;
        }
        if orbit.fit {
            let d = fitting_distance(orbit.mode, &frame, relief, fit_size);
            if (orbit.distance - d).abs() > 1e-3 * d {
                orbit.distance = d;
            }
        }
        let focus = orbit.focus + Vec3::Y * relief * 0.5 * frame.exaggeration;
        match orbit.mode {
            ViewMode::TopDown => {
                *transform = Transform::from_translation(
                    focus + Vec3::Y * (orbit.distance + relief * frame.exaggeration),
                )
                .looking_at(focus, Vec3::NEG_Z);
                let height = orbit.distance;
                let current = match *projection {
                    Projection::Orthographic(ref o) => match o.scaling_mode {
                        ScalingMode::FixedVertical { viewport_height } => Some(viewport_height),
                        _ => None,
                    },
                    _ => None,
                };
                if current != Some(height) {
                    *projection = Projection::Orthographic(OrthographicProjection {
                        scaling_mode: ScalingMode::FixedVertical {
                            viewport_height: height,
                        },
                        far: 100_000.0,
                        ..OrthographicProjection::default_3d()
                    });
                }
            }
            ViewMode::Perspective => {
                let (sy, cy) = orbit.yaw.sin_cos();
                let (sp, cp) = orbit.pitch.sin_cos();
                let offset = Vec3::new(cp * sy, sp, cp * cy) * orbit.distance;
                *transform = Transform::from_translation(focus + offset).looking_at(focus, Vec3::Y);
                if !matches!(*projection, Projection::Perspective(_)) {
                    *projection = Projection::Perspective(PerspectiveProjection {
                        far: 100_000.0,
                        ..default()
                    });
                } else if let Projection::Perspective(p) = projection.as_mut()
                    && p.far < 100_000.0
                {
                    p.far = 100_000.0;
                }
            }
        }
        // Move the camera sideways so the focus shows in the middle of the free area.
        let view_height = match projection.as_ref() {
            Projection::Orthographic(o) => match o.scaling_mode {
                ScalingMode::FixedVertical { viewport_height } => viewport_height,
                _ => 0.0,
            },
            Projection::Perspective(p) => 2.0 * orbit.distance * (p.fov / 2.0).tan(),
            _ => 0.0,
        };
        let (right, up) = (transform.right(), transform.up());
        transform.translation -= (right * shift.x - up * shift.y) * view_height;
    }
}

/// The free part of the picture as whole pixels inside a target of `target_px`; none when
/// the panels leave less than a pixel or the UI has not measured it yet.
fn free_viewport(free: &FreeView, target_px: UVec2) -> Option<Viewport> {
    let [x0, y0, x1, y1] = free.rect_px;
    let clamp = |v: f32, max: u32| (v.max(0.0) as u32).min(max);
    let (x0, y0) = (
        clamp(x0.floor(), target_px.x),
        clamp(y0.floor(), target_px.y),
    );
    let (x1, y1) = (clamp(x1.ceil(), target_px.x), clamp(y1.ceil(), target_px.y));
    (x1 > x0 && y1 > y0).then(|| Viewport {
        physical_position: UVec2::new(x0, y0),
        physical_size: UVec2::new(x1 - x0, y1 - y0),
        ..default()
    })
}

/// Viewport has no `PartialEq`; assigning it anew each frame would mark the camera changed.
fn same_viewport(a: Option<&Viewport>, b: Option<&Viewport>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => {
            a.physical_position == b.physical_position
                && a.physical_size == b.physical_size
                && a.depth == b.depth
        }
        (a, b) => a.is_none() && b.is_none(),
    }
}

/// Projects the task space's box (its ground square from the lowest to the highest ground,
/// drawn exaggerated) into the picture, beside the free part, for the run's caller
/// ([`RunRecord`]'s layout: `bench app --json` reports the last frame's).
fn measure_layout(
    frame: Res<WorldFrame>,
    mission: Res<LiveMission>,
    free: Res<FreeView>,
    cameras: Query<(&Camera, &Transform), With<OrbitCamera>>,
    record: Option<Res<RunRecord>>,
) {
    let relief = mission.env.terrain().relief_m() as f32 * frame.exaggeration;
    let half = frame.size_m / 2.0;
    let Some((camera, transform)) = cameras.iter().next() else {
        return;
    };
    let global = GlobalTransform::from(*transform);
    let mut rect = [
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    ];
    for x in [-half, half] {
        for z in [-half, half] {
            for y in [0.0, relief] {
                let Ok(p) = camera.world_to_viewport(&global, Vec3::new(x, y, z)) else {
                    return;
                };
                rect = [
                    rect[0].min(p.x),
                    rect[1].min(p.y),
                    rect[2].max(p.x),
                    rect[3].max(p.y),
                ];
            }
        }
    }
    // world_to_viewport is in logical pixels; the free rectangle in physical ones.
    let scale = camera.target_scaling_factor().unwrap_or(1.0);
    if let Some(record) = record
        && let Ok(mut data) = record.0.lock()
    {
        data.layout = Some(ViewLayout {
            free_px: free.rect_px,
            terrain_px: rect.map(|v| v * scale),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn free(rect_px: [f32; 4]) -> FreeView {
        FreeView {
            rect_px,
            ..FreeView::default()
        }
    }

    #[test]
    fn the_scenes_viewport_covers_the_free_part_in_whole_pixels_inside_the_picture() {
        // The viewport holds every pixel the free part touches and never a pixel outside
        // the picture (wgpu refuses a viewport past its target), and there is none for a
        // free part under a pixel or one not yet measured.
        let target = UVec2::new(1280, 720);
        let v = free_viewport(&free([307.44, 0.0, 857.97, 697.0]), target).unwrap();
        assert_eq!(v.physical_position, UVec2::new(307, 0));
        assert_eq!(v.physical_size, UVec2::new(551, 697));
        let v = free_viewport(&free([-5.0, -1.0, 1400.0, 800.0]), target).unwrap();
        assert_eq!(v.physical_position, UVec2::ZERO);
        assert_eq!(v.physical_size, target);
        assert!(free_viewport(&free([0.0; 4]), target).is_none());
        assert!(free_viewport(&free([600.0, 10.0, 600.0, 400.0]), target).is_none());
        assert!(free_viewport(&free([1290.0, 0.0, 1300.0, 720.0]), target).is_none());
    }
}
