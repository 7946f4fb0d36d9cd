//! terrasweep's command line: every command's arguments, and the commands the core runs alone.
//! The `terrasweep` binary links only the core; it hands the commands that learn or open the
//! app to `terrasweep-full` (crates/full), which parses the same [`cli::Cli`].

pub mod cli;
