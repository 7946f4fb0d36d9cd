//! Discrete choices among the DPs worth flying to (`[control] horizontal = "choice"`, beyond
//! the paper). At each decision a UAV over a DP picks one of its eight neighbouring DPs, the
//! DP it is over (`HERE`: at the start of a mission, or after a way round a zone, it may not
//! have looked at it yet), or "one DP towards the nearest DP not yet seen"
//! (`TOWARDS_UNSEEN`), and flies to that DP's centre in one detection cycle (at 10 m/s a
//! component, a neighbour's centre, diagonal too, is one 10 s cycle away).
//!
//! The mask: a neighbour may be chosen only when it lies inside the task space, its centre is
//! outside every no-fly zone's keep-out, the UAV's belief shows it never looked at (so it is
//! surveyed: DPs outside the area start as looked at), and it is not claimed. Claims are
//! resolved in the fleet's order at each decision: the DP every other UAV is over now, the DP
//! every earlier UAV chose this cycle, and the cell a diagonal move of an earlier UAV crosses
//! (the other diagonal of the same four DPs) are taken. So two UAVs never pick one DP, never
//! swap places and never cross: the pilot cannot choose a collision.
//!
//! A pilot gives each UAV up to three choices in order of preference; the first allowed one is
//! flown, and when none is, the fixed order decides: the DP it is over, the neighbours east,
//! north, west, south, then the diagonals (a diagonal costs the same cycle but 2.7 times the
//! energy at 14.1 m/s), then the move towards the nearest unseen DP, then holding over its DP.
//! That fixed order alone is the frontier planner (`planner::frontier`).

use crate::geometry::Point2;
use crate::sim::Env;
use crate::sim::plots::PlotGrid;
use std::collections::VecDeque;

/// Choices per decision: eight neighbours, the move towards the nearest unseen DP and the DP
/// the UAV is over.
pub const CHOICES: usize = 10;
/// The choice "one DP towards the nearest DP not yet seen".
pub const TOWARDS_UNSEEN: usize = 8;
/// The choice "the centre of the DP it is over".
pub const HERE: usize = 9;
/// The order ties and refusals fall back on: here, the neighbours straight then diagonal,
/// then towards the nearest unseen DP.
pub const FIXED_ORDER: [usize; CHOICES] = [HERE, 0, 1, 2, 3, 4, 5, 6, 7, TOWARDS_UNSEEN];
/// Neighbour offsets `(d col, d row)` (col east, row north), in the fixed order ties go by.
pub const NEIGHBOURS: [(i64, i64); 8] = [
    (1, 0),
    (0, 1),
    (-1, 0),
    (0, -1),
    (1, 1),
    (-1, 1),
    (-1, -1),
    (1, -1),
];
/// Ranked choices a decision carries (one per action component).
pub const RANKED: usize = 3;

/// A choice as an action component in [-1, 1]: 0 is -1, `CHOICES - 1` is 1.
pub fn encode(choice: usize) -> f64 {
    -1.0 + 2.0 * choice.min(CHOICES - 1) as f64 / (CHOICES - 1) as f64
}

/// The choice an action component names (the nearest one; NaN names none).
pub fn decode(value: f64) -> Option<usize> {
    if !value.is_finite() {
        return None;
    }
    let k = ((value.clamp(-1.0, 1.0) + 1.0) / 2.0 * (CHOICES - 1) as f64).round();
    Some(k as usize)
}

/// A decision of ranked choices, the most preferred first.
pub fn decision_of(ranked: [usize; RANKED]) -> [f64; 3] {
    ranked.map(encode)
}

/// What a UAV flies at a decision: a neighbouring DP (by choice), or holding over its DP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Move {
    /// The choice flown; None when the UAV holds.
    pub choice: Option<usize>,
    pub from: [usize; 2],
    pub to: [usize; 2],
}

/// The claims of one decision cycle, resolved in the fleet's order.
#[derive(Debug, Clone, Default)]
pub struct Claims {
    /// Per UAV: the DP it is over now (None when it is not flying).
    occupied: Vec<Option<[usize; 2]>>,
    /// The moves of the UAVs that have chosen so far this cycle.
    moves: Vec<Move>,
}

impl Claims {
    /// The claims at the start of a decision: every flying UAV holds the DP it is over.
    pub fn new(env: &Env) -> Claims {
        let plots = env.plot_grid();
        let occupied = env
            .uavs()
            .iter()
            .map(|u| {
                u.active
                    .then(|| plots.plot_at(u.position_m.x, u.position_m.y))
            })
            .collect();
        Claims {
            occupied,
            moves: Vec::new(),
        }
    }

    /// Whether `plot` is another UAV's than `uav`'s: held by it now, or chosen this cycle.
    fn is_claimed(&self, uav: usize, plot: [usize; 2]) -> bool {
        let held = self
            .occupied
            .iter()
            .enumerate()
            .any(|(j, o)| j != uav && *o == Some(plot));
        held || self.moves.iter().any(|m| m.to == plot)
    }

    /// Whether UAV `uav` may move from `from` to the neighbouring `to`.
    fn allows(&self, uav: usize, from: [usize; 2], to: [usize; 2]) -> bool {
        let crossed = self.moves.iter().any(|m| crosses(m.from, m.to, from, to));
        !(self.is_claimed(uav, to) || crossed)
    }

    /// Records UAV `uav`'s move for the UAVs after it.
    fn take(&mut self, m: Move) {
        self.moves.push(m);
    }
}

/// Whether the moves a -> b and c -> d are the two diagonals of the same four DPs.
fn crosses(a: [usize; 2], b: [usize; 2], c: [usize; 2], d: [usize; 2]) -> bool {
    let diagonal = |p: [usize; 2], q: [usize; 2]| p[0] != q[0] && p[1] != q[1];
    if !diagonal(a, b) || !diagonal(c, d) {
        return false;
    }
    let other = ([b[0], a[1]], [a[0], b[1]]);
    (c, d) == other || (d, c) == other
}

/// What one UAV's belief and the airspace say about the DPs, for its choices.
struct View<'a> {
    plots: PlotGrid,
    belief: &'a [f32],
    passable: &'a [bool],
}

impl View<'_> {
    fn new(env: &Env, uav: usize) -> View<'_> {
        View {
            plots: env.plot_grid(),
            belief: env.network().belief_map(uav),
            passable: env.mission().passable_plots(),
        }
    }

    /// A DP a UAV may pass over: its centre is outside every keep-out.
    fn passable(&self, plot: [usize; 2]) -> bool {
        self.passable[self.plots.index(plot)]
    }

    /// A DP worth flying to: passable and never looked at in this UAV's belief.
    fn unseen(&self, plot: [usize; 2]) -> bool {
        let k = self.plots.index(plot);
        self.belief[k] <= 0.0 && self.passable[k]
    }
}

/// The DP UAV `uav` is over.
pub fn plot_of(env: &Env, uav: usize) -> [usize; 2] {
    let p = env.uavs()[uav].position_m;
    env.plot_grid().plot_at(p.x, p.y)
}

/// The mask of UAV `uav`'s choices under `claims`: which of the `CHOICES` it may take, and the
/// DP each allowed one flies to.
pub fn allowed(env: &Env, uav: usize, claims: &Claims) -> [Option<[usize; 2]>; CHOICES] {
    let view = View::new(env, uav);
    let from = plot_of(env, uav);
    let mut out = [None; CHOICES];
    for (k, &(dc, dr)) in NEIGHBOURS.iter().enumerate() {
        out[k] = view
            .plots
            .neighbour(from, dc, dr)
            .filter(|&to| view.unseen(to) && claims.allows(uav, from, to));
    }
    out[TOWARDS_UNSEEN] = towards_unseen(
        &view,
        from,
        |goal| !claims.is_claimed(uav, goal),
        |to| claims.allows(uav, from, to),
    );
    out[HERE] = (view.unseen(from) && !claims.is_claimed(uav, from)).then_some(from);
    out
}

/// A planner's next DP for UAV `uav` as one of the ten choices: the allowed choice (under the
/// observation's mask, the claims at the decision's start) whose DP lies nearest `target` (in
/// DP moves, then in a straight line, then the fixed order), so the step straight towards it
/// where that is allowed and the nearest allowed one where not (a teacher's answer for a
/// learner on the choices); with no target, the first allowed in the fixed order (the
/// frontier rule). The choice and the DP it flies to; None when nothing is allowed.
pub fn choice_towards(
    env: &Env,
    uav: usize,
    target: Option<[usize; 2]>,
) -> Option<(usize, [usize; 2])> {
    let allowed = allowed(env, uav, &Claims::new(env));
    let mut options = FIXED_ORDER
        .iter()
        .filter_map(|&k| allowed[k].map(|to| (k, to)));
    let Some(target) = target else {
        return options.next();
    };
    options.min_by_key(|(_, to)| {
        let (dc, dr) = (to[0].abs_diff(target[0]), to[1].abs_diff(target[1]));
        (dc.max(dr), dc * dc + dr * dr)
    })
}

/// The mask as 1 (allowed) and 0, for an observation.
pub fn mask_values(env: &Env, uav: usize) -> [f32; CHOICES] {
    allowed(env, uav, &Claims::new(env)).map(|a| a.is_some() as u8 as f32)
}

/// The first step of a shortest way (over passable DPs, eight-connected) from `from` to the
/// nearest unseen DP other than its own that `goal_free` allows as a goal, if `free` allows
/// that step; None when no such DP is left or the step is not allowed. Among equally near DPs
/// the first the search reaches wins (it spreads in the fixed order of the neighbours); among
/// equally short first steps, the first in the fixed order (straight before diagonal) that
/// `free` allows.
fn towards_unseen(
    view: &View,
    from: [usize; 2],
    goal_free: impl Fn([usize; 2]) -> bool,
    free: impl Fn([usize; 2]) -> bool,
) -> Option<[usize; 2]> {
    let plots = view.plots;
    let (goal, d) = search(view, from, u32::MAX, |p| {
        p != from && view.unseen(p) && goal_free(p)
    })?;
    if d == 1 {
        return free(goal).then_some(goal);
    }
    // Distances back from the goal, as far as the UAV's neighbours.
    let mut to_goal = vec![None; plots.count()];
    search_marking(view, goal, d - 1, &mut to_goal);
    NEIGHBOURS
        .iter()
        .filter_map(|&(dc, dr)| plots.neighbour(from, dc, dr))
        .find(|&q| to_goal[plots.index(q)] == Some(d - 1) && free(q))
}

/// Breadth-first from `start` over passable DPs (eight-connected; `start` itself need not be
/// passable: a UAV may be inside a keep-out's margin) to the first DP `wanted` accepts, within
/// `radius` moves: that DP and its distance.
fn search(
    view: &View,
    start: [usize; 2],
    radius: u32,
    wanted: impl Fn([usize; 2]) -> bool,
) -> Option<([usize; 2], u32)> {
    let plots = view.plots;
    let mut seen = vec![false; plots.count()];
    seen[plots.index(start)] = true;
    let mut queue = VecDeque::from([(start, 0u32)]);
    while let Some((p, d)) = queue.pop_front() {
        if d > 0 && wanted(p) {
            return Some((p, d));
        }
        if d == radius {
            continue;
        }
        for &(dc, dr) in &NEIGHBOURS {
            if let Some(q) = plots.neighbour(p, dc, dr)
                && !seen[plots.index(q)]
                && view.passable(q)
            {
                seen[plots.index(q)] = true;
                queue.push_back((q, d + 1));
            }
        }
    }
    None
}

/// Marks in `d` every DP within `radius` moves of `start` (over passable DPs) with its
/// distance.
fn search_marking(view: &View, start: [usize; 2], radius: u32, d: &mut [Option<u32>]) {
    let plots = view.plots;
    d[plots.index(start)] = Some(0);
    let mut queue = VecDeque::from([(start, 0u32)]);
    while let Some((p, dist)) = queue.pop_front() {
        if dist == radius {
            continue;
        }
        for &(dc, dr) in &NEIGHBOURS {
            if let Some(q) = plots.neighbour(p, dc, dr)
                && d[plots.index(q)].is_none()
                && view.passable(q)
            {
                d[plots.index(q)] = Some(dist + 1);
                queue.push_back((q, dist + 1));
            }
        }
    }
}

/// Every UAV's move for this decision, in the fleet's order: each takes its first allowed
/// ranked choice, else the first allowed in [`FIXED_ORDER`], else holds. `ranked[i]` is UAV
/// i's preference (None: no preference, the fixed order alone). UAVs not flying hold.
pub fn resolve(env: &Env, ranked: &[[Option<usize>; RANKED]]) -> Vec<Move> {
    let mut claims = Claims::new(env);
    let mut moves = Vec::with_capacity(env.uav_count());
    for (i, u) in env.uavs().iter().enumerate() {
        let from = plot_of(env, i);
        let hold = Move {
            choice: None,
            from,
            to: from,
        };
        if !u.active {
            moves.push(hold);
            continue;
        }
        let allowed = allowed(env, i, &claims);
        let preferred = ranked.get(i).into_iter().flatten().flatten().copied();
        let m = preferred
            .chain(FIXED_ORDER)
            .find_map(|k| allowed.get(k).copied().flatten().map(|to| (k, to)))
            .map_or(hold, |(k, to)| Move {
                choice: Some(k),
                from,
                to,
            });
        claims.take(m);
        moves.push(m);
    }
    moves
}

/// A move's end: the centre of the DP it flies to.
pub fn waypoint_m(env: &Env, m: &Move) -> Point2 {
    env.plot_grid().centre_m(m.to)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::sim::Mission;
    use std::path::Path;
    use std::sync::Arc;

    fn env_with(starts: &[[f64; 2]]) -> Env {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.uavs = starts.len();
        s.fleet.starts = starts.iter().map(|p| p.to_vec()).collect();
        Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()))
    }

    #[test]
    fn choices_survive_their_encoding() {
        for k in 0..CHOICES {
            assert_eq!(decode(encode(k)), Some(k));
        }
        assert_eq!(decode(f64::NAN), None);
        assert_eq!(decode(-3.0), Some(0));
    }

    #[test]
    fn the_mask_never_offers_a_claimed_seen_or_outside_dp() {
        // The rule: an allowed neighbour is inside the task space, never looked at in the
        // UAV's belief, and neither held by another UAV nor chosen by an earlier one.
        // UAV 0 at DP (0, 0), UAV 1 at (1, 0): UAV 0's east is held, west and south outside.
        let env = env_with(&[[50.0, 50.0], [150.0, 50.0]]);
        let claims = Claims::new(&env);
        let a = allowed(&env, 0, &claims);
        let to = |k: usize| a[k];
        assert_eq!(to(0), None, "east is UAV 1's DP");
        assert_eq!(to(1), Some([0, 1]), "north is free");
        assert_eq!(to(2), None, "west is outside");
        assert_eq!(to(3), None, "south is outside");
        assert_eq!(to(4), Some([1, 1]), "north-east is free");
        assert_eq!(to(HERE), Some([0, 0]), "its own DP is unseen at the start");
        // UAV 0 takes north-east, (0, 0) -> (1, 1). UAV 1 prefers north-west, (1, 0) ->
        // (0, 1), the other diagonal of those four DPs, then west, UAV 0's DP: neither is
        // allowed, so the fixed order gives it its own DP first.
        let moves = resolve(&env, &[[Some(4), None, None], [Some(5), Some(2), None]]);
        assert_eq!(moves[0].to, [1, 1]);
        assert_eq!(moves[1].choice, Some(HERE), "the fixed order: here");
        assert_eq!(moves[1].to, [1, 0]);
        // With no preference at all, the fixed order: each UAV first looks at its own DP.
        let moves = resolve(&env, &[[None; RANKED]; 2]);
        assert_eq!(
            moves.iter().map(|m| m.to).collect::<Vec<_>>(),
            [[0, 0], [1, 0]]
        );
    }

    #[test]
    fn two_uavs_never_pick_the_same_dp() {
        // The rule: whatever every UAV prefers, the moves of one decision end on distinct DPs
        // and no two are the crossing diagonals of one square.
        let env = env_with(&[
            [250.0, 250.0],
            [450.0, 250.0],
            [350.0, 450.0],
            [350.0, 50.0],
        ]);
        for a in 0..CHOICES {
            for b in 0..CHOICES {
                let (pa, pb) = ([Some(a), None, None], [Some(b), None, None]);
                let ranked = vec![pa, pb, pa, pb];
                let moves = resolve(&env, &ranked);
                for (i, m) in moves.iter().enumerate() {
                    for n in &moves[i + 1..] {
                        assert_ne!(m.to, n.to, "{a} {b}: {moves:?}");
                        assert!(!crosses(m.from, m.to, n.from, n.to), "{a} {b}: {moves:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn with_no_unseen_neighbour_the_uav_heads_for_the_nearest_unseen_dp() {
        let mut env = env_with(&[[50.0, 50.0]]);
        // Hold for a cycle: the UAV sees DP (0, 0) only; its neighbours stay unseen.
        for _ in 0..10 {
            env.step(&[[0.0; 3]]).unwrap();
        }
        let a = allowed(&env, 0, &Claims::new(&env));
        assert_eq!(a[HERE], None, "its own DP is seen");
        assert_eq!(a[0], Some([1, 0]));
        assert_eq!(
            a[TOWARDS_UNSEEN],
            Some([1, 0]),
            "the nearest unseen is east, first"
        );
    }
}
