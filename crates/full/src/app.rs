//! `terrasweep app` and `terrasweep bench app`: the desktop app, on the command line's mission.

use terrasweep::cli::mission::{load_mission, scenario_from};
use terrasweep::cli::{
    AppArgs, AppBenchArgs, AppSurveyArgs, AppTrainArgs, HeatmapArg, MissionArgs, RenderArg,
    ViewArg, print_json,
};
use terrasweep_app::worker::training::TrainingRequest;
use terrasweep_app::{AppOptions, RenderMode};
use terrasweep_core::planner::{PilotChoice, PlannerKind};
use terrasweep_core::scenario::Scenario;
use terrasweep_learn::preset::Preset;
use terrasweep_learn::train::run_folder;

fn render_mode(r: RenderArg) -> RenderMode {
    match r {
        RenderArg::Window => RenderMode::Window,
        RenderArg::Offscreen => RenderMode::Offscreen,
    }
}

/// The training to start with the app, if `--train`.
fn training_request(
    args: &AppTrainArgs,
    scenario: &Scenario,
) -> anyhow::Result<Option<TrainingRequest>> {
    anyhow::ensure!(
        (0.0..=10.0).contains(&args.frame_period),
        "--frame-period {} is out of range: allowed 0 to 10 seconds",
        args.frame_period
    );
    if !args.train {
        return Ok(None);
    }
    let scenario = match &args.train_scenario {
        Some(path) => {
            let missions = MissionArgs::of_scenario(Some(path.clone()));
            scenario_from(&missions, |_| {})?.0
        }
        None => scenario.clone(),
    };
    // Without --train-out, a new folder under runs/training for each run (or the latest one
    // there to resume), said before the app opens.
    // The same defaults as `train`: the preset's own algorithm, `best`'s for `best`.
    let out = run_folder(args.train_out.as_deref(), args.resume)?;
    let (algorithm, preset) = crate::learn::algorithm_and_preset_to_train(
        args.algo.as_deref(),
        args.preset.as_deref(),
        args.resume.then_some(out.as_path()),
    )?;
    // The worker loads its preset by name: a resumed run's own must still be what its name
    // (and its task spaces) give.
    let (preset_name, tiles) = match &args.preset {
        Some(name) => (name.clone(), args.train_tiles.clone()),
        None if !args.resume || args.algo.is_some() => {
            ("best".to_string(), args.train_tiles.clone())
        }
        None => {
            let named = Preset::named(&preset.name).ok();
            let tiles = args.train_tiles.clone().or_else(|| {
                (named.as_ref()?.train_tiles != preset.train_tiles)
                    .then(|| preset.train_tiles.clone())
            });
            let given = match (&named, &tiles) {
                (Some(n), Some(t)) => n.clone().with_train_tiles(t.clone()).ok(),
                (n, None) => n.clone(),
                (None, Some(_)) => None,
            };
            anyhow::ensure!(
                given.as_ref() == Some(&preset),
                "--resume: {} was started with a preset {:?} that `--preset {}` no longer \
                 gives (a preset file, or one changed since): name it with --preset",
                out.display(),
                preset.name,
                preset.name
            );
            (preset.name.clone(), tiles)
        }
    };
    if args.train_out.is_none() {
        println!("training in {}", out.display());
    }
    Ok(Some(TrainingRequest {
        algorithm,
        preset: preset_name,
        tiles,
        seed: args.train_seed,
        out: Some(out),
        resume: args.resume,
        episodes: args.episodes,
        scenario,
    }))
}

pub fn app(args: AppArgs) -> anyhow::Result<()> {
    let render = render_mode(args.render);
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
    anyhow::ensure!(
        args.survey.heatmap == HeatmapArg::Coverage || args.survey.gsd_cm.is_some(),
        "--heatmap {}: that heatmap is a survey's; fly one with --gsd-cm CM --front-overlap F \
         --side-overlap S (or plan one in the Mission panel)",
        match args.survey.heatmap {
            HeatmapArg::Photos => "photos",
            _ => "gsd",
        }
    );
    let planner = crate::pilot_of(&args.planner)?;
    // A survey flies over its own task space (the area grown by a footprint and a half).
    let survey = survey_start(&args.mission, &args.survey)?;
    let mission = match &survey {
        Some(s) => s.mission.clone(),
        None => load_mission(&args.mission, |_| {})?,
    };
    if args.record.is_some() {
        terrasweep_app::capture::check_ffmpeg()?;
    }
    let train = training_request(&args.train, &mission.scenario)?;
    anyhow::ensure!(
        args.stats_every.is_finite() && args.stats_every > 0.0,
        "--stats-every {} must be a positive number of seconds",
        args.stats_every
    );
    if let Some(q) = args.quit_after {
        anyhow::ensure!(
            q.is_finite() && q > 0.0,
            "--quit-after {q} must be a positive number of seconds"
        );
    }
    let session = terrasweep_app::script::Session {
        script: match &args.script {
            Some(path) => terrasweep_app::script::Script::load(path)?.step,
            None => Vec::new(),
        },
        stats: args.stats.clone(),
        stats_every_s: args.stats_every,
        quit_after_s: args.quit_after,
        quit_when_trained: args.train.quit_when_trained,
        pilot_of: Some(|name| crate::pilot_of(&name.parse().map_err(anyhow::Error::msg)?)),
    };
    terrasweep_app::run(AppOptions {
        mission,
        planner,
        render,
        size: bevy::math::UVec2::new(args.size.0, args.size.1),
        frames: args.frames,
        out: args.out,
        record: args.record,
        speed: args.speed,
        start_at_s,
        view: view_mode(args.view),
        training_frame_period_s: args.train.frame_period,
        train,
        session,
        mavlink: args
            .link
            .mavlink
            .clone()
            .map(|a| (a, args.link.mavlink_sysid_base)),
        mavlink_in: args.mavlink_in.clone(),
        survey,
        heatmap: heatmap(args.survey.heatmap),
        heatmap_planned: args.survey.heatmap_planned,
    })?;
    Ok(())
}

/// The survey `--gsd-cm` asks for, planned over the mission's area (as `terrasweep survey`
/// plans it: the camera from `--camera` or the scenario's [camera]).
fn survey_start(
    mission: &MissionArgs,
    args: &AppSurveyArgs,
) -> anyhow::Result<Option<terrasweep_app::mission::SurveyStart>> {
    let Some(gsd_cm) = args.gsd_cm else {
        return Ok(None);
    };
    let (scenario, base_dir) = scenario_from(mission, |_| {})?;
    let camera = terrasweep_core::survey::camera::Camera::chosen(
        args.camera.as_deref(),
        scenario.camera.as_ref(),
    )?;
    let start = terrasweep_app::mission::SurveyStart::plan(
        scenario,
        &base_dir,
        camera,
        gsd_cm,
        args.front_overlap.unwrap_or(0.8),
        args.side_overlap.unwrap_or(0.7),
    )?;
    Ok(Some(start))
}

fn heatmap(h: HeatmapArg) -> terrasweep_app::scene::HeatmapView {
    match h {
        HeatmapArg::Coverage => terrasweep_app::scene::HeatmapView::Coverage,
        HeatmapArg::Photos => terrasweep_app::scene::HeatmapView::Photos,
        HeatmapArg::Gsd => terrasweep_app::scene::HeatmapView::Gsd,
    }
}

fn view_mode(view: ViewArg) -> terrasweep_app::camera::ViewMode {
    match view {
        ViewArg::ThreeD => terrasweep_app::camera::ViewMode::Perspective,
        ViewArg::Top => terrasweep_app::camera::ViewMode::TopDown,
    }
}

/// Runs the app for a number of frames (the mission started 100 s in, so the fleet is spread
/// out and the heatmap filling) and reports what it measured.
pub fn bench_app(args: AppBenchArgs) -> anyhow::Result<()> {
    let mission = load_mission(&args.mission, |s| s.fleet.uavs = args.uavs)?;
    let (default_scenario, _) = scenario_from(&MissionArgs::of_scenario(None), |_| {})?;
    let train = training_request(&args.train, &default_scenario)?;
    let report = terrasweep_app::run(AppOptions {
        mission,
        planner: PilotChoice::Planner(PlannerKind::Lawnmower),
        render: render_mode(args.render),
        size: bevy::math::UVec2::new(args.size.0, args.size.1),
        frames: Some(args.frames.max(2)),
        out: args.out.clone(),
        record: None,
        speed: args.speed,
        start_at_s: 100.0,
        view: view_mode(args.view),
        training_frame_period_s: args.train.frame_period,
        train,
        session: Default::default(),
        mavlink: None,
        mavlink_in: None,
        survey: None,
        heatmap: terrasweep_app::scene::HeatmapView::Coverage,
        heatmap_planned: false,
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

#[cfg(test)]
mod tests {
    use clap::Parser as _;
    use terrasweep::cli::{Cli, Command};

    #[test]
    fn app_train_without_algo_and_preset_trains_what_train_trains() {
        // The rule: `app --train` alone and `train` alone train one design, `best`'s.
        let Some(Command::App(app)) = Cli::try_parse_from(["terrasweep", "app", "--train"])
            .unwrap()
            .command
        else {
            panic!("not the app")
        };
        let Some(Command::Train(train)) =
            Cli::try_parse_from(["terrasweep", "train", "--out", "x"])
                .unwrap()
                .command
        else {
            panic!("not train")
        };
        let from_app = crate::learn::algorithm_and_preset_to_train(
            app.train.algo.as_deref(),
            app.train.preset.as_deref(),
            None,
        )
        .unwrap();
        let from_train = crate::learn::algorithm_and_preset_to_train(
            train.algo.as_deref(),
            train.preset.as_deref(),
            None,
        )
        .unwrap();
        assert_eq!(from_app.0, from_train.0);
        assert_eq!(from_app.1.name, from_train.1.name);
        assert_eq!(from_app.0, terrasweep_learn::preset::best_algorithm());
        assert_eq!(from_app.1.name, terrasweep_learn::preset::BEST);
        // Asked for, the app trains what it is told.
        let Some(Command::App(app)) = Cli::try_parse_from([
            "terrasweep",
            "app",
            "--train",
            "--algo",
            "matd3",
            "--preset",
            "quick",
        ])
        .unwrap()
        .command
        else {
            panic!("not the app")
        };
        let (algorithm, preset) = crate::learn::algorithm_and_preset_to_train(
            app.train.algo.as_deref(),
            app.train.preset.as_deref(),
            None,
        )
        .unwrap();
        assert_eq!(algorithm.name(), "matd3");
        assert_eq!(preset.name, "quick");
    }

    #[test]
    fn issue_36_a_resume_that_names_no_preset_goes_on_with_the_runs_own() {
        // README: `app --train --preset quick --train-out runs/live`, then `app --train
        // --train-out runs/live --resume` (no preset): the app resumed with `best`'s MADDPG
        // and stopped on the checkpoint's algorithm. `train --out DIR --resume` the same.
        let dir = std::env::temp_dir().join(format!("terrasweep-resume-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let quick = terrasweep_learn::preset::Preset::named("quick").unwrap();
        let run = serde_json::json!({ "algorithm": "fa-eimarl", "seed": 0, "preset": quick });
        std::fs::write(dir.join("run.json"), run.to_string()).unwrap();
        let folder = dir.to_str().unwrap();
        let parse = |words: &[&str]| -> super::AppTrainArgs {
            let argv = ["terrasweep", "app", "--train", "--train-out", folder];
            match Cli::try_parse_from(argv.iter().chain(words))
                .unwrap()
                .command
            {
                Some(Command::App(app)) => app.train,
                _ => panic!("not the app"),
            }
        };
        let scenario = terrasweep_core::scenario::Scenario::default();
        let resumed = super::training_request(&parse(&["--resume"]), &scenario)
            .unwrap()
            .unwrap();
        assert_eq!(
            (resumed.algorithm.name(), resumed.preset.as_str()),
            ("fa-eimarl", "quick")
        );
        assert_eq!(resumed.tiles, None);
        // Named, the preset and algorithm are what they say, resumed or not.
        let named =
            super::training_request(&parse(&["--resume", "--preset", "map-ppo"]), &scenario)
                .unwrap()
                .unwrap();
        assert_eq!(
            (named.algorithm.name(), named.preset.as_str()),
            ("map-ppo", "map-ppo")
        );
        let fresh = super::training_request(&parse(&[]), &scenario)
            .unwrap()
            .unwrap();
        assert_eq!(fresh.preset, "best");
        let Some(Command::Train(train)) =
            Cli::try_parse_from(["terrasweep", "train", "--out", folder, "--resume"])
                .unwrap()
                .command
        else {
            panic!("not train")
        };
        let (algorithm, preset) = crate::learn::algorithm_and_preset_to_train(
            train.algo.as_deref(),
            train.preset.as_deref(),
            Some(dir.as_path()),
        )
        .unwrap();
        assert_eq!((algorithm.name(), preset), ("fa-eimarl", quick));
        // A run description that is not one says so.
        std::fs::write(dir.join("run.json"), "{}").unwrap();
        let err = super::training_request(&parse(&["--resume"]), &scenario).unwrap_err();
        assert!(
            format!("{err:#}").contains("not a training's run description"),
            "{err:#}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
