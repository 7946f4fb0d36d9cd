//! A mission: a validated scenario with its terrain loaded, its detector, and its DQPN when
//! the scenario flies one. What simulators are built from; built once and shared by every
//! environment that flies it.

use crate::scenario::{Scenario, ScenarioError};
use crate::sim::detection::Detector;
use crate::sim::dqpn::{DqpnDetector, DqpnError, DqpnModel};
use crate::terrain::{TaskTerrain, TerrainError};
use std::path::Path;
use std::sync::Arc;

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
        })
    }
}
