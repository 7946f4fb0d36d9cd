//! Integration tests, one binary: the command line, the DEM readers on generated files, bad
//! input, the bundled Fuji DEM, determinism, step invariants and the planner's targets.

mod bad_input;
mod cli;
mod common;
mod dem_readers;
mod determinism;
mod fuji;
mod invariants;
mod planner_targets;
