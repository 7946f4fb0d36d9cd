//! terrasweep: multi-UAV survey planning over mountain terrain (FA-EIMARL, Drones 2025).
//!
//! The core (terrain, simulator, planners, scenarios, export) is plain Rust with no rendering
//! dependency: it builds and tests with `--no-default-features`. The desktop app (`app`, the
//! default feature) renders it with Bevy and egui; the command line drives both.

#[cfg(feature = "app")]
pub mod app;
pub mod cli;
pub mod export;
pub mod geometry;
pub mod io;
#[cfg(feature = "learn")]
pub mod learn;
pub mod planner;
pub mod scenario;
pub mod sim;
pub mod terrain;
pub mod trajectory;
