//! `terrasweep pretrain`, `train` and `bench policy`: the learners on the command line.

use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use terrasweep::cli::MissionArgs;
use terrasweep::cli::learn::{PolicyBenchArgs, PretrainCommand, TrainArgs};
use terrasweep::cli::mission::scenario_from;
use terrasweep::cli::print_json;
use terrasweep_core::scenario::Scenario;
use terrasweep_learn::config::Algorithm;
use terrasweep_learn::metrics::EpisodeRow;
use terrasweep_learn::preset::Preset;
use terrasweep_learn::train::{Round, TrainOptions, Trainer};
use terrasweep_learn::{DeviceChoice, device};

fn device_of(text: &str) -> anyhow::Result<tch::Device> {
    let choice: DeviceChoice = text.parse().map_err(anyhow::Error::msg)?;
    device(choice).map_err(anyhow::Error::msg)
}

fn algorithm_of(text: &str) -> anyhow::Result<Algorithm> {
    text.parse().map_err(anyhow::Error::msg)
}

/// The preset asked for and the algorithm to train on it: `--algo`, else the preset's own
/// (`best`'s for `best`). `train` and `app --train` both choose so.
/// The algorithm and preset a training trains: those asked for (`best` without a preset); a
/// resumed run (`resume_from`) asked for neither goes on with its own, as its run.json
/// says (so `--resume` needs no more than the folder).
pub fn algorithm_and_preset_to_train(
    algo: Option<&str>,
    preset: Option<&str>,
    resume_from: Option<&Path>,
) -> anyhow::Result<(Algorithm, Preset)> {
    if let (None, None, Some(out)) = (algo, preset, resume_from)
        && let Some(started) = terrasweep_learn::train::started_with(out)?
    {
        return Ok(started);
    }
    algorithm_and_preset(algo, preset.unwrap_or("best"))
}

pub fn algorithm_and_preset(
    algo: Option<&str>,
    preset: &str,
) -> anyhow::Result<(Algorithm, Preset)> {
    let loaded = Preset::named(preset)?;
    let algorithm = match algo {
        Some(name) => algorithm_of(name)?,
        None => terrasweep_learn::preset::default_algorithm(preset, &loaded),
    };
    Ok((algorithm, loaded))
}

fn say(json: bool) -> impl FnMut(&str) {
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    move |m: &str| {
        if !json || terminal {
            eprintln!("{m}");
        }
    }
}

pub fn pretrain(command: PretrainCommand) -> anyhow::Result<()> {
    let (kind, args) = match command {
        PretrainCommand::Dqpn(a) => ("dqpn", a),
        PretrainCommand::Fen(a) => ("fen", a),
    };
    let preset = Preset::named(&args.preset)?;
    let device = device_of(&args.device)?;
    let scenario = preset.apply(&Scenario::default())?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("pretrain-{kind}")));
    // One writer per folder, from before anything in it is read or written.
    let _lock = terrasweep_core::lock::FolderLock::acquire(&out)?;
    let mut progress = quiet_progress(args.json);
    if kind == "dqpn" {
        let r = terrasweep_learn::pretrain::pretrain_dqpn(
            &preset,
            &scenario,
            args.seed,
            device,
            &out,
            &mut progress,
        )?;
        if args.json {
            return print_json(&r);
        }
        println!("DQPN written to {}", out.join("dqpn.json").display());
        println!(
            "  held-out task spaces {:?}: MAE {:.4}, max error {:.4} ({} samples)",
            preset.held_out_tiles, r.mae, r.max_error, r.held_out_samples
        );
        println!(
            "  training: MAE {:.4} over {} samples, {} epochs, {:.0} s",
            r.train_mae, r.train_samples, r.epochs, r.wall_s
        );
        println!(
            "  time per prediction {:.2} us, per exact evaluation {:.2} us",
            r.predict_us, r.exact_us
        );
    } else {
        let (_, r) = terrasweep_learn::pretrain::pretrain_fen(
            &preset,
            &scenario,
            args.seed,
            device,
            &out,
            &mut progress,
        )?;
        if args.json {
            return print_json(&r);
        }
        println!("FEN written to {}", out.join("fen.safetensors").display());
        println!(
            "  held-out flights: task space accuracy {:.3}, position cell accuracy {:.3} \
             ({} samples)",
            r.task_accuracy, r.cell_accuracy, r.held_out_samples
        );
        println!(
            "  training: {:.3} and {:.3} over {} samples, {} epochs, {:.0} s",
            r.train_task_accuracy, r.train_cell_accuracy, r.train_samples, r.epochs, r.wall_s
        );
        let cost: Vec<String> = r
            .cost_us_by_points
            .iter()
            .map(|(p, us)| format!("{p}: {us:.1} us"))
            .collect();
        println!("  forward pass for 4 UAVs by points: {}", cost.join(", "));
    }
    Ok(())
}

/// Messages on a terminal, one line per epoch at most every second.
fn quiet_progress(json: bool) -> impl FnMut(&str) {
    let mut say = say(json);
    let mut last = Instant::now() - std::time::Duration::from_secs(10);
    move |m: &str| {
        if last.elapsed().as_secs_f64() >= 1.0 || !m.contains("epoch") {
            say(m);
            last = Instant::now();
        }
    }
}

/// Ctrl-C presses seen; the first asks for a clean stop, the second quits at once.
static INTERRUPTS: AtomicUsize = AtomicUsize::new(0);

fn catch_interrupts() {
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTS.fetch_add(1, Ordering::SeqCst) >= 1 {
            eprintln!("\nquitting without a new checkpoint; the last one is kept");
            std::process::exit(130);
        }
        eprintln!("\nstopping after this episode to write a checkpoint (Ctrl-C again to quit now)");
    });
}

pub fn train(args: TrainArgs) -> anyhow::Result<()> {
    let (algorithm, preset) = algorithm_and_preset_to_train(
        args.algo.as_deref(),
        args.preset.as_deref(),
        args.resume.then_some(args.out.as_path()),
    )?;
    let episodes = args.episodes.unwrap_or(preset.episodes);
    anyhow::ensure!(episodes >= 1, "--episodes must be at least 1");
    // A round flies one episode in every environment: say so where that trains more.
    let envs = preset.envs.max(1) as u64;
    if !episodes.is_multiple_of(envs) {
        eprintln!(
            "note: {} trains in rounds of {envs} episodes (one per environment): {episodes} \
             episodes round up to {}",
            preset.name,
            episodes.div_ceil(envs) * envs
        );
    }
    let device = device_of(&args.device)?;
    let (scenario, _) = scenario_from(&MissionArgs::of_scenario(args.scenario.clone()), |_| {})?;
    let options = TrainOptions {
        algorithm,
        preset,
        scenario,
        episodes,
        out: args.out.clone(),
        seed: args.seed,
        resume: args.resume,
        device,
    };
    let mut trainer = Trainer::new(options, &mut say(false))?;
    if trainer.is_finished() {
        println!(
            "{} has finished its {} episodes already",
            args.out.display(),
            trainer.episode()
        );
        return Ok(());
    }
    catch_interrupts();
    let bar = terrasweep::cli::progress(episodes, "training");
    bar.set_position(trainer.episode());
    let mut recent: Vec<EpisodeRow> = Vec::new();
    while !trainer.is_finished() && INTERRUPTS.load(Ordering::SeqCst) == 0 {
        let Round::Finished(rows) = trainer.train_round(&mut |_| Vec::new())? else {
            continue;
        };
        for row in rows {
            recent.push(row);
            if recent.len() > 20 {
                recent.remove(0);
            }
        }
        let n = recent.len().max(1) as f64;
        bar.set_position(trainer.episode());
        bar.set_message(format!(
            "training  reward {:.0}  coverage {:.3}",
            recent.iter().map(|r| r.reward).sum::<f64>() / n,
            recent.iter().map(|r| r.coverage).sum::<f64>() / n
        ));
    }
    // Interrupted: the finished run's checkpoint came with its last round.
    if !trainer.is_finished() {
        trainer.checkpoint()?;
    }
    bar.finish_and_clear();
    let n = recent.len().max(1) as f64;
    println!(
        "{} episodes of {algorithm} in {:.0} s; the last {}: reward {:.1}, coverage {:.3}",
        trainer.episode(),
        trainer.wall_s(),
        recent.len(),
        recent.iter().map(|r| r.reward).sum::<f64>() / n,
        recent.iter().map(|r| r.coverage).sum::<f64>() / n,
    );
    println!(
        "checkpoint and policy in {} (metrics.csv, policy.safetensors)",
        trainer.out().display()
    );
    if INTERRUPTS.load(Ordering::SeqCst) > 0 {
        println!("interrupted: continue with --resume");
    }
    Ok(())
}

#[derive(Debug, Serialize)]
struct PolicyBench {
    algorithm: Algorithm,
    uavs: usize,
    /// One decision step for all UAVs: observations, FEN, actors.
    inference_ms: f64,
    updates_per_s: f64,
    threads: i32,
    preset: String,
}

pub fn bench_policy(args: PolicyBenchArgs) -> anyhow::Result<()> {
    let algorithm = algorithm_of(&args.algo)?;
    anyhow::ensure!(
        (1..=terrasweep_core::scenario::MAX_UAVS).contains(&args.uavs),
        "--uavs {} is out of range: allowed 1 to {}",
        args.uavs,
        terrasweep_core::scenario::MAX_UAVS
    );
    let preset = Preset::named(&args.preset)?;
    let device = device_of("cpu")?;
    let mut scenario = preset.apply(&Scenario::default())?;
    scenario.fleet.uavs = args.uavs;
    let r = terrasweep_learn::bench::policy(algorithm, &preset, scenario, device)?;
    let report = PolicyBench {
        algorithm,
        uavs: args.uavs,
        inference_ms: r.inference_ms,
        updates_per_s: r.updates_per_s,
        threads: tch::get_num_threads(),
        preset: preset.name.clone(),
    };
    if args.json {
        return print_json(&report);
    }
    println!(
        "{algorithm}, {} UAVs, preset {}, {} libtorch thread(s)",
        args.uavs, report.preset, report.threads
    );
    println!(
        "  inference  {:.4} ms per decision step (all UAVs, FEN included)",
        report.inference_ms
    );
    println!("  updates    {:.0} per second", report.updates_per_s);
    Ok(())
}
