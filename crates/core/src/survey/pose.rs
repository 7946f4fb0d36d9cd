//! Where a photo is taken from and which way the camera looks, and what it sees there: rays
//! through the image, the image point of a place on the ground, the ground a pixel covers
//! (the GSD on sloped ground) and the image's corners cast onto the DEM.
//!
//! The camera frame: yaw clockwise from north, pitch from the horizon (-90 looks straight
//! down). The image's height runs along the yaw (its top edge ahead for a nadir photo) and its
//! width across it (to the right of the yaw). An image point is `(a, b)` in [-1, 1]^2: `a`
//! across (+1 the right edge), `b` along (+1 the top edge).

use crate::geometry::{Point3, Vector3};
use crate::survey::camera::Camera;
use crate::terrain::TaskTerrain;

/// A camera's position and attitude when it takes a photo.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Pose {
    pub position_m: Point3,
    /// Clockwise from north, degrees.
    pub yaw_deg: f64,
    /// From the horizon, degrees: -90 is nadir.
    pub pitch_deg: f64,
}

/// Where a point falls in a photo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagePoint {
    /// Across the image, -1 (left edge) to 1 (right edge).
    pub a: f64,
    /// Along it, -1 (bottom edge) to 1 (top edge).
    pub b: f64,
    /// Distance along the optical axis, metres.
    pub depth_m: f64,
}

impl ImagePoint {
    pub fn in_frame(&self) -> bool {
        self.depth_m > 0.0 && self.a.abs() <= 1.0 && self.b.abs() <= 1.0
    }
}

/// The camera's right, image-up and optical-axis unit vectors in the local frame.
struct Axes {
    right: Vector3,
    up: Vector3,
    axis: Vector3,
}

/// How far a ray is followed to the ground, as a multiple of the camera's height above it.
const CAST_REACH: f64 = 30.0;

impl Pose {
    fn axes(&self) -> Axes {
        let (yaw, pitch) = (self.yaw_deg.to_radians(), self.pitch_deg.to_radians());
        let forward = Vector3::new(yaw.sin(), yaw.cos(), 0.0);
        let right = Vector3::new(yaw.cos(), -yaw.sin(), 0.0);
        let vertical = Vector3::z();
        Axes {
            right,
            up: -pitch.sin() * forward + pitch.cos() * vertical,
            axis: pitch.cos() * forward + pitch.sin() * vertical,
        }
    }

    /// The ray from the camera through image point `(a, b)` (not of unit length).
    pub fn ray(&self, camera: &Camera, a: f64, b: f64) -> Vector3 {
        let [tx, ty] = camera.half_tan();
        let x = self.axes();
        x.axis + x.right * (a * tx) + x.up * (b * ty)
    }

    /// Where `p` falls in the image (None behind the camera).
    pub fn project(&self, camera: &Camera, p: Point3) -> Option<ImagePoint> {
        let x = self.axes();
        let d = p - self.position_m;
        let depth_m = d.dot(&x.axis);
        if depth_m <= 1e-9 {
            return None;
        }
        let [tx, ty] = camera.half_tan();
        Some(ImagePoint {
            a: d.dot(&x.right) / depth_m / tx,
            b: d.dot(&x.up) / depth_m / ty,
            depth_m,
        })
    }

    /// The GSD at `p` on ground of upward unit normal `normal`, cm per pixel: the side of the
    /// square of the ground one pixel covers there. A pixel at angle alpha off the optical
    /// axis spans the solid angle (pitch / f)^2 cos^3 alpha; at range r, on ground tilted by
    /// the incidence angle i to the ray, that is r^2 / cos i of it. So GSD =
    /// (pitch / f) r sqrt(cos^3 alpha / cos i): on level ground under a nadir camera, H pitch /
    /// f at every pixel. None where the ground faces away.
    pub fn gsd_cm(&self, camera: &Camera, p: Point3, normal: Vector3) -> Option<f64> {
        let d = p - self.position_m;
        let range_m = d.norm();
        let depth_m = d.dot(&self.axes().axis);
        let cos_incidence = -d.dot(&normal) / range_m;
        if depth_m <= 0.0 || cos_incidence <= 1e-6 {
            return None;
        }
        let cos_off_axis = depth_m / range_m;
        let scale = (cos_off_axis.powi(3) / cos_incidence).sqrt();
        Some(100.0 * camera.pixel_angle_rad() * range_m * scale)
    }

    /// Where the ray through image point `(a, b)` meets the terrain: the terrain collider's
    /// cast over the task space, the heightfield followed beyond it. None where it meets no
    /// ground within [`CAST_REACH`] times the camera's height above the ground below it.
    pub fn cast(&self, camera: &Camera, a: f64, b: f64, terrain: &TaskTerrain) -> Option<Point3> {
        let origin = self.position_m;
        let ground = terrain.elevation_m(origin.x, origin.y);
        let reach_m = CAST_REACH * (origin.z - ground).max(1.0);
        let direction = self.ray(camera, a, b);
        terrain
            .collider
            .cast(origin, direction, reach_m)
            .or_else(|| march(terrain, origin, direction, reach_m))
    }

    /// The image's four corners on the terrain (bottom left, bottom right, top right, top
    /// left), or None when a corner meets no ground (it sees the horizon).
    pub fn footprint(&self, camera: &Camera, terrain: &TaskTerrain) -> Option<[Point3; 4]> {
        let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
        let mut out = [Point3::origin(); 4];
        for (slot, (a, b)) in out.iter_mut().zip(corners) {
            *slot = self.cast(camera, a, b, terrain)?;
        }
        Some(out)
    }
}

/// A ray followed over the heightfield (bilinear) in steps of half a post, its crossing
/// refined by bisection: where the collider, which covers the task space only, has no posts.
fn march(
    terrain: &TaskTerrain,
    origin: Point3,
    direction: Vector3,
    reach_m: f64,
) -> Option<Point3> {
    let hf = &terrain.heightfield;
    let unit = direction.normalize();
    let step_m = 0.5 * hf.spacing_m().min();
    let above = |t: f64| {
        let p = origin + unit * t;
        p.z - hf.elevation_m(p.x, p.y)
    };
    let (lo_m, hi_m) = hf.extent_m();
    let (mut t0, mut h0) = (0.0, above(0.0));
    if h0 <= 0.0 {
        return None;
    }
    let mut t1 = step_m;
    while t1 <= reach_m {
        let p = origin + unit * t1;
        if p.x < lo_m.x || p.y < lo_m.y || p.x > hi_m.x || p.y > hi_m.y {
            return None;
        }
        let h1 = above(t1);
        if h1 <= 0.0 {
            let (mut a, mut b) = (t0, t1);
            for _ in 0..40 {
                let m = 0.5 * (a + b);
                if above(m) > 0.0 { a = m } else { b = m }
            }
            return Some(origin + unit * b);
        }
        (t0, h0) = (t1, h1);
        t1 += step_m;
    }
    let _ = h0;
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::TerrainSpec;
    use std::path::Path;

    fn plane(slope_deg: f64) -> TaskTerrain {
        TaskTerrain::load(&TerrainSpec::Plane { slope_deg }, 2000.0, Path::new(".")).unwrap()
    }

    #[test]
    fn a_nadir_footprint_on_a_plane_sloped_25_degrees_is_the_closed_form() {
        // The plane z = x tan(b) rises east; the camera is H above the plane at x0, flying
        // north (yaw 0), so the image's width runs east-west. The ray through the image's
        // side edge a = +-1, x = x0 +- t k, z = z0 + H - t (k = tan of half the width's
        // angle), meets the plane at t = H / (1 +- k tan b): the uphill (east) edge lies
        // k H / (1 + k tan b) east, the downhill one k H / (1 - k tan b) west. Along the
        // line the plane is level: the top and bottom edges lie H k_y / (1 +- k tan b)
        // north and south at the corners.
        let camera = Camera::built_in("mavic3e").unwrap();
        let terrain = plane(25.0);
        let (h, x0, y0) = (93.77, 1000.0, 1000.0);
        let z0 = terrain.elevation_m(x0, y0);
        let pose = Pose {
            position_m: Point3::new(x0, y0, z0 + h),
            yaw_deg: 0.0,
            pitch_deg: -90.0,
        };
        let [k, ky] = camera.half_tan();
        let tb = 25f64.to_radians().tan();
        let corners = pose.footprint(&camera, &terrain).unwrap();
        let (east, west) = (k * h / (1.0 + k * tb), k * h / (1.0 - k * tb));
        let (north_east, north_west) = (ky * h / (1.0 + k * tb), ky * h / (1.0 - k * tb));
        let expected = [
            Point3::new(x0 - west, y0 - north_west, z0 - west * tb),
            Point3::new(x0 + east, y0 - north_east, z0 + east * tb),
            Point3::new(x0 + east, y0 + north_east, z0 + east * tb),
            Point3::new(x0 - west, y0 + north_west, z0 - west * tb),
        ];
        for (got, want) in corners.iter().zip(&expected) {
            assert!((got - want).norm() < 0.05, "{got} against {want}");
        }
        // Uphill 49.69 m, downhill 98.24 m: 147.9 m across where level ground gives 132.0.
        assert!(
            (east - 49.69).abs() < 0.01 && (west - 98.24).abs() < 0.01,
            "{east} {west}"
        );
        // A point projects back where its ray came from.
        let p = pose.cast(&camera, 0.3, -0.6, &terrain).unwrap();
        let i = pose.project(&camera, p).unwrap();
        assert!(
            (i.a - 0.3).abs() < 1e-3 && (i.b + 0.6).abs() < 1e-3,
            "{i:?}"
        );
    }

    #[test]
    fn the_gsd_under_the_camera_on_a_slope_is_the_flat_one_over_the_root_of_its_cosine() {
        // Straight below, alpha = 0 and the incidence is the slope: GSD = (p / f) H /
        // sqrt(cos 25) = 1.0504 times level ground's. On level ground every pixel has H p / f.
        let camera = Camera::built_in("mavic3e").unwrap();
        let h = 100.0;
        let pose = Pose {
            position_m: Point3::new(0.0, 0.0, h),
            yaw_deg: 30.0,
            pitch_deg: -90.0,
        };
        let b = 25f64.to_radians();
        let tilted = Vector3::new(-b.sin(), 0.0, b.cos());
        let g = pose.gsd_cm(&camera, Point3::origin(), tilted).unwrap();
        assert!((g - camera.gsd_cm_at(h) / b.cos().sqrt()).abs() < 1e-9);
        assert!((g / camera.gsd_cm_at(h) - 1.0504).abs() < 1e-4);
        for (x, y) in [(40.0, 0.0), (-50.0, 30.0), (10.0, -45.0)] {
            let g = pose
                .gsd_cm(&camera, Point3::new(x, y, 0.0), Vector3::z())
                .unwrap();
            assert!((g - camera.gsd_cm_at(h)).abs() < 1e-9, "{x} {y}: {g}");
        }
        // Ground facing away from the camera is not seen.
        let away = Vector3::new(-1.0, 0.0, 0.1).normalize();
        assert!(
            pose.gsd_cm(&camera, Point3::new(-40.0, 0.0, 0.0), away)
                .is_none()
        );
    }

    #[test]
    fn yaw_turns_the_image_and_pitch_tilts_it_forward() {
        let camera = Camera::built_in("mavic3e").unwrap();
        // Flying east (yaw 90): the image's top edge is east, its right edge south.
        let pose = Pose {
            position_m: Point3::new(0.0, 0.0, 100.0),
            yaw_deg: 90.0,
            pitch_deg: -90.0,
        };
        let top = pose.ray(&camera, 0.0, 1.0);
        let right = pose.ray(&camera, 1.0, 0.0);
        assert!(top.x > 0.0 && top.y.abs() < 1e-12 && top.z == -1.0, "{top}");
        assert!(right.y < 0.0 && right.x.abs() < 1e-12, "{right}");
        // Pitched 30 degrees forward of nadir, the centre ray meets level ground
        // 100 tan 30 = 57.7 m ahead.
        let ahead = Pose {
            pitch_deg: -60.0,
            ..pose
        };
        let flat = TaskTerrain::load(&TerrainSpec::Flat, 2000.0, Path::new(".")).unwrap();
        let at = Pose {
            position_m: Point3::new(500.0, 500.0, 100.0),
            ..ahead
        };
        let hit = at.cast(&camera, 0.0, 0.0, &flat).unwrap();
        assert!((hit.x - 500.0 - 100.0 / 3f64.sqrt()).abs() < 0.05, "{hit}");
    }
}
