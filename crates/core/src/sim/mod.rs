//! The mission simulator: one `step(actions)` for every user (planners, learners, the app).
//!
//! Each step, in this order: every active UAV moves (clamped into R^3) and spends energy; on a
//! detection step (k % t_d == 0) every active UAV evaluates the DP under it (exactly, or with
//! the DQPN when the scenario says so), samples terrain points inside it for the FEN, sends the
//! record to the base station and broadcasts its position and belief map; records due a retry
//! are retried; then distances, rewards, coverage, termination and observations are updated.
//!
//! What a learner reads after a step: the rewards, each UAV's observation (one contiguous f32
//! buffer), its FEN input, the global state for centralised critics, the active mask, and
//! whether the episode terminated (coverage reached, or no UAV left) or was truncated (K_end).

pub mod batch;
pub mod bound;
pub mod choice;
pub mod comm;
pub mod control;
pub mod detection;
pub mod dqpn;
pub mod egocentric;
pub mod energy;
pub mod kinematics;
pub mod metrics;
pub mod mission;
pub mod observation;
pub mod plots;
pub mod reward;
pub mod sensing;
pub mod sortie;
mod state;
pub mod timing;

use crate::geometry::{Point3, Vector3, distance};
use crate::scenario::FlightBand;
use crate::scenario::{RewardSection, Scenario};
use crate::sim::comm::{CommCounters, LinkModel, Network, Node};
use crate::sim::detection::Detector;
use crate::sim::energy::EnergyModel;
use crate::sim::plots::PlotGrid;
use crate::sim::reward::{RewardLedger, RewardTerms};
use crate::terrain::TaskTerrain;
use metrics::Counters;
pub use metrics::{CommMetrics, EpisodeMetrics};
pub use mission::{Mission, MissionError};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sensing::SensedPoints;
pub use sensing::{FEN_HORIZONTAL_SCALE_M, FEN_VERTICAL_SCALE_M, fen_input_len};
use serde::Serialize;
pub use sortie::Phase;
use std::sync::Arc;

/// One UAV's state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UavState {
    pub position_m: Point3,
    pub velocity_mps: Vector3,
    /// Height above the ground below it.
    pub height_agl_m: f64,
    pub battery_j: f64,
    pub energy_used_j: f64,
    pub active: bool,
    pub detections: u32,
    /// Q_overall of its last detection.
    pub last_quality: f64,
    /// SNR of its link to the base station when it last sent a record.
    pub last_base_snr_db: Option<f64>,
    /// When it was lost (`[fleet] failures`), seconds from the start.
    pub failed_at_s: Option<f64>,
    /// What it is doing (`sortie`): always surveying without takeoff sites.
    pub phase: Phase,
    /// Flights it has started: 1, and one more after each battery swap.
    pub sorties: u32,
}

impl From<&UavState> for Node {
    fn from(u: &UavState) -> Node {
        Node {
            position_m: u.position_m,
            height_agl_m: u.height_agl_m,
            active: u.active,
        }
    }
}

/// A detection made this step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Detection {
    pub uav: usize,
    pub plot: [usize; 2],
    pub quality: f64,
}

/// How a step left the episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StepOutcome {
    /// The episode reached its end state: coverage M_th, or no UAV active. Nothing follows, so
    /// a learner does not bootstrap past it.
    pub terminated: bool,
    /// The episode was cut off at K_end with the mission unfinished.
    pub truncated: bool,
}

impl StepOutcome {
    pub fn is_done(self) -> bool {
        self.terminated || self.truncated
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("{got} actions for {expected} UAVs: give one [a_x, a_y, a_z] per UAV")]
    ActionCount { expected: usize, got: usize },
    #[error("{0}")]
    Mismatch(String),
}

/// Scenario constants the step needs, resolved once per mission.
#[derive(Debug, Clone)]
struct Constants {
    step_s: f64,
    end_step: u64,
    detection_every: u64,
    plots: PlotGrid,
    observation_len: usize,
    band: FlightBand,
    energy: EnergyModel,
    detector: Detector,
    terrain_points: usize,
    points_per_detection: usize,
    /// The autopilot's limits for climbs, returns and landings.
    limits: sortie::Limits,
}

impl Constants {
    fn new(mission: &Mission) -> Constants {
        let s = &mission.scenario;
        let energy = EnergyModel::new(&s.energy, &s.comm);
        let detector = mission.detector;
        let steps = |seconds: f64| (seconds / s.time.step_s).round() as u64;
        Constants {
            step_s: s.time.step_s,
            end_step: steps(s.time.end_s),
            detection_every: steps(s.time.detection_cycle_s),
            plots: detector.plot_grid(s.terrain.size_m),
            observation_len: observation::observation_len(&s.observation),
            band: s.flight.band(),
            energy,
            detector,
            terrain_points: s.observation.terrain_points,
            points_per_detection: s.observation.terrain_points_per_detection,
            limits: sortie::Limits {
                band: s.flight.band(),
                horizontal_mps: s.flight.max_speed_horizontal_mps,
                vertical_mps: s.flight.max_speed_vertical_mps,
                step_s: s.time.step_s,
            },
        }
    }
}

/// A simulated mission.
#[derive(Debug, Clone)]
pub struct Env {
    /// Where each step's time goes, when `time_parts` asks (bench sim).
    clock: timing::LapClock,
    mission: Arc<Mission>,
    k: Constants,
    /// The reward's weights and rules; the scenario's at first, changeable while flying.
    reward: RewardSection,
    seed: u64,
    step: u64,
    outcome: StepOutcome,
    uavs: Vec<UavState>,
    active: Vec<bool>,
    nodes: Vec<Node>,
    /// M(DP); 1 from the start over the DPs not surveyed.
    visitation: Vec<f32>,
    /// The sum of M over the surveyed DPs.
    visitation_sum: f64,
    network: Network,
    nearest_m: Vec<f64>,
    previous_nearest_m: Vec<f64>,
    height_dev_m: Vec<f64>,
    completion_step: Option<u64>,
    /// Coverage has reached M_th (with takeoff sites the mission completes on the last
    /// landing after it).
    coverage_reached: bool,
    /// Per UAV, whether its pilot has sent it home for good (`send_home`): landed, it stays.
    finished: Vec<bool>,
    /// This step's reward terms and rewards, and their sums over the episode.
    ledger: RewardLedger,
    detections: Vec<Detection>,
    counters: Counters,
    observations: Vec<f32>,
    sensed: Vec<SensedPoints>,
    /// Per UAV, where the energy it used went.
    energy_terms: Vec<crate::sim::energy::EnergyTerms>,
    /// Draws the terrain points sampled at detections; seeded from the episode's seed.
    sensing_rng: ChaCha8Rng,
}

/// The base station's position over a mission's terrain.
fn base_station_m(mission: &Mission) -> Point3 {
    let base = &mission.scenario.base_station;
    Point3::new(
        base.x_m,
        base.y_m,
        mission.terrain.elevation_m(base.x_m, base.y_m) + base.height_m,
    )
}

fn network_for(mission: &Mission, k: &Constants) -> Network {
    let s = &mission.scenario;
    Network::new(
        LinkModel::new(&s.comm, &k.energy),
        &s.comm,
        s.time.step_s,
        s.fleet.uavs,
        k.plots.count(),
        base_station_m(mission),
    )
    .with_base_horizon(mission.base_horizon(base_station_m(mission)))
}

impl Env {
    /// A simulator for the mission, reset with the scenario's seed.
    pub fn new(mission: Arc<Mission>) -> Env {
        let seed = mission.scenario.fleet.seed;
        Self::with_seed(mission, seed)
    }

    pub fn with_seed(mission: Arc<Mission>, seed: u64) -> Env {
        let s = &mission.scenario;
        let n = s.fleet.uavs;
        let k = Constants::new(&mission);
        let plots = k.plots.count();
        let network = network_for(&mission, &k);
        let observation_len = k.observation_len;
        let mut env = Env {
            clock: timing::LapClock::default(),
            reward: s.reward,
            seed,
            step: 0,
            outcome: StepOutcome::default(),
            uavs: Vec::with_capacity(n),
            active: vec![true; n],
            nodes: Vec::with_capacity(n),
            visitation: vec![0.0; plots],
            visitation_sum: 0.0,
            network,
            nearest_m: vec![f64::INFINITY; n],
            previous_nearest_m: vec![f64::INFINITY; n],
            height_dev_m: vec![0.0; n],
            completion_step: None,
            coverage_reached: false,
            finished: vec![false; n],
            ledger: RewardLedger::new(n),
            detections: Vec::with_capacity(n),
            counters: Counters::default(),
            observations: vec![0.0; n * observation_len],
            energy_terms: vec![crate::sim::energy::EnergyTerms::default(); n],
            sensed: vec![
                SensedPoints {
                    points: Vec::with_capacity(k.terrain_points),
                    next: 0,
                };
                n
            ],
            sensing_rng: ChaCha8Rng::seed_from_u64(seed),
            k,
            mission,
        };
        env.reset(seed);
        env
    }

    /// Starts a new episode on another mission (another task space, any terrain) with the same
    /// fleet size, DP grid and observation: the buffers are kept, the mission's constants,
    /// links and base station are taken anew. The reward section becomes the new mission's.
    pub fn reset_onto(&mut self, mission: Arc<Mission>, seed: u64) -> Result<(), SimError> {
        let k = Constants::new(&mission);
        let (old, new) = (&self.mission.scenario, &mission.scenario);
        if new.fleet.uavs != old.fleet.uavs
            || k.plots.per_side() != self.k.plots.per_side()
            || k.observation_len != self.k.observation_len
        {
            return Err(SimError::Mismatch(format!(
                "cannot move a {} UAV, {} x {} DP mission onto one with {} UAVs and {} x {} DPs \
                 (or another observation)",
                old.fleet.uavs,
                self.k.plots.per_side(),
                self.k.plots.per_side(),
                new.fleet.uavs,
                k.plots.per_side(),
                k.plots.per_side()
            )));
        }
        self.network = network_for(&mission, &k);
        self.reward = mission.scenario.reward;
        self.k = k;
        self.mission = mission;
        self.reset(seed);
        Ok(())
    }

    /// Starts a new episode. Random start positions are drawn from `seed`.
    pub fn reset(&mut self, seed: u64) {
        self.seed = seed;
        let s = &self.mission.scenario;
        let terrain = &self.mission.terrain;
        let size = s.terrain.size_m;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let airspace = &self.mission.area.airspace;
        self.uavs.clear();
        self.energy_terms.clear();
        self.energy_terms
            .resize(s.fleet.uavs, crate::sim::energy::EnergyTerms::default());
        for i in 0..s.fleet.uavs {
            let pad = self.mission.pads_m.get(i);
            let (x, y, h) = match (pad, s.fleet.starts.get(i)) {
                (Some(pad), _) => (pad.x, pad.y, 0.0),
                (None, Some(p)) => (p[0], p[1], p.get(2).copied().unwrap_or(self.k.band.mid_m())),
                (None, None) => {
                    // A random start outside the no-fly zones' keep-outs (a bounded number of
                    // draws: a task space all keep-out keeps the last).
                    let mut draw = || (rng.random_range(0.0..=size), rng.random_range(0.0..=size));
                    let mut xy = draw();
                    for _ in 0..1000 {
                        if !airspace.in_keep_out(crate::geometry::Point2::new(xy.0, xy.1)) {
                            break;
                        }
                        xy = draw();
                    }
                    (xy.0, xy.1, self.k.band.mid_m())
                }
            };
            let ground = terrain.elevation_m(x, y);
            self.uavs.push(UavState {
                position_m: Point3::new(x, y, ground + h),
                velocity_mps: Vector3::zeros(),
                height_agl_m: h,
                battery_j: s.energy.battery_j,
                energy_used_j: 0.0,
                active: true,
                detections: 0,
                last_quality: 0.0,
                last_base_snr_db: None,
                failed_at_s: None,
                phase: if pad.is_some() {
                    Phase::Climbing
                } else {
                    Phase::Surveying
                },
                sorties: 1,
            });
            // Before its first detection a UAV knows the ground right below it.
            self.sensed[i].reset([x as f32, y as f32, ground as f32]);
        }
        // The sensing draws are a stream of their own, so they leave the starts unchanged.
        self.sensing_rng = ChaCha8Rng::seed_from_u64(seed);
        self.sensing_rng.set_stream(1);
        self.active.fill(true);
        self.step = 0;
        self.outcome = StepOutcome::default();
        self.visitation
            .copy_from_slice(self.mission.initial_visitation());
        self.visitation_sum = 0.0;
        self.completion_step = None;
        self.coverage_reached = false;
        self.finished.clear();
        self.finished.resize(s.fleet.uavs, false);
        self.ledger.reset();
        self.detections.clear();
        self.counters = Counters::default();
        self.sync_nodes();
        self.network
            .reset(&self.nodes, self.mission.initial_visitation());
        self.update_nearest();
        for i in 0..self.uavs.len() {
            self.height_dev_m[i] = self.uavs[i].height_agl_m - self.k.band.mid_m();
        }
        self.write_observations();
    }

    /// Advances one step. `actions` holds one `[a_x, a_y, a_z]` in [-1, 1]^3 per UAV (values
    /// outside are clipped; inactive UAVs ignore theirs); any other count is an error. A
    /// finished episode does not move until `reset`: stepping it returns its last outcome.
    pub fn step(&mut self, actions: &[[f64; 3]]) -> Result<StepOutcome, SimError> {
        if actions.len() != self.uavs.len() {
            return Err(SimError::ActionCount {
                expected: self.uavs.len(),
                got: actions.len(),
            });
        }
        if self.outcome.is_done() {
            return Ok(self.outcome);
        }
        self.clock.start();
        let mission = Arc::clone(&self.mission);
        let (s, terrain) = (&mission.scenario, &*mission.terrain);
        self.step += 1;
        self.network.begin_step(self.step);
        self.ledger.begin_step();
        let has_zones = mission.area.has_no_fly_zones();
        // UAVs lost this step stop where they are, before anything else happens.
        let now_s = self.step as f64 * self.k.step_s;
        for f in &s.fleet.failures {
            let u = &mut self.uavs[f.uav];
            if u.failed_at_s.is_none() && f.at_s <= now_s + 1e-9 {
                u.failed_at_s = Some(now_s);
                u.active = false;
                u.velocity_mps = Vector3::zeros();
                self.active[f.uav] = false;
            }
        }

        let limits = self.k.limits;
        let done_surveying = self.coverage_reached;
        self.clock.lap(timing::StepPart::Start);
        for (i, (uav, &action)) in self.uavs.iter_mut().zip(actions).enumerate() {
            if !uav.active {
                uav.velocity_mps = Vector3::zeros();
                continue;
            }
            let pad = mission.pads_m.get(i).copied();
            // On the pad: no flight, no energy; a swap ends with a full battery and a climb.
            if let Phase::Swapping { until_step } = uav.phase
                && self.step >= until_step
            {
                uav.battery_j = s.energy.battery_j;
                uav.sorties += 1;
                uav.phase = if done_surveying {
                    Phase::Landed
                } else {
                    Phase::Climbing
                };
            }
            if uav.phase.grounded() {
                uav.velocity_mps = Vector3::zeros();
                self.ledger.terms[i] = RewardTerms::default();
                continue;
            }
            let (moved, next_phase) = match pad.and_then(|pad| {
                sortie::autopilot_step(
                    uav.phase,
                    uav.position_m,
                    pad,
                    sortie::return_height_m(self.k.band, self.reward.collision_distance_m, i),
                    limits,
                    &mission.area.airspace,
                    |q| terrain.elevation_m(q.x, q.y),
                )
            }) {
                Some((to, phase)) => (
                    kinematics::Move {
                        position_m: to,
                        velocity_mps: (to - uav.position_m) / self.k.step_s,
                        clamped: false,
                    },
                    phase,
                ),
                None => (
                    kinematics::advance(terrain, &s.flight, uav.position_m, action, self.k.step_s),
                    uav.phase,
                ),
            };
            self.clock.lap(timing::StepPart::Kinematics);
            let accel_mps2 = (moved.velocity_mps - uav.velocity_mps) / self.k.step_s;
            // The battery cannot give more than it holds; empty, the UAV stops at once (no
            // detection in this step).
            let drawn_j =
                self.k
                    .energy
                    .step_energy_j(moved.velocity_mps, accel_mps2, self.k.step_s);
            let energy_j = drawn_j.min(uav.battery_j);
            if drawn_j > 0.0 {
                let terms = self
                    .k
                    .energy
                    .step_terms(moved.velocity_mps, accel_mps2, self.k.step_s);
                self.energy_terms[i].scaled_add(&terms, energy_j / drawn_j);
            }
            self.clock.lap(timing::StepPart::Energy);
            let surveyed = uav.phase.surveys();
            uav.position_m = moved.position_m;
            uav.velocity_mps = moved.velocity_mps;
            let p = moved.position_m;
            uav.height_agl_m = p.z - terrain.elevation_m(p.x, p.y);
            uav.energy_used_j += energy_j;
            uav.battery_j -= energy_j;
            uav.phase = match next_phase {
                Phase::Landed if !done_surveying && !self.finished[i] => Phase::Swapping {
                    until_step: self.step + (s.fleet.swap_s / self.k.step_s).round() as u64,
                },
                other => other,
            };
            if let (Some(pad), Phase::Surveying) = (pad, uav.phase) {
                let reserve_j = s.fleet.battery_reserve * s.energy.battery_j;
                let home = sortie::Home {
                    pad,
                    airspace: &mission.area.airspace,
                };
                if home.is_due(
                    &self.k.energy,
                    limits,
                    p,
                    uav.height_agl_m,
                    uav.battery_j - reserve_j,
                ) {
                    uav.phase = Phase::Returning;
                }
            }
            if uav.battery_j <= 0.0 {
                uav.battery_j = 0.0;
                uav.active = false;
                self.active[i] = false;
            }
            let t = &mut self.ledger.terms[i];
            t.energy_j = energy_j;
            t.flyout = moved.clamped as u8 as f64;
            let deviation = uav.height_agl_m - self.k.band.mid_m();
            // The height penalty is the pilot's: not charged while the autopilot flies.
            t.height_m = if surveyed {
                self.reward
                    .height_penalty
                    .term_m(deviation, self.height_dev_m[i])
            } else {
                0.0
            };
            self.height_dev_m[i] = deviation;
            self.counters.flyouts += moved.clamped as u64;
            if has_zones && mission.area.in_no_fly_zone(p.xy()) {
                self.counters.nofly_steps += 1;
            }
            self.clock.lap(timing::StepPart::Sorties);
        }
        self.sync_nodes();
        self.clock.lap(timing::StepPart::Sorties);

        if self.step.is_multiple_of(self.k.detection_every) {
            self.detect();
            self.clock.lap(timing::StepPart::Detection);
            for d in 0..self.detections.len() {
                let uav = self.detections[d].uav;
                self.network.send_record(terrain, &self.nodes, uav);
                self.uavs[uav].last_base_snr_db =
                    Some(self.network.base_link(terrain, &self.nodes, uav).snr_db);
            }
            self.network.broadcast(terrain, &self.nodes);
        } else {
            self.detections.clear();
        }
        self.network.process_retries(terrain, &self.nodes);
        self.clock.lap(timing::StepPart::Communication);

        std::mem::swap(&mut self.nearest_m, &mut self.previous_nearest_m);
        self.update_nearest();
        for i in 0..self.uavs.len() {
            if !self.uavs[i].active {
                continue;
            }
            let (near, collided) = self.ledger.terms[i].set_proximity(
                self.nearest_m[i],
                self.previous_nearest_m[i],
                &self.reward,
            );
            self.counters.near_events += near as u64;
            self.counters.collisions += collided as u64;
        }
        self.clock.lap(timing::StepPart::Proximity);
        let uavs = &self.uavs;
        self.ledger.close_step(&self.reward, |i, terms| {
            uavs[i].active || terms.energy_j > 0.0
        });
        let coverage = self.coverage();
        if coverage >= s.detection.coverage_threshold {
            self.coverage_reached = true;
        }
        if self.coverage_reached && !mission.pads_m.is_empty() {
            // Surveyed: every UAV flies home and lands; the mission ends with the last.
            for u in &mut self.uavs {
                u.phase = match u.phase {
                    Phase::Surveying | Phase::Climbing => Phase::Returning,
                    Phase::Swapping { .. } => Phase::Landed,
                    other => other,
                };
            }
        }
        let all_home = self
            .uavs
            .iter()
            .all(|u| !u.active || u.phase == Phase::Landed);
        if self.completion_step.is_none()
            && self.coverage_reached
            && (mission.pads_m.is_empty() || all_home)
        {
            self.completion_step = Some(self.step);
        }
        let terminated = self.completion_step.is_some() || !self.active.contains(&true);
        self.outcome = StepOutcome {
            terminated,
            truncated: !terminated && self.step >= self.k.end_step,
        };
        if self.outcome.is_done() {
            self.network.finish();
        }
        self.clock.lap(timing::StepPart::RewardAndCoverage);
        self.write_observations();
        self.clock.lap(timing::StepPart::Observation);
        Ok(self.outcome)
    }

    /// Times each part of every step from now on (`on`), or stops; the times add up across
    /// episodes ([`Env::part_times`]).
    pub fn time_parts(&mut self, on: bool) {
        self.clock.set_on(on);
    }

    /// Seconds spent in each part of the steps timed so far.
    pub fn part_times(&self) -> timing::PartTimes {
        self.clock.times()
    }

    /// Every active UAV evaluates the DP under it and samples terrain points inside it; when
    /// two look at one DP in the same step the better detection gets the credit.
    fn detect(&mut self) {
        let mission = Arc::clone(&self.mission);
        let (s, terrain) = (&mission.scenario, &*mission.terrain);
        let plot_m = self.k.plots.plot_size_m();
        self.detections.clear();
        for (i, uav) in self.uavs.iter().enumerate() {
            if !uav.active || !uav.phase.surveys() {
                continue;
            }
            let p = uav.position_m;
            let plot = self.k.plots.plot_at(p.x, p.y);
            // Nothing is surveyed outside the area or in a no-fly zone's keep-out.
            if !mission.surveyed_plots()[self.k.plots.index(plot)] {
                continue;
            }
            let quality = match &mission.dqpn {
                Some(dqpn) => dqpn.quality(&self.k.detector, plot, p),
                None => self.k.detector.quality(terrain, plot, p),
            };
            self.detections.push(Detection {
                uav: i,
                plot,
                quality,
            });
            self.sensed[i].sample_plot(
                &mut self.sensing_rng,
                terrain,
                plot,
                plot_m,
                self.k.points_per_detection,
                self.k.terrain_points,
            );
        }
        let q_th = s.detection.quality_threshold as f32;
        for d in 0..self.detections.len() {
            let Detection { uav, plot, quality } = self.detections[d];
            let index = self.k.plots.index(plot);
            let before = self.visitation[index];
            let beaten = self.detections.iter().any(|o| {
                o.plot == plot && (o.quality > quality || (o.quality == quality && o.uav < uav))
            });
            let t = &mut self.ledger.terms[uav];
            if before >= q_th {
                t.redundant = 1.0;
                self.counters.redundant += 1;
            }
            if !beaten {
                t.coverage_gain = (quality - before as f64).max(0.0);
            }
            self.counters.detections += 1;
            let u = &mut self.uavs[uav];
            u.detections += 1;
            u.last_quality = quality;
            self.network.note_detection(uav, index, quality as f32);
        }
        for d in &self.detections {
            let index = self.k.plots.index(d.plot);
            let v = &mut self.visitation[index];
            if d.quality as f32 > *v {
                self.visitation_sum += d.quality - *v as f64;
                *v = d.quality as f32;
            }
        }
    }

    fn sync_nodes(&mut self) {
        self.nodes.clear();
        self.nodes.extend(self.uavs.iter().map(Node::from));
    }

    /// d_UAV: distance to the nearest other active UAV (infinite when alone). UAVs on,
    /// leaving or coming down onto their pads are not counted: the pads are apart.
    fn update_nearest(&mut self) {
        let aloft =
            |u: &UavState| u.active && matches!(u.phase, Phase::Surveying | Phase::Returning);
        for i in 0..self.uavs.len() {
            let p = self.uavs[i].position_m;
            if !aloft(&self.uavs[i]) {
                self.nearest_m[i] = f64::INFINITY;
                continue;
            }
            self.nearest_m[i] = self
                .uavs
                .iter()
                .enumerate()
                .filter(|&(j, u)| j != i && aloft(u))
                .map(|(_, u)| distance(&p, &u.position_m))
                .fold(f64::INFINITY, f64::min);
        }
    }

    fn write_observations(&mut self) {
        let mission = Arc::clone(&self.mission);
        // The map observation is read only where a decision is due (it costs a search over
        // the DPs per UAV): skip the steps in between.
        let decides_every = u64::from(mission.scenario.control.decision_steps).max(1);
        if mission.scenario.observation.layout == crate::scenario::ObservationLayout::Map
            && !self.step.is_multiple_of(decides_every)
            && !self.outcome.is_done()
        {
            return;
        }
        let mut out = std::mem::take(&mut self.observations);
        observation::write_all(self, &mission.scenario.observation, &mut out);
        self.observations = out;
    }

    /// A pilot whose plan ends a sortie sends its UAV home: a surveying (or climbing) UAV
    /// with a takeoff site starts its return now, lands, and then has its battery swapped
    /// and climbs again, or, with `for_good`, stays landed. Without takeoff sites, or for a
    /// UAV doing anything else, nothing changes.
    pub fn send_home(&mut self, uav: usize, for_good: bool) {
        let Some(u) = self.uavs.get_mut(uav) else {
            return;
        };
        if self.mission.pads_m.get(uav).is_none() {
            return;
        }
        if for_good {
            self.finished[uav] = true;
        }
        if matches!(u.phase, Phase::Surveying | Phase::Climbing) {
            u.phase = Phase::Returning;
        }
    }

    /// The autopilot's band, speed limits and step (the returns' energy counts them).
    pub fn sortie_limits(&self) -> sortie::Limits {
        self.k.limits
    }

    pub fn mission(&self) -> &Arc<Mission> {
        &self.mission
    }

    pub fn scenario(&self) -> &Scenario {
        &self.mission.scenario
    }

    pub fn terrain(&self) -> &TaskTerrain {
        &self.mission.terrain
    }

    pub fn detector(&self) -> &Detector {
        &self.k.detector
    }

    pub fn energy_model(&self) -> &EnergyModel {
        &self.k.energy
    }

    pub fn network(&self) -> &Network {
        &self.network
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn uav_count(&self) -> usize {
        self.uavs.len()
    }

    pub fn uavs(&self) -> &[UavState] {
        &self.uavs
    }

    /// Whether each UAV is still flying (its battery not empty).
    pub fn active_mask(&self) -> &[bool] {
        &self.active
    }

    /// Steps taken this episode.
    pub fn step_index(&self) -> u64 {
        self.step
    }

    pub fn time_s(&self) -> f64 {
        self.step as f64 * self.k.step_s
    }

    pub fn end_step(&self) -> u64 {
        self.k.end_step
    }

    pub fn detection_every(&self) -> u64 {
        self.k.detection_every
    }

    pub fn is_done(&self) -> bool {
        self.outcome.is_done()
    }

    /// How the last step left the episode.
    pub fn outcome(&self) -> StepOutcome {
        self.outcome
    }

    /// M3 so far: when coverage first reached the threshold.
    pub fn completion_time_s(&self) -> Option<f64> {
        self.completion_step.map(|k| k as f64 * self.k.step_s)
    }

    /// The detection plots; maps over them (`visitation_map`, beliefs) are row-major on it.
    pub fn plot_grid(&self) -> PlotGrid {
        self.k.plots
    }

    /// The true visitation map M(DP), row-major from the south-west DP.
    pub fn visitation_map(&self) -> &[f32] {
        &self.visitation
    }

    /// M_V: the mean of the visitation map over the surveyed DPs.
    pub fn coverage(&self) -> f64 {
        (self.visitation_sum / self.mission.surveyed_count().max(1) as f64).min(1.0)
    }

    /// Rewards of the last step, one per UAV.
    pub fn rewards(&self) -> &[f64] {
        &self.ledger.rewards
    }

    /// Raw reward terms of the last step, one per UAV.
    pub fn reward_terms(&self) -> &[RewardTerms] {
        &self.ledger.terms
    }

    /// Raw reward terms summed over the episode, one per UAV.
    pub fn episode_terms(&self) -> &[RewardTerms] {
        &self.ledger.term_sums
    }

    /// Rewards summed over the episode, one per UAV.
    pub fn episode_rewards(&self) -> &[f64] {
        &self.ledger.sums
    }

    /// Detections made in the last step.
    pub fn detections(&self) -> &[Detection] {
        &self.detections
    }

    /// The reward's weights, penalties, distances and height rule in force.
    pub fn reward_section(&self) -> RewardSection {
        self.reward
    }

    /// New weights and rules apply from the next step on.
    pub fn set_reward_section(&mut self, reward: RewardSection) {
        self.reward = reward;
    }

    /// Values in one UAV's observation.
    pub fn observation_len(&self) -> usize {
        self.k.observation_len
    }

    /// All observations, `observation_len()` values per UAV.
    pub fn observations(&self) -> &[f32] {
        &self.observations
    }

    pub fn observation(&self, uav: usize) -> &[f32] {
        let len = self.k.observation_len;
        &self.observations[uav * len..(uav + 1) * len]
    }

    /// k / K_end.
    pub fn time_fraction(&self) -> f32 {
        (self.step as f64 / self.k.end_step as f64) as f32
    }

    pub fn comm_counters(&self) -> &CommCounters {
        &self.network.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::HeightPenalty;
    use std::path::Path;

    /// A mission over flat ground with the UAVs started where the test says.
    fn env(starts: &[[f64; 3]], edit: impl FnOnce(&mut Scenario)) -> Env {
        let mut s = Scenario::default();
        s.terrain.source = "flat".into();
        s.fleet.uavs = starts.len();
        s.fleet.starts = starts.iter().map(|p| p.to_vec()).collect();
        edit(&mut s);
        Env::new(Arc::new(Mission::new(s, Path::new(".")).unwrap()))
    }

    fn hover(env: &mut Env, steps: usize) {
        let actions = vec![[0.0; 3]; env.uav_count()];
        for _ in 0..steps {
            env.step(&actions).unwrap();
        }
    }

    #[test]
    fn detection_happens_every_cycle_and_raises_coverage() {
        let mut e = env(&[[50.0, 50.0, 75.0]], |_| {});
        hover(&mut e, 9);
        assert_eq!(e.coverage(), 0.0);
        assert!(e.detections().is_empty());
        hover(&mut e, 1);
        assert_eq!(e.detections().len(), 1);
        assert_eq!(e.visitation_map()[0], 1.0);
        assert_eq!(e.coverage(), 1.0 / 400.0);
        assert_eq!(e.reward_terms()[0].coverage_gain, 1.0);
        // The second look at a sensed DP gains nothing and is redundant.
        hover(&mut e, 10);
        assert_eq!(e.reward_terms()[0].coverage_gain, 0.0);
        assert_eq!(e.reward_terms()[0].redundant, 1.0);
        assert_eq!(e.metrics().redundant, 1);
    }

    #[test]
    fn the_better_of_two_detections_of_one_dp_gets_the_credit() {
        // Both over DP (0, 0); the one at 40 m sees about half of it, the one at 75 m all.
        let mut e = env(&[[50.0, 50.0, 40.0], [50.0, 54.0, 75.0]], |s| {
            s.flight.band_min_m = 30.0
        });
        hover(&mut e, 10);
        let t = e.reward_terms();
        assert_eq!(t[0].coverage_gain, 0.0);
        assert_eq!(t[1].coverage_gain, 1.0);
        assert_eq!(e.visitation_map()[0], 1.0);
    }

    #[test]
    fn the_mission_ends_at_the_coverage_threshold() {
        let mut e = env(&[[50.0, 50.0, 75.0], [250.0, 50.0, 75.0]], |s| {
            s.detection.coverage_threshold = 0.005
        });
        hover(&mut e, 9);
        assert!(!e.is_done());
        assert!(e.step(&[[0.0; 3]; 2]).unwrap().terminated);
        let m = e.metrics();
        assert_eq!((m.completion_time_s, m.steps), (Some(10.0), 10));
        // A finished episode stays put.
        assert!(e.step(&[[1.0, 1.0, 1.0]; 2]).unwrap().terminated);
        assert_eq!(e.step_index(), 10);
    }

    #[test]
    fn the_mission_ends_at_t_end_or_when_every_battery_is_empty() {
        let mut e = env(&[[50.0, 50.0, 75.0]], |s| s.time.end_s = 30.0);
        hover(&mut e, 29);
        assert!(!e.is_done());
        hover(&mut e, 1);
        assert!(e.is_done() && e.metrics().completion_time_s.is_none());

        // 26.06 W hovering: a 100 J battery lasts 3.84 s.
        let mut e = env(&[[50.0, 50.0, 75.0]], |s| s.energy.battery_j = 100.0);
        hover(&mut e, 3);
        assert!(e.uavs()[0].active && !e.is_done());
        hover(&mut e, 1);
        assert!(!e.uavs()[0].active && e.is_done());
        assert_eq!(e.uavs()[0].battery_j, 0.0);
    }

    #[test]
    fn a_uav_whose_battery_empties_does_not_detect_in_that_step() {
        // Hovering draws about 26.06 J a step: 9.5 steps' worth runs out in step 10, a
        // detection step.
        let per_step = {
            let e = env(&[[50.0, 50.0, 75.0]], |_| {});
            20.0 + e.energy_model().communication_w + e.energy_model().hover_w
        };
        let mut e = env(&[[50.0, 50.0, 75.0]], |s| {
            s.energy.battery_j = 9.5 * per_step
        });
        hover(&mut e, 10);
        assert!(!e.uavs()[0].active);
        assert!(e.detections().is_empty());
        assert_eq!(e.coverage(), 0.0);
        // It paid for what the battery still had, no more.
        assert!((e.uavs()[0].energy_used_j - 9.5 * per_step).abs() < 1e-6);
    }

    #[test]
    fn others_unheard_for_three_cycles_leave_the_observation() {
        // 20 MHz and 2.7 km apart: they never hear each other after the start.
        let mut e = env(&[[50.0, 50.0, 75.0], [1950.0, 1950.0, 75.0]], |s| {
            s.comm.bandwidth_hz = 20e6
        });
        hover(&mut e, 30);
        assert!(
            e.observation(0)[6] < 1.0,
            "the start position is still believed"
        );
        hover(&mut e, 1);
        assert_eq!(&e.observation(0)[3..7], &[0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn each_reward_term_appears_alone() {
        // Energy only: hovering costs (20 + 0.113 + 5.949) J a step, a2 = 0.001.
        let mut e = env(&[[500.0, 500.0, 75.0]], |_| {});
        hover(&mut e, 1);
        let t = e.reward_terms()[0];
        let hover_j = 20.0 + e.energy_model().communication_w + e.energy_model().hover_w;
        assert!((t.energy_j - hover_j).abs() < 1e-9);
        assert!((e.rewards()[0] + 0.001 * hover_j).abs() < 1e-12);
        assert_eq!(
            (
                t.flyout,
                t.collision,
                t.near_m,
                t.redundant,
                t.coverage_gain,
                t.height_m
            ),
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        );

        // Height: 60 m up is 15 m below mid-band.
        let mut e = env(&[[500.0, 500.0, 60.0]], |_| {});
        hover(&mut e, 1);
        assert!((e.reward_terms()[0].height_m - 15.0).abs() < 1e-9);

        // Fly-out: pushing against the west edge.
        let mut e = env(&[[0.0, 500.0, 75.0]], |_| {});
        e.step(&[[-1.0, 0.0, 0.0]]).unwrap();
        assert_eq!(e.reward_terms()[0].flyout, 1.0);
        assert_eq!(e.metrics().flyouts, 1);

        // Near and collision: two UAVs closing from 50 m to 30 m, then 3 m apart.
        let mut e = env(&[[500.0, 500.0, 75.0], [550.0, 500.0, 75.0]], |_| {});
        e.step(&[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]).unwrap();
        let t = e.reward_terms();
        assert!((t[0].near_m - 20.0).abs() < 1e-9 && (t[1].near_m - 20.0).abs() < 1e-9);
        assert_eq!(t[0].collision, 0.0);
        let mut e = env(&[[500.0, 500.0, 75.0], [503.0, 500.0, 75.0]], |_| {});
        hover(&mut e, 1);
        assert_eq!(e.reward_terms()[0].collision, 1.0);
        assert_eq!(e.metrics().collisions, 2);
    }

    #[test]
    fn the_variation_height_penalty_charges_changes_only() {
        let mut e = env(&[[500.0, 500.0, 60.0]], |s| {
            s.reward.height_penalty = HeightPenalty::Variation
        });
        hover(&mut e, 1);
        assert_eq!(e.reward_terms()[0].height_m, 0.0);
        e.step(&[[0.0, 0.0, 1.0]]).unwrap();
        assert!((e.reward_terms()[0].height_m - 5.0).abs() < 1e-9);
    }

    #[test]
    fn a_new_reward_weight_applies_from_the_next_step() {
        let mut e = env(&[[0.0, 500.0, 75.0]], |_| {});
        e.step(&[[-1.0, 0.0, 0.0]]).unwrap();
        let before = e.rewards()[0];
        e.set_reward_section(RewardSection {
            po: 0.0,
            ..e.reward_section()
        });
        e.step(&[[-1.0, 0.0, 0.0]]).unwrap();
        assert!((e.rewards()[0] - (before + 50.0)).abs() < 1e-9);
    }

    #[test]
    fn broadcasts_share_the_map_when_links_are_up() {
        let mut e = env(&[[50.0, 50.0, 75.0], [1950.0, 1950.0, 75.0]], |_| {});
        hover(&mut e, 10);
        let net = e.network();
        assert_eq!(net.belief_map(0)[0], 1.0);
        assert_eq!(net.belief_map(1)[0], 1.0, "UAV 1 heard of UAV 0's DP");
        assert_eq!(net.belief_map(0)[399], 1.0);
        assert_eq!(e.comm_counters().broadcasts_received, 2);
        assert_eq!(e.comm_counters().records_delivered, 2);
    }

    #[test]
    fn a_wideband_link_drops_and_records_are_retried_relayed_or_lost() {
        // 20 MHz: a 2.7 km link is down; the base station at (0, 0) hears the near UAV only.
        let mut e = env(
            &[
                [50.0, 50.0, 75.0],
                [1950.0, 1950.0, 75.0],
                [150.0, 50.0, 75.0],
            ],
            |s| s.comm.bandwidth_hz = 20e6,
        );
        hover(&mut e, 10);
        let net = e.network();
        assert_eq!(net.belief_map(1)[0], 0.0, "too far to hear");
        assert_eq!(net.belief_map(2)[0], 1.0, "close enough");
        hover(&mut e, 3);
        let c = *e.comm_counters();
        // UAV 0 and 2 deliver; UAV 1 retries three times, then has no relay within range.
        assert_eq!(
            (c.records_delivered, c.records_relayed, c.records_lost),
            (2, 0, 1)
        );
    }
}
