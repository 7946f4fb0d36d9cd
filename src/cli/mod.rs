//! The command line. Every command prints a human summary, or with `--json` exactly one JSON
//! object on stdout; failures print one `error:` line on stderr and exit non-zero.

mod bench;
mod mission;
mod terrain;

use crate::planner::PlannerKind;
use crate::terrain::TerrainSpec;
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    name = "terrasweep",
    version,
    about = "Plan and simulate multi-UAV surveys of mountain terrain (FA-EIMARL, Drones 2025)",
    long_about = "Plan and simulate multi-UAV surveys of mountain terrain (FA-EIMARL, Drones \
                  2025).\n\nWithout a command, flies the paper's mission (4 UAVs, Fuji task \
                  space 0) with the lawnmower planner and prints its metrics."
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Inspect DEM files and the bundled Mt Fuji task spaces.
    Terrain {
        #[command(subcommand)]
        command: TerrainCommand,
    },
    /// Exact detection quality of the DP under a UAV.
    Detect(DetectArgs),
    /// Fly one mission with a planner and report its metrics.
    Simulate(SimulateArgs),
    /// Measure the simulator's speed.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
}

#[derive(Debug, Subcommand)]
enum TerrainCommand {
    /// Size, CRS, extent, resolution, elevation range and voids of a GeoTIFF or .hgt DEM.
    Info {
        file: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// The ten Fuji task spaces with their corners, relief and mean slope.
    Tiles {
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Simulator throughput over all threads and on one, and one exact DP evaluation.
    Sim(bench::SimBenchArgs),
}

/// Which mission: a scenario file and a terrain to fly it over.
#[derive(Debug, Clone, Args)]
pub struct MissionArgs {
    /// Scenario file (TOML); without it, the paper's scenario on Fuji task space 0.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Overrides the scenario's terrain: fuji:N, flat, plane:SLOPE_DEG,
    /// procedural:SEED[:RELIEF_M] or dem:FILE (the centre 2 km x 2 km of FILE).
    #[arg(long, value_name = "SPEC")]
    terrain: Option<TerrainSpec>,
}

#[derive(Debug, Args)]
struct DetectArgs {
    #[command(flatten)]
    mission: MissionArgs,
    /// UAV x in the task space, metres from its west edge.
    #[arg(long, allow_negative_numbers = true)]
    x: f64,
    /// UAV y in the task space, metres from its south edge.
    #[arg(long, allow_negative_numbers = true)]
    y: f64,
    /// UAV height above the ground at (x, y), metres.
    #[arg(long, allow_negative_numbers = true)]
    height: f64,
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
struct SimulateArgs {
    #[command(flatten)]
    mission: MissionArgs,
    /// Number of UAVs (1-64), overriding the scenario's.
    #[arg(long)]
    uavs: Option<usize>,
    #[arg(long, default_value = "lawnmower")]
    planner: PlannerKind,
    /// Seed of the start positions and the random planner, overriding the scenario's.
    #[arg(long)]
    seed: Option<u64>,
    #[arg(long)]
    json: bool,
    /// Writes every UAV's position at every step to this CSV file.
    #[arg(long, value_name = "OUT.csv")]
    trajectory: Option<PathBuf>,
}

/// Parses the arguments and runs the command.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => mission::simulate(SimulateArgs {
            mission: MissionArgs {
                scenario: None,
                terrain: None,
            },
            uavs: None,
            planner: PlannerKind::Lawnmower,
            seed: None,
            json: false,
            trajectory: None,
        }),
        Some(Command::Terrain { command }) => match command {
            TerrainCommand::Info { file, json } => terrain::info(&file, json),
            TerrainCommand::Tiles { json } => terrain::tiles(json),
        },
        Some(Command::Detect(args)) => mission::detect(args),
        Some(Command::Simulate(args)) => mission::simulate(args),
        Some(Command::Bench { command }) => match command {
            BenchCommand::Sim(args) => bench::sim(args),
        },
    }
}

/// Prints one JSON object on stdout.
fn print_json(value: &impl serde::Serialize) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// A progress bar on stderr when it is a terminal; hidden otherwise.
fn progress(len: u64, message: &'static str) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len).with_message(message);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({eta})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}
