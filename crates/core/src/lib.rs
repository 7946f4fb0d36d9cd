//! terrasweep's core: the terrain, the simulator, the planners, scenarios, trajectories and
//! export. Plain Rust with no rendering stack and no libtorch; the learners
//! (`terrasweep-learn`), the app (`terrasweep-app`) and the command line build on it.
//!
//! Its modules are layers: geometry, io, lock, stats, formats, terrain, area, scenario, sim,
//! trajectory, planner, export, survey, each using only those its row allows (ARCHITECTURE.md's table; `tests/layers.rs` checks it).

pub mod area;
pub mod export;
pub mod formats;
pub mod geometry;
pub mod io;
pub mod lock;
pub mod planner;
pub mod scenario;
pub mod sim;
pub mod stats;
pub mod survey;
pub mod terrain;
pub mod trajectory;
