//! The scenario file: one TOML document describing a whole mission. Every key is optional and
//! defaults to the paper's value (SPEC.md); an unknown key or an out-of-range value is an error
//! that names the key.

use crate::geometry::Point2;
use crate::sim::dqpn::{DqpnDetector, DqpnError, DqpnModel};
use crate::terrain::{TaskTerrain, TerrainError, TerrainSpec};
use serde::{Deserialize, Serialize};
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Terrain(#[from] TerrainError),
    #[error(transparent)]
    Dqpn(#[from] DqpnError),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    pub name: String,
    pub terrain: TerrainSection,
    pub fleet: FleetSection,
    pub time: TimeSection,
    pub flight: FlightSection,
    pub energy: EnergySection,
    pub comm: CommSection,
    pub base_station: BaseStationSection,
    pub detection: DetectionSection,
    pub reward: RewardSection,
    pub observation: ObservationSection,
    pub control: ControlSection,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainSection {
    /// `fuji:N`, `flat`, `plane:SLOPE_DEG`, `procedural:SEED[:RELIEF_M]` or `dem:FILE` (relative
    /// to the scenario file).
    pub source: String,
    /// With `dem:`, centre the task space here instead of on the DEM's centre.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub centre_lonlat: Option<[f64; 2]>,
    /// Side of the square task space.
    pub size_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FleetSection {
    pub uavs: usize,
    /// Seeds the random start positions (and anything else random in a run).
    pub seed: u64,
    /// Start positions `[x_m, y_m]` (at mid-band) or `[x_m, y_m, height_above_ground_m]`, one
    /// per UAV; empty for seeded-random starts inside the task space at mid-band.
    pub starts: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeSection {
    pub step_s: f64,
    pub end_s: f64,
    /// Detection and broadcast cycle t_d.
    pub detection_cycle_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightSection {
    /// Bound on each horizontal velocity component.
    pub max_speed_horizontal_mps: f64,
    pub max_speed_vertical_mps: f64,
    /// Flight band, height above ground.
    pub band_min_m: f64,
    pub band_max_m: f64,
}

impl FlightSection {
    pub fn band(&self) -> FlightBand {
        FlightBand {
            min_m: self.band_min_m,
            max_m: self.band_max_m,
        }
    }
}

/// The flight band (SPEC 3, Eq. 32e): the heights above the ground a UAV may fly at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightBand {
    pub min_m: f64,
    pub max_m: f64,
}

impl FlightBand {
    /// Where the observation's height offset is 0, and where UAVs start by default.
    pub fn mid_m(&self) -> f64 {
        (self.min_m + self.max_m) / 2.0
    }

    /// Half the band's depth: the height offset that observations scale to 1.
    pub fn half_depth_m(&self) -> f64 {
        (self.max_m - self.min_m) / 2.0
    }

    pub fn contains(&self, height_agl_m: f64) -> bool {
        (self.min_m..=self.max_m).contains(&height_agl_m)
    }

    /// The band `margin_m` inside each edge.
    pub fn shrunk(&self, margin_m: f64) -> FlightBand {
        FlightBand {
            min_m: self.min_m + margin_m,
            max_m: self.max_m - margin_m,
        }
    }

    /// The band's absolute elevations over ground at `ground_m`.
    pub fn over(&self, ground_m: f64) -> (f64, f64) {
        (ground_m + self.min_m, ground_m + self.max_m)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnergySection {
    pub mass_kg: f64,
    pub gravity_mps2: f64,
    pub air_density_kgpm3: f64,
    pub drag_coefficient: f64,
    pub fuselage_area_m2: f64,
    pub propellers: u32,
    pub propeller_radius_m: f64,
    pub mechanical_efficiency: f64,
    /// Below this speed the UAV hovers.
    pub hover_threshold_mps: f64,
    pub static_power_w: f64,
    pub voltage_v: f64,
    pub clock_hz: f64,
    pub activity_factor: f64,
    pub load_capacitance_f: f64,
    pub battery_j: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommSection {
    pub carrier_ghz: f64,
    pub tx_power_dbm: f64,
    pub tx_gain_dbi: f64,
    pub rx_gain_dbi: f64,
    /// L of P_comm = P_TX (1 + G_t G_r / L).
    pub system_loss: f64,
    pub bandwidth_hz: f64,
    pub temperature_k: f64,
    pub boltzmann_jpk: f64,
    pub snr_threshold_db: f64,
    /// t_f: wait before retrying a record the base station did not acknowledge.
    pub retry_interval_s: f64,
    /// n_f: retries before relaying through another UAV.
    pub retries: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaseStationSection {
    pub x_m: f64,
    pub y_m: f64,
    pub height_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectionSection {
    /// d_DP: side of a detection plot.
    pub plot_size_m: f64,
    /// n_grid: cells along each side of a plot.
    pub grid: usize,
    pub distance_threshold_m: f64,
    pub fov_deg: f64,
    /// Q_th: a plot is successfully sensed at this quality.
    pub quality_threshold: f64,
    /// M_th: the mission ends at this coverage.
    pub coverage_threshold: f64,
    /// Beyond the paper: cells hidden from the UAV by terrain score 0.
    pub occlusion: bool,
    /// Height above a cell from which its occlusion ray starts.
    pub occlusion_clearance_m: f64,
    /// Use the detection quality prediction network (DQPN, SPEC 9) instead of the exact
    /// evaluation (Algorithm 3); needs `dqpn_model`.
    pub use_dqpn: bool,
    /// The DQPN model file written by `terrasweep pretrain dqpn` (relative to the scenario
    /// file).
    pub dqpn_model: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationSection {
    /// Side, in DPs, of the window of the belief map around the UAV's DP that it observes (odd).
    pub window_plots: usize,
    /// `paper`: SPEC 8's values. `extended` (beyond the paper) adds the UAV's offset from its
    /// DP's centre, the way to the nearest DP its belief shows unsensed, and a coarse map of the
    /// whole task space around it.
    pub layout: ObservationLayout,
    /// Extended layout: side, in blocks, of the coarse egocentric map (odd).
    pub coarse_window: usize,
    /// Extended layout: side, in DPs, of one block of the coarse map (odd).
    pub coarse_block_plots: usize,
    /// n_sample: terrain points in the FEN's input (SPEC 9).
    pub terrain_points: usize,
    /// Terrain points a UAV samples, seeded-random, inside each DP it detects.
    pub terrain_points_per_detection: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObservationLayout {
    Paper,
    Extended,
}

/// How a learned policy's actions become UAV commands. The paper decides every step with the
/// action as the velocity (the defaults); the learners' quick preset decides once per detection
/// cycle, names the next DP to fly to and the height above ground (SPEC 3's velocity limits and
/// flight band still hold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlSection {
    /// Steps a decision is held for (1: every step).
    pub decision_steps: u32,
    /// `velocity`: a_x, a_y are the horizontal velocity (SPEC 3). `waypoint`: they pick a point
    /// up to one DP away from the centre of the UAV's DP at the decision (a = (1, 0): the
    /// centre of the DP to the east), flown to at up to the speed limit and held.
    pub horizontal: HorizontalControl,
    /// `velocity`: a_z is the vertical velocity (SPEC 3). `height`: a_z picks a height above
    /// ground in the band, held by following the terrain under the vertical speed limit.
    pub vertical: VerticalControl,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HorizontalControl {
    Velocity,
    Waypoint,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VerticalControl {
    Velocity,
    Height,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeightPenalty {
    /// PH |h - mid-band| each step (the SPEC's reading).
    Deviation,
    /// PH |h_d(k) - h_d(k-1)| each step (Eq. 21 literally).
    Variation,
}

/// Eq. 33's weights and penalties (Table 2) and the distances and height rule they use.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardSection {
    pub a1: f64,
    pub a2: f64,
    pub pr: f64,
    pub ph: f64,
    pub po: f64,
    pub pn: f64,
    pub pc: f64,
    pub safety_distance_m: f64,
    pub collision_distance_m: f64,
    pub height_penalty: HeightPenalty,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "paper".into(),
            terrain: TerrainSection::default(),
            fleet: FleetSection::default(),
            time: TimeSection::default(),
            flight: FlightSection::default(),
            energy: EnergySection::default(),
            comm: CommSection::default(),
            base_station: BaseStationSection::default(),
            detection: DetectionSection::default(),
            reward: RewardSection::default(),
            observation: ObservationSection::default(),
            control: ControlSection::default(),
        }
    }
}

impl Default for TerrainSection {
    fn default() -> Self {
        TerrainSection {
            source: "fuji:0".into(),
            centre_lonlat: None,
            size_m: 2000.0,
        }
    }
}

impl Default for FleetSection {
    fn default() -> Self {
        FleetSection {
            uavs: 4,
            seed: 0,
            starts: Vec::new(),
        }
    }
}

impl Default for TimeSection {
    fn default() -> Self {
        TimeSection {
            step_s: 1.0,
            end_s: 2000.0,
            detection_cycle_s: 10.0,
        }
    }
}

impl Default for FlightSection {
    fn default() -> Self {
        FlightSection {
            max_speed_horizontal_mps: 10.0,
            max_speed_vertical_mps: 5.0,
            band_min_m: 50.0,
            band_max_m: 100.0,
        }
    }
}

impl Default for EnergySection {
    fn default() -> Self {
        EnergySection {
            mass_kg: 0.2,
            gravity_mps2: 9.8,
            air_density_kgpm3: 1.225,
            drag_coefficient: 0.5,
            fuselage_area_m2: 0.01,
            propellers: 4,
            propeller_radius_m: 0.1,
            mechanical_efficiency: 0.8,
            hover_threshold_mps: 1.0,
            static_power_w: 4.0,
            voltage_v: 5.0,
            clock_hz: 200e6,
            activity_factor: 0.5,
            load_capacitance_f: 6.4e-9,
            battery_j: 311_040.0,
        }
    }
}

impl Default for CommSection {
    fn default() -> Self {
        CommSection {
            carrier_ghz: 3.5,
            tx_power_dbm: 17.0,
            tx_gain_dbi: 2.0,
            rx_gain_dbi: 2.0,
            system_loss: 2.0,
            bandwidth_hz: 10e3,
            temperature_k: 298.0,
            boltzmann_jpk: 1.38e-23,
            snr_threshold_db: 13.0,
            retry_interval_s: 1.0,
            retries: 3,
        }
    }
}

impl Default for BaseStationSection {
    fn default() -> Self {
        BaseStationSection {
            x_m: 0.0,
            y_m: 0.0,
            height_m: 10.0,
        }
    }
}

impl Default for DetectionSection {
    fn default() -> Self {
        DetectionSection {
            plot_size_m: 100.0,
            grid: 100,
            distance_threshold_m: 150.0,
            fov_deg: 45.0,
            quality_threshold: 0.8,
            coverage_threshold: 0.85,
            occlusion: false,
            occlusion_clearance_m: 2.0,
            use_dqpn: false,
            dqpn_model: String::new(),
        }
    }
}

impl Default for ObservationSection {
    fn default() -> Self {
        ObservationSection {
            window_plots: 5,
            layout: ObservationLayout::Paper,
            coarse_window: 5,
            coarse_block_plots: 7,
            terrain_points: 64,
            terrain_points_per_detection: 8,
        }
    }
}

impl Default for ControlSection {
    fn default() -> Self {
        ControlSection {
            decision_steps: 1,
            horizontal: HorizontalControl::Velocity,
            vertical: VerticalControl::Velocity,
        }
    }
}

impl Default for RewardSection {
    fn default() -> Self {
        RewardSection {
            a1: 20.0,
            a2: 0.001,
            pr: 5.0,
            ph: 0.02,
            po: 50.0,
            pn: 0.01,
            pc: 50.0,
            safety_distance_m: 100.0,
            collision_distance_m: 5.0,
            height_penalty: HeightPenalty::Deviation,
        }
    }
}

/// Largest fleet a scenario may have.
pub const MAX_UAVS: usize = 64;
/// Largest n_grid: the detection kernel keeps a row of cells on the stack.
pub const MAX_GRID: usize = 500;

/// `field!(self.section.key)`: the key as the file names it ("section.key") and its value. The
/// name is the field's own, so a message cannot name a key that is not there.
macro_rules! field {
    ($scenario:ident . $section:ident . $key:ident) => {
        (
            concat!(stringify!($section), ".", stringify!($key)),
            $scenario.$section.$key,
        )
    };
}

/// `check_ranges!(self.section { key: range, ... })`: each key of a section, declared once with
/// its allowed range, checked with its own name in the message.
macro_rules! check_ranges {
    ($scenario:ident . $section:ident { $($key:ident : $range:expr),+ $(,)? }) => {
        $(
            let (key, value) = field!($scenario.$section.$key);
            check(key, Number::to_f64(value), $range)?;
        )+
    };
}

/// The numeric types of scenario keys, as the f64 that ranges are written in.
trait Number {
    fn to_f64(self) -> f64;
}

impl Number for f64 {
    fn to_f64(self) -> f64 {
        self
    }
}

impl Number for u32 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

impl Number for usize {
    fn to_f64(self) -> f64 {
        self as f64
    }
}

fn check(key: &str, value: f64, allowed: RangeInclusive<f64>) -> Result<(), ScenarioError> {
    if value.is_finite() && allowed.contains(&value) {
        Ok(())
    } else {
        Err(ScenarioError::Invalid(format!(
            "{key} = {value} is out of range: allowed {} to {}",
            allowed.start(),
            allowed.end()
        )))
    }
}

/// True when `a` is a whole multiple of `b` (within rounding).
fn is_multiple(a: f64, b: f64) -> bool {
    let ratio = a / b;
    (ratio - ratio.round()).abs() < 1e-9 && ratio.round() >= 1.0
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = crate::io::read_text(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let scenario = Self::parse(&text).map_err(|e| match e {
            ScenarioError::Invalid(message) | ScenarioError::Parse { message, .. } => {
                ScenarioError::Parse {
                    path: path.to_path_buf(),
                    message,
                }
            }
            e => e,
        })?;
        Ok(scenario)
    }

    pub fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: PathBuf::new(),
            message: e.to_string().trim_end().to_string(),
        })?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// The scenario as a file would hold it. An error (never an empty text, which would load as
    /// the paper's default) where TOML cannot represent a value.
    pub fn to_toml(&self) -> Result<String, ScenarioError> {
        toml::to_string(self)
            .map_err(|e| ScenarioError::Invalid(format!("cannot write the scenario as TOML: {e}")))
    }

    pub fn terrain_spec(&self) -> Result<TerrainSpec, ScenarioError> {
        let mut spec: TerrainSpec = self
            .terrain
            .source
            .parse()
            .map_err(|e| ScenarioError::Invalid(format!("terrain.source: {e}")))?;
        match (&mut spec, self.terrain.centre_lonlat) {
            (TerrainSpec::Dem { centre_lonlat, .. }, Some(ll)) => {
                *centre_lonlat = Some(Point2::from(ll))
            }
            (_, Some(_)) => {
                return Err(ScenarioError::Invalid(
                    "terrain.centre_lonlat is only for dem: sources".into(),
                ));
            }
            _ => {}
        }
        Ok(spec)
    }

    /// Checks every value against its allowed range.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let size = self.terrain.size_m;
        check_ranges!(self.terrain { size_m: 200.0..=20_000.0 });
        self.terrain_spec()?;
        if let Some([lon, lat]) = self.terrain.centre_lonlat {
            check("terrain.centre_lonlat[0]", lon, -180.0..=180.0)?;
            check("terrain.centre_lonlat[1]", lat, -85.0..=85.0)?;
        }

        let f = &self.fleet;
        check_ranges!(self.fleet { uavs: 1.0..=MAX_UAVS as f64 });
        if !f.starts.is_empty() && f.starts.len() != f.uavs {
            return Err(ScenarioError::Invalid(format!(
                "fleet.starts has {} positions for {} UAVs: give one per UAV, or none for random \
                 starts",
                f.starts.len(),
                f.uavs
            )));
        }
        for (i, s) in f.starts.iter().enumerate() {
            if !(2..=3).contains(&s.len()) {
                return Err(ScenarioError::Invalid(format!(
                    "fleet.starts[{i}] has {} values: expected [x_m, y_m] or [x_m, y_m, height_m]",
                    s.len()
                )));
            }
            check(&format!("fleet.starts[{i}][0]"), s[0], 0.0..=size)?;
            check(&format!("fleet.starts[{i}][1]"), s[1], 0.0..=size)?;
            if let Some(&h) = s.get(2) {
                check(
                    &format!("fleet.starts[{i}][2]"),
                    h,
                    self.flight.band_min_m..=self.flight.band_max_m,
                )?;
            }
        }

        let t = &self.time;
        check_ranges!(self.time {
            step_s: 0.01..=60.0,
            end_s: t.step_s..=1e6,
            detection_cycle_s: t.step_s..=t.end_s,
        });
        for (key, value) in [
            field!(self.time.end_s),
            field!(self.time.detection_cycle_s),
            field!(self.comm.retry_interval_s),
        ] {
            if !is_multiple(value, t.step_s) {
                return Err(ScenarioError::Invalid(format!(
                    "{key} = {value} must be a whole number of steps (time.step_s = {})",
                    t.step_s
                )));
            }
        }

        let fl = &self.flight;
        check_ranges!(self.flight {
            max_speed_horizontal_mps: 0.1..=100.0,
            max_speed_vertical_mps: 0.1..=50.0,
            band_min_m: 1.0..=1000.0,
            // A band at least a metre deep: observations scale heights by it.
            band_max_m: (fl.band_min_m + 1.0)..=2000.0,
        });

        check_ranges!(self.energy {
            mass_kg: 0.01..=100.0,
            gravity_mps2: 0.1..=30.0,
            air_density_kgpm3: 0.1..=2.0,
            drag_coefficient: 0.0..=5.0,
            fuselage_area_m2: 0.0..=10.0,
            propellers: 1.0..=16.0,
            propeller_radius_m: 0.01..=5.0,
            mechanical_efficiency: 0.05..=1.0,
            hover_threshold_mps: 0.01..=10.0,
            static_power_w: 0.0..=1000.0,
            voltage_v: 0.0..=100.0,
            clock_hz: 0.0..=1e10,
            activity_factor: 0.0..=1.0,
            load_capacitance_f: 0.0..=1e-3,
            battery_j: 1.0..=1e9,
        });

        check_ranges!(self.comm {
            carrier_ghz: 0.1..=100.0,
            tx_power_dbm: -30.0..=60.0,
            tx_gain_dbi: -20.0..=40.0,
            rx_gain_dbi: -20.0..=40.0,
            system_loss: 0.01..=1e6,
            bandwidth_hz: 1.0..=1e10,
            temperature_k: 1.0..=1000.0,
            boltzmann_jpk: 1e-24..=1e-22,
            snr_threshold_db: -50.0..=100.0,
            retry_interval_s: t.step_s..=t.end_s,
            retries: 0.0..=100.0,
        });

        check_ranges!(self.base_station {
            x_m: 0.0..=size,
            y_m: 0.0..=size,
            height_m: 0.0..=1000.0,
        });

        let d = &self.detection;
        check_ranges!(self.detection { plot_size_m: 1.0..=size });
        if !is_multiple(size, d.plot_size_m) {
            return Err(ScenarioError::Invalid(format!(
                "detection.plot_size_m = {} must divide terrain.size_m = {size}",
                d.plot_size_m
            )));
        }
        check_ranges!(self.detection {
            grid: 1.0..=MAX_GRID as f64,
            distance_threshold_m: 0.0..=10_000.0,
            fov_deg: 0.0..=89.9,
            quality_threshold: 0.0..=1.0,
            coverage_threshold: 0.0..=1.0,
            occlusion_clearance_m: 0.0..=100.0,
        });

        let r = &self.reward;
        check_ranges!(self.reward {
            a1: 0.0..=1e6,
            a2: 0.0..=1e6,
            pr: 0.0..=1e6,
            ph: 0.0..=1e6,
            po: 0.0..=1e6,
            pn: 0.0..=1e6,
            pc: 0.0..=1e6,
            safety_distance_m: 0.0..=size,
            collision_distance_m: 0.0..=r.safety_distance_m,
        });

        if d.use_dqpn && d.dqpn_model.trim().is_empty() {
            return Err(ScenarioError::Invalid(
                "detection.use_dqpn = true needs detection.dqpn_model, the file `terrasweep \
                 pretrain dqpn` writes"
                    .into(),
            ));
        }

        let o = &self.observation;
        check_ranges!(self.observation {
            window_plots: 1.0..=15.0,
            coarse_window: 1.0..=15.0,
            coarse_block_plots: 1.0..=15.0,
            terrain_points: 1.0..=4096.0,
            terrain_points_per_detection: 1.0..=o.terrain_points as f64,
        });
        for (key, value) in [
            field!(self.observation.window_plots),
            field!(self.observation.coarse_window),
            field!(self.observation.coarse_block_plots),
        ] {
            if value.is_multiple_of(2) {
                return Err(ScenarioError::Invalid(format!(
                    "{key} = {value} must be odd, so the window centres on the UAV's DP"
                )));
            }
        }
        check_ranges!(self.control {
            decision_steps: 1.0..=(t.end_s / t.step_s).round(),
        });
        Ok(())
    }
}

/// A validated scenario with its terrain loaded: what simulators are built from.
#[derive(Debug, Clone)]
pub struct Mission {
    pub scenario: Scenario,
    pub terrain: Arc<TaskTerrain>,
    /// The DQPN and this terrain's DP summaries, when `detection.use_dqpn` is on.
    pub dqpn: Option<Arc<DqpnDetector>>,
}

impl Mission {
    /// Loads the scenario's terrain (and DQPN model); relative paths resolve against
    /// `base_dir`.
    pub fn new(scenario: Scenario, base_dir: &Path) -> Result<Mission, ScenarioError> {
        scenario.validate()?;
        let spec = scenario.terrain_spec()?;
        let terrain = TaskTerrain::load(&spec, scenario.terrain.size_m, base_dir)?;
        Self::with_terrain(scenario, Arc::new(terrain), base_dir)
    }

    /// The same mission over another, already loaded terrain.
    pub fn with_terrain(
        scenario: Scenario,
        terrain: Arc<TaskTerrain>,
        base_dir: &Path,
    ) -> Result<Mission, ScenarioError> {
        scenario.validate()?;
        if (terrain.size_m - scenario.terrain.size_m).abs() > 1e-9 {
            return Err(ScenarioError::Invalid(format!(
                "the terrain is {} m across but terrain.size_m is {}",
                terrain.size_m, scenario.terrain.size_m
            )));
        }
        let dqpn = if scenario.detection.use_dqpn {
            let model = DqpnModel::load(&base_dir.join(&scenario.detection.dqpn_model))?;
            let detector = crate::sim::detection::Detector::new(&scenario.detection);
            Some(Arc::new(DqpnDetector::new(
                Arc::new(model),
                &detector,
                &terrain,
            )))
        } else {
            None
        };
        Ok(Mission {
            scenario,
            terrain,
            dqpn,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_is_the_paper() {
        let s = Scenario::parse("").unwrap();
        assert_eq!(s, Scenario::default());
        assert_eq!(s.fleet.uavs, 4);
        assert_eq!(s.reward.pr, 5.0);
    }

    #[test]
    fn round_trips_through_toml() {
        let mut s = Scenario::default();
        s.fleet.starts = vec![
            vec![10.0, 20.0],
            vec![30.0, 40.0, 60.0],
            vec![1.0, 1.0],
            vec![2.0, 2.0],
        ];
        s.reward.height_penalty = HeightPenalty::Variation;
        assert_eq!(Scenario::parse(&s.to_toml().unwrap()).unwrap(), s);
    }

    #[test]
    fn an_unknown_key_is_named() {
        let err = Scenario::parse("[reward]\npx = 3\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("px"), "{err}");
        let err = Scenario::parse("colour = 1\n").unwrap_err().to_string();
        assert!(err.contains("colour"), "{err}");
    }

    #[test]
    fn out_of_range_values_name_the_key_and_the_range() {
        for (text, key) in [
            ("[fleet]\nuavs = 0", "fleet.uavs"),
            ("[fleet]\nuavs = 65", "fleet.uavs"),
            ("[detection]\ngrid = 0", "detection.grid"),
            ("[detection]\nfov_deg = 120", "detection.fov_deg"),
            ("[reward]\npr = -1", "reward.pr"),
            (
                "[flight]\nband_min_m = 100\nband_max_m = 50",
                "flight.band_max_m",
            ),
            ("[base_station]\nx_m = 5000", "base_station.x_m"),
            ("[energy]\nbattery_j = nan", "energy.battery_j"),
            (
                "[fleet]\nuavs = 2\nstarts = [[0, 0], [3000, 0]]",
                "fleet.starts[1][0]",
            ),
        ] {
            let err = Scenario::parse(text).unwrap_err().to_string();
            assert!(err.contains(key), "{text}: {err}");
            assert!(
                err.contains("allowed") || err.contains("must"),
                "{text}: {err}"
            );
        }
    }

    #[test]
    fn every_out_of_range_message_names_the_key_that_was_set() {
        // The rule: setting any numeric key of a section out of range gives an error naming
        // exactly that key. Keys and messages come from one declaration, so none drift apart.
        let text = Scenario::default().to_toml().unwrap();
        let (mut section, mut checked) = (String::new(), 0);
        for line in text.lines() {
            if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                section = name.to_string();
                continue;
            }
            let Some((key, value)) = line.split_once(" = ") else {
                continue;
            };
            if value.parse::<f64>().is_err() {
                continue;
            }
            let full = format!("{section}.{key}");
            let whole = value.parse::<i64>().is_ok();
            let bad = if whole {
                ["1000000000", "0"]
            } else {
                ["1e300", "-1e300"]
            };
            for bad in bad {
                let edited = text.replace(line, &format!("{key} = {bad}"));
                match Scenario::parse(&edited) {
                    Ok(_) => {}
                    Err(e) => {
                        let message = e.to_string();
                        assert!(
                            message.starts_with(&format!("{full} = ")) || message.contains(&full),
                            "setting {full} = {bad} gave: {message}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 60, "{checked} out-of-range keys checked");
    }

    #[test]
    fn a_flight_band_under_1_m_deep_is_refused() {
        // The band must be at least 1 m deep; the fix that made it so came without a test.
        for max in ["50", "50.5", "50.99"] {
            let text = format!("[flight]\nband_min_m = 50\nband_max_m = {max}");
            let err = Scenario::parse(&text).unwrap_err().to_string();
            assert!(err.contains("flight.band_max_m"), "{text}: {err}");
        }
        assert!(Scenario::parse("[flight]\nband_min_m = 50\nband_max_m = 51").is_ok());
    }

    #[test]
    fn wrong_types_and_bad_sources_are_errors() {
        assert!(Scenario::parse("[fleet]\nuavs = \"four\"").is_err());
        let err = Scenario::parse("[terrain]\nsource = \"moon\"")
            .unwrap_err()
            .to_string();
        assert!(err.contains("terrain.source"), "{err}");
        let err = Scenario::parse("[time]\ndetection_cycle_s = 2.5")
            .unwrap_err()
            .to_string();
        assert!(err.contains("whole number of steps"), "{err}");
        let err = Scenario::parse("[fleet]\nuavs = 2\nstarts = [[1, 1]]")
            .unwrap_err()
            .to_string();
        assert!(err.contains("one per UAV"), "{err}");
    }
}
