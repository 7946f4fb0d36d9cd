//! Where a UAV may fly around the no-fly zones, and how it gets round them.
//!
//! Each zone is kept out of by its *keep-out*: the convex hull of the zone grown by the
//! margin (the hull's Minkowski sum with a 16-gon circumscribing a circle of the margin's
//! radius, so the keep-out holds every point within the margin of the zone). Working on the
//! hull is conservative, a deviation made for simplicity and speed: a concave zone's bays
//! are kept out of too, and DPs whose centres lie in them are not surveyed.
//!
//! A path between two points is the shortest one (in metres) on the visibility graph of the
//! keep-outs' *corners*: the vertices of each zone grown by the margin and one metre more, so
//! a leg between neighbouring corners runs outside the keep-out. Straight flight between two
//! points of a path never crosses a keep-out's interior. A UAV flies each leg straight (the
//! kinematics have no overshoot), so it stays out of every zone by the margin.

use crate::geometry::{Point2, Vector2, distance};

/// Sides of the polygon the margin's circle is replaced by.
const MARGIN_SIDES: usize = 16;
/// How much further out than the keep-out a path's corners lie, metres.
const CORNER_CLEARANCE_M: f64 = 1.0;
/// A segment crossing less than this much of a keep-out (a touch) does not cross it, metres.
const TOUCH_M: f64 = 1e-6;

/// A convex polygon, counter-clockwise, with its bounding box.
#[derive(Debug, Clone, PartialEq)]
pub struct Convex {
    vertices: Vec<Point2>,
    min: Point2,
    max: Point2,
}

impl Convex {
    /// The convex hull of `points` (Andrew's monotone chain), counter-clockwise.
    pub fn hull(points: &[Point2]) -> Convex {
        let mut p: Vec<Point2> = points.to_vec();
        p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        p.dedup();
        let cross = |o: Point2, a: Point2, b: Point2| (a - o).perp(&(b - o));
        let mut hull: Vec<Point2> = Vec::with_capacity(p.len() + 1);
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &Point2>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for &q in iter {
                while hull.len() >= start + 2
                    && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
                {
                    hull.pop();
                }
                hull.push(q);
            }
            hull.pop();
        }
        let (mut min, mut max) = (
            Point2::new(f64::INFINITY, f64::INFINITY),
            Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for v in &hull {
            min = min.inf(v);
            max = max.sup(v);
        }
        Convex {
            vertices: hull,
            min,
            max,
        }
    }

    /// This polygon grown by `margin_m` (its Minkowski sum with a 16-gon circumscribing the
    /// circle of that radius).
    pub fn grown(&self, margin_m: f64) -> Convex {
        if margin_m <= 0.0 {
            return self.clone();
        }
        let r = margin_m / (std::f64::consts::PI / MARGIN_SIDES as f64).cos();
        let points: Vec<Point2> = self
            .vertices
            .iter()
            .flat_map(|&v| {
                (0..MARGIN_SIDES).map(move |k| {
                    let a = std::f64::consts::TAU * (k as f64 + 0.5) / MARGIN_SIDES as f64;
                    v + Vector2::new(a.cos(), a.sin()) * r
                })
            })
            .collect();
        Convex::hull(&points)
    }

    pub fn vertices(&self) -> &[Point2] {
        &self.vertices
    }

    /// Whether `p` lies strictly inside.
    pub fn contains(&self, p: Point2) -> bool {
        if self.vertices.len() < 3
            || p.x <= self.min.x
            || p.y <= self.min.y
            || p.x >= self.max.x
            || p.y >= self.max.y
        {
            return false;
        }
        let n = self.vertices.len();
        (0..n).all(|i| {
            let (a, b) = (self.vertices[i], self.vertices[(i + 1) % n]);
            (b - a).perp(&(p - a)) > 0.0
        })
    }

    /// How far the segment `a`-`b` runs through the interior, metres (Cyrus-Beck clipping).
    pub fn crossing_m(&self, a: Point2, b: Point2) -> f64 {
        self.clip(a, b)
            .map_or(0.0, |(t0, t1)| (t1 - t0) * (b - a).norm())
    }

    /// The part of the segment `a`-`b` inside, as the interval of its parameter (0 at `a`,
    /// 1 at `b`); None when it does not enter (Cyrus-Beck clipping).
    pub fn clip(&self, a: Point2, b: Point2) -> Option<(f64, f64)> {
        if self.vertices.len() < 3
            || a.x.max(b.x) <= self.min.x
            || a.y.max(b.y) <= self.min.y
            || a.x.min(b.x) >= self.max.x
            || a.y.min(b.y) >= self.max.y
        {
            return None;
        }
        let d = b - a;
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let n = self.vertices.len();
        for i in 0..n {
            let (v, w) = (self.vertices[i], self.vertices[(i + 1) % n]);
            let edge = w - v;
            // Inside is to the left of each edge: edge.perp(p - v) > 0.
            let num = edge.perp(&(a - v));
            let den = edge.perp(&d);
            if den == 0.0 {
                if num <= 0.0 {
                    return None;
                }
                continue;
            }
            let t = -num / den;
            if den > 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 >= t1 {
                return None;
            }
        }
        Some((t0, t1))
    }
}

/// The no-fly zones' keep-outs, and paths around them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Airspace {
    keep_outs: Vec<Convex>,
    corners: Vec<Point2>,
    /// Whether corner i sees corner j (row-major).
    corner_sight: Vec<bool>,
}

impl Airspace {
    /// The airspace around zones (each given by its vertices, local metres) kept out of by
    /// `margin_m`, inside the task space `[0, size_m]^2` (no way round leaves it).
    pub fn new(zones: &[Vec<Point2>], margin_m: f64, size_m: f64) -> Airspace {
        let hulls: Vec<Convex> = zones.iter().map(|z| Convex::hull(z)).collect();
        let keep_outs: Vec<Convex> = hulls.iter().map(|h| h.grown(margin_m)).collect();
        let corners: Vec<Point2> = hulls
            .iter()
            .flat_map(|h| h.grown(margin_m + CORNER_CLEARANCE_M).vertices)
            .collect();
        let mut airspace = Airspace {
            keep_outs,
            corners: Vec::new(),
            corner_sight: Vec::new(),
        };
        // A corner inside another zone's keep-out is no way round.
        airspace.corners = corners
            .into_iter()
            .filter(|&c| !airspace.in_keep_out(c))
            .filter(|c| (0.0..=size_m).contains(&c.x) && (0.0..=size_m).contains(&c.y))
            .collect();
        let n = airspace.corners.len();
        let mut sight = vec![false; n * n];
        for i in 0..n {
            for j in i + 1..n {
                let clear = airspace.is_clear(airspace.corners[i], airspace.corners[j]);
                sight[i * n + j] = clear;
                sight[j * n + i] = clear;
            }
        }
        airspace.corner_sight = sight;
        airspace
    }

    pub fn is_empty(&self) -> bool {
        self.keep_outs.is_empty()
    }

    pub fn keep_outs(&self) -> &[Convex] {
        &self.keep_outs
    }

    /// Whether `p` lies inside a keep-out (a zone or within the margin of one).
    pub fn in_keep_out(&self, p: Point2) -> bool {
        self.keep_outs.iter().any(|k| k.contains(p))
    }

    /// Whether straight flight from `a` to `b` stays out of every keep-out's interior.
    pub fn is_clear(&self, a: Point2, b: Point2) -> bool {
        self.keep_outs.iter().all(|k| k.crossing_m(a, b) <= TOUCH_M)
    }

    /// Straight flight from `a` to `b`, ignoring the keep-outs that hold `a` or `b` (a UAV
    /// inside one flies straight out; a goal inside one is reached from where it is).
    fn sees(&self, a: Point2, b: Point2, ignore: &[usize]) -> bool {
        self.keep_outs
            .iter()
            .enumerate()
            .all(|(k, z)| ignore.contains(&k) || z.crossing_m(a, b) <= TOUCH_M)
    }

    /// The shortest way from `from` to `to` around the keep-outs: its corners, then `to`
    /// (just `[to]` when the straight line is clear). None when no way exists (the goal is
    /// walled in).
    pub fn path(&self, from: Point2, to: Point2) -> Option<Vec<Point2>> {
        if self.is_clear(from, to) {
            return Some(vec![to]);
        }
        let holding = |p: Point2| -> Vec<usize> {
            (0..self.keep_outs.len())
                .filter(|&k| self.keep_outs[k].contains(p))
                .collect()
        };
        let (ignore_from, ignore_to) = (holding(from), holding(to));
        if !ignore_from.is_empty() || !ignore_to.is_empty() {
            let both: Vec<usize> = ignore_from.iter().chain(&ignore_to).copied().collect();
            if self.sees(from, to, &both) {
                return Some(vec![to]);
            }
        }
        // Dijkstra over from (index n), the corners (0..n) and to (n + 1).
        let n = self.corners.len();
        let (start, goal) = (n, n + 1);
        let point = |i: usize| match i {
            i if i == start => from,
            i if i == goal => to,
            i => self.corners[i],
        };
        let visible = |i: usize, j: usize| -> bool {
            match (i, j) {
                (i, j) if i < n && j < n => self.corner_sight[i * n + j],
                (i, j) if i == start || j == start => {
                    let other = if i == start { j } else { i };
                    let mut ignore = ignore_from.clone();
                    if other == goal {
                        ignore.extend(&ignore_to);
                    }
                    self.sees(from, point(other), &ignore)
                }
                (i, j) => {
                    let other = if i == goal { j } else { i };
                    self.sees(point(other), to, &ignore_to)
                }
            }
        };
        let mut dist = vec![f64::INFINITY; n + 2];
        let mut previous = vec![usize::MAX; n + 2];
        let mut done = vec![false; n + 2];
        dist[start] = 0.0;
        loop {
            let u = (0..n + 2)
                .filter(|&i| !done[i] && dist[i].is_finite())
                .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))?;
            if u == goal {
                break;
            }
            done[u] = true;
            for v in 0..n + 2 {
                if done[v] || v == u || v == start {
                    continue;
                }
                let d = dist[u] + distance(&point(u), &point(v));
                if d < dist[v] && visible(u, v) {
                    dist[v] = d;
                    previous[v] = u;
                }
            }
        }
        let mut way = vec![to];
        let mut at = previous[goal];
        while at != start && at != usize::MAX {
            way.push(self.corners[at]);
            at = previous[at];
        }
        way.reverse();
        Some(way)
    }

    /// The sum of `leg` over the legs of the way from `from` to `to` (the straight leg when it
    /// is clear); infinite when no way exists.
    pub fn along_path(&self, from: Point2, to: Point2, leg: impl Fn(Point2, Point2) -> f64) -> f64 {
        if self.is_empty() || self.is_clear(from, to) {
            return leg(from, to);
        }
        let Some(path) = self.path(from, to) else {
            return f64::INFINITY;
        };
        std::iter::once(from)
            .chain(path.iter().copied())
            .zip(path.iter().copied())
            .map(|(a, b)| leg(a, b))
            .sum()
    }

    /// Where to head from `from` for `to`: the first point of the path (or `to` when there is
    /// none: a walled-in goal is flown at straight, and the fence stops the step).
    pub fn next_point(&self, from: Point2, to: Point2) -> Point2 {
        self.path(from, to)
            .and_then(|p| p.first().copied())
            .unwrap_or(to)
    }

    /// The fence: a horizontal move from `p` whose straight line would enter a keep-out (from
    /// outside) is not flown. A UAV already inside one may move, so it can get out.
    pub fn fence(&self, p: Point2, step: Vector2) -> Vector2 {
        let end = p + step;
        let entering = self
            .keep_outs
            .iter()
            .any(|k| !k.contains(p) && k.crossing_m(p, end) > TOUCH_M);
        if entering { Vector2::zeros() } else { step }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: f64, y: f64, side: f64) -> Vec<Point2> {
        vec![
            Point2::new(x, y),
            Point2::new(x + side, y),
            Point2::new(x + side, y + side),
            Point2::new(x, y + side),
        ]
    }

    #[test]
    fn a_keep_out_holds_every_point_within_the_margin_of_its_zone() {
        let hull = Convex::hull(&square(100.0, 100.0, 50.0));
        let grown = hull.grown(20.0);
        for k in 0..360 {
            let a = (k as f64).to_radians();
            // Points 19.9 m from the zone's corners and edges are inside the keep-out.
            let corner = Point2::new(150.0, 150.0) + Vector2::new(a.cos(), a.sin()) * 19.9;
            let near_edge = Point2::new(125.0, 100.0) + Vector2::new(a.cos(), a.sin()) * 19.9;
            assert!(grown.contains(corner) && grown.contains(near_edge), "{k}");
        }
        assert!(!grown.contains(Point2::new(175.0, 125.0)));
        assert!(
            hull.contains(Point2::new(125.0, 125.0)) && !hull.contains(Point2::new(99.0, 125.0))
        );
    }

    #[test]
    fn crossing_measures_the_run_through_the_interior_only() {
        let c = Convex::hull(&square(0.0, 0.0, 10.0));
        assert!((c.crossing_m(Point2::new(-5.0, 5.0), Point2::new(15.0, 5.0)) - 10.0).abs() < 1e-9);
        assert!((c.crossing_m(Point2::new(5.0, 5.0), Point2::new(5.0, 50.0)) - 5.0).abs() < 1e-9);
        assert_eq!(
            c.crossing_m(Point2::new(-5.0, 0.0), Point2::new(15.0, 0.0)),
            0.0,
            "along an edge"
        );
        assert_eq!(
            c.crossing_m(Point2::new(-5.0, 20.0), Point2::new(15.0, 20.0)),
            0.0
        );
        assert_eq!(
            c.crossing_m(Point2::new(10.0, 0.0), Point2::new(20.0, -10.0)),
            0.0,
            "a touch"
        );
    }

    #[test]
    fn a_path_around_a_zone_never_cuts_through_its_keep_out_and_is_short() {
        let airspace = Airspace::new(&[square(400.0, 400.0, 200.0)], 30.0, 1000.0);
        let (from, to) = (Point2::new(500.0, 100.0), Point2::new(500.0, 900.0));
        assert!(!airspace.is_clear(from, to));
        let path = airspace.path(from, to).unwrap();
        assert_eq!(*path.last().unwrap(), to);
        let mut at = from;
        let mut length = 0.0;
        for &q in &path {
            assert!(airspace.is_clear(at, q), "{at} -> {q}");
            length += distance(&at, &q);
            at = q;
        }
        // Round the side: at least the straight 800 m, at most round the square's corners.
        assert!(length > 800.0 && length < 800.0 + 2.0 * 160.0, "{length}");
        // Straight when the way is clear.
        assert_eq!(
            airspace
                .path(Point2::new(0.0, 0.0), Point2::new(0.0, 900.0))
                .unwrap(),
            vec![Point2::new(0.0, 900.0)]
        );
    }

    #[test]
    fn a_uav_inside_a_keep_out_gets_out_and_the_fence_stops_entries() {
        let airspace = Airspace::new(&[square(200.0, 200.0, 100.0)], 10.0, 1000.0);
        let inside = Point2::new(250.0, 250.0);
        assert!(airspace.in_keep_out(inside));
        assert!(airspace.path(inside, Point2::new(500.0, 250.0)).is_some());
        let outside = Point2::new(180.0, 250.0);
        assert_eq!(
            airspace.fence(outside, Vector2::new(20.0, 0.0)),
            Vector2::zeros()
        );
        assert_eq!(
            airspace.fence(outside, Vector2::new(10.0, 0.0)),
            Vector2::new(10.0, 0.0),
            "to the margin's edge"
        );
        assert_eq!(
            airspace.fence(outside, Vector2::new(-10.0, 0.0)),
            Vector2::new(-10.0, 0.0)
        );
        assert_eq!(
            airspace.fence(inside, Vector2::new(10.0, 0.0)),
            Vector2::new(10.0, 0.0)
        );
    }

    #[test]
    fn two_overlapping_zones_are_gone_round_together() {
        let airspace = Airspace::new(
            &[square(200.0, 200.0, 100.0), square(290.0, 200.0, 100.0)],
            10.0,
            1000.0,
        );
        let path = airspace
            .path(Point2::new(295.0, 100.0), Point2::new(295.0, 400.0))
            .unwrap();
        let mut at = Point2::new(295.0, 100.0);
        for &q in &path {
            assert!(airspace.is_clear(at, q));
            at = q;
        }
        assert!(path.len() >= 3);
    }
}
