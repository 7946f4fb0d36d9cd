//! The fleet's split, one rule for every planner that shares a sequence among UAVs (the route
//! planner's DPs, the lawnmower's, a mapping survey's passes): the sequence cut into one
//! contiguous run per UAV (with gaps between runs where the caller allows items to be left
//! out), each run given to a UAV by the bottleneck assignment, so the slowest finishes as early
//! as it can, and the cuts improved by local search judged by that makespan (then the sum of
//! the UAVs' times). The caller says what a run costs a UAV; this module owns the rest.
//!
//! The search moves each run's ends along the sequence (a run grows into a gap or its
//! neighbour, or gives items up to them) and neighbouring ends together (a gap, a shared end, a
//! whole run, chains of them, so items can pass from the slowest UAV through the runs between
//! to one with time to spare), by steps from one item to half a run; the first change that
//! lowers the makespan is kept, until none helps or the budget is spent. A budget in
//! evaluations keeps it deterministic; the wall-clock cap only stops a search that would run
//! far longer than planned, and says so.

use std::time::{Duration, Instant};

/// The most neighbouring ends one change moves together (a chain through three runs).
const MAX_CHAIN: usize = 6;

/// Runs `[cuts[2k], cuts[2k + 1])` of the sequence, one per UAV.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cuts(pub Vec<usize>);

impl Cuts {
    /// Runs of `lengths` items each, one after the other from the sequence's start, no gaps.
    pub fn contiguous(lengths: impl IntoIterator<Item = usize>) -> Cuts {
        let mut cuts = Vec::new();
        let mut at = 0;
        for len in lengths {
            cuts.push(at);
            at += len;
            cuts.push(at);
        }
        Cuts(cuts)
    }

    pub fn runs(&self) -> usize {
        self.0.len() / 2
    }

    /// Run `k` as `[a, b)`.
    pub fn run(&self, k: usize) -> (usize, usize) {
        (self.0[2 * k], self.0[2 * k + 1])
    }

    /// Whether the runs leave no item of `0..n` out.
    pub fn covers(&self, n: usize) -> bool {
        let c = &self.0;
        c.first().is_none_or(|&a| a == 0)
            && c.last().is_none_or(|&b| b == n)
            && (1..self.runs()).all(|k| c[2 * k - 1] == c[2 * k])
    }
}

/// A run flown one way: `[a, b)` of the sequence, backwards with `reverse`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Piece {
    pub a: usize,
    pub b: usize,
    pub reverse: bool,
}

impl Piece {
    /// The index flown first.
    pub fn first(&self) -> usize {
        if self.reverse { self.b - 1 } else { self.a }
    }

    /// The index flown last.
    pub fn last(&self) -> usize {
        if self.reverse { self.a } else { self.b - 1 }
    }

    pub fn is_empty(&self) -> bool {
        self.b <= self.a
    }
}

/// How good a split is: the makespan first (the last UAV done, in the caller's unit), then the
/// sum of the UAVs' times.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    pub makespan: f64,
    pub total: f64,
    /// Per UAV: its run and the way it flies it.
    pub pieces: Vec<Piece>,
}

impl Split {
    pub fn better_than(&self, other: &Split) -> bool {
        self.makespan < other.makespan
            || (self.makespan == other.makespan && self.total < other.total)
    }

    /// The split `cuts` makes when `cost(uav, piece)` is what flying `piece` costs that UAV:
    /// each run flown the quicker way by the UAV the bottleneck assignment gives it.
    pub fn of(cuts: &Cuts, uavs: usize, mut cost: impl FnMut(usize, Piece) -> f64) -> Split {
        let mut best_way = vec![vec![Piece::default(); cuts.runs()]; uavs];
        let table: Vec<Vec<f64>> = (0..uavs)
            .map(|v| {
                (0..cuts.runs())
                    .map(|k| {
                        let (a, b) = cuts.run(k);
                        let forward = Piece {
                            a,
                            b,
                            reverse: false,
                        };
                        let back = Piece {
                            reverse: true,
                            ..forward
                        };
                        let (tf, tb) = (cost(v, forward), cost(v, back));
                        let (t, way) = if tb < tf { (tb, back) } else { (tf, forward) };
                        best_way[v][k] = way;
                        t
                    })
                    .collect()
            })
            .collect();
        if table.is_empty() {
            return Split {
                makespan: 0.0,
                total: 0.0,
                pieces: Vec::new(),
            };
        }
        let assignment = bottleneck_assignment(&table);
        let times: Vec<f64> = (0..uavs).map(|v| table[v][assignment[v]]).collect();
        Split {
            makespan: times.iter().copied().fold(0.0, f64::max),
            total: times.iter().sum(),
            pieces: (0..uavs).map(|v| best_way[v][assignment[v]]).collect(),
        }
    }
}

/// What a search did.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchReport {
    pub evaluations: u64,
    /// The makespan of the cuts it started from.
    pub initial_makespan: f64,
    /// The wall-clock cap stopped it (so another machine may plan otherwise).
    pub cut_by_clock: bool,
}

/// The best split found from `initial` over a sequence of `n` items, `evaluate` judging each
/// cuts (None where they are not allowed: too little left in, or a gap where none may be);
/// None where `initial` itself is not allowed.
pub fn search(
    initial: Cuts,
    n: usize,
    budget: u64,
    clock_cap: Duration,
    mut evaluate: impl FnMut(&Cuts) -> Option<Split>,
) -> Option<(Split, SearchReport)> {
    let m = initial.runs();
    if m == 0 {
        return None;
    }
    let started = Instant::now();
    let mut cuts = initial;
    let mut best = evaluate(&cuts)?;
    let mut report = SearchReport {
        evaluations: 1,
        initial_makespan: best.makespan,
        cut_by_clock: false,
    };
    let mut deltas: Vec<i64> = Vec::new();
    let mut d = 1i64;
    while d as usize <= (n / m).max(1) {
        deltas.push(d);
        deltas.push(-d);
        d *= 2;
    }
    let boundaries = 2 * m;
    'sweeps: loop {
        let mut improved = false;
        for width in 1..=boundaries.min(MAX_CHAIN) {
            for j in 0..boundaries + 1 - width {
                for &delta in &deltas {
                    if report.evaluations >= budget {
                        break 'sweeps;
                    }
                    if report.evaluations.is_multiple_of(256) && started.elapsed() > clock_cap {
                        report.cut_by_clock = true;
                        break 'sweeps;
                    }
                    let Some(moved) = shifted(&cuts, j, width, delta, n) else {
                        continue;
                    };
                    report.evaluations += 1;
                    if let Some(split) = evaluate(&moved)
                        && split.better_than(&best)
                    {
                        best = split;
                        cuts = moved;
                        improved = true;
                    }
                }
            }
        }
        if !improved {
            break;
        }
    }
    Some((best, report))
}

/// `cuts` with boundaries `j .. j + width` moved by `delta`, None where that breaks their
/// order or leaves the sequence.
fn shifted(cuts: &Cuts, j: usize, width: usize, delta: i64, n: usize) -> Option<Cuts> {
    let c = &cuts.0;
    let mut out = c.clone();
    for k in j..j + width {
        let v = c[k] as i64 + delta;
        if v < 0 || v > n as i64 {
            return None;
        }
        out[k] = v as usize;
    }
    let ordered = out.windows(2).all(|w| w[0] <= w[1]);
    (ordered && out != *c).then_some(Cuts(out))
}

/// Assigns each row (UAV) a distinct column (run) so the largest cost is as small as possible;
/// among such assignments, pairwise swaps lower the total.
pub fn bottleneck_assignment(cost: &[Vec<f64>]) -> Vec<usize> {
    let n = cost.len();
    let mut values: Vec<f64> = cost.iter().flatten().copied().collect();
    values.sort_by(f64::total_cmp);
    values.dedup();
    let (mut lo, mut hi) = (0, values.len() - 1);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if perfect_matching(cost, values[mid]).is_some() {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    let bound = values[lo];
    let mut assignment = perfect_matching(cost, bound).unwrap_or_else(|| (0..n).collect());
    let mut improved = true;
    while improved {
        improved = false;
        for a in 0..n {
            for b in a + 1..n {
                let (ca, cb) = (assignment[a], assignment[b]);
                let swapped = cost[a][cb] + cost[b][ca];
                if cost[a][cb] <= bound
                    && cost[b][ca] <= bound
                    && swapped < cost[a][ca] + cost[b][cb] - 1e-9
                {
                    assignment.swap(a, b);
                    improved = true;
                }
            }
        }
    }
    assignment
}

/// Kuhn's augmenting paths over the edges costing at most `bound`.
fn perfect_matching(cost: &[Vec<f64>], bound: f64) -> Option<Vec<usize>> {
    let n = cost.len();
    let mut column_owner: Vec<Option<usize>> = vec![None; n];
    fn augment(
        row: usize,
        cost: &[Vec<f64>],
        bound: f64,
        seen: &mut [bool],
        owner: &mut [Option<usize>],
    ) -> bool {
        for col in 0..cost.len() {
            if cost[row][col] > bound || seen[col] {
                continue;
            }
            seen[col] = true;
            if owner[col].is_none_or(|other| augment(other, cost, bound, seen, owner)) {
                owner[col] = Some(row);
                return true;
            }
        }
        false
    }
    for row in 0..n {
        let mut seen = vec![false; n];
        if !augment(row, cost, bound, &mut seen, &mut column_owner) {
            return None;
        }
    }
    let mut assignment = vec![0; n];
    for (col, owner) in column_owner.iter().enumerate() {
        assignment[(*owner)?] = col;
    }
    Some(assignment)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_search_shifts_work_off_the_slowest_uav_and_leaves_no_gap_where_none_may_be() {
        // The rule: the search ends no slower than its initial cuts, and where the evaluator
        // refuses gaps every item stays in a run. Two UAVs, 40 items of 1 s each; UAV 0 is
        // busy for 20 s first, so the equal cuts (20 and 20) take 40 s and the best (10 and
        // 30) 30 s.
        let busy = [20.0, 0.0];
        let cost =
            |v: usize, p: Piece| busy[v] + (p.b - p.a) as f64 + if p.reverse { 0.5 } else { 0.0 };
        let initial = Cuts::contiguous([20, 20]);
        assert!(initial.covers(40));
        assert!(!Cuts(vec![0, 19, 20, 40]).covers(40));
        let (split, report) = search(initial, 40, 10_000, Duration::from_secs(60), |cuts| {
            cuts.covers(40).then(|| Split::of(cuts, 2, cost))
        })
        .unwrap();
        assert_eq!(report.initial_makespan, 40.0);
        assert_eq!(split.makespan, 30.0, "{split:?}");
        assert!(split.pieces.iter().all(|p| !p.reverse));
        let mut pieces = split.pieces.clone();
        pieces.sort_by_key(|p| p.a);
        assert_eq!((pieces[0].a, pieces[1].b), (0, 40));
        assert_eq!(pieces[0].b, pieces[1].a, "no gap: {pieces:?}");
        assert_eq!(
            split.pieces[0].b - split.pieces[0].a,
            10,
            "UAV 0 gets the short run"
        );
        // With gaps allowed and only 30 items needed, the makespan falls further.
        let (gapped, _) = search(
            Cuts::contiguous([20, 20]),
            40,
            10_000,
            Duration::from_secs(60),
            |cuts| {
                let kept: usize = (0..cuts.runs())
                    .map(|k| cuts.run(k).1 - cuts.run(k).0)
                    .sum();
                (kept >= 30).then(|| Split::of(cuts, 2, cost))
            },
        )
        .unwrap();
        assert_eq!(gapped.makespan, 25.0, "{gapped:?}");
    }

    #[test]
    fn bottleneck_assignment_minimises_the_worst_cost() {
        // Greedy row by row would give row 0 column 0 (cost 1) and row 1 column 1 (cost 10).
        let cost = vec![vec![1.0, 2.0], vec![3.0, 10.0]];
        assert_eq!(bottleneck_assignment(&cost), vec![1, 0]);
        let cost = vec![
            vec![5.0, 1.0, 9.0],
            vec![1.0, 5.0, 9.0],
            vec![9.0, 9.0, 2.0],
        ];
        assert_eq!(bottleneck_assignment(&cost), vec![1, 0, 2]);
    }

    #[test]
    fn bottleneck_assignment_agrees_with_brute_force() {
        // The rule: a permutation whose worst cost is the least any permutation achieves.
        use rand::{RngExt, SeedableRng};
        fn permutations(n: usize) -> Vec<Vec<usize>> {
            if n == 0 {
                return vec![Vec::new()];
            }
            let mut out = Vec::new();
            for p in permutations(n - 1) {
                for at in 0..n {
                    let mut q = p.clone();
                    q.insert(at, n - 1);
                    out.push(q);
                }
            }
            out
        }
        let worst = |cost: &[Vec<f64>], a: &[usize]| {
            a.iter()
                .enumerate()
                .map(|(r, &c)| cost[r][c])
                .fold(f64::MIN, f64::max)
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for case in 0..400 {
            let n = 1 + case % 6;
            // Few distinct values, so ties are common.
            let cost: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..n).map(|_| rng.random_range(0..8) as f64).collect())
                .collect();
            let a = bottleneck_assignment(&cost);
            let mut sorted = a.clone();
            sorted.sort();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "{cost:?}");
            let best = permutations(n)
                .iter()
                .map(|p| worst(&cost, p))
                .fold(f64::MAX, f64::min);
            assert_eq!(worst(&cost, &a), best, "{cost:?}: {a:?}");
        }
    }
}
