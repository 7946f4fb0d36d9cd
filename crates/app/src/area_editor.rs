//! Drawing a survey area or a no-fly zone on the terrain: left click places a vertex where the
//! pointer meets the ground, left drag moves the vertex under the pointer, right click deletes
//! it. The Mission section starts and finishes a drawing (`ui::controls_panel`); a finished
//! polygon is saved as GeoJSON and the mission flown again with it (`dialogs`). While drawing,
//! the left button belongs to the editor, not to the camera's orbit.

use crate::WorldFrame;
use crate::mission::{LiveMission, MissionSet};
use bevy::prelude::*;
use bevy_egui::input::EguiWantsInput;
use terrasweep_core::geometry::{Point2, Point3};
use terrasweep_core::terrain::TaskTerrain;

pub struct AreaEditorPlugin;

impl Plugin for AreaEditorPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<AreaEditor>().add_systems(
            Update,
            (edit_with_pointer, draw_drawing)
                .chain()
                .after(MissionSet::Sync),
        );
    }
}

/// What a drawing becomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DrawingKind {
    Area,
    NoFly,
    /// One point: where every UAV takes off (their pads in a row from it).
    Takeoff,
}

/// A polygon being drawn, in the task space's local metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Drawing {
    pub kind: DrawingKind,
    pub vertices_m: Vec<Point2>,
    dragging: Option<usize>,
}

#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct AreaEditor {
    pub drawing: Option<Drawing>,
}

/// How near the pointer, in pixels, a vertex is picked.
const PICK_PX: f32 = 12.0;

impl AreaEditor {
    pub fn is_drawing(&self) -> bool {
        self.drawing.is_some()
    }

    pub fn start(&mut self, kind: DrawingKind, vertices_m: Vec<Point2>) {
        self.drawing = Some(Drawing {
            kind,
            vertices_m,
            dragging: None,
        });
    }
}

impl Drawing {
    /// The vertex within `PICK_PX` of the pointer (nearest first), given each vertex's place
    /// on the screen.
    fn picked(&self, on_screen: impl Fn(Point2) -> Option<Vec2>, pointer: Vec2) -> Option<usize> {
        self.vertices_m
            .iter()
            .enumerate()
            .filter_map(|(k, &v)| on_screen(v).map(|p| (k, p.distance(pointer))))
            .filter(|&(_, d)| d <= PICK_PX)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k)
    }

    /// A new vertex goes into the edge it lies nearest to (at the end for fewer than three); a
    /// takeoff site is one point, moved by each click.
    fn insert(&mut self, q: Point2) {
        if self.kind == DrawingKind::Takeoff {
            self.vertices_m = vec![q];
            return;
        }
        let n = self.vertices_m.len();
        if n < 3 {
            self.vertices_m.push(q);
            return;
        }
        let to_segment = |a: Point2, b: Point2| {
            let ab = b - a;
            let t = ((q - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
            (a + ab * t - q).norm()
        };
        let best = (0..n)
            .min_by(|&i, &j| {
                let di = to_segment(self.vertices_m[i], self.vertices_m[(i + 1) % n]);
                let dj = to_segment(self.vertices_m[j], self.vertices_m[(j + 1) % n]);
                di.total_cmp(&dj)
            })
            .unwrap_or(n - 1);
        self.vertices_m.insert(best + 1, q);
    }
}

/// Where a ray from the camera first meets the terrain inside the task space, local metres.
pub fn ground_under(ray: Ray3d, frame: &WorldFrame, terrain: &TaskTerrain) -> Option<Point2> {
    let c = frame.size_m / 2.0;
    let local = |w: Vec3| {
        (
            Point2::new((w.x + c) as f64, (c - w.z) as f64),
            (w.y / frame.exaggeration) as f64,
        )
    };
    let above = |t: f32| {
        let (q, z) = local(ray.origin + *ray.direction * t);
        z - terrain.elevation_m(
            q.x.clamp(0.0, terrain.size_m),
            q.y.clamp(0.0, terrain.size_m),
        )
    };
    const STEP: f32 = 5.0;
    let far = 4.0 * frame.size_m + 50_000.0;
    let (mut lo, mut t) = (0.0f32, 0.0f32);
    while t < far {
        if above(t) <= 0.0 {
            // Bisect between the last point above the ground and this one.
            let mut hi = t;
            for _ in 0..30 {
                let mid = (lo + hi) / 2.0;
                if above(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let (q, _) = local(ray.origin + *ray.direction * hi);
            let inside =
                (0.0..=terrain.size_m).contains(&q.x) && (0.0..=terrain.size_m).contains(&q.y);
            return inside.then_some(q);
        }
        lo = t;
        t += STEP;
    }
    None
}

fn edit_with_pointer(
    mut editor: ResMut<AreaEditor>,
    mouse: Option<Res<ButtonInput<MouseButton>>>,
    wants: Option<Res<EguiWantsInput>>,
    windows: Query<&Window>,
    // The scene's camera (egui draws through a Camera2d of its own).
    cameras: Query<(&Camera, &GlobalTransform), With<Camera3d>>,
    mission: Res<LiveMission>,
    frame: Res<WorldFrame>,
) {
    let (Some(drawing), Some(mouse)) = (editor.drawing.as_mut(), mouse) else {
        return;
    };
    if wants.is_some_and(|w| w.wants_any_pointer_input()) {
        return;
    }
    let (Some(pointer), Some((camera, transform))) = (
        windows.iter().find_map(Window::cursor_position),
        cameras.iter().next(),
    ) else {
        return;
    };
    let terrain = &*mission.env.mission().terrain;
    let on_screen = |v: Point2| {
        let p = Point3::new(v.x, v.y, terrain.elevation_m(v.x, v.y));
        camera
            .world_to_viewport(transform, frame.world_from_local(p))
            .ok()
    };
    let ground = camera
        .viewport_to_world(transform, pointer)
        .ok()
        .and_then(|ray| ground_under(ray, &frame, terrain));
    if mouse.just_pressed(MouseButton::Left) {
        drawing.dragging = drawing.picked(on_screen, pointer);
        if drawing.dragging.is_none()
            && let Some(q) = ground
        {
            drawing.insert(q);
        }
    }
    if mouse.pressed(MouseButton::Left)
        && let (Some(k), Some(q)) = (drawing.dragging, ground)
    {
        drawing.vertices_m[k] = q;
    }
    if mouse.just_released(MouseButton::Left) {
        drawing.dragging = None;
    }
    if mouse.just_pressed(MouseButton::Right)
        && let Some(k) = drawing.picked(on_screen, pointer)
    {
        drawing.vertices_m.remove(k);
    }
}

fn draw_drawing(
    mut gizmos: Gizmos,
    editor: Res<AreaEditor>,
    mission: Res<LiveMission>,
    frame: Res<WorldFrame>,
) {
    let Some(drawing) = &editor.drawing else {
        return;
    };
    let terrain = &*mission.env.mission().terrain;
    let at = |v: Point2| {
        frame.world_from_local(Point3::new(v.x, v.y, terrain.elevation_m(v.x, v.y) + 4.0))
    };
    let colour = match drawing.kind {
        DrawingKind::Area => Color::srgb(1.0, 0.9, 0.1),
        DrawingKind::NoFly => Color::srgb(1.0, 0.4, 0.1),
        DrawingKind::Takeoff => Color::srgb(1.0, 1.0, 1.0),
    };
    let mut ring: Vec<Vec3> = drawing.vertices_m.iter().map(|&v| at(v)).collect();
    if ring.len() >= 3 && drawing.kind != DrawingKind::Takeoff {
        ring.push(ring[0]);
    }
    gizmos.linestrip(ring, colour);
    for &v in &drawing.vertices_m {
        gizmos.sphere(Isometry3d::from_translation(at(v)), 12.0, colour);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vertex_goes_into_the_nearest_edge_and_is_picked_within_a_few_pixels() {
        let mut d = Drawing {
            kind: DrawingKind::Area,
            vertices_m: vec![
                Point2::new(0.0, 0.0),
                Point2::new(100.0, 0.0),
                Point2::new(100.0, 100.0),
            ],
            dragging: None,
        };
        // Beside the edge from (100, 100) back to (0, 0): goes last.
        d.insert(Point2::new(40.0, 60.0));
        assert_eq!(d.vertices_m[3], Point2::new(40.0, 60.0));
        // Beside the first edge: goes second.
        d.insert(Point2::new(50.0, -5.0));
        assert_eq!(d.vertices_m[1], Point2::new(50.0, -5.0));
        let screen = |v: Point2| Some(Vec2::new(v.x as f32, v.y as f32));
        assert_eq!(d.picked(screen, Vec2::new(98.0, 3.0)), Some(2));
        assert_eq!(d.picked(screen, Vec2::new(70.0, 50.0)), None);
    }

    #[test]
    fn a_ray_meets_the_ground_where_the_terrain_is() {
        let terrain = TaskTerrain::synthetic("slope".into(), 2000.0, |x, _| x * 0.1);
        let frame = WorldFrame {
            size_m: 2000.0,
            exaggeration: 1.5,
        };
        // Straight down over local (1500, 500): world x = 500, z = 500.
        let ray = Ray3d::new(Vec3::new(500.0, 5000.0, 500.0), Dir3::NEG_Y);
        let q = ground_under(ray, &frame, &terrain).unwrap();
        assert!((q - Point2::new(1500.0, 500.0)).norm() < 0.01, "{q}");
        // Up into the sky: nowhere.
        assert!(
            ground_under(
                Ray3d::new(Vec3::new(0.0, 1000.0, 0.0), Dir3::Y),
                &frame,
                &terrain
            )
            .is_none()
        );
    }
}
