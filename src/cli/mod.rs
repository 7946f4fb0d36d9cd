//! The command line. Every command prints a human summary, or with `--json` exactly one JSON
//! object on stdout; failures print one `error:` line on stderr and exit non-zero.

//!
//! Two binaries parse this one [`Cli`]: `terrasweep` links only the core and runs the commands
//! it can ([`run_core`]); a command that needs the learners (libtorch) or the app (Bevy) it hands
//! to `terrasweep-full` beside it ([`needs_full`], [`hand_over_to_full`]), so `--version`,
//! `terrain`, `detect`, `simulate` with a planner and `export` never load either.

pub mod bench;
pub mod eval;
pub mod experiment;
pub mod learn;
pub mod link;
pub mod mission;
pub mod pilot;
pub mod survey;
pub mod terrain;

use clap::{Args, Parser, Subcommand};
pub use pilot::PilotName;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use terrasweep_core::planner::PilotChoice;
use terrasweep_core::terrain::TerrainSpec;

#[derive(Debug, Parser)]
#[command(
    name = "terrasweep",
    bin_name = "terrasweep",
    version,
    about = "Plan and simulate multi-UAV surveys of mountain terrain (FA-EIMARL, Drones 2025)",
    long_about = "Plan and simulate multi-UAV surveys of mountain terrain (FA-EIMARL, Drones \
                  2025).\n\nWithout a command, opens the mission planner on the paper's mission \
                  (4 UAVs, Fuji task space 0)."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

// Parsed once per process: boxing the larger commands' arguments would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Open the mission planner in a window, or render it offscreen to a PNG.
    App(AppArgs),
    /// Inspect DEM files and the bundled Mt Fuji task spaces.
    Terrain {
        #[command(subcommand)]
        command: TerrainCommand,
    },
    /// Exact detection quality of the DP under a UAV.
    Detect(DetectArgs),
    /// Fly one mission with a planner and report its metrics.
    Simulate(SimulateArgs),
    /// Export a flown trajectory (from `simulate --trajectory`) for a ground station.
    Export(ExportArgs),
    /// Upload plans to vehicles over MAVLink's mission protocol (mission, geofence, rally
    /// points), then read them back and compare.
    Upload(UploadArgs),
    /// Plan a mapping survey for a camera, a GSD and overlaps on the terrain (and the flat
    /// way beside it), verify both on the area's cells, fly it, and write its plans.
    Survey(survey::SurveyArgs),
    /// Pretrain the DQPN or the FEN on their own.
    Pretrain {
        #[command(subcommand)]
        command: learn::PretrainCommand,
    },
    /// Train FA-EIMARL (or an ablation, or a baseline) across the Fuji task spaces.
    Train(learn::TrainArgs),
    /// Fly a trained policy on held-out task spaces (or any terrain) and report M1-M3.
    Eval(eval::EvalArgs),
    /// Reproduce a table or figure of the paper (or all): train what it needs, evaluate, and
    /// write its CSV, PNG and markdown beside the paper's figures; or emit it for Slurm.
    Experiment(experiment::ExperimentArgs),
    /// Measure the simulator's, the app's or a learner's speed.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
}

#[derive(Debug, Subcommand)]
pub enum TerrainCommand {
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
pub enum BenchCommand {
    /// Simulator throughput over all threads and on one, and one exact DP evaluation.
    Sim(bench::SimBenchArgs),
    /// The app's frame times, startup, simulated speed and peak memory.
    App(AppBenchArgs),
    /// A learner's inference time per decision step and its updates per second.
    Policy(learn::PolicyBenchArgs),
    /// What sending the simulated fleet over MAVLink costs: the link thread's and the frames'
    /// CPU time per wall-clock second, and the rates that reached a listener.
    Mavlink(bench::MavlinkBenchArgs),
}

#[derive(Debug, Args)]
pub struct AppBenchArgs {
    /// The mission drawn (the paper's without one; `--area scenarios/areas/fuji-10km.geojson`
    /// for a 10,000-DP survey).
    #[command(flatten)]
    pub mission: MissionArgs,
    #[arg(long, value_enum, default_value = "window")]
    pub render: RenderArg,
    #[arg(long, default_value_t = 15)]
    pub uavs: usize,
    #[arg(long, default_value = "1280x720")]
    pub size: Size,
    #[arg(long, default_value_t = 20)]
    pub frames: u32,
    #[arg(long, default_value_t = 100.0)]
    pub speed: f64,
    /// The camera's view: 3d, or top (the top-down map).
    #[arg(long, value_enum, default_value = "3d")]
    pub view: ViewArg,
    /// Prints, beside the figures, where the scene lay in the last frame (`layout`: the part
    /// the panels leave free and the task space's box, in pixels; `vehicles`: each UAV's
    /// marker, its centre in pixels and the state it shows; `panels`: each panel's rectangle,
    /// the part where its content scrolls and that content's height).
    #[arg(long)]
    pub json: bool,
    /// Writes the last frame here as PNG (the frame `--json` describes).
    #[arg(long, value_name = "PNG")]
    pub out: Option<std::path::PathBuf>,
    /// With --train, the frames are rendered while a training runs in the background (on the
    /// scenario `terrasweep train` learns by default, whatever --uavs flies).
    #[command(flatten)]
    pub train: AppTrainArgs,
}

/// Which mission: a scenario file and a terrain to fly it over.
#[derive(Debug, Clone, Args)]
pub struct MissionArgs {
    /// Scenario file (TOML); without it, the paper's scenario on Fuji task space 0.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Overrides the scenario's terrain: fuji:N, flat, plane:SLOPE_DEG,
    /// procedural:SEED[:RELIEF_M] or dem:FILE (the centre 2 km x 2 km of FILE).
    #[arg(long, value_name = "SPEC")]
    pub terrain: Option<TerrainSpec>,
    /// The survey area, overriding the scenario's: a KML, GeoJSON or QGroundControl .plan
    /// polygon in longitude and latitude over the terrain's DEM (fuji:N or dem:FILE). The task
    /// space becomes the square about it; only the DPs inside it are surveyed.
    #[arg(long, value_name = "FILE")]
    pub area: Option<PathBuf>,
    /// A file of no-fly zones (same formats; a .plan's geofence exclusions), kept out of by
    /// `[area] no_fly_margin_m`. Repeat it for several files; replaces the scenario's.
    #[arg(long = "no-fly", value_name = "FILE")]
    pub no_fly: Vec<PathBuf>,
    /// UAV number UAV (0 is the first) is lost SECONDS into the mission: it stops where it
    /// is, and the others fly on. Repeat it for several; replaces the scenario's failures.
    #[arg(long = "fail", value_name = "UAV@SECONDS")]
    pub fail: Vec<terrasweep_core::scenario::Failure>,
}

impl MissionArgs {
    /// A scenario file (or the paper's) with nothing overridden.
    pub fn of_scenario(scenario: Option<PathBuf>) -> MissionArgs {
        MissionArgs {
            scenario,
            terrain: None,
            area: None,
            no_fly: Vec::new(),
            fail: Vec::new(),
        }
    }
}

/// The simulated fleet as MAVLink vehicles (`simulate`, `app`).
#[derive(Debug, Clone, Args)]
pub struct FleetLinkArgs {
    /// Sends every simulated UAV to a ground station as its own MAVLink vehicle (system ids
    /// from --mavlink-sysid-base, component 1): udpout:HOST:PORT (QGroundControl and Mission
    /// Planner listen on udpout:127.0.0.1:14550), udpin:HOST:PORT, tcpout:HOST:PORT or
    /// tcpin:HOST:PORT.
    #[arg(long, value_name = "URL")]
    pub mavlink: Option<terrasweep_mavlink::LinkAddress>,
    /// The first UAV's MAVLink system id; the others follow it (1-255).
    #[arg(long, value_name = "ID", default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..))]
    pub mavlink_sysid_base: u8,
}

impl FleetLinkArgs {
    pub fn none() -> FleetLinkArgs {
        FleetLinkArgs {
            mavlink: None,
            mavlink_sysid_base: 1,
        }
    }
}

#[derive(Debug, Args)]
pub struct DetectArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// UAV x in the task space, metres from its west edge.
    #[arg(long, allow_negative_numbers = true)]
    pub x: f64,
    /// UAV y in the task space, metres from its south edge.
    #[arg(long, allow_negative_numbers = true)]
    pub y: f64,
    /// UAV height above the ground at (x, y), metres.
    #[arg(long, allow_negative_numbers = true)]
    pub height: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RenderArg {
    Window,
    Offscreen,
}

/// `WIDTHxHEIGHT` in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size(pub u32, pub u32);

impl std::str::FromStr for Size {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            format!(
                "{s:?} is not a size: expected WIDTHxHEIGHT, 64 to 8192 pixels each, like 1280x720"
            )
        };
        let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        let (w, h) = (
            w.parse::<u32>().map_err(|_| bad())?,
            h.parse::<u32>().map_err(|_| bad())?,
        );
        if !(64..=8192).contains(&w) || !(64..=8192).contains(&h) {
            return Err(bad());
        }
        Ok(Size(w, h))
    }
}

#[derive(Debug, Args)]
pub struct AppArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    #[arg(long, default_value = "route", help = crate::cli::pilot::planner_help())]
    pub planner: PilotName,
    /// window: an interactive window; offscreen: no window and no display server, the frame
    /// goes to --out.
    #[arg(long, value_enum, default_value = "window")]
    pub render: RenderArg,
    /// Write the last frame to this PNG (required offscreen, unless recording).
    #[arg(long, value_name = "FILE.png")]
    pub out: Option<PathBuf>,
    #[arg(long, default_value = "1280x720")]
    pub size: Size,
    /// Quit after this many frames (offscreen the default is 3).
    #[arg(long)]
    pub frames: Option<u32>,
    /// Write numbered PNG frames here at a fixed simulated rate, and an MP4 when ffmpeg is on
    /// PATH.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Simulated seconds per wall-clock second (1-100).
    #[arg(long, default_value_t = 10.0)]
    pub speed: f64,
    /// Fly the mission this far, simulated seconds, before the first frame (offscreen default
    /// 300, so the snapshot shows the fleet at work).
    #[arg(long, value_name = "SECONDS")]
    pub start_at: Option<f64>,
    /// The camera's first view: 3d, or top (the top-down map).
    #[arg(long, value_enum, default_value = "3d")]
    pub view: ViewArg,
    /// A scripted session: `[[step]]` tables of `at_s` (wall seconds after the start) and
    /// `do` = reward (name, value), elite (name, value), imitate-now, pause-training,
    /// resume-training, pause, resume, speed (times), reset or pilot (name); see
    /// scripts/soak-script.toml.
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// Append a row of the app's health to this CSV every --stats-every seconds: frame
    /// times, the simulator's speed, training episodes, resident memory, open files, threads.
    #[arg(long, value_name = "FILE.csv")]
    pub stats: Option<PathBuf>,
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
    pub stats_every: f64,
    /// Quit after this many wall-clock seconds.
    #[arg(long, value_name = "SECONDS")]
    pub quit_after: Option<f64>,
    #[command(flatten)]
    pub link: FleetLinkArgs,
    /// Draws every vehicle heard on this MAVLink link (its HEARTBEAT and
    /// GLOBAL_POSITION_INT) over the terrain with its trail, and lists it in the telemetry
    /// panel: udpin:0.0.0.0:14551 to listen, say, as a vehicle or a MAVLink router sends.
    #[arg(long, value_name = "URL")]
    pub mavlink_in: Option<terrasweep_mavlink::LinkAddress>,
    #[command(flatten)]
    pub train: AppTrainArgs,
    #[command(flatten)]
    pub survey: AppSurveyArgs,
}

/// A mapping survey flown from the start of the app (planned as `terrasweep survey` plans
/// it, over the mission's area), and the heatmap shown.
#[derive(Debug, Clone, Default, Args)]
pub struct AppSurveyArgs {
    /// The survey's camera: a built-in model (mavic3e, phantom4rtk, zenmuse-p1-35) or a camera
    /// file; the scenario's [camera] without it.
    #[arg(long, value_name = "NAME|FILE", requires = "gsd_cm")]
    pub camera: Option<String>,
    /// Flies a mapping survey of the mission's area at this GSD, cm per pixel.
    #[arg(long, value_name = "CM", requires_all = ["front_overlap", "side_overlap"])]
    pub gsd_cm: Option<f64>,
    /// The survey's front overlap, a share (0.8 for 80 %).
    #[arg(long, value_name = "F", requires = "gsd_cm")]
    pub front_overlap: Option<f64>,
    /// The survey's side overlap, a share.
    #[arg(long, value_name = "S", requires = "gsd_cm")]
    pub side_overlap: Option<f64>,
    /// The heatmap on the terrain: coverage (the DPs' detection quality), or a survey's:
    /// photos (per cell) or gsd (its best), of the photos taken so far.
    #[arg(long, value_enum, default_value = "coverage")]
    pub heatmap: HeatmapArg,
    /// A survey's heatmap shows its plan (every photo planned) instead of the photos taken
    /// so far.
    #[arg(long, requires = "gsd_cm")]
    pub heatmap_planned: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum HeatmapArg {
    #[default]
    Coverage,
    Photos,
    Gsd,
}

/// What `terrasweep` alone (the app, no arguments) trains: nothing.
impl Default for AppTrainArgs {
    fn default() -> Self {
        AppTrainArgs {
            train: false,
            algo: None,
            preset: None,
            train_tiles: None,
            train_out: None,
            train_seed: 0,
            train_scenario: None,
            resume: false,
            quit_when_trained: false,
            episodes: None,
            frame_period: DEFAULT_TRAINING_FRAME_PERIOD_S,
        }
    }
}

/// While training, a window draws a frame at most this often, seconds, unless told otherwise:
/// not at all (the trainer's priority over the renderer is enough, see crates/app/src/worker/training/cpu.rs).
pub const DEFAULT_TRAINING_FRAME_PERIOD_S: f64 = 0.0;

/// A training started with the app (the Training panel, filled in and started).
#[derive(Debug, Args)]
pub struct AppTrainArgs {
    /// Train in the background from the start; offscreen, the snapshot waits for the first
    /// episode so the Training panel's curves show.
    #[arg(long)]
    pub train: bool,
    /// fa-eimarl, the ablations eimarl and famarl, the baselines matd3, maddpg, masac and
    /// mappo, or the map learners map-ppo and map-dqn. Without it, what `train` trains: the
    /// preset's own algorithm (`best`'s for `best`), fa-eimarl for a preset naming none.
    #[arg(long, requires = "train")]
    pub algo: Option<String>,
    /// quick, paper, sweep, map-ppo, map-dqn, best (the design measured best, as `train`
    /// trains without --preset), or a preset file; with --resume and no --algo, the run's
    /// own (its run.json).
    #[arg(long, requires = "train")]
    pub preset: Option<String>,
    /// Fuji task spaces to train on instead of the preset's.
    #[arg(long, value_delimiter = ',', requires = "train")]
    pub train_tiles: Option<Vec<usize>>,
    /// The training's folder (metrics.csv, events.csv, checkpoint, policy); without it, a new
    /// folder for each run under runs/training, named after when it starts (UTC), and with
    /// --resume the latest there.
    #[arg(long, value_name = "DIR", requires = "train")]
    pub train_out: Option<PathBuf>,
    #[arg(long, default_value_t = 0, requires = "train")]
    pub train_seed: u64,
    /// The mission the training learns, when it is not the one the app flies (watch 15 UAVs
    /// while the policy learns the preset's usual mission, say).
    #[arg(long, value_name = "FILE", requires = "train")]
    pub train_scenario: Option<PathBuf>,
    /// Continue the run in --train-out (without it, the latest under runs/training) from its
    /// checkpoint.
    #[arg(long, requires = "train")]
    pub resume: bool,
    /// Quit once the training has ended (its checkpoint and policy written); a training that
    /// failed ends the app with its error.
    #[arg(long, requires = "train")]
    pub quit_when_trained: bool,
    /// Episodes in all (the preset's number otherwise).
    #[arg(long, requires = "train")]
    pub episodes: Option<u64>,
    /// While training, a window draws a frame at most this often (0: as fast as it can; the
    /// trainer has priority over the renderer either way).
    #[arg(long, value_name = "SECONDS", default_value_t = DEFAULT_TRAINING_FRAME_PERIOD_S)]
    pub frame_period: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ViewArg {
    #[value(name = "3d")]
    ThreeD,
    Top,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Trajectory CSV written by `terrasweep simulate --trajectory`.
    #[arg(long, value_name = "FILE")]
    pub trajectory: PathBuf,
    /// qgc: QGroundControl .plan, one file per UAV (-uavN before the extension when there are
    /// several); kml: one KML file with a line per UAV.
    #[arg(long)]
    pub format: terrasweep_core::export::ExportFormat,
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// The survey area (KML, GeoJSON or .plan): each plan's geofence inclusion polygon, and
    /// drawn in the KML.
    #[arg(long, value_name = "FILE")]
    pub area: Option<PathBuf>,
    /// No-fly zones (same formats): each plan's geofence exclusion polygons, and drawn in
    /// the KML. Repeat it for several files.
    #[arg(long = "no-fly", value_name = "FILE")]
    pub no_fly: Vec<PathBuf>,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Number of UAVs (1-64), overriding the scenario's.
    #[arg(long)]
    pub uavs: Option<usize>,
    #[arg(long, default_value = "lawnmower", help = crate::cli::pilot::planner_help())]
    pub planner: PilotName,
    /// Seed of the start positions and the random planner, overriding the scenario's.
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long)]
    pub json: bool,
    /// Writes every UAV's position at every step to this CSV file.
    #[arg(long, value_name = "OUT.csv")]
    pub trajectory: Option<PathBuf>,
    #[command(flatten)]
    pub link: FleetLinkArgs,
    /// Paces the simulator at FACTOR simulated seconds per wall-clock second (1 without a
    /// value; 0.1-1000). With --mavlink and without it, the pace is 1.
    #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1")]
    pub realtime: Option<f64>,
}

#[derive(Debug, Args)]
pub struct UploadArgs {
    /// QGroundControl plans, one per vehicle (what `terrasweep export --format qgc`
    /// writes: each UAV's mission, geofence and rally points).
    #[arg(required = true, value_name = "PLAN.plan")]
    pub plans: Vec<PathBuf>,
    /// The link to the vehicles: udpout:HOST:PORT, udpin:HOST:PORT, tcpout:HOST:PORT or
    /// tcpin:HOST:PORT.
    #[arg(long, value_name = "URL")]
    pub to: terrasweep_mavlink::LinkAddress,
    /// Each plan's vehicle (system id, component 1), in the plans' order; 1, 2, ... without.
    #[arg(long = "sysid", value_name = "ID", value_parser = clap::value_parser!(u8).range(1..))]
    pub sysids: Vec<u8>,
    /// Seconds each step waits for the vehicle's answer before asking again.
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
    pub timeout: f64,
    /// Times each step is tried before the upload fails.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub tries: u32,
    /// Skips reading each list back and comparing it with the plan.
    #[arg(long)]
    pub no_read_back: bool,
}

impl AppArgs {
    /// `terrasweep` with no command: the mission planner in a window, on the paper's mission.
    pub fn window() -> AppArgs {
        AppArgs {
            mission: MissionArgs::of_scenario(None),
            planner: PilotName::route(),
            render: RenderArg::Window,
            out: None,
            size: Size(1280, 720),
            frames: None,
            record: None,
            speed: 10.0,
            start_at: None,
            view: ViewArg::ThreeD,
            script: None,
            stats: None,
            stats_every: 10.0,
            quit_after: None,
            link: FleetLinkArgs::none(),
            mavlink_in: None,
            train: AppTrainArgs::default(),
            survey: AppSurveyArgs::default(),
        }
    }
}

/// Parses the arguments and runs the command, or hands it to `terrasweep-full`.
pub fn main() -> ExitCode {
    prepare_process();
    let cli = Cli::parse();
    finish(match (needs_full(cli.command.as_ref()), cli.command) {
        (None, Some(command)) => run_core(command, &PilotName::classical),
        // Without a command it is the app, which needs_full names too.
        (what, _) => Err(hand_over_to_full(what.unwrap_or("the app"))),
    })
}

/// What every terrasweep process does first: a reader that goes away ends it quietly, and the
/// desktop libraries get a runtime folder.
pub fn prepare_process() {
    quiet_broken_pipe();
    private_runtime_dir();
    large_blocks_from_the_kernel();
}

/// Blocks of 16 MiB and more get pages of their own from the kernel, given back when freed, and
/// malloc keeps up to 64 MiB free at the top of an arena instead of 128 KiB. glibc starts with
/// 128 KiB for both and raises them after a large block is freed (to its size, up to 32 MiB);
/// after that a large block comes from an arena and, freed, can stay resident: the app's hour
/// with a training behind it gained about 21 MiB of resident memory in one step, in two runs,
/// while the heap in use did not change. Fixed values turn that adaptation off. A 4 MiB bar
/// (tried) held the memory flat but made the app's training 23 % slower (`train` alone lost
/// 4 %: blocks of a few MiB mapped, faulted in and unmapped by two threads at once, we take
/// it); below 16 MiB they stay in the arenas, and the high trim bar keeps an arena from giving
/// back pages the next update would fault in again. results/soak/diagnostics/window-runs/.
fn large_blocks_from_the_kernel() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets parameters of glibc's allocator, which takes its own lock;
    // nothing has started a thread yet.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 16 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
    }
}

/// The exit of a command: success, or its error on one `error:` line and a failure status.
pub fn finish(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_line(&e));
            ExitCode::FAILURE
        }
    }
}

/// What a command needs that only `terrasweep-full` links (the learners' libtorch or the app's
/// Bevy), if anything. `None` is the app too: `terrasweep` alone opens it.
pub fn needs_full(command: Option<&Command>) -> Option<&'static str> {
    const LEARNERS: &str = "the learners (libtorch)";
    match command {
        None | Some(Command::App(_)) => Some("the app"),
        Some(Command::Bench {
            command: BenchCommand::App(_),
        }) => Some("the app"),
        Some(
            Command::Pretrain { .. }
            | Command::Train(_)
            | Command::Experiment(_)
            | Command::Bench {
                command: BenchCommand::Policy(_),
            },
        ) => Some(LEARNERS),
        Some(Command::Simulate(args)) if args.planner.is_learned() => {
            Some("a learned policy (libtorch)")
        }
        Some(Command::Eval(args)) if args.pilot_name().is_learned() => {
            Some("a learned policy (libtorch)")
        }
        Some(
            Command::Terrain { .. }
            | Command::Detect(_)
            | Command::Simulate(_)
            | Command::Eval(_)
            | Command::Export(_)
            | Command::Upload(_)
            | Command::Survey(_)
            | Command::Bench {
                command: BenchCommand::Sim(_) | BenchCommand::Mavlink(_),
            },
        ) => None,
    }
}

/// The `terrasweep-full` beside this binary, given this process's arguments in its place.
/// Returns only if it cannot start: with what is missing and the command that brings it.
pub fn hand_over_to_full(what: &str) -> anyhow::Error {
    let exe = match std::env::current_exe() {
        Ok(exe) => exe,
        Err(e) => return anyhow::anyhow!("cannot find this binary to start terrasweep-full: {e}"),
    };
    let full = exe.with_file_name("terrasweep-full");
    if !full.is_file() {
        return anyhow::anyhow!(
            "this command needs {what}, in terrasweep-full, which is not built beside {}: \
             build it with `cargo build --workspace` (or run `bash scripts/run`)",
            exe.display()
        );
    }
    if let Some(missing) = missing_libtorch() {
        return anyhow::anyhow!(
            "this command needs {what}, and libtorch is missing ({} is not there): install it \
             with `bash scripts/setup`",
            missing.display()
        );
    }
    let mut command = std::process::Command::new(&full);
    command.args(std::env::args_os().skip(1));
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        if let Some(arg0) = std::env::args_os().next() {
            command.arg0(arg0);
        }
        let error = command.exec();
        anyhow::anyhow!("cannot start {}: {error}", full.display())
    }
    #[cfg(not(unix))]
    match command.status() {
        Ok(status) => std::process::exit(status.code().unwrap_or(1)),
        Err(error) => anyhow::anyhow!("cannot start {}: {error}", full.display()),
    }
}

/// libtorch's CPU library where the build found it, when it is not there any more (and no
/// LD_LIBRARY_PATH may bring it from elsewhere).
fn missing_libtorch() -> Option<PathBuf> {
    let lib = Path::new(option_env!("TERRASWEEP_LIBTORCH_LIB")?).join("libtorch_cpu.so");
    (!lib.is_file() && std::env::var_os("LD_LIBRARY_PATH").is_none()).then_some(lib)
}

/// The error and its causes on one line, each cause once: library errors spell out their
/// source in their own message, so a cause the line already ends with is not repeated.
pub fn error_line(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if !line.ends_with(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
    }
    line
}

/// Runs a command the core alone can run; `pilot_of` turns a `--planner` into the pilot
/// (`terrasweep-full`'s knows learned policies too).
pub fn run_core(
    command: Command,
    pilot_of: &dyn Fn(&PilotName) -> anyhow::Result<PilotChoice>,
) -> anyhow::Result<()> {
    match command {
        Command::Terrain { command } => match command {
            TerrainCommand::Info { file, json } => terrain::info(&file, json),
            TerrainCommand::Tiles { json } => terrain::tiles(json),
        },
        Command::Detect(args) => mission::detect(args),
        Command::Simulate(args) => {
            let pilot = pilot_of(&args.planner)?;
            mission::simulate(args, pilot)
        }
        Command::Eval(args) => eval::eval(args, pilot_of),
        Command::Export(args) => export(args),
        Command::Upload(args) => link::upload(args),
        Command::Survey(args) => survey::survey(args),
        Command::Bench {
            command: BenchCommand::Sim(args),
        } => bench::sim(args),
        Command::Bench {
            command: BenchCommand::Mavlink(args),
        } => bench::mavlink(args),
        other => anyhow::bail!(
            "this command needs {}: run it with terrasweep-full",
            needs_full(Some(&other)).unwrap_or("terrasweep-full")
        ),
    }
}

fn export(args: ExportArgs) -> anyhow::Result<()> {
    use anyhow::Context;
    let text = terrasweep_core::io::read_text(&args.trajectory)
        .with_context(|| format!("cannot read {}", args.trajectory.display()))?;
    let trajectory =
        terrasweep_core::trajectory::Trajectory::from_csv(&text).with_context(|| {
            format!(
                "{} is not a terrasweep trajectory",
                args.trajectory.display()
            )
        })?;
    let outline =
        terrasweep_core::export::MissionOutline::read(args.area.as_deref(), &args.no_fly)?;
    for path in terrasweep_core::export::export(&trajectory, args.format, &args.out, &outline)? {
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Graphics and desktop libraries complain on stderr when XDG_RUNTIME_DIR is unset (as under
/// CI or ssh); give them a private one.
/// `terrasweep terrain info FILE | head`: a reader that goes away ends the process quietly, as
/// it does any Unix tool, instead of making every print panic (Rust ignores SIGPIPE).
fn quiet_broken_pipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any other thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn private_runtime_dir() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
        let dir = std::env::temp_dir().join(format!("terrasweep-runtime-{user}"));
        if std::fs::create_dir_all(&dir).is_ok()
            && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
        {
            // SAFETY: called first thing in main, before any other thread exists.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
}

/// Prints one JSON object on stdout.
pub fn print_json(value: &impl serde::Serialize) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// A progress bar on stderr when it is a terminal; hidden otherwise.
pub fn progress(len: u64, message: &'static str) -> indicatif::ProgressBar {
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

#[cfg(test)]
mod tests {
    use std::path::Path;

    #[test]
    fn an_error_line_names_each_cause_once() {
        let missing =
            terrasweep_core::terrain::read_dem(Path::new("/nonexistent/dem.tif")).unwrap_err();
        let error = anyhow::Error::new(missing).context("loading the mission");
        let io = error.chain().last().unwrap().to_string();
        let line = super::error_line(&error);
        assert_eq!(line.matches(&io).count(), 1, "{line}");
        assert_eq!(
            line,
            format!("loading the mission: cannot read /nonexistent/dem.tif: {io}")
        );
    }
}
