//! The scenario file: one TOML document describing a whole mission. Every key is optional and
//! defaults to the paper's value (SPEC.md); an unknown key or an out-of-range value is an error
//! that names the key.

use crate::geometry::Point2;
use crate::terrain::{TerrainError, TerrainSpec};
use serde::{Deserialize, Serialize};
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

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
    pub area: AreaSection,
    /// The camera a mapping survey flies (`terrasweep survey`; beyond the paper). None: the
    /// survey names one on the command line.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraSection>,
    pub survey: SurveySection,
}

/// `section! { "key" (scenario, this) struct Name { field: Type = default, in range; ... } }`:
/// a scenario section with each key declared once: its type, its default (the paper's value,
/// SPEC.md) and, for numbers, its allowed range, checked by `check_ranges` with the key's name
/// as the file writes it. A range may read the section (`this`) and the whole scenario
/// (`scenario`), named at the top so the expressions can use them.
macro_rules! section {
    (
        $(#[$meta:meta])*
        $key:literal ($scenario:ident, $this:ident) pub struct $name:ident {
            $(
                $(#[$field_meta:meta])*
                pub $field:ident : $ty:ty = $default:expr $(, in $range:expr)? ;
            )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                $(#[$field_meta])*
                pub $field: $ty,
            )+
        }

        impl Default for $name {
            fn default() -> Self {
                $name {
                    $( $field: $default, )+
                }
            }
        }

        impl $name {
            /// Every numeric key of the section within its range.
            #[allow(unused_variables)]
            fn check_ranges(&self, $scenario: &Scenario) -> Result<(), ScenarioError> {
                let $this = self;
                $($(
                    check(
                        concat!($key, ".", stringify!($field)),
                        Number::to_f64($this.$field),
                        $range,
                    )?;
                )?)+
                Ok(())
            }
        }
    };
}

section! {
    "terrain" (scenario, this) pub struct TerrainSection {
        /// `fuji:N`, `flat`, `plane:SLOPE_DEG`, `procedural:SEED[:RELIEF_M]` or `dem:FILE`
        /// (relative to the scenario file).
        pub source: String = "fuji:0".into();
        /// With `dem:`, centre the task space here instead of on the DEM's centre.
        #[serde(skip_serializing_if = "Option::is_none")]
        pub centre_lonlat: Option<[f64; 2]> = None;
        /// Side of the square task space.
        pub size_m: f64 = 2000.0, in 200.0..=20_000.0;
    }
}

section! {
    /// The survey area and the no-fly zones (beyond the paper; `area` in ARCHITECTURE.md).
    "area" (scenario, this) pub struct AreaSection {
        /// A KML, GeoJSON or QGroundControl `.plan` polygon (relative to the scenario file):
        /// the task space becomes the square about it, and only the DPs inside it are
        /// surveyed. Empty: the whole task space, `terrain.size_m` across.
        #[serde(skip_serializing_if = "String::is_empty")]
        pub file: String = String::new();
        /// Files of no-fly zones, the same formats (a `.plan`'s geofence exclusions).
        #[serde(skip_serializing_if = "Vec::is_empty")]
        pub no_fly: Vec<String> = Vec::new();
        /// How far every UAV keeps from a no-fly zone.
        pub no_fly_margin_m: f64 = 20.0, in 0.0..=1000.0;
    }
}

section! {
    "fleet" (scenario, this) pub struct FleetSection {
        pub uavs: usize = 4, in 1.0..=MAX_UAVS as f64;
        /// Seeds the random start positions (and anything else random in a run).
        pub seed: u64 = 0;
        /// Start positions `[x_m, y_m]` (at mid-band) or `[x_m, y_m, height_above_ground_m]`,
        /// one per UAV; empty for seeded-random starts inside the task space at mid-band.
        pub starts: Vec<Vec<f64>> = Vec::new();
        /// UAVs lost during the mission: each stops where it is at `at_s` (beyond the paper).
        #[serde(skip_serializing_if = "Vec::is_empty")]
        pub failures: Vec<Failure> = Vec::new();
        /// Takeoff sites `[lon, lat]`: one for every UAV (their pads in a row eastwards from
        /// it), or one per UAV. Empty: UAVs start in the air and never land (the paper).
        #[serde(skip_serializing_if = "Vec::is_empty")]
        pub takeoff: Vec<[f64; 2]> = Vec::new();
        /// With takeoff sites: seconds a landed UAV waits for its battery to be swapped.
        pub swap_s: f64 = 120.0, in 0.0..=86_400.0;
        /// With takeoff sites: the share of the battery a UAV still holds when it lands after
        /// its return.
        pub battery_reserve: f64 = 0.1, in 0.0..=0.9;
    }
}

/// A UAV lost at a moment of the mission: it stops flying, sensing and sending there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Failure {
    /// Which UAV (0 is the first).
    pub uav: usize,
    /// When, seconds from the mission's start.
    pub at_s: f64,
}

impl std::str::FromStr for Failure {
    type Err = String;

    /// `UAV@SECONDS`, the `--fail` syntax.
    fn from_str(s: &str) -> Result<Failure, String> {
        let usage = || format!("{s:?}: expected UAV@SECONDS, e.g. 2@300 (UAV 2 lost 300 s in)");
        let (uav, at) = s.split_once('@').ok_or_else(usage)?;
        let uav = uav.trim().parse::<usize>().map_err(|_| usage())?;
        let at_s = at
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|t| t.is_finite())
            .ok_or_else(usage)?;
        Ok(Failure { uav, at_s })
    }
}

section! {
    "time" (scenario, this) pub struct TimeSection {
        pub step_s: f64 = 1.0, in 0.01..=60.0;
        pub end_s: f64 = 2000.0, in this.step_s..=1e6;
        /// Detection and broadcast cycle t_d.
        pub detection_cycle_s: f64 = 10.0, in this.step_s..=this.end_s;
    }
}

section! {
    "flight" (scenario, this) pub struct FlightSection {
        /// Bound on each horizontal velocity component.
        pub max_speed_horizontal_mps: f64 = 10.0, in 0.1..=100.0;
        pub max_speed_vertical_mps: f64 = 5.0, in 0.1..=50.0;
        /// Flight band, height above ground.
        pub band_min_m: f64 = 50.0, in 1.0..=1000.0;
        /// A band at least a metre deep: observations scale heights by it.
        pub band_max_m: f64 = 100.0, in (this.band_min_m + 1.0)..=2000.0;
    }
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

section! {
    "energy" (scenario, this) pub struct EnergySection {
        pub mass_kg: f64 = 0.2, in 0.01..=100.0;
        pub gravity_mps2: f64 = 9.8, in 0.1..=30.0;
        pub air_density_kgpm3: f64 = 1.225, in 0.1..=2.0;
        pub drag_coefficient: f64 = 0.5, in 0.0..=5.0;
        pub fuselage_area_m2: f64 = 0.01, in 0.0..=10.0;
        pub propellers: u32 = 4, in 1.0..=16.0;
        pub propeller_radius_m: f64 = 0.1, in 0.01..=5.0;
        pub mechanical_efficiency: f64 = 0.8, in 0.05..=1.0;
        /// Below this speed the UAV hovers.
        pub hover_threshold_mps: f64 = 1.0, in 0.01..=10.0;
        pub static_power_w: f64 = 4.0, in 0.0..=1000.0;
        pub voltage_v: f64 = 5.0, in 0.0..=100.0;
        pub clock_hz: f64 = 200e6, in 0.0..=1e10;
        pub activity_factor: f64 = 0.5, in 0.0..=1.0;
        pub load_capacitance_f: f64 = 6.4e-9, in 0.0..=1e-3;
        pub battery_j: f64 = 311_040.0, in 1.0..=1e9;
    }
}

section! {
    "comm" (scenario, this) pub struct CommSection {
        pub carrier_ghz: f64 = 3.5, in 0.1..=100.0;
        pub tx_power_dbm: f64 = 17.0, in -30.0..=60.0;
        pub tx_gain_dbi: f64 = 2.0, in -20.0..=40.0;
        pub rx_gain_dbi: f64 = 2.0, in -20.0..=40.0;
        /// L of P_comm = P_TX (1 + G_t G_r / L).
        pub system_loss: f64 = 2.0, in 0.01..=1e6;
        pub bandwidth_hz: f64 = 10e3, in 1.0..=1e10;
        pub temperature_k: f64 = 298.0, in 1.0..=1000.0;
        pub boltzmann_jpk: f64 = 1.38e-23, in 1e-24..=1e-22;
        pub snr_threshold_db: f64 = 13.0, in -50.0..=100.0;
        /// t_f: wait before retrying a record the base station did not acknowledge.
        pub retry_interval_s: f64 = 1.0, in scenario.time.step_s..=scenario.time.end_s;
        /// n_f: retries before relaying through another UAV.
        pub retries: u32 = 3, in 0.0..=100.0;
    }
}

section! {
    "base_station" (scenario, this) pub struct BaseStationSection {
        pub x_m: f64 = 0.0, in 0.0..=scenario.terrain.size_m;
        pub y_m: f64 = 0.0, in 0.0..=scenario.terrain.size_m;
        pub height_m: f64 = 10.0, in 0.0..=1000.0;
    }
}

section! {
    "detection" (scenario, this) pub struct DetectionSection {
        /// d_DP: side of a detection plot.
        pub plot_size_m: f64 = 100.0, in 1.0..=scenario.terrain.size_m;
        /// n_grid: cells along each side of a plot.
        pub grid: usize = 100, in 1.0..=MAX_GRID as f64;
        pub distance_threshold_m: f64 = 150.0, in 0.0..=10_000.0;
        pub fov_deg: f64 = 45.0, in 0.0..=89.9;
        /// Q_th: a plot is successfully sensed at this quality.
        pub quality_threshold: f64 = 0.8, in 0.0..=1.0;
        /// M_th: the mission ends at this coverage.
        pub coverage_threshold: f64 = 0.85, in 0.0..=1.0;
        /// Beyond the paper: cells hidden from the UAV by terrain score 0.
        pub occlusion: bool = false;
        /// Height above a cell from which its occlusion ray starts.
        pub occlusion_clearance_m: f64 = 2.0, in 0.0..=100.0;
        /// Use the detection quality prediction network (DQPN, SPEC 9) instead of the exact
        /// evaluation (Algorithm 3); needs `dqpn_model`.
        pub use_dqpn: bool = false;
        /// The DQPN model file written by `terrasweep pretrain dqpn` (relative to the scenario
        /// file).
        pub dqpn_model: String = String::new();
    }
}

section! {
    "observation" (scenario, this) pub struct ObservationSection {
        /// Side, in DPs, of the window of the belief map around the UAV's DP that it observes
        /// (odd).
        pub window_plots: usize = 5, in 1.0..=15.0;
        /// `paper`: SPEC 8's values. `extended` (beyond the paper) adds the UAV's offset from
        /// its DP's centre, the way to the nearest DP its belief shows unsensed, and a coarse
        /// map of the whole task space around it.
        pub layout: ObservationLayout = ObservationLayout::Paper;
        /// Extended layout: side, in blocks, of the coarse egocentric map (odd).
        pub coarse_window: usize = 5, in 1.0..=15.0;
        /// Extended layout: side, in DPs, of one block of the coarse map (odd).
        pub coarse_block_plots: usize = 7, in 1.0..=15.0;
        /// n_sample: terrain points in the FEN's input (SPEC 9).
        pub terrain_points: usize = 64, in 1.0..=4096.0;
        /// Terrain points a UAV samples, seeded-random, inside each DP it detects.
        pub terrain_points_per_detection: usize = 8, in 1.0..=this.terrain_points as f64;
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObservationLayout {
    Paper,
    Extended,
    /// For `choice` control: the mask of the ten choices, a few scalars and an egocentric
    /// map at two scales (`sim::egocentric`); no UAV index, so one shared policy flies any
    /// fleet.
    Map,
}

section! {
    /// How a learned policy's actions become UAV commands. The paper decides every step with
    /// the action as the velocity (the defaults); the learners' quick preset decides once per
    /// detection cycle, names the next DP to fly to and the height above ground (SPEC 3's
    /// velocity limits and flight band still hold).
    #[derive(Copy)]
    "control" (scenario, this) pub struct ControlSection {
        /// Steps a decision is held for (1: every step).
        pub decision_steps: u32 = 1,
            in 1.0..=(scenario.time.end_s / scenario.time.step_s).round();
        /// `velocity`: a_x, a_y are the horizontal velocity (SPEC 3). `waypoint`: they pick a
        /// point up to one DP away from the centre of the UAV's DP at the decision (a = (1, 0):
        /// the centre of the DP to the east), flown to at up to the speed limit and held.
        /// `choice`: a_x, a_y, a_z rank up to three of the ten discrete choices (the eight
        /// neighbouring DPs, its own, and the way to the nearest unseen one, `sim::choice`),
        /// masked and deconflicted so no two UAVs claim one DP.
        pub horizontal: HorizontalControl = HorizontalControl::Velocity;
        /// `velocity`: a_z is the vertical velocity (SPEC 3). `height`: a_z picks a height
        /// above ground in the band, held by following the terrain under the vertical speed
        /// limit. `best`: the autopilot picks the height that sees the next DP best.
        /// `middle`: the autopilot holds mid-band above ground.
        pub vertical: VerticalControl = VerticalControl::Velocity;
        /// With `waypoint`: a waypoint over a DP the UAV believes sensed (or another UAV's) is
        /// replaced by the free neighbouring DP the UAV believes unsensed nearest to it; with
        /// none around, the UAV heads one DP towards the nearest it believes unsensed. A mask
        /// on the action: the policy chooses among the DPs worth flying to.
        pub skip_sensed: bool = false;
        /// When a trained policy flies (not in training): the autopilot's safety stop holds
        /// any step that would end within twice the collision distance of another UAV. Read
        /// from the mission flown, whatever the policy's training said; `false` shows what the
        /// policy itself learned (`eval --no-safety-stop`).
        pub safety_stop: bool = true;
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HorizontalControl {
    Velocity,
    Waypoint,
    Choice,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VerticalControl {
    Velocity,
    Height,
    /// The height in the band that sees the DP ahead best by the exact model
    /// (`Mission::detection_heights_m`, as the lawnmower flies), held by the same autopilot;
    /// a_z is not used.
    Best,
    /// Mid-band above ground, held by the same autopilot; a_z is not used.
    Middle,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeightPenalty {
    /// PH |h - mid-band| each step (the SPEC's reading).
    Deviation,
    /// PH |h_d(k) - h_d(k-1)| each step (Eq. 21 literally).
    Variation,
}

section! {
    /// Eq. 33's weights and penalties (Table 2) and the distances and height rule they use.
    /// The seven weights' names, labels and ranges are [`RewardWeight`]'s.
    #[derive(Copy)]
    "reward" (scenario, this) pub struct RewardSection {
        pub a1: f64 = 20.0, in RewardWeight::A1.range();
        pub a2: f64 = 0.001, in RewardWeight::A2.range();
        pub pr: f64 = 5.0, in RewardWeight::Pr.range();
        pub ph: f64 = 0.02, in RewardWeight::Ph.range();
        pub po: f64 = 50.0, in RewardWeight::Po.range();
        pub pn: f64 = 0.01, in RewardWeight::Pn.range();
        pub pc: f64 = 50.0, in RewardWeight::Pc.range();
        pub safety_distance_m: f64 = 100.0, in 0.0..=scenario.terrain.size_m;
        pub collision_distance_m: f64 = 5.0, in 0.0..=this.safety_distance_m;
        pub height_penalty: HeightPenalty = HeightPenalty::Deviation;
    }
}

/// One of Eq. 33's seven weights: its name (in the scenario file and `events.csv`), its label
/// (on the sliders), the values it may take, and the span a slider offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RewardWeight {
    Pr,
    Ph,
    Po,
    Pn,
    Pc,
    A1,
    A2,
}

impl RewardWeight {
    /// In `events.csv`'s order and the sliders'.
    pub const ALL: [RewardWeight; 7] = [
        RewardWeight::Pr,
        RewardWeight::Ph,
        RewardWeight::Po,
        RewardWeight::Pn,
        RewardWeight::Pc,
        RewardWeight::A1,
        RewardWeight::A2,
    ];

    /// Its key in the `[reward]` section and its name in `events.csv`.
    pub fn name(self) -> &'static str {
        match self {
            RewardWeight::Pr => "pr",
            RewardWeight::Ph => "ph",
            RewardWeight::Po => "po",
            RewardWeight::Pn => "pn",
            RewardWeight::Pc => "pc",
            RewardWeight::A1 => "a1",
            RewardWeight::A2 => "a2",
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            RewardWeight::Pr => "PR redundant",
            RewardWeight::Ph => "PH height",
            RewardWeight::Po => "PO fly-out",
            RewardWeight::Pn => "PN near",
            RewardWeight::Pc => "PC collision",
            RewardWeight::A1 => "a1 coverage",
            RewardWeight::A2 => "a2 energy",
        }
    }

    /// The values a scenario (or a change to a running training) may give it.
    pub fn range(self) -> RangeInclusive<f64> {
        0.0..=1e6
    }

    /// `value` for this weight, or the error naming it and its range.
    pub fn check(self, value: f64) -> Result<(), ScenarioError> {
        check(self.name(), value, self.range())
    }

    /// What a slider offers: a few times the paper's value.
    pub fn slider_range(self) -> RangeInclusive<f64> {
        match self {
            RewardWeight::Pr => 0.0..=50.0,
            RewardWeight::Ph | RewardWeight::Pn => 0.0..=1.0,
            RewardWeight::Po | RewardWeight::Pc => 0.0..=500.0,
            RewardWeight::A1 => 0.0..=100.0,
            RewardWeight::A2 => 0.0..=0.01,
        }
    }
}

impl RewardSection {
    pub fn weight(&self, w: RewardWeight) -> f64 {
        let mut copy = *self;
        *copy.weight_mut(w)
    }

    /// This section with `other`'s seven weights; how the penalties are charged stays this
    /// one's.
    pub fn with_weights_of(mut self, other: &RewardSection) -> RewardSection {
        for w in RewardWeight::ALL {
            *self.weight_mut(w) = other.weight(w);
        }
        self
    }

    pub fn weight_mut(&mut self, w: RewardWeight) -> &mut f64 {
        match w {
            RewardWeight::Pr => &mut self.pr,
            RewardWeight::Ph => &mut self.ph,
            RewardWeight::Po => &mut self.po,
            RewardWeight::Pn => &mut self.pn,
            RewardWeight::Pc => &mut self.pc,
            RewardWeight::A1 => &mut self.a1,
            RewardWeight::A2 => &mut self.a2,
        }
    }
}

/// A mapping camera's published figures: a scenario's `[camera]` section and a camera file
/// (`terrasweep survey --camera FILE`) take the same keys. Every key but `min_interval_s`,
/// `gimbal_pitch_deg` and `name` is required: a camera without its focal length is not a
/// camera (`survey::camera::Camera` is what plans with it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// What the camera is called in reports (a file's name without it).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    pub sensor_width_mm: f64,
    pub sensor_height_mm: f64,
    pub focal_length_mm: f64,
    /// The image's width runs across the flight line, its height along it.
    pub image_width_px: u32,
    pub image_height_px: u32,
    /// The gimbal's pitch: -90 looks straight down (nadir), -60 is 30 degrees forward.
    #[serde(default = "CameraSection::nadir_deg")]
    pub gimbal_pitch_deg: f64,
    /// The shortest time between two photos the camera can keep.
    #[serde(default)]
    pub min_interval_s: f64,
}

impl CameraSection {
    fn nadir_deg() -> f64 {
        -90.0
    }

    /// Every key within its range, and pixels square within 5 % (the across and along pixel
    /// pitches are the sensor's sides over the image's): a camera whose are not has its
    /// sensor or image sides swapped or mistyped. Messages name the key as `prefix.key` (the
    /// bare key with an empty prefix: a camera file's keys are at its top level).
    pub fn check(&self, prefix: &str) -> Result<(), ScenarioError> {
        let key = |k: &str| {
            if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            }
        };
        check(&key("sensor_width_mm"), self.sensor_width_mm, 1.0..=100.0)?;
        check(&key("sensor_height_mm"), self.sensor_height_mm, 1.0..=100.0)?;
        check(&key("focal_length_mm"), self.focal_length_mm, 1.0..=1000.0)?;
        check(
            &key("image_width_px"),
            self.image_width_px as f64,
            100.0..=100_000.0,
        )?;
        check(
            &key("image_height_px"),
            self.image_height_px as f64,
            100.0..=100_000.0,
        )?;
        check(
            &key("gimbal_pitch_deg"),
            self.gimbal_pitch_deg,
            -90.0..=-30.0,
        )?;
        check(&key("min_interval_s"), self.min_interval_s, 0.0..=60.0)?;
        let across_um = 1000.0 * self.sensor_width_mm / self.image_width_px as f64;
        let along_um = 1000.0 * self.sensor_height_mm / self.image_height_px as f64;
        if (across_um / along_um - 1.0).abs() > 0.05 {
            return Err(ScenarioError::Invalid(format!(
                "{prefix}: its pixels are {across_um:.2} um across and {along_um:.2} um along \
                 (sensor_width_mm / image_width_px against sensor_height_mm / image_height_px): \
                 not square within 5 %, so a sensor or image side is swapped or mistyped"
            )));
        }
        Ok(())
    }
}

/// How a survey's plans fire the camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraTrigger {
    /// MAV_CMD_DO_SET_CAM_TRIGG_DIST at a line's first photo and 0 at its end (a DJI
    /// wayline's `multipleDistance` photo action): few items.
    Distance,
    /// A waypoint with MAV_CMD_IMAGE_START_CAPTURE at every photo (`reachPoint` photos).
    Photo,
}

section! {
    /// A mapping survey's rules beside its targets (`terrasweep survey`; beyond the paper).
    "survey" (scenario, this) pub struct SurveySection {
        /// How far the height above the ground under the camera may be from the height the
        /// GSD asks for, as a share of it.
        pub height_tolerance: f64 = 0.1, in 0.01..=0.5;
        /// The lines' bearing, degrees clockwise from north (0-180); none: the bearing that
        /// flies the area soonest, turns and climbs counted.
        #[serde(skip_serializing_if = "Option::is_none")]
        pub line_bearing_deg: Option<f64> = None;
        /// Side of the cells the plan is verified on (and coverage.tif's pixels).
        pub cell_size_m: f64 = 5.0, in 0.5..=50.0;
        /// `distance` or `photo` (see `CameraTrigger`).
        pub trigger: CameraTrigger = CameraTrigger::Distance;
    }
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
            area: AreaSection::default(),
            camera: None,
            survey: SurveySection::default(),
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
    /// This scenario over another terrain source (`fuji:N`, `dem:FILE`, ...): a centre given
    /// in lon/lat belongs to its source, so it goes with it. The same source changes nothing.
    pub fn over_terrain(mut self, source: &str) -> Scenario {
        if self.terrain.source != source {
            self.terrain.source = source.to_string();
            self.terrain.centre_lonlat = None;
        }
        self
    }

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

    /// Checks every value against its allowed range (each section's keys declared with their
    /// ranges above), then the rules that tie keys together.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let size = self.terrain.size_m;
        self.terrain.check_ranges(self)?;
        self.terrain_spec()?;
        if let Some([lon, lat]) = self.terrain.centre_lonlat {
            check("terrain.centre_lonlat[0]", lon, -180.0..=180.0)?;
            check("terrain.centre_lonlat[1]", lat, -85.0..=85.0)?;
        }

        let f = &self.fleet;
        f.check_ranges(self)?;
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

        if f.takeoff.len() > 1 && f.takeoff.len() != f.uavs {
            return Err(ScenarioError::Invalid(format!(
                "fleet.takeoff has {} sites for {} UAVs: give one for all, or one per UAV",
                f.takeoff.len(),
                f.uavs
            )));
        }
        if !f.takeoff.is_empty() && !f.starts.is_empty() {
            return Err(ScenarioError::Invalid(
                "fleet.takeoff and fleet.starts: UAVs start from their takeoff sites; give one \
                 or the other"
                    .into(),
            ));
        }
        for (k, [lon, lat]) in f.takeoff.iter().enumerate() {
            check(&format!("fleet.takeoff[{k}][0]"), *lon, -180.0..=180.0)?;
            check(&format!("fleet.takeoff[{k}][1]"), *lat, -85.0..=85.0)?;
        }
        for (k, failure) in f.failures.iter().enumerate() {
            check(
                &format!("fleet.failures[{k}].uav"),
                failure.uav as f64,
                0.0..=(f.uavs as f64 - 1.0),
            )?;
            check(
                &format!("fleet.failures[{k}].at_s"),
                failure.at_s,
                0.0..=self.time.end_s,
            )?;
        }

        let t = &self.time;
        t.check_ranges(self)?;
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

        self.flight.check_ranges(self)?;
        self.energy.check_ranges(self)?;
        self.comm.check_ranges(self)?;
        self.base_station.check_ranges(self)?;

        let d = &self.detection;
        d.check_ranges(self)?;
        if !is_multiple(size, d.plot_size_m) {
            return Err(ScenarioError::Invalid(format!(
                "detection.plot_size_m = {} must divide terrain.size_m = {size}",
                d.plot_size_m
            )));
        }

        self.reward.check_ranges(self)?;

        if d.use_dqpn && d.dqpn_model.trim().is_empty() {
            return Err(ScenarioError::Invalid(
                "detection.use_dqpn = true needs detection.dqpn_model, the file `terrasweep \
                 pretrain dqpn` writes"
                    .into(),
            ));
        }

        self.observation.check_ranges(self)?;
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
        self.control.check_ranges(self)?;
        self.area.check_ranges(self)?;
        if let Some(camera) = &self.camera {
            camera.check("camera")?;
        }
        self.survey.check_ranges(self)?;
        if let Some(bearing) = self.survey.line_bearing_deg {
            check("survey.line_bearing_deg", bearing, 0.0..=180.0)?;
        }
        Ok(())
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
    fn a_camera_section_needs_its_figures_and_names_a_key_out_of_range() {
        // The same keys as a camera file: all but min_interval_s, gimbal_pitch_deg and name
        // required; each checked, and pixels square.
        let good = "[camera]\nsensor_width_mm = 17.3\nsensor_height_mm = 13.0\n\
                    focal_length_mm = 12.29\nimage_width_px = 5280\nimage_height_px = 3956\n";
        let s = Scenario::parse(good).unwrap();
        let c = s.camera.clone().unwrap();
        assert_eq!((c.gimbal_pitch_deg, c.min_interval_s), (-90.0, 0.0));
        assert_eq!(Scenario::parse(&s.to_toml().unwrap()).unwrap(), s);
        let err = Scenario::parse(&good.replace("12.29", "0.5"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("camera.focal_length_mm"), "{err}");
        let err = Scenario::parse(&good.replace("image_height_px = 3956\n", ""))
            .unwrap_err()
            .to_string();
        assert!(err.contains("image_height_px"), "{err}");
        let err = Scenario::parse(&format!("{good}gimbal_pitch_deg = 10\n"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("camera.gimbal_pitch_deg"), "{err}");
        let err = Scenario::parse("[survey]\nline_bearing_deg = 200")
            .unwrap_err()
            .to_string();
        assert!(err.contains("survey.line_bearing_deg"), "{err}");
        assert!(Scenario::default().camera.is_none());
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
