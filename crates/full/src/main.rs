//! `terrasweep-full`: terrasweep's command line with the learners (libtorch) and the app (Bevy)
//! linked in. `terrasweep` hands it the commands that need them; it runs the others as
//! `terrasweep` does, knowing learned policies too (`--planner policy:DIR`).

mod app;
mod experiment;
mod learn;

use clap::Parser;
use std::process::ExitCode;
use terrasweep::cli::{AppArgs, BenchCommand, Cli, Command, PilotName};
use terrasweep_core::planner::PilotChoice;

fn main() -> ExitCode {
    terrasweep::cli::prepare_process();
    terrasweep::cli::finish(run(Cli::parse()))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => app::app(AppArgs::window()),
        Some(Command::App(args)) => app::app(args),
        Some(Command::Pretrain { command }) => learn::pretrain(command),
        Some(Command::Train(args)) => learn::train(args),
        Some(Command::Experiment(args)) => experiment::experiment(args),
        Some(Command::Bench {
            command: BenchCommand::App(args),
        }) => app::bench_app(args),
        Some(Command::Bench {
            command: BenchCommand::Policy(args),
        }) => learn::bench_policy(args),
        Some(command) => terrasweep::cli::run_core(command, &pilot_of),
    }
}

/// Who a `--planner` names: a classical planner, or the learned policy in its folder (loaded
/// now).
fn pilot_of(name: &PilotName) -> anyhow::Result<PilotChoice> {
    match name.policy_dir() {
        Some(dir) => terrasweep_learn::policy::load_pilot(dir).map_err(anyhow::Error::msg),
        None => name.classical(),
    }
}
