//! A mission: a validated scenario with its terrain loaded, its detector, and its DQPN when
//! the scenario flies one. What simulators are built from; built once and shared by every
//! environment that flies it.

use crate::geometry::Point3;
use crate::scenario::{Scenario, ScenarioError};
use crate::sim::detection::Detector;
use crate::sim::dqpn::{DqpnDetector, DqpnError, DqpnModel};
use crate::sim::plots::PlotGrid;
use crate::terrain::{TaskTerrain, TerrainError};
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// Distance from the band's edges kept by a height chosen for detection, metres.
pub const BAND_MARGIN_M: f64 = 1.0;
/// Evenly spaced heights above ground tried for each DP, between the band's edges (mid-band
/// too).
const HEIGHT_CHOICES: usize = 11;

#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Terrain(#[from] TerrainError),
    #[error(transparent)]
    Dqpn(#[from] DqpnError),
    #[error("the terrain is {terrain_m} m across but terrain.size_m is {scenario_m}")]
    TerrainSize { terrain_m: f64, scenario_m: f64 },
}

/// A validated scenario with its terrain loaded: what simulators are built from.
#[derive(Debug, Clone)]
pub struct Mission {
    pub scenario: Scenario,
    pub terrain: Arc<TaskTerrain>,
    /// The exact detection model of `scenario.detection`.
    pub detector: Detector,
    /// The DQPN and this terrain's DP summaries, when `detection.use_dqpn` is on.
    pub dqpn: Option<Arc<DqpnDetector>>,
    /// [`Mission::detection_heights_m`], computed on first use.
    detection_heights_m: OnceLock<Vec<f64>>,
}

impl Mission {
    /// Loads the scenario's terrain (and DQPN model); relative paths resolve against
    /// `base_dir`.
    pub fn new(scenario: Scenario, base_dir: &Path) -> Result<Mission, MissionError> {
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
    ) -> Result<Mission, MissionError> {
        scenario.validate()?;
        if (terrain.size_m - scenario.terrain.size_m).abs() > 1e-9 {
            return Err(MissionError::TerrainSize {
                terrain_m: terrain.size_m,
                scenario_m: scenario.terrain.size_m,
            });
        }
        let detector = Detector::new(&scenario.detection);
        let dqpn = if scenario.detection.use_dqpn {
            let model = DqpnModel::load(&base_dir.join(&scenario.detection.dqpn_model))?;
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
            detector,
            dqpn,
            detection_heights_m: OnceLock::new(),
        })
    }

    /// For every DP (row-major), the height above the ground at its centre, among evenly spaced
    /// heights in the band, from which the exact model sees it best from over its centre; ties
    /// go to the one nearest mid-band. The lawnmower flies these, and so does a policy whose
    /// `[control] vertical` is `best`. Computed once per mission (4,800 exact evaluations for
    /// 400 DPs).
    pub fn detection_heights_m(&self) -> &[f64] {
        self.detection_heights_m.get_or_init(|| {
            let s = &self.scenario;
            let band = s.flight.band();
            let flyable = band.shrunk(BAND_MARGIN_M);
            let (lo, hi, mid) = (flyable.min_m, flyable.max_m, band.mid_m());
            let mut choices: Vec<f64> = (0..HEIGHT_CHOICES)
                .map(|k| lo + (hi - lo) * k as f64 / (HEIGHT_CHOICES - 1) as f64)
                .collect();
            choices.push(mid);
            choices.sort_by(|a, b| (a - mid).abs().total_cmp(&(b - mid).abs()));
            let plots = PlotGrid::new(s.terrain.size_m, s.detection.plot_size_m);
            let terrain = &self.terrain;
            plots
                .plots()
                .map(|plot| {
                    let centre = plots.centre_m(plot);
                    let ground = terrain.elevation_m(centre.x, centre.y);
                    let mut best = (f64::NEG_INFINITY, mid);
                    for &h in &choices {
                        let uav_m = Point3::new(centre.x, centre.y, ground + h);
                        let q = self.detector.quality(terrain, plot, uav_m);
                        if q > best.0 {
                            best = (q, h);
                        }
                    }
                    best.1
                })
                .collect()
        })
    }
}
