//! Communication (SPEC 5, paper Sec 4.2): 3GPP TR 36.777 path loss, line of sight against the
//! terrain, SNR, and the protocol: broadcasts that keep each UAV's belief of the map and of the
//! others' positions, and detection records sent to the base station with retries and relay.

use crate::geometry::{Point3, distance};
use crate::scenario::CommSection;
use crate::sim::energy::EnergyModel;
use crate::terrain::TaskTerrain;
use crate::terrain::horizon::Horizon;
use serde::Serialize;
use std::sync::Arc;

/// Broadcast cycles without news after which another UAV's position is no longer believed
/// (the observations' nearest UAV and the map pilots' map both follow it).
pub const STALE_CYCLES: u64 = 3;

/// Link budget constants derived once from a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkModel {
    pub carrier_ghz: f64,
    /// S before path loss: 10 log10(P_comm / 1 mW).
    pub transmit_dbm: f64,
    /// P_thermal = k_B T B_w, in dBm.
    pub noise_dbm: f64,
    pub snr_threshold_db: f64,
}

/// One evaluated link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Link {
    pub line_of_sight: bool,
    pub distance_m: f64,
    pub path_loss_db: f64,
    pub snr_db: f64,
    pub up: bool,
}

impl LinkModel {
    pub fn new(comm: &CommSection, energy: &EnergyModel) -> LinkModel {
        let noise_w = comm.boltzmann_jpk * comm.temperature_k * comm.bandwidth_hz;
        LinkModel {
            carrier_ghz: comm.carrier_ghz,
            transmit_dbm: 10.0 * (energy.communication_w / 1e-3).log10(),
            noise_dbm: 10.0 * (noise_w / 1e-3).log10(),
            snr_threshold_db: comm.snr_threshold_db,
        }
    }

    /// 3GPP TR 36.777 UMa-AV path loss (dB) over a 3D distance; `aerial_height_m` is the height
    /// above ground of the aerial end, used by the NLoS form.
    pub fn path_loss_db(&self, distance_m: f64, line_of_sight: bool, aerial_height_m: f64) -> f64 {
        let d = distance_m.max(1.0);
        let fc = self.carrier_ghz;
        if line_of_sight {
            28.0 + 22.0 * d.log10() + 20.0 * fc.log10()
        } else {
            let h = aerial_height_m.max(1.0);
            -17.5
                + (46.0 - 7.0 * h.log10()) * d.log10()
                + 20.0 * (40.0 * std::f64::consts::PI * fc / 3.0).log10()
        }
    }

    /// SNR = S - P_thermal with S = 10 log10(P_comm / 1 mW) - PL.
    pub fn snr_db(&self, path_loss_db: f64) -> f64 {
        self.transmit_dbm - path_loss_db - self.noise_dbm
    }

    /// Whether the link between two points is up. The same decision as [`LinkModel::link`]'s,
    /// but the terrain ray cast is only made when LoS and NLoS would decide differently.
    pub fn is_up(&self, terrain: &TaskTerrain, a: Point3, b: Point3, aerial_height_m: f64) -> bool {
        let d = distance(&a, &b);
        let snr_los = self.snr_db(self.path_loss_db(d, true, aerial_height_m));
        let snr_nlos = self.snr_db(self.path_loss_db(d, false, aerial_height_m));
        let threshold = self.snr_threshold_db;
        match (snr_los >= threshold, snr_nlos >= threshold) {
            (true, true) => true,
            (false, false) => false,
            (los_up, _) => los_up != terrain.collider.blocks(a, b),
        }
    }

    /// The link between two UAVs. Both ends are aerial; the NLoS form takes the higher one's
    /// height, so the link is the same both ways.
    pub fn uav_pair_link(&self, terrain: &TaskTerrain, a: &Node, b: &Node) -> Link {
        self.link(terrain, a.position_m, b.position_m, pair_height_m(a, b))
    }

    /// Whether [`LinkModel::uav_pair_link`] is up, with the ray cast only where it decides.
    pub fn uav_pair_is_up(&self, terrain: &TaskTerrain, a: &Node, b: &Node) -> bool {
        self.is_up(terrain, a.position_m, b.position_m, pair_height_m(a, b))
    }

    /// The link between a UAV and the base station on the ground; the UAV is the aerial end.
    pub fn base_link(&self, terrain: &TaskTerrain, uav: &Node, base_station_m: Point3) -> Link {
        self.link(terrain, uav.position_m, base_station_m, uav.height_agl_m)
    }

    /// [`LinkModel::base_link`] where `horizon` (the base station's) can tell the UAV is in
    /// sight without the ray cast: the same link, decided by a table look-up.
    pub fn base_link_seen(
        &self,
        terrain: &TaskTerrain,
        uav: &Node,
        base_station_m: Point3,
        horizon: &Horizon,
    ) -> Link {
        if horizon.clears(uav.position_m) {
            self.link_of(uav.position_m, base_station_m, uav.height_agl_m, true)
        } else {
            self.base_link(terrain, uav, base_station_m)
        }
    }

    /// The link between two points (local metres); blocked by terrain means NLoS.
    pub fn link(&self, terrain: &TaskTerrain, a: Point3, b: Point3, aerial_height_m: f64) -> Link {
        self.link_of(a, b, aerial_height_m, !terrain.collider.blocks(a, b))
    }

    /// The link between two points given whether the terrain leaves them in sight.
    fn link_of(&self, a: Point3, b: Point3, aerial_height_m: f64, line_of_sight: bool) -> Link {
        let distance_m = distance(&a, &b);
        let path_loss_db = self.path_loss_db(distance_m, line_of_sight, aerial_height_m);
        let snr_db = self.snr_db(path_loss_db);
        Link {
            line_of_sight,
            distance_m,
            path_loss_db,
            snr_db,
            up: snr_db >= self.snr_threshold_db,
        }
    }
}

/// Counters of the protocol over an episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CommCounters {
    /// One per UAV per detection cycle.
    pub broadcasts_sent: u64,
    /// One per (receiver, sender) pair whose link was up.
    pub broadcasts_received: u64,
    /// Records the base station acknowledged from their UAV, first try or a retry.
    pub records_delivered: u64,
    /// Records another UAV forwarded after the retries failed.
    pub records_relayed: u64,
    /// Records that found no way to the base station.
    pub records_lost: u64,
    /// Sum of the delivered and relayed records' latencies, in steps.
    pub record_latency_total_steps: u64,
}

/// A detection record still waiting for the base station's acknowledgement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendingRecord {
    pub uav: usize,
    pub created_step: u64,
    pub retries_done: u32,
    pub next_try_step: u64,
}

/// How a record ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecordOutcome {
    Delivered,
    Relayed {
        via: usize,
    },
    Lost,
    /// Still waiting for a retry.
    Pending,
}

/// The protocol's state: what each UAV believes, the records in flight, and this step's links.
#[derive(Debug, Clone)]
pub struct Network {
    model: LinkModel,
    uavs: usize,
    plots: usize,
    base_station_m: Point3,
    retry_steps: u64,
    retries: u32,
    /// Row i: UAV i's belief of the visitation map.
    belief_maps: Vec<f32>,
    /// Sum of each belief map, kept up to date as the maps change.
    belief_sums: Vec<f64>,
    /// What every UAV knows before the episode (1 over the DPs not surveyed), its sum, and
    /// how many DPs are surveyed: a belief's coverage is of those.
    prior_sum: f64,
    surveyed: usize,
    /// Row i: every change to UAV i's belief this episode, `(plot, new value)` in order. A
    /// belief is the prior raised by its own log, so a receiver that has merged a sender's log
    /// up to some entry holds everything the sender's map held then: a broadcast merges only
    /// what is new, not the whole map (10,000 DPs and 15 UAVs made the whole maps 98 % of a
    /// step).
    change_logs: Vec<Vec<(u32, f32)>>,
    /// `[receiver * uavs + sender]`: how much of the sender's log the receiver has merged.
    merged_upto: Vec<usize>,
    /// Scratch for one merge: the new entries, by plot.
    incoming: Vec<(u32, f32)>,
    /// `[i * uavs + j]`: where UAV i last heard UAV j was, and in which step.
    known_positions: Vec<Point3>,
    heard_at_step: Vec<u64>,
    pending: Vec<PendingRecord>,
    /// Scratch for the records due a retry this step.
    due: Vec<PendingRecord>,
    pub counters: CommCounters,
    /// Links evaluated this step, stamped with the step they belong to: whether each UAV pair's
    /// is up, and each UAV's link to the base station.
    pair_up: Vec<(u64, bool)>,
    base_links: Vec<(u64, Link)>,
    step: u64,
    /// The base station's view over the terrain, where the mission made one
    /// ([`Network::with_base_horizon`]): links it shows in sight skip the ray cast.
    base_horizon: Option<Arc<Horizon>>,
}

/// What the network needs to know of a UAV.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    pub position_m: Point3,
    pub height_agl_m: f64,
    pub active: bool,
}

const NO_LINK: Link = Link {
    line_of_sight: false,
    distance_m: 0.0,
    path_loss_db: f64::INFINITY,
    snr_db: f64::NEG_INFINITY,
    up: false,
};

impl Network {
    pub fn new(
        model: LinkModel,
        comm: &CommSection,
        step_s: f64,
        uavs: usize,
        plots: usize,
        base_station_m: Point3,
    ) -> Network {
        Network {
            model,
            uavs,
            plots,
            base_station_m,
            retry_steps: (comm.retry_interval_s / step_s).round() as u64,
            retries: comm.retries,
            belief_maps: vec![0.0; uavs * plots],
            belief_sums: vec![0.0; uavs],
            prior_sum: 0.0,
            surveyed: plots,
            change_logs: vec![Vec::new(); uavs],
            merged_upto: vec![0; uavs * uavs],
            incoming: Vec::new(),
            known_positions: vec![Point3::origin(); uavs * uavs],
            heard_at_step: vec![0; uavs * uavs],
            pending: Vec::new(),
            due: Vec::new(),
            counters: CommCounters::default(),
            pair_up: vec![(u64::MAX, false); uavs * uavs],
            base_links: vec![(u64::MAX, NO_LINK); uavs],
            step: 0,
            base_horizon: None,
        }
    }

    /// The same network with the base station's view over the terrain (its eye must be this
    /// network's base station), so links in sight need no ray cast; every link is the same.
    pub fn with_base_horizon(mut self, horizon: Arc<Horizon>) -> Network {
        if horizon.eye_m() == self.base_station_m {
            self.base_horizon = Some(horizon);
        }
        self
    }

    /// Back to the start of an episode: every belief the prior (0 over a surveyed DP, 1 over
    /// one outside the area or in a no-fly zone's keep-out, so it looks done), everyone's
    /// start position known.
    pub fn reset(&mut self, nodes: &[Node], prior: &[f32]) {
        for map in self.belief_maps.chunks_exact_mut(self.plots) {
            map.copy_from_slice(prior);
        }
        self.prior_sum = prior.iter().map(|&b| b as f64).sum();
        self.surveyed = prior.iter().filter(|&&b| b < 1.0).count().max(1);
        self.belief_sums.fill(self.prior_sum);
        for log in &mut self.change_logs {
            log.clear();
        }
        self.merged_upto.fill(0);
        for i in 0..self.uavs {
            for (j, node) in nodes.iter().enumerate() {
                self.known_positions[i * self.uavs + j] = node.position_m;
            }
        }
        self.heard_at_step.fill(0);
        self.pending.clear();
        self.counters = CommCounters::default();
        self.pair_up.fill((u64::MAX, false));
        self.base_links.fill((u64::MAX, NO_LINK));
        self.step = 0;
    }

    pub fn model(&self) -> &LinkModel {
        &self.model
    }

    pub fn base_station_m(&self) -> Point3 {
        self.base_station_m
    }

    /// Links are evaluated at most once per step; a new step forgets the last one's.
    pub fn begin_step(&mut self, step: u64) {
        self.step = step;
    }

    pub fn belief_map(&self, uav: usize) -> &[f32] {
        &self.belief_maps[uav * self.plots..(uav + 1) * self.plots]
    }

    /// Where `uav` believes `other` is.
    pub fn known_position(&self, uav: usize, other: usize) -> Point3 {
        self.known_positions[uav * self.uavs + other]
    }

    /// The step in which `uav` last heard from `other` (0: the start, when all positions are
    /// known).
    pub fn heard_at_step(&self, uav: usize, other: usize) -> u64 {
        self.heard_at_step[uav * self.uavs + other]
    }

    /// Whether `uav` still believes where `other` is at step `now`: it heard from it within
    /// the last [`STALE_CYCLES`] broadcast cycles of `cycle_steps` steps (out of range, or
    /// landed with an empty battery, it drops out).
    pub fn still_heard(&self, uav: usize, other: usize, now: u64, cycle_steps: u64) -> bool {
        now.saturating_sub(self.heard_at_step(uav, other)) <= STALE_CYCLES * cycle_steps
    }

    /// The mean of a UAV's belief map over the surveyed DPs: the coverage it believes the
    /// fleet has reached.
    pub fn belief_coverage(&self, uav: usize) -> f64 {
        (self.belief_sums[uav] - self.prior_sum) / self.surveyed as f64
    }

    /// A UAV's own detection enters its own belief at once.
    pub fn note_detection(&mut self, uav: usize, plot: usize, quality: f32) {
        let b = &mut self.belief_maps[uav * self.plots + plot];
        if quality > *b {
            self.belief_sums[uav] += (quality - *b) as f64;
            *b = quality;
            self.change_logs[uav].push((plot as u32, quality));
        }
    }

    /// Whether the link between two UAVs is up this step (symmetric).
    pub fn pair_up(&mut self, terrain: &TaskTerrain, nodes: &[Node], i: usize, j: usize) -> bool {
        let key = i.min(j) * self.uavs + i.max(j);
        if self.pair_up[key].0 != self.step {
            let up = self.model.uav_pair_is_up(terrain, &nodes[i], &nodes[j]);
            self.pair_up[key] = (self.step, up);
        }
        self.pair_up[key].1
    }

    /// The link between a UAV and the base station this step.
    pub fn base_link(&mut self, terrain: &TaskTerrain, nodes: &[Node], i: usize) -> Link {
        if self.base_links[i].0 != self.step {
            let n = nodes[i];
            let link = match &self.base_horizon {
                Some(h) => self
                    .model
                    .base_link_seen(terrain, &n, self.base_station_m, h),
                None => self.model.base_link(terrain, &n, self.base_station_m),
            };
            self.base_links[i] = (self.step, link);
        }
        self.base_links[i].1
    }

    /// Every active UAV sends its position and belief map; each receiver whose link is up
    /// merges the map (per plot maximum) and records the position. Receivers merge the maps as
    /// they were before this round, so the result does not depend on the order of the UAVs.
    pub fn broadcast(&mut self, terrain: &TaskTerrain, nodes: &[Node]) {
        // The maps as they were before this round: each sender's log up to here.
        let sent: Vec<usize> = self.change_logs.iter().map(Vec::len).collect();
        let n = self.uavs;
        for sender in 0..n {
            if !nodes[sender].active {
                continue;
            }
            self.counters.broadcasts_sent += 1;
            for receiver in 0..n {
                if receiver == sender
                    || !nodes[receiver].active
                    || !self.pair_up(terrain, nodes, sender, receiver)
                {
                    continue;
                }
                self.counters.broadcasts_received += 1;
                self.known_positions[receiver * n + sender] = nodes[sender].position_m;
                self.heard_at_step[receiver * n + sender] = self.step;
                self.merge(receiver, sender, sent[sender]);
            }
        }
    }

    /// Merges into `receiver`'s belief the entries of `sender`'s log it has not merged, up to
    /// `upto`: per plot the largest, in plot order, so the belief and its sum come out as a
    /// merge of the whole map would make them, to the bit (a plot not in the entries holds no
    /// more in the sender's map than the receiver already has).
    fn merge(&mut self, receiver: usize, sender: usize, upto: usize) {
        let key = receiver * self.uavs + sender;
        let from = self.merged_upto[key];
        if from >= upto {
            return;
        }
        self.incoming.clear();
        self.incoming
            .extend_from_slice(&self.change_logs[sender][from..upto]);
        self.merged_upto[key] = upto;
        self.incoming
            .sort_by(|a, b| a.0.cmp(&b.0).then(b.1.total_cmp(&a.1)));
        self.incoming.dedup_by_key(|e| e.0);
        let into = &mut self.belief_maps[receiver * self.plots..(receiver + 1) * self.plots];
        let mut gain = 0.0f32;
        for &(plot, s) in &self.incoming {
            let b = &mut into[plot as usize];
            gain += (s - *b).max(0.0);
            if s > *b {
                *b = s;
                self.change_logs[receiver].push((plot, s));
            }
        }
        self.belief_sums[receiver] += gain as f64;
    }

    /// A UAV sends the record of a detection it just made.
    pub fn send_record(
        &mut self,
        terrain: &TaskTerrain,
        nodes: &[Node],
        uav: usize,
    ) -> RecordOutcome {
        let record = PendingRecord {
            uav,
            created_step: self.step,
            retries_done: 0,
            next_try_step: self.step,
        };
        self.attempt(terrain, nodes, record)
    }

    /// Retries the records due this step, relaying those that have used up their retries.
    pub fn process_retries(&mut self, terrain: &TaskTerrain, nodes: &[Node]) {
        if self.pending.is_empty() {
            return;
        }
        // The due records move to a buffer the network keeps, so a step allocates nothing.
        let mut due = std::mem::take(&mut self.due);
        let step = self.step;
        due.extend(self.pending.iter().filter(|r| r.next_try_step == step));
        self.pending.retain(|r| r.next_try_step != step);
        for &record in &due {
            self.attempt(terrain, nodes, record);
        }
        due.clear();
        self.due = due;
    }

    fn attempt(
        &mut self,
        terrain: &TaskTerrain,
        nodes: &[Node],
        mut record: PendingRecord,
    ) -> RecordOutcome {
        let i = record.uav;
        if !nodes[i].active {
            self.counters.records_lost += 1;
            return RecordOutcome::Lost;
        }
        if self.base_link(terrain, nodes, i).up {
            self.counters.records_delivered += 1;
            self.counters.record_latency_total_steps += self.step - record.created_step;
            return RecordOutcome::Delivered;
        }
        if record.retries_done < self.retries {
            record.retries_done += 1;
            record.next_try_step = self.step + self.retry_steps;
            self.pending.push(record);
            return RecordOutcome::Pending;
        }
        // Out of retries: relay through the nearest UAV that hears this one and the base.
        let mut best: Option<(f64, usize)> = None;
        for j in 0..self.uavs {
            if j == i || !nodes[j].active {
                continue;
            }
            let d = distance(&nodes[i].position_m, &nodes[j].position_m);
            if best.is_none_or(|(nearest, _)| d < nearest)
                && self.pair_up(terrain, nodes, i, j)
                && self.base_link(terrain, nodes, j).up
            {
                best = Some((d, j));
            }
        }
        match best {
            Some((_, via)) => {
                self.counters.records_relayed += 1;
                self.counters.record_latency_total_steps += self.step - record.created_step;
                RecordOutcome::Relayed { via }
            }
            None => {
                self.counters.records_lost += 1;
                RecordOutcome::Lost
            }
        }
    }

    /// The episode is over: records still waiting for a retry are lost.
    pub fn finish(&mut self) {
        self.counters.records_lost += self.pending.len() as u64;
        self.pending.clear();
    }
}

/// The aerial height of a UAV-to-UAV link: the higher end's height above the ground.
fn pair_height_m(a: &Node, b: &Node) -> f64 {
    a.height_agl_m.max(b.height_agl_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::EnergySection;
    use crate::terrain::{TaskTerrain, TerrainSpec};
    use std::path::Path;

    fn paper(bandwidth_hz: f64) -> LinkModel {
        let comm = CommSection {
            bandwidth_hz,
            ..CommSection::default()
        };
        LinkModel::new(&comm, &EnergyModel::new(&EnergySection::default(), &comm))
    }

    #[test]
    fn path_loss_los_at_known_distances() {
        let m = paper(10e3);
        // 28 + 22 log10(1000) + 20 log10(3.5) = 28 + 66 + 10.881 = 104.881 dB.
        assert!((m.path_loss_db(1000.0, true, 75.0) - 104.881).abs() < 1e-3);
        // At 100 m: 28 + 44 + 10.881.
        assert!((m.path_loss_db(100.0, true, 75.0) - 82.881).abs() < 1e-3);
    }

    #[test]
    fn path_loss_nlos_at_known_distances() {
        let m = paper(10e3);
        // -17.5 + (46 - 7 log10 75) * 3 + 20 log10(40 pi 3.5 / 3) = -17.5 + 98.624 + 43.323.
        let expected = -17.5 + (46.0 - 7.0 * 75f64.log10()) * 3.0 + 20.0 * (146.608f64).log10();
        assert!((m.path_loss_db(1000.0, false, 75.0) - expected).abs() < 1e-3);
        assert!((expected - 124.447).abs() < 1e-2, "{expected}");
        // Higher aerial ends lose less.
        assert!(m.path_loss_db(1000.0, false, 100.0) < m.path_loss_db(1000.0, false, 50.0));
    }

    #[test]
    fn snr_matches_the_spec_at_both_bandwidths() {
        let narrow = paper(10e3);
        // Noise k T B = 1.38e-23 * 298 * 1e4 W = -133.86 dBm; S = 20.53 dBm.
        assert!(
            (narrow.noise_dbm + 133.86).abs() < 0.01,
            "{}",
            narrow.noise_dbm
        );
        assert!(
            (narrow.transmit_dbm - 20.533).abs() < 0.01,
            "{}",
            narrow.transmit_dbm
        );
        // 130 dB of path loss leaves 24.4 dB.
        assert!((narrow.snr_db(130.0) - 24.39).abs() < 0.01);
        let wide = paper(20e6);
        assert!((wide.noise_dbm + 100.85).abs() < 0.01, "{}", wide.noise_dbm);
        assert!(wide.snr_db(130.0) < wide.snr_threshold_db);
    }

    #[test]
    fn a_hill_turns_a_link_nlos() {
        let flat = TaskTerrain::load(&TerrainSpec::Flat, 2000.0, Path::new(".")).unwrap();
        let m = paper(10e3);
        let l = m.link(
            &flat,
            Point3::new(100.0, 100.0, 75.0),
            Point3::new(1100.0, 100.0, 75.0),
            75.0,
        );
        assert!(l.line_of_sight && l.up);
        assert!((l.distance_m - 1000.0).abs() < 1e-9);
        let ridge = TaskTerrain::synthetic("ridge".into(), 2000.0, |x, _| {
            if (x - 600.0).abs() < 40.0 { 200.0 } else { 0.0 }
        });
        let l = m.link(
            &ridge,
            Point3::new(100.0, 100.0, 75.0),
            Point3::new(1100.0, 100.0, 75.0),
            75.0,
        );
        assert!(!l.line_of_sight);
        assert!((l.path_loss_db - m.path_loss_db(1000.0, false, 75.0)).abs() < 1e-9);
    }

    #[test]
    fn a_record_out_of_retries_is_relayed_through_a_uav_that_hears_both_ends() {
        // Behind a 300 m ridge a UAV cannot reach the base station at 20 MHz; one over the
        // ridge hears both, so after the last retry the record goes through it.
        let ridge = TaskTerrain::synthetic("ridge".into(), 2000.0, |x, _| {
            if (x - 1000.0).abs() < 60.0 {
                300.0
            } else {
                0.0
            }
        });
        let comm = CommSection {
            bandwidth_hz: 20e6,
            ..CommSection::default()
        };
        let model = LinkModel::new(&comm, &EnergyModel::new(&EnergySection::default(), &comm));
        let mut net = Network::new(model, &comm, 1.0, 2, 400, Point3::new(0.0, 500.0, 10.0));
        let node = |x: f64, z: f64| Node {
            position_m: Point3::new(x, 500.0, z),
            height_agl_m: 75.0,
            active: true,
        };
        // 1400 m lies on a post line of the collider's grid, where a ray once missed the ridge.
        let nodes = [node(1400.0, 75.0), node(1000.0, 375.0)];
        net.reset(&nodes, &vec![0.0; net.plots]);
        let hidden = net.base_link(&ridge, &nodes, 0);
        assert!(!hidden.up, "the hidden UAV: {hidden:?}");
        assert!(
            net.base_link(&ridge, &nodes, 1).up,
            "the UAV over the ridge"
        );
        assert!(net.pair_up(&ridge, &nodes, 0, 1));
        assert!(matches!(
            net.send_record(&ridge, &nodes, 0),
            RecordOutcome::Pending
        ));
        for step in 1..=10 {
            net.begin_step(step);
            net.process_retries(&ridge, &nodes);
        }
        let c = net.counters;
        assert_eq!(
            (c.records_relayed, c.records_delivered, c.records_lost),
            (1, 0, 0)
        );
        assert_eq!(c.record_latency_total_steps, u64::from(comm.retries));
    }

    #[test]
    fn is_up_decides_as_link_does() {
        // The rule: is_up(a, b, h) == link(a, b, h).up, for any pair on any terrain; is_up only
        // skips the ray cast where LoS and NLoS agree. Bandwidths from narrow to wide reach
        // every branch (both up, both down, the terrain decides).
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut branches = [0u32; 3];
        for seed in 1..=3 {
            let spec = TerrainSpec::Procedural {
                seed,
                relief_m: 400.0,
            };
            let t = TaskTerrain::load(&spec, 2000.0, Path::new(".")).unwrap();
            for bandwidth_hz in [10e3, 2e6, 20e6] {
                let m = paper(bandwidth_hz);
                for _ in 0..300 {
                    let mut point = || {
                        let (x, y) = (rng.random_range(0.0..2000.0), rng.random_range(0.0..2000.0));
                        let h = rng.random_range(50.0..100.0);
                        (Point3::new(x, y, t.elevation_m(x, y) + h), h)
                    };
                    let ((a, ha), (b, hb)) = (point(), point());
                    let h = ha.max(hb);
                    let link = m.link(&t, a, b, h);
                    assert_eq!(m.is_up(&t, a, b, h), link.up, "{a:?} {b:?}: {link:?}");
                    let d = link.distance_m;
                    let los = m.snr_db(m.path_loss_db(d, true, h)) >= m.snr_threshold_db;
                    let nlos = m.snr_db(m.path_loss_db(d, false, h)) >= m.snr_threshold_db;
                    branches[match (los, nlos) {
                        (true, true) => 0,
                        (false, false) => 1,
                        _ => 2,
                    }] += 1;
                }
            }
        }
        assert!(
            branches.iter().all(|&n| n > 50),
            "branches reached: {branches:?}"
        );
    }

    #[test]
    fn the_base_stations_horizon_changes_no_link() {
        // The rule: a network with the base station's horizon table gives every UAV the very
        // link the ray cast alone gives (line of sight, SNR, up), on rough procedural terrain
        // from a base in a valley and one on a slope; and the table decides most of those in
        // sight, or it would save nothing.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let comm = CommSection::default();
        let model = LinkModel::new(&comm, &EnergyModel::new(&EnergySection::default(), &comm));
        let (mut in_sight, mut told) = (0, 0);
        for seed in 1..=3 {
            let spec = TerrainSpec::Procedural {
                seed,
                relief_m: 300.0,
            };
            let t = TaskTerrain::load(&spec, 2000.0, Path::new(".")).unwrap();
            for (bx, by) in [(1000.0, 1000.0), (150.0, 1700.0)] {
                let base = Point3::new(bx, by, t.elevation_m(bx, by) + 10.0);
                let posts = t.heightfield.window(
                    crate::geometry::Point2::origin(),
                    crate::geometry::Point2::new(2000.0, 2000.0),
                );
                let horizon = Arc::new(Horizon::new(&posts, base));
                let nodes: Vec<Node> = (0..400)
                    .map(|_| {
                        let (x, y) = (rng.random_range(0.0..2000.0), rng.random_range(0.0..2000.0));
                        let h = rng.random_range(50.0..100.0);
                        Node {
                            position_m: Point3::new(x, y, t.elevation_m(x, y) + h),
                            height_agl_m: h,
                            active: true,
                        }
                    })
                    .collect();
                let mut plain = Network::new(model, &comm, 1.0, nodes.len(), 4, base);
                let mut seen = Network::new(model, &comm, 1.0, nodes.len(), 4, base)
                    .with_base_horizon(horizon.clone());
                for i in 0..nodes.len() {
                    let link = plain.base_link(&t, &nodes, i);
                    assert_eq!(seen.base_link(&t, &nodes, i), link, "{:?}", nodes[i]);
                    in_sight += usize::from(link.line_of_sight);
                    told += usize::from(horizon.clears(nodes[i].position_m));
                }
            }
        }
        assert!(in_sight > 500, "{in_sight} in sight");
        assert!(told * 10 > in_sight * 6, "{told} of {in_sight} told");
    }

    #[test]
    fn merging_the_new_log_entries_is_merging_the_whole_maps_to_the_bit() {
        // Rule: a broadcast leaves every belief and every belief's sum exactly as merging the
        // senders' whole maps (as they were before the round) would.
        use rand::{RngExt, SeedableRng};
        let flat = TaskTerrain::load(&TerrainSpec::Flat, 2000.0, Path::new(".")).unwrap();
        let comm = CommSection::default();
        let model = LinkModel::new(&comm, &EnergyModel::new(&EnergySection::default(), &comm));
        let (uavs, plots) = (6, 400);
        let mut net = Network::new(model, &comm, 1.0, uavs, plots, Point3::new(0.0, 0.0, 10.0));
        // Far apart in pairs: some links up, some down, and they change.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut prior = vec![0.0f32; plots];
        prior[7] = 1.0;
        let mut nodes: Vec<Node> = (0..uavs)
            .map(|i| Node {
                position_m: Point3::new(300.0 * i as f64, 0.0, 75.0),
                height_agl_m: 75.0,
                active: true,
            })
            .collect();
        net.reset(&nodes, &prior);
        let mut maps: Vec<Vec<f32>> = vec![prior.clone(); uavs];
        let mut sums: Vec<f64> = vec![prior.iter().map(|&b| b as f64).sum(); uavs];
        for step in 1..300 {
            net.begin_step(step);
            for (i, n) in nodes.iter_mut().enumerate() {
                n.position_m.x =
                    (n.position_m.x + rng.random_range(-400.0..400.0)).clamp(0.0, 2000.0);
                n.active = i != 3 || step < 150;
            }
            for i in 0..uavs {
                let plot = rng.random_range(0..plots);
                let q: f32 = rng.random_range(0.0..1.0);
                net.note_detection(i, plot, q);
                if q > maps[i][plot] {
                    sums[i] += (q - maps[i][plot]) as f64;
                    maps[i][plot] = q;
                }
            }
            // The reference: whole maps, as before the round.
            let snapshot = maps.clone();
            for s in 0..uavs {
                for r in 0..uavs {
                    if r == s
                        || !nodes[s].active
                        || !nodes[r].active
                        || !net.pair_up(&flat, &nodes, s, r)
                    {
                        continue;
                    }
                    let mut gain = 0.0f32;
                    for (b, &v) in maps[r].iter_mut().zip(&snapshot[s]) {
                        gain += (v - *b).max(0.0);
                        *b = b.max(v);
                    }
                    sums[r] += gain as f64;
                }
            }
            net.broadcast(&flat, &nodes);
            for i in 0..uavs {
                assert_eq!(net.belief_map(i), &maps[i][..], "UAV {i}, step {step}");
                assert_eq!(
                    net.belief_sums[i].to_bits(),
                    sums[i].to_bits(),
                    "UAV {i}, step {step}"
                );
            }
        }
    }
}
