//! The survey's lines: their bearing, where they lie across the area, and the passes flown
//! along them (the stretches between the no-fly zones' keep-outs, each with its heights and
//! its photos).
//!
//! On the terrain every spacing comes from the real footprint: the image's edges cast onto the
//! DEM (at both ends and the middle of each edge, the shortest reach counting) give, at every
//! station along a line, how far the ground it sees reaches ahead, behind, left and right.
//! A line's neighbour lies as far across as keeps the side overlap at every station the two
//! share, and a pass's photos as far apart as keeps the front overlap at every station along
//! it: the ground the two footprints share, across (along), at least the overlap's share of
//! each one's width (length). That is the photos' count over the ground: with overlaps f and
//! s every point inside the lines lies in 1 / (1 - f) photos of a line and 1 / (1 - s) lines,
//! as on level ground. Where the ground rises into the image (a valley flown along, the foot
//! of a ridge) the footprint shrinks and so do the spacings; where it falls away they grow.
//! The flat way is what the usual tools do: level ground's spacings everywhere, at one
//! altitude.
//!
//! Lines run past the area so its edge cells are seen as often as its middle: a line reaches
//! every part of the area within half a footprint across it, and half a footprint less half a
//! photo spacing beyond that along it; the first and last lines lie half a footprint less half
//! a line spacing outside the area.

use crate::geometry::{Point2, Point3, Vector2};
use crate::survey::Context;
use crate::survey::pose::Pose;
use crate::survey::profile::{self, Sample, Window};
use geo::CoordsIter;

/// Bearings tried for the lines, degrees apart.
const BEARING_STEP_DEG: f64 = 5.0;
/// Stations along lines where overlaps are checked, metres apart.
const STATION_M: f64 = 10.0;
/// Stations along a pass where the front overlap is checked, metres apart.
const PHOTO_STATION_M: f64 = 5.0;
/// The share of a line's stations where its neighbour may keep less than the side overlap:
/// a cliff wall or a gully rising into one image there would otherwise pull the whole line
/// in (the verification says where it falls short).
const SHORT_STATIONS: f64 = 0.03;
/// A stretch of a pass with one trigger distance is at least this long, metres.
const MIN_STRETCH_M: f64 = 100.0;
/// A trigger distance holds while the spacing each station allows stays within this factor
/// of it.
const STRETCH_FACTOR: f64 = 0.85;
/// Spacings searched, as multiples of level ground's.
const SPACING_RANGE: (f64, f64) = (0.25, 1.6);
/// Bisection steps of a spacing search.
const SEARCH_STEPS: usize = 14;
/// Seconds a turn costs beyond its length, when bearings are compared.
const TURN_S: f64 = 5.0;
/// How far inside the height tolerance the lines are planned, metres: the simulator (and a
/// vehicle) flies straight from one step's position to the next, cutting a little off where
/// the climb rate changes, and photos between samples see the ground bend a little.
const FLOWN_MARGIN_M: f64 = 1.5;
/// How far a pass keeps from a keep-out's edge and the task space's, metres.
const CLEARANCE_M: f64 = 1.0;

/// The lines' frame: `along` the bearing, `across` to its right.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFrame {
    /// Clockwise from north, degrees, in [0, 180).
    pub bearing_deg: f64,
    along: Vector2,
    across: Vector2,
}

impl LineFrame {
    pub fn new(bearing_deg: f64) -> LineFrame {
        let b = bearing_deg.to_radians();
        LineFrame {
            bearing_deg,
            along: Vector2::new(b.sin(), b.cos()),
            across: Vector2::new(b.cos(), -b.sin()),
        }
    }

    pub fn point(&self, s_m: f64, o_m: f64) -> Point2 {
        Point2::from(self.along * s_m + self.across * o_m)
    }

    /// (along, across) of a point.
    pub fn coords(&self, p: Point2) -> (f64, f64) {
        (p.coords.dot(&self.along), p.coords.dot(&self.across))
    }
}

/// A stretch of a line flown with the camera on, from `start_m` along its bearing: photos at
/// `photo_s_m`, evenly spaced within each stretch of it where one camera trigger distance
/// holds, at the heights of its waypoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Pass {
    /// Which line, counted across the area.
    pub line: usize,
    /// Where its first photo is taken.
    pub start_m: Point2,
    /// The way the line runs (clockwise from north); a pass may be flown either way.
    pub bearing_deg: f64,
    /// Each photo's distance from the start, rising: the first 0, the last the pass's end.
    pub photo_s_m: Vec<f64>,
    /// (distance from the start, elevation) of the waypoints that keep its heights, the
    /// first at 0 and the last at its end; straight between them.
    pub waypoints: Vec<[f64; 2]>,
    /// Its cruise speed (less than the mission's where the camera's interval needs it).
    pub speed_mps: f64,
}

impl Pass {
    pub fn photos(&self) -> usize {
        self.photo_s_m.len()
    }

    pub fn length_m(&self) -> f64 {
        self.photo_s_m.last().copied().unwrap_or(0.0)
    }

    pub fn along(&self) -> Vector2 {
        let b = self.bearing_deg.to_radians();
        Vector2::new(b.sin(), b.cos())
    }

    pub fn xy_at(&self, s_m: f64) -> Point2 {
        self.start_m + self.along() * s_m
    }

    /// The height at `s_m` along it: straight between its waypoints.
    pub fn z_at(&self, s_m: f64) -> f64 {
        interpolate(&self.waypoints, s_m)
    }

    pub fn point_at(&self, s_m: f64) -> Point3 {
        let xy = self.xy_at(s_m);
        Point3::new(xy.x, xy.y, self.z_at(s_m))
    }

    /// Where photo `k` is taken, along it.
    pub fn photo_s(&self, k: usize) -> f64 {
        self.photo_s_m.get(k).copied().unwrap_or(0.0)
    }

    /// The smallest spacing between its photos (0 with one).
    pub fn min_spacing_m(&self) -> f64 {
        self.photo_s_m
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min)
            .min(if self.photos() > 1 {
                f64::INFINITY
            } else {
                0.0
            })
    }
}

/// `n + 1` photo places cutting `[a, b]` into `n` equal spacings.
fn evenly(a: f64, b: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..=n).map(move |i| {
        if i == n {
            b
        } else {
            a + (b - a) * i as f64 / n as f64
        }
    })
}

/// `y` at `x` on the polyline through `points` ([x, y], x rising), held at its ends.
pub fn interpolate(points: &[[f64; 2]], x: f64) -> f64 {
    let Some(first) = points.first() else {
        return 0.0;
    };
    if x <= first[0] {
        return first[1];
    }
    for w in points.windows(2) {
        let ([x0, y0], [x1, y1]) = (w[0], w[1]);
        if x <= x1 {
            let t = if x1 > x0 { (x - x0) / (x1 - x0) } else { 1.0 };
            return y0 + t * (y1 - y0);
        }
    }
    points[points.len() - 1][1]
}

/// How the lines are laid out and flown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// Heights following the DEM within the tolerance, spacings from the real footprint.
    Terrain,
    /// One altitude (elevation, metres) and level ground's spacings.
    Flat { altitude_m: f64 },
}

/// The lines and their passes.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub frame: LineFrame,
    pub lines: usize,
    /// Every pass, line by line across the area, each line's from its start along the bearing.
    pub passes: Vec<Pass>,
    /// The densest waypoints before thinning, for the report: samples along the passes.
    pub dense_points: usize,
}

/// A line's place and heights while the next one is looked for.
struct LineGeom {
    offset_m: f64,
    s_range: (f64, f64),
    /// Dense heights: (s, z).
    heights: Vec<[f64; 2]>,
}

/// How far the ground a photo sees reaches from below the camera: ahead, behind, left and
/// right, horizontally along and across the line (the shortest of each edge's ends and
/// middle). None where an edge meets no ground.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reach {
    ahead_m: f64,
    behind_m: f64,
    left_m: f64,
    right_m: f64,
}

impl Reach {
    fn of(ctx: &Context, frame: &LineFrame, pose: &Pose) -> Option<Reach> {
        let c = ctx.camera;
        let at = pose.position_m.xy();
        let edge = |points: [(f64, f64); 3], axis: Vector2, sign: f64| -> Option<f64> {
            let mut least = f64::INFINITY;
            for (a, b) in points {
                let hit = pose.cast(c, a, b, ctx.terrain)?;
                least = least.min(sign * (hit.xy() - at).dot(&axis));
            }
            Some(least)
        };
        Some(Reach {
            ahead_m: edge([(0.0, 1.0); 3], frame.along, 1.0)?,
            behind_m: edge([(0.0, -1.0); 3], frame.along, -1.0)?,
            left_m: edge([(-1.0, 0.0); 3], frame.across, -1.0)?,
            right_m: edge([(1.0, 0.0); 3], frame.across, 1.0)?,
        })
    }

    /// The reach interpolated between two stations.
    fn between(a: &Reach, b: &Reach, f: f64) -> Reach {
        let mix = |x: f64, y: f64| x + f * (y - x);
        Reach {
            ahead_m: mix(a.ahead_m, b.ahead_m),
            behind_m: mix(a.behind_m, b.behind_m),
            left_m: mix(a.left_m, b.left_m),
            right_m: mix(a.right_m, b.right_m),
        }
    }
}

/// Whether two footprints `apart_m` apart, the first `first_far_m` reaching towards the
/// second and `first_len_m` long, the second `second_near_m` reaching back and `second_len_m`
/// long, share at least `overlap` of each.
fn shares(
    first_far_m: f64,
    first_len_m: f64,
    second_near_m: f64,
    second_len_m: f64,
    apart_m: f64,
    overlap: f64,
) -> bool {
    let shared = first_far_m + second_near_m - apart_m;
    shared >= overlap * first_len_m && shared >= overlap * second_len_m
}

/// The area's outer rings in local metres (the task space's square without an area).
fn outer_rings(ctx: &Context) -> Vec<Vec<Point2>> {
    let polygons = ctx.area.area_polygons_m();
    if polygons.0.is_empty() {
        let s = ctx.terrain.size_m;
        return vec![vec![
            Point2::new(0.0, 0.0),
            Point2::new(s, 0.0),
            Point2::new(s, s),
            Point2::new(0.0, s),
            Point2::new(0.0, 0.0),
        ]];
    }
    polygons
        .0
        .iter()
        .map(|p| {
            p.exterior()
                .coords_iter()
                .map(|c| Point2::new(c.x, c.y))
                .collect()
        })
        .collect()
}

/// The area's extent across the lines.
fn across_extent(rings: &[Vec<Point2>], frame: &LineFrame) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for p in rings.iter().flatten() {
        let (_, o) = frame.coords(*p);
        lo = lo.min(o);
        hi = hi.max(o);
    }
    (lo, hi)
}

/// The area's extent along the lines within `half_m` of the line at offset `o_m`: the
/// boundary's parts inside the strip span the area's there. None when the strip misses it.
fn strip_extent(
    rings: &[Vec<Point2>],
    frame: &LineFrame,
    o_m: f64,
    half_m: f64,
) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for ring in rings {
        for w in ring.windows(2) {
            let (sa, oa) = frame.coords(w[0]);
            let (sb, ob) = frame.coords(w[1]);
            // Clip the edge's parameter to |o - o_m| <= half.
            let (mut t0, mut t1) = (0.0f64, 1.0f64);
            let d = ob - oa;
            if d.abs() < 1e-12 {
                if (oa - o_m).abs() > half_m {
                    continue;
                }
            } else {
                let ta = (o_m - half_m - oa) / d;
                let tb = (o_m + half_m - oa) / d;
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
                if t0 > t1 {
                    continue;
                }
            }
            for t in [t0, t1] {
                let s = sa + t * (sb - sa);
                lo = lo.min(s);
                hi = hi.max(s);
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The interval of `s` at which the line at `o_m` stays inside the task space (less the
/// clearance).
fn inside_task_space(frame: &LineFrame, o_m: f64, size_m: f64) -> Option<(f64, f64)> {
    let (lo_b, hi_b) = (CLEARANCE_M, size_m - CLEARANCE_M);
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for axis in 0..2 {
        let a = frame.along[axis];
        let c = frame.across[axis] * o_m;
        if a.abs() < 1e-12 {
            if c < lo_b || c > hi_b {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((lo_b - c) / a, (hi_b - c) / a);
        lo = lo.max(t0.min(t1));
        hi = hi.min(t0.max(t1));
    }
    (lo < hi).then_some((lo, hi))
}

/// Where the line at `o_m` runs: the area within half a footprint across it, extended along
/// it, inside the task space.
fn line_extent(
    ctx: &Context,
    rings: &[Vec<Point2>],
    frame: &LineFrame,
    o_m: f64,
) -> Option<(f64, f64)> {
    let [across_m, along_m] = ctx.camera.footprint_m(ctx.window.target_m);
    let [photo_m, _] = ctx.targets.flat_spacing_m(ctx.camera);
    let (s0, s1) = strip_extent(rings, frame, o_m, across_m / 2.0)?;
    let grow = (along_m / 2.0 - photo_m / 2.0).max(0.0);
    let (t0, t1) = inside_task_space(frame, o_m, ctx.terrain.size_m)?;
    let (a, b) = ((s0 - grow).max(t0), (s1 + grow).min(t1));
    (a < b).then_some((a, b))
}

/// The height window of survey lines, for the profile.
/// The height window of survey lines, for the profile: the tolerance less
/// [`FLOWN_MARGIN_M`] each side (a quarter of it at most), so the photos flown keep it.
fn line_window(ctx: &Context) -> Window {
    let w = &ctx.window;
    let margin = FLOWN_MARGIN_M.min(0.25 * (w.max_m - w.min_m));
    Window {
        min_agl_m: w.min_m + margin,
        max_agl_m: w.max_m - margin,
        target_agl_m: w.target_m,
    }
}

/// Dense heights along the line at `o_m` from `s0` to `s1`: the DEM followed at the target
/// height within the tolerance, under the vertical speed limit at `speed_mps`.
fn line_heights(
    ctx: &Context,
    frame: &LineFrame,
    o_m: f64,
    (s0, s1): (f64, f64),
    speed_mps: f64,
) -> (Vec<Sample>, Vec<f64>) {
    let path = [frame.point(s0, o_m), frame.point(s1, o_m)];
    let samples = profile::sample_path(&path, ctx.terrain, line_window(ctx));
    let (z, _) = profile::heights(&samples, None, None, ctx.vertical_mps / speed_mps);
    (samples, z)
}

/// The pose of a photo on the line at `o_m`, `s_m` along it, at elevation `z_m`.
fn pose(ctx: &Context, frame: &LineFrame, s_m: f64, o_m: f64, z_m: f64) -> Pose {
    let xy = frame.point(s_m, o_m);
    Pose {
        position_m: Point3::new(xy.x, xy.y, z_m),
        yaw_deg: frame.bearing_deg,
        pitch_deg: ctx.camera.gimbal_pitch_deg,
    }
}

/// The largest spacing in `[lo, hi]` for which `ok` holds (bisection; `lo` when even it
/// fails).
fn largest(lo: f64, hi: f64, ok: impl Fn(f64) -> bool) -> f64 {
    if ok(hi) {
        return hi;
    }
    let (mut a, mut b) = (lo, hi);
    for _ in 0..SEARCH_STEPS {
        let m = 0.5 * (a + b);
        if ok(m) { a = m } else { b = m }
    }
    a
}

/// The lines' bearing: the scenario's, else the one (every 5 degrees) whose lines, at level
/// ground's spacing, fly the area soonest: each line's length at the cruise speed, slower
/// where the ground climbs faster than the vertical limit allows, and each turn.
pub fn choose_bearing(ctx: &Context) -> f64 {
    if let Some(b) = ctx.line_bearing_deg {
        return b.rem_euclid(180.0);
    }
    let rings = outer_rings(ctx);
    let [_, line_m] = ctx.targets.flat_spacing_m(ctx.camera);
    let [across_m, _] = ctx.camera.footprint_m(ctx.window.target_m);
    let mut best = (f64::INFINITY, 0.0);
    let mut bearing = 0.0;
    while bearing < 180.0 - 1e-9 {
        let frame = LineFrame::new(bearing);
        let (lo, hi) = across_extent(&rings, &frame);
        let mut o = lo - across_m / 2.0 + line_m / 2.0;
        let mut time_s = 0.0;
        while o <= hi + across_m / 2.0 - line_m / 2.0 + line_m {
            if let Some((s0, s1)) = line_extent(ctx, &rings, &frame, o) {
                let n = ((s1 - s0) / 20.0).ceil().max(1.0) as usize;
                let ds = (s1 - s0) / n as f64;
                let ground = |s: f64| {
                    let p = frame.point(s, o);
                    ctx.terrain.elevation_m(p.x, p.y)
                };
                for k in 0..n {
                    let s = s0 + k as f64 * ds;
                    let dz = ground(s + ds) - ground(s);
                    time_s += (ds / ctx.cruise_mps).max(dz.abs() / ctx.vertical_mps);
                }
                time_s += line_m / ctx.cruise_mps + TURN_S;
            }
            o += line_m;
        }
        if time_s < best.0 - 1e-6 {
            best = (time_s, bearing);
        }
        bearing += BEARING_STEP_DEG;
    }
    best.1
}

/// Lays out the lines and passes of `style` at `bearing_deg`.
pub fn lay_out(ctx: &Context, bearing_deg: f64, style: Style) -> Layout {
    let frame = LineFrame::new(bearing_deg);
    let rings = outer_rings(ctx);
    let [_, line_m] = ctx.targets.flat_spacing_m(ctx.camera);
    let [across_m, _] = ctx.camera.footprint_m(ctx.window.target_m);
    let (lo, hi) = across_extent(&rings, &frame);
    let first = lo - across_m / 2.0 + line_m / 2.0;
    let last = hi + across_m / 2.0 - line_m / 2.0;
    let mut offsets = Vec::new();
    let mut o = first;
    loop {
        let extent = line_extent(ctx, &rings, &frame, o);
        if let Some(range) = extent {
            offsets.push((o, range));
        }
        if o >= last - 1e-9 {
            break;
        }
        let step = match (style, extent) {
            (Style::Terrain, Some(range)) => {
                let (samples, z) = line_heights(ctx, &frame, o, range, ctx.cruise_mps);
                let here = LineGeom {
                    offset_m: o,
                    s_range: range,
                    heights: samples
                        .iter()
                        .zip(&z)
                        .map(|(s, z)| [s.s_m + range.0, *z])
                        .collect(),
                };
                next_line_spacing(ctx, &rings, &frame, &here, o, line_m)
            }
            // Level ground's spacing, and across a gap in the area.
            _ => line_m,
        };
        o += step;
    }
    let mut passes = Vec::new();
    let mut dense_points = 0;
    for (line, &(o, range)) in offsets.iter().enumerate() {
        for piece in pieces(ctx, &frame, o, range) {
            let (pass, dense) = make_pass(ctx, &frame, line, o, piece, style);
            dense_points += dense;
            passes.push(pass);
        }
    }
    Layout {
        frame,
        lines: offsets.len(),
        passes,
        dense_points,
    }
}

/// How far across from the line `line` (whose heights are known) the next one may lie at
/// offset `o_m + spacing` and keep the side overlap at the stations the two share (all but
/// [`SHORT_STATIONS`] of them).
fn next_line_spacing(
    ctx: &Context,
    rings: &[Vec<Point2>],
    frame: &LineFrame,
    line: &LineGeom,
    o_m: f64,
    flat_m: f64,
) -> f64 {
    let side = ctx.targets.side_overlap;
    let (s0, s1) = line.s_range;
    let first_k = (s0 / STATION_M).ceil() as i64;
    let last_k = (s1 / STATION_M).floor() as i64;
    let base: Vec<(f64, Reach)> = (first_k..=last_k)
        .filter_map(|k| {
            let s = k as f64 * STATION_M;
            let z = interpolate(&line.heights, s);
            let p = pose(ctx, frame, s, line.offset_m, z);
            Reach::of(ctx, frame, &p).map(|r| (s, r))
        })
        .collect();
    let ok = |spacing: f64| -> bool {
        let o = o_m + spacing;
        let Some(range) = line_extent(ctx, rings, frame, o) else {
            return true;
        };
        let (samples, z) = line_heights(ctx, frame, o, range, ctx.cruise_mps);
        let heights: Vec<[f64; 2]> = samples
            .iter()
            .zip(&z)
            .map(|(q, z)| [q.s_m + range.0, *z])
            .collect();
        let (mut checked, mut short) = (0usize, 0usize);
        for (s, here) in base.iter().filter(|(s, _)| *s >= range.0 && *s <= range.1) {
            let next = pose(ctx, frame, *s, o, interpolate(&heights, *s));
            let Some(r) = Reach::of(ctx, frame, &next) else {
                continue;
            };
            checked += 1;
            let fine = shares(
                here.right_m,
                here.left_m + here.right_m,
                r.left_m,
                r.left_m + r.right_m,
                spacing,
                side,
            );
            short += !fine as usize;
        }
        short as f64 <= SHORT_STATIONS * checked as f64
    };
    largest(SPACING_RANGE.0 * flat_m, SPACING_RANGE.1 * flat_m, ok)
}

/// The stretches of the line at `o_m` over `range` outside every keep-out (less a metre).
fn pieces(ctx: &Context, frame: &LineFrame, o_m: f64, range: (f64, f64)) -> Vec<(f64, f64)> {
    let (a, b) = (frame.point(range.0, o_m), frame.point(range.1, o_m));
    let len = range.1 - range.0;
    let mut cuts: Vec<(f64, f64)> = ctx
        .area
        .airspace
        .keep_outs()
        .iter()
        .filter_map(|k| k.clip(a, b))
        .map(|(t0, t1)| {
            (
                range.0 + t0 * len - CLEARANCE_M,
                range.0 + t1 * len + CLEARANCE_M,
            )
        })
        .collect();
    cuts.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut out = Vec::new();
    let mut from = range.0;
    for (c0, c1) in cuts {
        if c0 > from {
            out.push((from, c0));
        }
        from = from.max(c1);
    }
    if from < range.1 {
        out.push((from, range.1));
    }
    out
}

/// The pass over `piece` of the line at `o_m`: its heights, waypoints, photos and speed.
/// Returns it and the number of dense samples its heights were worked out on.
fn make_pass(
    ctx: &Context,
    frame: &LineFrame,
    line: usize,
    o_m: f64,
    piece: (f64, f64),
    style: Style,
) -> (Pass, usize) {
    let len = piece.1 - piece.0;
    let [flat_photo_m, _] = ctx.targets.flat_spacing_m(ctx.camera);
    let start_m = frame.point(piece.0, o_m);
    let speed_for = |spacing: f64| {
        if ctx.camera.min_interval_s > 0.0 && spacing > 0.0 {
            ctx.cruise_mps.min(spacing / ctx.camera.min_interval_s)
        } else {
            ctx.cruise_mps
        }
    };
    match style {
        Style::Flat { altitude_m } => {
            let intervals = (len / flat_photo_m - 1e-9).ceil().max(1.0) as usize;
            let photo_s_m: Vec<f64> = if len <= 1e-6 {
                vec![0.0]
            } else {
                evenly(0.0, len, intervals).collect()
            };
            let pass = Pass {
                line,
                start_m,
                bearing_deg: frame.bearing_deg,
                photo_s_m,
                waypoints: vec![[0.0, altitude_m], [len, altitude_m]],
                speed_mps: ctx.cruise_mps,
            };
            let pass = Pass {
                speed_mps: speed_for(pass.min_spacing_m()),
                ..pass
            };
            (pass, 2)
        }
        Style::Terrain => {
            let mut speed = ctx.cruise_mps;
            let mut result = None;
            // Twice at most: a spacing the camera's interval cannot keep at the cruise speed
            // slows the pass, which lets its heights follow the ground more closely.
            for _ in 0..2 {
                let (samples, z) = line_heights(ctx, frame, o_m, piece, speed);
                let kept = profile::thin(&samples, &z);
                let waypoints: Vec<[f64; 2]> =
                    kept.iter().map(|&i| [samples[i].s_m, z[i]]).collect();
                let photo_s_m = photo_places(ctx, frame, o_m, piece, &waypoints, flat_photo_m);
                let pass = Pass {
                    line,
                    start_m,
                    bearing_deg: frame.bearing_deg,
                    photo_s_m,
                    waypoints,
                    speed_mps: speed,
                };
                let needed = speed_for(pass.min_spacing_m());
                let slower = needed < speed - 1e-9;
                speed = needed;
                result = Some((
                    Pass {
                        speed_mps: needed,
                        ..pass
                    },
                    samples.len(),
                ));
                if !slower {
                    break;
                }
            }
            result.unwrap_or_else(|| {
                (
                    Pass {
                        line,
                        start_m,
                        bearing_deg: frame.bearing_deg,
                        photo_s_m: vec![0.0],
                        waypoints: vec![[
                            0.0,
                            ctx.terrain.elevation_m(start_m.x, start_m.y) + ctx.window.target_m,
                        ]],
                        speed_mps: ctx.cruise_mps,
                    },
                    1,
                )
            })
        }
    }
}

/// Where a pass's photos go: its length cut into stretches (at least [`MIN_STRETCH_M`] long)
/// over which the spacing each station allows stays within [`STRETCH_FACTOR`], each stretch
/// into the fewest equal spacings that keep the front overlap between every two photos that
/// far apart in it (checked at stations at most 5 m apart). A stretch is one camera trigger
/// distance: the photos close up only where the ground needs it.
fn photo_places(
    ctx: &Context,
    frame: &LineFrame,
    o_m: f64,
    piece: (f64, f64),
    waypoints: &[[f64; 2]],
    flat_m: f64,
) -> Vec<f64> {
    let front = ctx.targets.front_overlap;
    let len = piece.1 - piece.0;
    if len <= 1e-6 {
        return vec![0.0];
    }
    let (lo, hi) = (SPACING_RANGE.0 * flat_m, SPACING_RANGE.1 * flat_m);
    let n_st = (len / PHOTO_STATION_M).ceil().max(1.0) as usize;
    let step = len / n_st as f64;
    let stations: Vec<Option<Reach>> = (0..=n_st)
        .map(|k| {
            let s = k as f64 * step;
            let p = pose(ctx, frame, piece.0 + s, o_m, interpolate(waypoints, s));
            Reach::of(ctx, frame, &p)
        })
        .collect();
    let reach_at = |s: f64| -> Option<Reach> {
        let x = (s / step).clamp(0.0, n_st as f64);
        let i = (x.floor() as usize).min(n_st - 1);
        let (a, b) = (stations[i].as_ref()?, stations[i + 1].as_ref()?);
        Some(Reach::between(a, b, x - i as f64))
    };
    // Whether photos at station k and `d` further on (before `end`) share the overlap.
    let pair = |k: usize, d: f64, end: f64| -> bool {
        let s = k as f64 * step;
        if s + d > end + 1e-6 {
            return true;
        }
        let (Some(a), Some(b)) = (&stations[k], reach_at(s + d)) else {
            return true;
        };
        shares(
            a.ahead_m,
            a.ahead_m + a.behind_m,
            b.behind_m,
            b.ahead_m + b.behind_m,
            d,
            front,
        )
    };
    // The longest spacing each station allows (infinite where no photo that far on lies on
    // the pass: nothing there to keep).
    let allowed: Vec<f64> = (0..=n_st)
        .map(|k| {
            let d = largest(lo, hi, |d| pair(k, d, len));
            if d >= len - k as f64 * step {
                f64::INFINITY
            } else {
                d
            }
        })
        .collect();
    // Stretches of stations [a, b].
    let mut stretches: Vec<(usize, usize)> = Vec::new();
    let (mut start, mut least) = (0usize, allowed[0]);
    for (k, &a) in allowed.iter().enumerate().skip(1) {
        if a.is_infinite() {
            continue;
        }
        let long_enough = (k - start) as f64 * step >= MIN_STRETCH_M;
        let apart = a < STRETCH_FACTOR * least || (least.is_finite() && a * STRETCH_FACTOR > least);
        if long_enough && apart && k < n_st {
            stretches.push((start, k));
            (start, least) = (k, a);
        } else {
            least = least.min(a);
        }
    }
    stretches.push((start, n_st));
    let mut places = vec![0.0];
    for (a, b) in stretches {
        let (sa, sb) = (a as f64 * step, b as f64 * step);
        let d = allowed[a..b.max(a + 1)].iter().copied().fold(hi, f64::min);
        let mut n = ((sb - sa) / d - 1e-9).ceil().max(1.0) as usize;
        let ok = |d: f64| (a..=b).all(|k| pair(k, d, sb));
        while n < 100_000 && !ok((sb - sa) / n as f64) {
            n += 1;
        }
        places.extend(evenly(sa, sb, n).skip(1));
    }
    places
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frame_runs_along_the_bearing_with_across_to_its_right() {
        let north = LineFrame::new(0.0);
        assert_eq!(north.point(10.0, 0.0), Point2::new(0.0, 10.0));
        assert_eq!(north.point(0.0, 5.0), Point2::new(5.0, 0.0));
        let east = LineFrame::new(90.0);
        let p = east.point(10.0, 5.0);
        assert!((p - Point2::new(10.0, -5.0)).norm() < 1e-12);
        let (s, o) = east.coords(p);
        assert!((s - 10.0).abs() < 1e-12 && (o - 5.0).abs() < 1e-12);
        assert_eq!(interpolate(&[[0.0, 1.0], [10.0, 3.0]], 5.0), 2.0);
        assert_eq!(interpolate(&[[0.0, 1.0], [10.0, 3.0]], 50.0), 3.0);
    }

    use crate::area::SurveyArea;
    use crate::scenario::FlightBand;
    use crate::survey::camera::Camera;
    use crate::survey::targets::Targets;
    use crate::terrain::{TaskTerrain, TerrainSpec};

    fn on_plane(slope_deg: f64, camera: &Camera) -> (TaskTerrain, SurveyArea, Targets, FlightBand) {
        let terrain = TaskTerrain::load(
            &TerrainSpec::Plane { slope_deg },
            800.0,
            std::path::Path::new("."),
        )
        .unwrap();
        let band = FlightBand {
            min_m: 50.0,
            max_m: 120.0,
        };
        let targets = Targets::checked(2.5, 0.8, 0.7, 0.1, camera, band).unwrap();
        (terrain, SurveyArea::whole(), targets, band)
    }

    fn context<'a>(
        terrain: &'a TaskTerrain,
        area: &'a SurveyArea,
        camera: &'a Camera,
        targets: Targets,
        band: FlightBand,
    ) -> Context<'a> {
        Context {
            terrain,
            area,
            camera,
            targets,
            window: targets.window(camera, band),
            band,
            cruise_mps: 10.0,
            vertical_mps: 5.0,
            line_bearing_deg: None,
        }
    }

    #[test]
    fn across_a_25_degree_slope_lines_lie_as_far_apart_as_the_wider_footprint_allows() {
        // Lines running north on ground rising east at 25 degrees, H = 93.77 m above it: the
        // footprint reaches k H / (1 + k tan 25) = 49.69 m uphill and k H / (1 - k tan 25) =
        // 98.24 m downhill (k = 17.3 / 24.58), 147.93 m across where level ground's is 132;
        // 70 % of it shared leaves 0.3 x 147.93 = 44.38 m between lines (39.6 on the level).
        let camera = Camera::built_in("mavic3e").unwrap();
        let (terrain, area, targets, band) = on_plane(25.0, &camera);
        let ctx = context(&terrain, &area, &camera, targets, band);
        let layout = lay_out(&ctx, 0.0, Style::Terrain);
        let [k, _] = camera.half_tan();
        let (h, tb) = (targets.height_agl_m(&camera), 25f64.to_radians().tan());
        let width = k * h / (1.0 + k * tb) + k * h / (1.0 - k * tb);
        let mid = layout.passes.len() / 2;
        let (a, b) = (&layout.passes[mid], &layout.passes[mid + 1]);
        assert_eq!(b.line, a.line + 1);
        let spacing = b.start_m.x - a.start_m.x;
        assert!(
            (spacing - 0.3 * width).abs() < 0.05,
            "{spacing} against {}",
            0.3 * width
        );
        // Every photo H above the ground below it (the ground is level along the line).
        for k in 0..a.photos() {
            let p = a.point_at(a.photo_s(k));
            let agl = p.z - terrain.elevation_m(p.x, p.y);
            assert!((agl - h).abs() < 0.01, "{agl}");
        }
    }

    #[test]
    fn up_a_25_degree_slope_photos_lie_as_far_apart_as_the_footprint_allows() {
        // Lines running east, up the slope: the footprint reaches ky H / (1 + ky tan 25) =
        // 39.78 m ahead (uphill) and ky H / (1 - ky tan 25) = 65.83 m behind, 105.61 m where
        // level ground's is 99.19; 80 % shared leaves at most 0.2 x 105.61 = 21.12 m between
        // photos (the pass's length cut into whole spacings, so a little less).
        let camera = Camera::built_in("mavic3e").unwrap();
        let (terrain, area, targets, band) = on_plane(25.0, &camera);
        let ctx = context(&terrain, &area, &camera, targets, band);
        let layout = lay_out(&ctx, 90.0, Style::Terrain);
        let pass = &layout.passes[layout.passes.len() / 2];
        let [_, ky] = camera.half_tan();
        let (h, tb) = (targets.height_agl_m(&camera), 25f64.to_radians().tan());
        let length = ky * h / (1.0 + ky * tb) + ky * h / (1.0 - ky * tb);
        let most = 0.2 * length;
        let n = pass.photos() as f64;
        let spacing = pass.photo_s(1);
        assert!(
            spacing <= most + 0.01 && spacing > most * n / (n + 1.0),
            "{spacing} against {most} ({n} photos)"
        );
        // One spacing the whole pass: one trigger distance.
        assert!((pass.min_spacing_m() - spacing).abs() < 1e-9);
    }

    #[test]
    fn a_strip_spans_the_boundary_inside_it() {
        // A right triangle (0,0) (100,0) (0,100): the strip |x - 20| <= 10 of north-running
        // lines spans y from 0 to 90.
        let ring = vec![
            Point2::new(0.0, 0.0),
            Point2::new(100.0, 0.0),
            Point2::new(0.0, 100.0),
            Point2::new(0.0, 0.0),
        ];
        let frame = LineFrame::new(0.0);
        let (s0, s1) = strip_extent(std::slice::from_ref(&ring), &frame, 20.0, 10.0).unwrap();
        assert!(
            (s0 - 0.0).abs() < 1e-9 && (s1 - 90.0).abs() < 1e-9,
            "{s0} {s1}"
        );
        assert!(strip_extent(&[ring], &frame, 150.0, 10.0).is_none());
    }
}
