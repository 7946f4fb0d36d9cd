//! terrasweep: multi-UAV survey planning over mountain terrain (FA-EIMARL, Drones 2025).
//!
//! The core (terrain, simulator, planners, scenarios) is plain Rust with no rendering
//! dependency; the command line drives it.

pub mod cli;
pub mod io;
pub mod planner;
pub mod scenario;
pub mod sim;
pub mod terrain;
