//! The `map` observation (beyond the paper, for one policy shared by every UAV, as uavSim
//! and Jonnarth et al. observe coverage): what the UAV's belief, the airspace and the terrain
//! look like around it, as a stack of egocentric maps at two scales, with the mask of its ten
//! choices (`sim::choice`) and a few scalars. It holds no UAV index and no fleet size, so one
//! policy flies any fleet, any area, any terrain cut.
//!
//! Layout: the mask (`CHOICES` values, 1 allowed, 0 not); the scalars (`SCALARS`: battery
//! fraction, time fraction, the share of the surveyed DPs it believes looked at, height from
//! mid-band over the half band, offset from its DP's centre in x and y over half a DP); then
//! `CHANNELS` maps at the fine scale (one DP a cell) and the same `CHANNELS` at the coarse
//! scale (`coarse_block_plots` DPs a side a cell), each `window_plots` cells a side, centred
//! on the UAV's DP, row by row from the south-west. Channel by channel, per cell:
//! - unseen: the share of its DPs inside the task space the UAV's belief shows never looked at;
//! - blocked: the share of its DP places outside the task space or in a no-fly keep-out;
//! - others: the share of its DPs where the UAV last heard another UAV to be (heard within
//!   `comm::STALE_CYCLES`); at a decision every UAV is over the DP it claimed at the last
//!   one, so this is also where the others' claims were;
//! - relief: the mean ground height of its DPs' centres above the ground under the UAV, over
//!   `RELIEF_SCALE_M`, clipped to [-1, 1] (0 outside the task space);
//! - quality: the mean best quality a detection can give over its unseen DPs
//!   (`Mission::best_qualities`);
//! - distance: the mean number of DP moves from its DPs to the nearest unseen DP, over
//!   `DISTANCE_SCALE` moves, clipped to 1 (1 where none is reachable).

use crate::sim::Env;
use crate::sim::choice::{self, CHOICES};
use std::collections::VecDeque;

/// Scalars after the mask.
pub const SCALARS: usize = 6;
/// Maps per scale.
pub const CHANNELS: usize = 6;
/// Scales: one DP a cell, and `coarse_block_plots` DPs a cell.
pub const SCALES: usize = 2;
/// Relief over this is 1.
pub const RELIEF_SCALE_M: f64 = 200.0;
/// Moves to the nearest unseen DP over this are 1.
pub const DISTANCE_SCALE: f64 = 20.0;

/// Where the maps start.
pub const MAPS_OFFSET: usize = CHOICES + SCALARS;

/// Values in the `map` observation with maps `side` cells a side.
pub fn observation_len(side: usize) -> usize {
    MAPS_OFFSET + SCALES * CHANNELS * side * side
}

/// A summed-area table over the DPs: any block's sum in four look-ups.
#[derive(Debug, Clone, Default)]
struct Sums {
    /// `(n + 1)^2` values: entry `(r, c)` sums the DPs of rows below `r` and columns left of
    /// `c`.
    table: Vec<f64>,
    n: usize,
}

impl Sums {
    fn of(n: usize, value: impl Fn(usize) -> f64) -> Sums {
        let w = n + 1;
        let mut table = vec![0.0; w * w];
        for r in 0..n {
            let mut row = 0.0;
            for c in 0..n {
                row += value(r * n + c);
                table[(r + 1) * w + c + 1] = table[r * w + c + 1] + row;
            }
        }
        Sums { table, n }
    }

    /// The sum over the DPs of columns `c0..c0 + b` and rows `r0..r0 + b` inside the grid.
    fn block(&self, c0: i64, r0: i64, b: i64) -> f64 {
        let clip = |v: i64| v.clamp(0, self.n as i64) as usize;
        let (c1, r1, c0, r0) = (clip(c0 + b), clip(r0 + b), clip(c0), clip(r0));
        if c1 <= c0 || r1 <= r0 {
            return 0.0;
        }
        let w = self.n + 1;
        let t = &self.table;
        t[r1 * w + c1] - t[r0 * w + c1] - t[r1 * w + c0] + t[r0 * w + c0]
    }
}

/// What the maps of a fleet's UAVs share in one decision: the mission's tables (the DPs inside,
/// blocked, their ground's height), made once, and per belief which DPs are unseen, the
/// quality left in them and how far each DP is from one. Writing a fleet's observations
/// through one makes the searches and the tables once per belief (with every link up, once
/// per decision), not once per UAV.
#[derive(Debug, Clone, Default)]
pub struct SharedMaps {
    /// DPs inside the task space (one each), blocked, ground height.
    fixed: Option<[Sums; 3]>,
    belief: Vec<f32>,
    /// Unseen, best quality of the unseen ones, distance to the nearest unseen.
    of_belief: Option<[Sums; 3]>,
}

impl SharedMaps {
    fn update(&mut self, env: &Env, belief: &[f32]) {
        let plots = env.plot_grid();
        let n = plots.per_side();
        let mission = env.mission();
        let passable = mission.passable_plots();
        if self.fixed.is_none() {
            let ground = mission.plot_ground_m();
            self.fixed = Some([
                Sums::of(n, |_| 1.0),
                Sums::of(n, |k| !passable[k] as u8 as f64),
                Sums::of(n, |k| ground[k]),
            ]);
        }
        if self.of_belief.is_some() && self.belief == belief {
            return;
        }
        self.belief.clear();
        self.belief.extend_from_slice(belief);
        let unseen: Vec<bool> = (0..plots.count())
            .map(|k| belief[k] <= 0.0 && passable[k])
            .collect();
        let distance = moves_to_unseen(&plots, passable, &unseen);
        let quality = mission.best_qualities();
        self.of_belief = Some([
            Sums::of(n, |k| unseen[k] as u8 as f64),
            Sums::of(n, |k| if unseen[k] { quality[k] } else { 0.0 }),
            Sums::of(n, |k| {
                distance[k].map_or(1.0, |d| (d as f64 / DISTANCE_SCALE).min(1.0))
            }),
        ]);
    }
}

/// Writes UAV `i`'s `map` observation (`observation_len(side)` values) into `out`.
pub fn write(env: &Env, i: usize, side: usize, coarse_block_plots: usize, out: &mut [f32]) {
    write_shared(
        &mut SharedMaps::default(),
        env,
        i,
        side,
        coarse_block_plots,
        out,
    );
}

/// [`write`], reusing what `shared` holds of UAVs with the same belief.
pub fn write_shared(
    shared: &mut SharedMaps,
    env: &Env,
    i: usize,
    side: usize,
    coarse_block_plots: usize,
    out: &mut [f32],
) {
    out[..CHOICES].copy_from_slice(&choice::mask_values(env, i));
    let s = env.scenario();
    let uav = &env.uavs()[i];
    let band = s.flight.band();
    let plots = env.plot_grid();
    let p = uav.position_m;
    let here = plots.plot_at(p.x, p.y);
    let from_centre = (p.xy() - plots.centre_m(here)) / (plots.plot_size_m() / 2.0);
    let net = env.network();
    let scalars = [
        uav.battery_j / s.energy.battery_j,
        env.time_fraction() as f64,
        net.belief_coverage(i),
        (uav.height_agl_m - band.mid_m()) / band.half_depth_m(),
        from_centre.x,
        from_centre.y,
    ];
    for (o, v) in out[CHOICES..MAPS_OFFSET].iter_mut().zip(scalars) {
        *o = v as f32;
    }

    shared.update(env, net.belief_map(i));
    let (Some([inside, blocked, ground]), Some([unseen, quality, distance])) =
        (&shared.fixed, &shared.of_belief)
    else {
        return;
    };
    // The DPs where this UAV last heard the others (each once).
    let (now, cycle) = (env.step_index(), env.detection_every());
    let mut others: Vec<[usize; 2]> = (0..env.uav_count())
        .filter(|&j| j != i && net.still_heard(i, j, now, cycle))
        .map(|j| {
            let q = net.known_position(i, j);
            plots.plot_at(q.x, q.y)
        })
        .collect();
    others.sort_unstable();
    others.dedup();
    let ground_here = env.terrain().elevation_m(p.x, p.y);

    let half = (side / 2) as i64;
    for (scale, block) in [1, coarse_block_plots.max(1)].into_iter().enumerate() {
        let b = block as i64;
        for r in 0..side as i64 {
            for c in 0..side as i64 {
                let c0 = here[0] as i64 + (c - half) * b - b / 2;
                let r0 = here[1] as i64 + (r - half) * b - b / 2;
                let count = inside.block(c0, r0, b);
                let unseen_n = unseen.block(c0, r0, b);
                let others_n = others
                    .iter()
                    .filter(|o| {
                        let (oc, or) = (o[0] as i64, o[1] as i64);
                        oc >= c0 && oc < c0 + b && or >= r0 && or < r0 + b
                    })
                    .count() as f64;
                let mean = |v: f64, n: f64| if n > 0.0 { v / n } else { 0.0 };
                let places = (b * b) as f64;
                let values = [
                    mean(unseen_n, count),
                    (places - count + blocked.block(c0, r0, b)) / places,
                    mean(others_n, count),
                    ((mean(ground.block(c0, r0, b), count) - ground_here) / RELIEF_SCALE_M)
                        .clamp(-1.0, 1.0)
                        * (count > 0.0) as u8 as f64,
                    mean(quality.block(c0, r0, b), unseen_n),
                    if count > 0.0 {
                        distance.block(c0, r0, b) / count
                    } else {
                        1.0
                    },
                ];
                for (channel, v) in values.into_iter().enumerate() {
                    let at = MAPS_OFFSET
                        + ((scale * CHANNELS + channel) * side + r as usize) * side
                        + c as usize;
                    out[at] = v as f32;
                }
            }
        }
    }
}

/// Per DP, the fewest eight-connected moves over passable DPs to an unseen one (0 on one);
/// None where none is reachable.
fn moves_to_unseen(
    plots: &crate::sim::plots::PlotGrid,
    passable: &[bool],
    unseen: &[bool],
) -> Vec<Option<u32>> {
    let mut d: Vec<Option<u32>> = unseen.iter().map(|&u| u.then_some(0)).collect();
    let mut queue: VecDeque<[usize; 2]> =
        plots.plots().filter(|&q| unseen[plots.index(q)]).collect();
    while let Some(q) = queue.pop_front() {
        let next = d[plots.index(q)].unwrap_or(0) + 1;
        for &(dc, dr) in &choice::NEIGHBOURS {
            if let Some(r) = plots.neighbour(q, dc, dr) {
                let k = plots.index(r);
                if d[k].is_none() && passable[k] {
                    d[k] = Some(next);
                    queue.push_back(r);
                }
            }
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{ObservationLayout, Scenario};
    use crate::sim::Mission;
    use std::path::Path;
    use std::sync::Arc;

    fn map_env(starts: &[[f64; 2]]) -> Env {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.uavs = starts.len();
        s.fleet.starts = starts.iter().map(|p| p.to_vec()).collect();
        s.observation.layout = ObservationLayout::Map;
        s.observation.window_plots = 5;
        s.observation.coarse_block_plots = 5;
        Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()))
    }

    fn at(side: usize, scale: usize, channel: usize, col: usize, row: usize) -> usize {
        MAPS_OFFSET + ((scale * CHANNELS + channel) * side + row) * side + col
    }

    #[test]
    fn the_map_shows_the_edge_the_others_and_the_mask_in_their_places() {
        // UAV 0 over DP (0, 0), UAV 1 over (1, 0): a 5 x 5 fine window centred on (0, 0).
        let env = map_env(&[[50.0, 50.0], [150.0, 50.0]]);
        let o = env.observation(0).to_vec();
        assert_eq!(o.len(), observation_len(5));
        // Mask: east held by UAV 1; north free; west and south outside; its own DP unseen.
        assert_eq!(&o[..4], &[0.0, 1.0, 0.0, 0.0]);
        assert_eq!(o[crate::sim::choice::HERE], 1.0);
        assert_eq!(o[CHOICES], 1.0, "full battery");
        // Fine scale: the cell west of the UAV (col 1, row 2) is outside: blocked 1, unseen 0.
        assert_eq!(o[at(5, 0, 1, 1, 2)], 1.0);
        assert_eq!(o[at(5, 0, 0, 1, 2)], 0.0);
        // The UAV's own cell and the one east are inside and unseen.
        assert_eq!(o[at(5, 0, 0, 2, 2)], 1.0);
        assert_eq!(o[at(5, 0, 2, 3, 2)], 1.0, "UAV 1 heard east");
        assert_eq!(o[at(5, 0, 2, 2, 2)], 0.0, "not itself");
        // Flat ground: no relief; every unseen DP is seen whole from the best height.
        assert_eq!(o[at(5, 0, 3, 3, 2)], 0.0);
        assert!((o[at(5, 0, 4, 3, 2)] - 1.0).abs() < 1e-6);
        assert_eq!(
            o[at(5, 0, 5, 3, 2)],
            0.0,
            "an unseen DP is 0 moves from one"
        );
        // Coarse scale: the centre block (5 x 5 DPs about (0, 0)) has 9 inside of 25.
        assert!((o[at(5, 1, 1, 2, 2)] - 16.0 / 25.0).abs() < 1e-6);
    }
}
