//! The fleet's split: the DPs worth flying as one snake (lanes east-west or north-south,
//! through the DPs only, round the keep-outs), cut into one run per UAV with gaps between the
//! runs. A gap is DPs left out: 85 % is enough, so the planner chooses which 15 % to leave
//! where leaving them shortens a run. What a run costs a UAV is counted here (`Model`); the
//! cuts, the assignment and the search are the fleet's split all planners share
//! (`planner::fleet_split`).

use crate::planner::fleet_split::{Cuts, Piece, Split};
use crate::planner::lawnmower::snake;
use crate::planner::route::model::Model;

/// The DPs in snake order with the cycles and the gains along it.
#[derive(Debug, Clone)]
pub struct Snake {
    pub plots: Vec<[usize; 2]>,
    /// `cycles[j]`: cycles from `plots[0]` to `plots[j]` along the snake.
    pub cycles: Vec<u64>,
    /// `gain[j]`: the coverage the DPs before `j` add, in DP units.
    pub gain: Vec<f64>,
    /// Per vehicle and DP: the detection step it can first be over the DP at, and the
    /// flight steps between the DP and its pad (0 without one).
    arrive: Vec<Vec<u64>>,
    pad: Vec<Vec<u64>>,
}

impl Snake {
    /// The snake through the DPs `gains` gives a positive gain for (row-major), in lanes
    /// east-west, or north-south with `north_south`.
    pub fn new(model: &Model, gains: &[f64], north_south: bool) -> Snake {
        let plots = model.plots;
        let to_plot = |p: [usize; 2]| if north_south { [p[1], p[0]] } else { p };
        let order: Vec<[usize; 2]> = snake(plots.per_side())
            .into_iter()
            .map(to_plot)
            .filter(|&p| gains[plots.index(p)] > 0.0)
            .collect();
        let mut cycles = Vec::with_capacity(order.len());
        let mut gain = Vec::with_capacity(order.len() + 1);
        let (mut c, mut g) = (0u64, 0.0);
        gain.push(0.0);
        for (j, &p) in order.iter().enumerate() {
            if j > 0 {
                c += model.cycles_between(order[j - 1], p);
            }
            cycles.push(c);
            g += gains[plots.index(p)];
            gain.push(g);
        }
        let arrive = model
            .vehicles
            .iter()
            .map(|v| order.iter().map(|&p| model.arrival_step(v, p)).collect())
            .collect();
        let pad = model
            .vehicles
            .iter()
            .map(|v| {
                order
                    .iter()
                    .map(|&p| model.pad_flight_steps(v, p))
                    .collect()
            })
            .collect();
        Snake {
            plots: order,
            cycles,
            gain,
            arrive,
            pad,
        }
    }

    /// The index along the snake of DP `plot` in the run `[a, b)` `c` cycles after its first
    /// (backwards with `reverse`).
    fn index_at(&self, a: usize, b: usize, reverse: bool, c: u64) -> usize {
        let run = &self.cycles[a..b];
        let j = if reverse {
            let target = self.cycles[b - 1].saturating_sub(c);
            match run.binary_search(&target) {
                Ok(k) => k,
                Err(k) => k.min(run.len() - 1),
            }
        } else {
            let target = self.cycles[a] + c;
            match run.binary_search(&target) {
                Ok(k) => k,
                Err(k) => k.saturating_sub(1),
            }
        };
        a + j
    }

    pub fn len(&self) -> usize {
        self.plots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.plots.is_empty()
    }

    /// The gain of the run `[a, b)`.
    pub fn run_gain(&self, a: usize, b: usize) -> f64 {
        self.gain[b] - self.gain[a]
    }

    /// Cycles from the run's first DP to its last.
    pub fn run_cycles(&self, a: usize, b: usize) -> u64 {
        if b <= a + 1 {
            0
        } else {
            self.cycles[b - 1] - self.cycles[a]
        }
    }
}

/// The time vehicle `v` takes over `piece`, landed where it has a pad.
fn piece_time(model: &Model, snake: &Snake, v: usize, piece: Piece) -> u64 {
    if piece.is_empty() {
        return 0;
    }
    let Piece { a, b, reverse } = piece;
    model.finish_step(
        &model.vehicles[v],
        snake.arrive[v][piece.first()],
        piece.last(),
        snake.run_cycles(a, b),
        |c| snake.index_at(a, b, reverse, c),
        |j| snake.pad[v][j],
    )
}

/// The split `cuts` makes, None where its runs do not hold `target` of gain.
pub fn evaluate(model: &Model, snake: &Snake, cuts: &Cuts, target: f64) -> Option<Split> {
    let m = model.vehicles.len();
    let gain: f64 = (0..cuts.runs())
        .map(|k| {
            let (a, b) = cuts.run(k);
            snake.run_gain(a, b)
        })
        .sum();
    if gain + 1e-9 < target {
        return None;
    }
    Some(Split::of(cuts, m, |v, piece| {
        piece_time(model, snake, v, piece) as f64
    }))
}

/// The first cuts: the shortest prefix of the snake that holds `target`, cut into runs of equal
/// length.
pub fn initial_cuts(snake: &Snake, runs: usize, target: f64) -> Cuts {
    let n = snake.len();
    let end = (1..=n)
        .find(|&b| snake.run_gain(0, b) + 1e-9 >= target)
        .unwrap_or(n);
    let mut cuts = Vec::with_capacity(2 * runs);
    for k in 0..runs {
        cuts.push(k * end / runs);
        cuts.push((k + 1) * end / runs);
    }
    Cuts(cuts)
}
