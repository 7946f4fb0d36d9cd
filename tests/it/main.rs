//! Integration tests, one binary: the command line, the DEM readers on generated files, bad
//! input, the bundled Fuji DEM and its CRS fixtures, determinism, step invariants, the planner's targets, mission
//! export, mapping surveys, the learners' commands, the experiments, one writer per folder, the app rendered offscreen and in a virtual X
//! server, and start-up (the core binary alone, and its hand-over to terrasweep-full).

// Helpers outside #[test] functions may unwrap too: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod app;
mod areas;
mod bad_input;
mod cli;
mod common;
mod crs_fixtures;
mod dem_readers;
mod determinism;
mod experiments;
mod export;
mod fuji;
mod full_disk;
mod fuzzing;
mod help;
mod invariants;
mod kills;
mod learn;
mod locks;
mod mavlink;
mod planner_targets;
mod startup;
mod survey;
mod test_dems;
