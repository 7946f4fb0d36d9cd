//! The command line. Every command prints a human summary, or with `--json` exactly one JSON
//! object on stdout; failures print one `error:` line on stderr and exit non-zero.

mod bench;
mod experiment;
mod learn;
mod mission;
mod terrain;

use crate::planner::{PilotChoice, PlannerKind};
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
                  2025).\n\nWithout a command, opens the mission planner on the paper's mission \
                  (4 UAVs, Fuji task space 0)."
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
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
    /// Pretrain the DQPN or the FEN on their own.
    Pretrain {
        #[command(subcommand)]
        command: learn::PretrainCommand,
    },
    /// Train FA-EIMARL (or an ablation, or a baseline) across the Fuji task spaces.
    Train(learn::TrainArgs),
    /// Fly a trained policy on held-out task spaces (or any terrain) and report M1-M3.
    Eval(learn::EvalArgs),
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
    /// The app's frame times, startup, simulated speed and peak memory.
    App(AppBenchArgs),
    /// A learner's inference time per decision step and its updates per second.
    Policy(learn::PolicyBenchArgs),
}

#[derive(Debug, Args)]
struct AppBenchArgs {
    #[arg(long, value_enum, default_value = "window")]
    render: RenderArg,
    #[arg(long, default_value_t = 15)]
    uavs: usize,
    #[arg(long, default_value = "1280x720")]
    size: Size,
    #[arg(long, default_value_t = 20)]
    frames: u32,
    #[arg(long, default_value_t = 100.0)]
    speed: f64,
    #[arg(long)]
    json: bool,
    /// With --train, the frames are rendered while a training runs in the background (on the
    /// scenario `terrasweep train` learns by default, whatever --uavs flies).
    #[command(flatten)]
    train: AppTrainArgs,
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum RenderArg {
    Window,
    Offscreen,
}

/// `WIDTHxHEIGHT` in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Size(u32, u32);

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
struct AppArgs {
    #[command(flatten)]
    mission: MissionArgs,
    /// lawnmower, random, hold, or policy:DIR (a policy `terrasweep train` wrote).
    #[arg(long, default_value = "lawnmower", value_parser = PilotChoice::load)]
    planner: PilotChoice,
    /// window: an interactive window; offscreen: no window and no display server, the frame
    /// goes to --out.
    #[arg(long, value_enum, default_value = "window")]
    render: RenderArg,
    /// Write the last frame to this PNG (required offscreen, unless recording).
    #[arg(long, value_name = "FILE.png")]
    out: Option<PathBuf>,
    #[arg(long, default_value = "1280x720")]
    size: Size,
    /// Quit after this many frames (offscreen the default is 3).
    #[arg(long)]
    frames: Option<u32>,
    /// Write numbered PNG frames here at a fixed simulated rate, and an MP4 when ffmpeg is on
    /// PATH.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Simulated seconds per wall-clock second (1-100).
    #[arg(long, default_value_t = 10.0)]
    speed: f64,
    /// Fly the mission this far, simulated seconds, before the first frame (offscreen default
    /// 300, so the snapshot shows the fleet at work).
    #[arg(long, value_name = "SECONDS")]
    start_at: Option<f64>,
    /// The camera's first view: 3d, or top (the top-down map).
    #[arg(long, value_enum, default_value = "3d")]
    view: ViewArg,
    #[command(flatten)]
    train: AppTrainArgs,
}

/// What `terrasweep` alone (the app, no arguments) trains: nothing.
impl Default for AppTrainArgs {
    fn default() -> Self {
        AppTrainArgs {
            train: false,
            algo: "fa-eimarl".into(),
            preset: "quick".into(),
            train_tiles: None,
            train_out: PathBuf::from("runs/training"),
            train_seed: 0,
            resume: false,
            episodes: None,
            frame_period: DEFAULT_TRAINING_FRAME_PERIOD_S,
        }
    }
}

#[cfg(feature = "app")]
impl AppTrainArgs {
    /// The training to start with the app, if `--train`.
    fn request(
        &self,
        scenario: &crate::scenario::Scenario,
    ) -> anyhow::Result<Option<crate::app::worker::training::TrainingRequest>> {
        anyhow::ensure!(
            (0.0..=10.0).contains(&self.frame_period),
            "--frame-period {} is out of range: allowed 0 to 10 seconds",
            self.frame_period
        );
        if !self.train {
            return Ok(None);
        }
        Ok(Some(crate::app::worker::training::TrainingRequest {
            algorithm: self.algo.parse().map_err(anyhow::Error::msg)?,
            preset: self.preset.clone(),
            tiles: self.train_tiles.clone(),
            seed: self.train_seed,
            out: self.train_out.clone(),
            resume: self.resume,
            episodes: self.episodes,
            scenario: scenario.clone(),
        }))
    }
}

/// While training, a window draws a frame at most this often, seconds, unless told otherwise:
/// not at all (the trainer's priority over the renderer is enough, see app/worker/training.rs).
const DEFAULT_TRAINING_FRAME_PERIOD_S: f64 = 0.0;

/// A training started with the app (the Training panel, filled in and started).
#[derive(Debug, Args)]
struct AppTrainArgs {
    /// Train in the background from the start; offscreen, the snapshot waits for the first
    /// episode so the Training panel's curves show.
    #[arg(long)]
    train: bool,
    /// fa-eimarl, the ablations eimarl and famarl, or the baselines matd3, maddpg, masac and
    /// mappo.
    #[arg(long, default_value = "fa-eimarl", requires = "train")]
    algo: String,
    /// quick, paper, or a preset file.
    #[arg(long, default_value = "quick", requires = "train")]
    preset: String,
    /// Fuji task spaces to train on instead of the preset's.
    #[arg(long, value_delimiter = ',', requires = "train")]
    train_tiles: Option<Vec<usize>>,
    /// The training's folder (metrics.csv, events.csv, checkpoint, policy).
    #[arg(
        long,
        value_name = "DIR",
        default_value = "runs/training",
        requires = "train"
    )]
    train_out: PathBuf,
    #[arg(long, default_value_t = 0, requires = "train")]
    train_seed: u64,
    /// Continue the run in --train-out from its checkpoint.
    #[arg(long, requires = "train")]
    resume: bool,
    /// Episodes in all (the preset's number otherwise).
    #[arg(long, requires = "train")]
    episodes: Option<u64>,
    /// While training, a window draws a frame at most this often (0: as fast as it can; the
    /// trainer has priority over the renderer either way).
    #[arg(long, value_name = "SECONDS", default_value_t = DEFAULT_TRAINING_FRAME_PERIOD_S)]
    frame_period: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ViewArg {
    #[value(name = "3d")]
    ThreeD,
    Top,
}

#[derive(Debug, Args)]
struct ExportArgs {
    /// Trajectory CSV written by `terrasweep simulate --trajectory`.
    #[arg(long, value_name = "FILE")]
    trajectory: PathBuf,
    /// qgc: QGroundControl .plan, one file per UAV (-uavN before the extension when there are
    /// several); kml: one KML file with a line per UAV.
    #[arg(long)]
    format: crate::export::ExportFormat,
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct SimulateArgs {
    #[command(flatten)]
    mission: MissionArgs,
    /// Number of UAVs (1-64), overriding the scenario's.
    #[arg(long)]
    uavs: Option<usize>,
    /// lawnmower, random, hold, or policy:DIR (a policy `terrasweep train` wrote).
    #[arg(long, default_value = "lawnmower", value_parser = PilotChoice::load)]
    planner: PilotChoice,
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
    quiet_broken_pipe();
    private_runtime_dir();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_line(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, each cause once: library errors spell out their
/// source in their own message, so a cause the line already ends with is not repeated.
fn error_line(error: &anyhow::Error) -> String {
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

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => app(AppArgs {
            mission: MissionArgs {
                scenario: None,
                terrain: None,
            },
            planner: PilotChoice::Planner(PlannerKind::Lawnmower),
            render: RenderArg::Window,
            out: None,
            size: Size(1280, 720),
            frames: None,
            record: None,
            speed: 10.0,
            start_at: None,
            view: ViewArg::ThreeD,
            train: AppTrainArgs::default(),
        }),
        Some(Command::App(args)) => app(args),
        Some(Command::Terrain { command }) => match command {
            TerrainCommand::Info { file, json } => terrain::info(&file, json),
            TerrainCommand::Tiles { json } => terrain::tiles(json),
        },
        Some(Command::Detect(args)) => mission::detect(args),
        Some(Command::Simulate(args)) => mission::simulate(args),
        Some(Command::Export(args)) => export(args),
        Some(Command::Pretrain { command }) => learn::pretrain(command),
        Some(Command::Train(args)) => learn::train(args),
        Some(Command::Eval(args)) => learn::eval(args),
        Some(Command::Experiment(args)) => experiment::experiment(args),
        Some(Command::Bench { command }) => match command {
            BenchCommand::Sim(args) => bench::sim(args),
            BenchCommand::App(args) => bench_app(args),
            BenchCommand::Policy(args) => learn::bench_policy(args),
        },
    }
}

#[cfg(feature = "app")]
impl From<RenderArg> for crate::app::RenderMode {
    fn from(r: RenderArg) -> Self {
        match r {
            RenderArg::Window => crate::app::RenderMode::Window,
            RenderArg::Offscreen => crate::app::RenderMode::Offscreen,
        }
    }
}

#[cfg(feature = "app")]
fn app(args: AppArgs) -> anyhow::Result<()> {
    use crate::app::{AppOptions, RenderMode};
    let render = RenderMode::from(args.render);
    anyhow::ensure!(
        args.speed.is_finite() && (1.0..=100.0).contains(&args.speed),
        "--speed {} is out of range: allowed 1 to 100",
        args.speed
    );
    anyhow::ensure!(
        render == RenderMode::Window || args.out.is_some() || args.record.is_some(),
        "--render offscreen needs --out FILE.png (or --record DIR): there is no window to look at"
    );
    if let Some(out) = &args.out {
        anyhow::ensure!(
            out.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("png")),
            "--out {} must name a .png file",
            out.display()
        );
    }
    let start_at_s = args.start_at.unwrap_or(if render == RenderMode::Offscreen {
        300.0
    } else {
        0.0
    });
    anyhow::ensure!(
        start_at_s.is_finite() && start_at_s >= 0.0,
        "--start-at {start_at_s} must be zero or more seconds"
    );
    let mission = mission::load_mission(&args.mission, |_| {})?;
    if args.record.is_some() {
        crate::app::capture::check_ffmpeg()?;
    }
    let train = args.train.request(&mission.scenario)?;
    crate::app::run(AppOptions {
        mission,
        planner: args.planner,
        render,
        size: bevy::math::UVec2::new(args.size.0, args.size.1),
        frames: args.frames,
        out: args.out,
        record: args.record,
        speed: args.speed,
        start_at_s,
        view: match args.view {
            ViewArg::ThreeD => crate::app::camera::ViewMode::Perspective,
            ViewArg::Top => crate::app::camera::ViewMode::TopDown,
        },
        training_frame_period_s: args.train.frame_period,
        train,
    })?;
    Ok(())
}

/// Runs the app for a number of frames (the mission started 100 s in, so the fleet is spread
/// out and the heatmap filling) and reports what it measured.
#[cfg(feature = "app")]
fn bench_app(args: AppBenchArgs) -> anyhow::Result<()> {
    use crate::app::AppOptions;
    let missions = MissionArgs {
        scenario: None,
        terrain: None,
    };
    let mission = mission::load_mission(&missions, |s| s.fleet.uavs = args.uavs)?;
    let (default_scenario, _) = mission::scenario_from(&missions, |_| {})?;
    let train = args.train.request(&default_scenario)?;
    let report = crate::app::run(AppOptions {
        mission,
        planner: PilotChoice::Planner(PlannerKind::Lawnmower),
        render: args.render.into(),
        size: bevy::math::UVec2::new(args.size.0, args.size.1),
        frames: Some(args.frames.max(2)),
        out: None,
        record: None,
        speed: args.speed,
        start_at_s: 100.0,
        view: crate::app::camera::ViewMode::Perspective,
        training_frame_period_s: args.train.frame_period,
        train,
    })?;
    if args.json {
        return print_json(&report);
    }
    println!("{} frames on {}", report.frames, report.adapter);
    println!("  startup to first frame  {:.2} s", report.startup_s);
    println!(
        "  frame time              mean {:.3} s, p95 {:.3} s, max {:.3} s",
        report.mean_frame_s, report.p95_frame_s, report.max_frame_s
    );
    println!("  simulated speed         {:.1}x", report.sim_speed);
    if let Some(rss) = report.peak_rss_mib {
        println!("  peak resident memory    {rss:.0} MiB");
    }
    Ok(())
}

#[cfg(not(feature = "app"))]
fn app(_args: AppArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "this terrasweep was built without the app (the `app` feature); rebuild with default features"
    )
}

#[cfg(not(feature = "app"))]
fn bench_app(_args: AppBenchArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "this terrasweep was built without the app (the `app` feature); rebuild with default features"
    )
}

fn export(args: ExportArgs) -> anyhow::Result<()> {
    use anyhow::Context;
    let text = crate::io::read_text(&args.trajectory)
        .with_context(|| format!("cannot read {}", args.trajectory.display()))?;
    let trajectory = crate::trajectory::Trajectory::from_csv(&text).with_context(|| {
        format!(
            "{} is not a terrasweep trajectory",
            args.trajectory.display()
        )
    })?;
    for path in crate::export::export(&trajectory, args.format, &args.out)? {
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

#[cfg(test)]
mod tests {
    use std::path::Path;

    #[test]
    fn an_error_line_names_each_cause_once() {
        let missing = crate::terrain::read_dem(Path::new("/nonexistent/dem.tif")).unwrap_err();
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
