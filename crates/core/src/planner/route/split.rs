//! The fleet's split: the DPs worth flying as one snake (lanes east-west or north-south, or
//! petals round the pads; through the DPs only, round the keep-outs), cut into one run per UAV
//! with gaps between the runs. A gap is DPs left out: 85 % is enough, so the planner chooses
//! which 15 % to leave where leaving them shortens a run (petals leave the farthest from the
//! pads out before the cuts). What a run costs a UAV is counted here (`Model`); the
//! cuts, the assignment and the search are the fleet's split all planners share
//! (`planner::fleet_split`).

use crate::geometry::Point2;
use crate::planner::fleet_split::{Cuts, Piece, Split};
use crate::planner::lawnmower::snake;
use crate::planner::route::model::Model;
use std::collections::HashMap;

/// The DPs in snake order with the cycles and the gains along it.
#[derive(Debug, Clone)]
pub struct Snake {
    pub plots: Vec<[usize; 2]>,
    /// `cycles[j]`: cycles from `plots[0]` to `plots[j]` along the snake.
    pub cycles: Vec<u64>,
    /// `gain[j]`: the coverage the DPs before `j` add, in DP units.
    pub gain: Vec<f64>,
    /// Per vehicle and DP: the detection step it can first be over the DP at, the flight
    /// steps between the DP and its pad (0 without one), and the energy to get home from it.
    arrive: Vec<Vec<u64>>,
    pad: Vec<Vec<u64>>,
    home_j: Vec<Vec<f64>>,
}

/// How the snake runs through the DPs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lanes {
    EastWest,
    NorthSouth,
    /// `count` petals round the pads: wedges of the area by their bearing from the pads, each
    /// flown out along one half and back along the other, so that a run of whole petals
    /// starts and ends near the pads and a sortie ends where the way home is short (with
    /// lanes, a UAV whose share lies far from the pads flies out and back twice).
    Petals {
        count: usize,
    },
}

impl Lanes {
    /// The name reports give the lanes.
    pub fn label(self) -> String {
        match self {
            Lanes::EastWest => "east-west lanes".into(),
            Lanes::NorthSouth => "north-south lanes".into(),
            Lanes::Petals { count } => format!("{count} petals round the pads"),
        }
    }

    /// The lanes the planner tries: both straight ones, and with pads petals, two and three
    /// per UAV (one per UAV was measured: slower on survey-fuji and the 10 km area, its
    /// petals longer than a sortie).
    pub fn candidates(model: &Model) -> Vec<Lanes> {
        let mut all = vec![Lanes::EastWest, Lanes::NorthSouth];
        if model.pads_centre_m().is_some() {
            let uavs = model.vehicles.len();
            all.extend([2, 3].map(|k| Lanes::Petals { count: k * uavs }));
        }
        all
    }
}

/// The DPs `keep` holds (row-major) as `count` petals round `pad`: the DPs sorted by bearing
/// from the pad and cut into wedges of equal counts; each wedge's first half (by bearing)
/// flown outwards ring by ring (rings of one DP's width by distance from the pad, each
/// crossed sideways, every other one back), its second half inwards the same way.
fn petals(model: &Model, keep: &[bool], pad: Point2, count: usize) -> Vec<Vec<[usize; 2]>> {
    let plots = model.plots;
    let side_m = plots.plot_size_m();
    let mut all: Vec<([usize; 2], f64, u64)> = plots
        .plots()
        .filter(|&p| keep[plots.index(p)])
        .map(|p| {
            let d = plots.centre_m(p) - pad;
            let ring = (d.norm() / side_m).floor() as u64;
            (p, d.y.atan2(d.x), ring)
        })
        .collect();
    all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    // A pad inside the area: start the bearings at the widest empty sector, so that no
    // wedge straddles the way round.
    if let Some(k) = widest_gap_after(&all) {
        all.rotate_left(k);
    }
    let n = all.len();
    let count = count.clamp(1, n.max(1));
    (0..count)
        .map(|w| {
            let wedge = &all[w * n / count..(w + 1) * n / count];
            let (first, second) = wedge.split_at(wedge.len() / 2);
            let mut petal = sweep(first, true);
            petal.extend(sweep(second, false));
            petal
        })
        .collect()
}

/// Where the bearings (sorted) have their widest gap: the index after it; None for fewer
/// than two.
fn widest_gap_after(sorted: &[([usize; 2], f64, u64)]) -> Option<usize> {
    let n = sorted.len();
    if n < 2 {
        return None;
    }
    let gap = |k: usize| {
        let a = sorted[k].1;
        let b = sorted[(k + 1) % n].1;
        if k + 1 == n {
            b + std::f64::consts::TAU - a
        } else {
            b - a
        }
    };
    (0..n)
        .max_by(|&a, &b| gap(a).total_cmp(&gap(b)))
        .map(|k| (k + 1) % n)
}

/// One half-wedge's DPs ring by ring, outwards or inwards, each ring crossed sideways and
/// every other one back.
fn sweep(half: &[([usize; 2], f64, u64)], outwards: bool) -> Vec<[usize; 2]> {
    let mut by_ring = half.to_vec();
    by_ring.sort_by(|a, b| a.2.cmp(&b.2).then(a.1.total_cmp(&b.1)).then(a.0.cmp(&b.0)));
    let mut rings: Vec<&[([usize; 2], f64, u64)]> = by_ring.chunk_by(|a, b| a.2 == b.2).collect();
    if !outwards {
        rings.reverse();
    }
    let mut out = Vec::with_capacity(half.len());
    for (k, ring) in rings.into_iter().enumerate() {
        let ring = ring.iter().map(|h| h.0);
        if k % 2 == 1 {
            out.extend(ring.rev());
        } else {
            out.extend(ring);
        }
    }
    out
}

impl Snake {
    /// The snake through the DPs `gains` gives a positive gain for (row-major), by `lanes`.
    pub fn new(model: &Model, gains: &[f64], lanes: Lanes) -> Snake {
        let plots = model.plots;
        let keep: Vec<bool> = gains.iter().map(|&g| g > 0.0).collect();
        let order: Vec<[usize; 2]> = match (lanes, model.pads_centre_m()) {
            (Lanes::Petals { count }, Some(pad)) => petals(model, &keep, pad, count).concat(),
            _ => {
                let north_south = lanes == Lanes::NorthSouth;
                let to_plot = |p: [usize; 2]| if north_south { [p[1], p[0]] } else { p };
                snake(plots.per_side())
                    .into_iter()
                    .map(to_plot)
                    .filter(|&p| keep[plots.index(p)])
                    .collect()
            }
        };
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
        let home_j = model
            .vehicles
            .iter()
            .map(|v| {
                if v.pad_m.is_none() {
                    return Vec::new();
                }
                order.iter().map(|&p| model.home_j(v, p)).collect()
            })
            .collect();
        Snake {
            plots: order,
            cycles,
            gain,
            arrive,
            pad,
            home_j,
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

/// Vehicle `v` over `piece` as the model counts it: the step it is done (landed where it has a
/// pad; 0 for an empty piece), each sortie's end told to `on_end` as the DPs of the piece (in
/// flying order) that still follow the sortie's last DP.
fn count_piece(
    model: &Model,
    snake: &Snake,
    v: usize,
    piece: Piece,
    mut on_end: impl FnMut(usize),
) -> u64 {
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
        |j| snake.home_j[v].get(j).copied().unwrap_or(0.0),
        |c| {
            let j = snake.index_at(a, b, reverse, c);
            on_end(if reverse { j - a } else { b - 1 - j });
        },
    )
}

/// The time vehicle `v` takes over `piece`, landed where it has a pad.
fn piece_time(model: &Model, snake: &Snake, v: usize, piece: Piece) -> u64 {
    count_piece(model, snake, v, piece, |_| {})
}

/// Where vehicle `v`'s sorties over `piece` end as the model plans them: per sortie but the
/// last, the DPs of the piece (in flying order) that still follow the sortie's last DP.
pub fn piece_sortie_ends(model: &Model, snake: &Snake, v: usize, piece: Piece) -> Vec<usize> {
    let mut ends = Vec::new();
    count_piece(model, snake, v, piece, |left| ends.push(left));
    ends
}

/// What a search has counted of the pieces: the time per vehicle and piece (a search moves a
/// few cuts at a time, so most pieces it weighs it has weighed before).
pub type PieceTimes = HashMap<(usize, Piece), u64>;

/// The split `cuts` makes, None where its runs do not hold `target` of gain; `memo` keeps the
/// pieces' times from one evaluation of a search to the next.
pub fn evaluate(
    model: &Model,
    snake: &Snake,
    cuts: &Cuts,
    target: f64,
    memo: &mut PieceTimes,
) -> Option<Split> {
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
        *memo
            .entry((v, piece))
            .or_insert_with(|| piece_time(model, snake, v, piece)) as f64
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::sim::{Env, Mission};
    use std::path::Path;
    use std::sync::Arc;

    #[test]
    fn petals_start_and_end_near_the_pads_and_hold_every_dp_once() {
        // The rule: each petal begins and ends among the quarter of its DPs nearest the pads
        // (a run of whole petals starts and ends near them), and the petals together hold
        // every DP kept, once.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let s = Scenario::load(&dir.join("survey-fuji.toml")).unwrap();
        let env = Env::with_seed(Arc::new(Mission::new(s, &dir).unwrap()), 0);
        let fleet: Vec<usize> = (0..env.uav_count()).collect();
        let model = Model::new(&env, &fleet);
        let pad = model.pads_centre_m().unwrap();
        let keep = env.mission().surveyed_plots().to_vec();
        let plots = model.plots;
        let all = petals(&model, &keep, pad, 8);
        assert_eq!(all.len(), 8);
        let mut seen: Vec<[usize; 2]> = all.concat();
        seen.sort();
        let mut kept: Vec<[usize; 2]> = plots.plots().filter(|&p| keep[plots.index(p)]).collect();
        kept.sort();
        assert_eq!(seen, kept);
        let from_pad = |p: [usize; 2]| (plots.centre_m(p) - pad).norm();
        for (k, petal) in all.iter().enumerate() {
            let mut d: Vec<f64> = petal.iter().map(|&p| from_pad(p)).collect();
            d.sort_by(f64::total_cmp);
            let near = d[petal.len() / 4];
            for end in [petal[0], petal[petal.len() - 1]] {
                assert!(
                    from_pad(end) <= near,
                    "petal {k}: an end {:.0} m out",
                    from_pad(end)
                );
            }
        }
    }
}
