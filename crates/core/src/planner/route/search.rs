//! Local search over the cuts: each run's ends move along the snake (a run grows into a gap or
//! its neighbour, or gives DPs up to them) and each gap moves (DPs left out here instead of
//! there), by steps from one DP to half a run, the first change that lowers the makespan (then
//! the sum of the UAVs' times) kept, until no change helps or the budget is spent. A budget in
//! evaluations keeps it deterministic; the wall-clock cap only stops a search that would run
//! far longer than planned, and says so.

use crate::planner::route::model::Model;
use crate::planner::route::split::{Cuts, Snake, Split, evaluate, initial_cuts};
use std::time::{Duration, Instant};

/// The most neighbouring ends one change moves together (a chain through three runs).
const MAX_CHAIN: usize = 6;

/// What a search did.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchReport {
    pub evaluations: u64,
    /// The wall-clock cap stopped it (so another machine may plan otherwise).
    pub cut_by_clock: bool,
}

/// The best split found from the initial cuts.
pub fn search(
    model: &Model,
    snake: &Snake,
    target: f64,
    budget: u64,
    clock_cap: Duration,
) -> Option<(Split, SearchReport)> {
    let m = model.vehicles.len();
    if m == 0 || snake.is_empty() {
        return None;
    }
    let started = Instant::now();
    let mut cuts = initial_cuts(snake, m, target);
    let mut best = evaluate(model, snake, &cuts, target)?;
    let mut report = SearchReport {
        evaluations: 1,
        cut_by_clock: false,
    };
    let n = snake.len();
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
        // Single ends, then neighbouring ends together: a gap's two ends (or two touching
        // runs' shared end), a whole run, and chains of them, so DPs can pass from the slowest
        // UAV through the runs between to one with time to spare.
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
                    if let Some(split) = evaluate(model, snake, &moved, target)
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
/// order or leaves the snake.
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
