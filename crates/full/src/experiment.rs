//! `terrasweep experiment NAME`: a table or figure of the paper (or all of them) trained,
//! evaluated and written, locally or as Slurm jobs.

use anyhow::{Context, bail};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use terrasweep::cli::experiment::ExperimentArgs;
use terrasweep_learn::config::Algorithm;
use terrasweep_learn::experiment::{
    self, Experiment, ExperimentOptions, Plan, Provenance, RunSpec, RunState, TrainingProgress,
    collect::Collector,
};
use terrasweep_learn::preset::Preset;
use terrasweep_learn::{DeviceChoice, device};

static INTERRUPTS: AtomicUsize = AtomicUsize::new(0);
static STOP: AtomicBool = AtomicBool::new(false);

fn minutes(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.0} s")
    } else if s >= 5400.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.0} min", (s / 60.0).ceil())
    }
}

fn product_steps(episodes: u64) -> u64 {
    (episodes / 100).max(1)
}

/// One bar over the whole plan's episodes.
struct Bar(indicatif::ProgressBar);

impl TrainingProgress for Bar {
    fn episodes(&self, _: &RunSpec, episodes: u64) {
        self.0.inc(episodes);
    }

    /// On the bar's line on a terminal; a line of its own otherwise (logs, Slurm).
    fn message(&self, text: &str) {
        if text.contains("epoch") {
            return;
        }
        if self.0.is_hidden() {
            eprintln!("{text}");
        } else {
            self.0.set_message(text.to_string());
        }
    }
}

/// `experiment check DIR`: every product in DIR still matches today's preset and terrain.
fn check(dir: Option<&PathBuf>) -> anyhow::Result<()> {
    let dir = dir.context("experiment check needs the folder of products: check DIR")?;
    let checked = experiment::made_from::check(dir)?;
    let stale: Vec<_> = checked.iter().filter(|c| !c.problems.is_empty()).collect();
    for c in &stale {
        for p in &c.problems {
            eprintln!("{}: {p}", c.product.display());
        }
    }
    if !stale.is_empty() {
        bail!(
            "{} of the {} products in {} no longer match today's preset or terrain",
            stale.len(),
            checked.len(),
            dir.display()
        );
    }
    println!(
        "{}: all {} products match today's preset and terrain",
        dir.display(),
        checked.len()
    );
    Ok(())
}

pub fn experiment(args: ExperimentArgs) -> anyhow::Result<()> {
    if args.name == "check" {
        return check(args.check_dir.as_ref());
    }
    if let Some(dir) = &args.check_dir {
        bail!(
            "experiment {}: unexpected argument {} (a folder goes after `check`, or to --out \
             and --collect)",
            args.name,
            dir.display()
        );
    }
    let name: Experiment = args.name.parse().map_err(anyhow::Error::msg)?;
    let preset = Preset::named(&args.preset)?;
    anyhow::ensure!(args.seeds >= 1, "--seeds must be at least 1");
    let episodes = args.episodes.unwrap_or(preset.episodes);
    anyhow::ensure!(episodes >= 1, "--episodes must be at least 1");
    let (emit, emit_dir) = match &args.emit {
        None => (None, None),
        Some(v) => {
            if v[0] != "slurm" {
                bail!("--emit {}: the plan can be emitted for slurm only", v[0]);
            }
            (Some("slurm"), v.get(1).map(PathBuf::from))
        }
    };
    let collect_dir = args.collect.clone().flatten();
    let dirs: Vec<&PathBuf> = [args.out.as_ref(), emit_dir.as_ref(), collect_dir.as_ref()]
        .into_iter()
        .flatten()
        .collect();
    if dirs.windows(2).any(|w| w[0] != w[1]) {
        bail!("--out, --emit and --collect name different folders");
    }
    let out = dirs
        .first()
        .map(|d| d.to_path_buf())
        .unwrap_or_else(|| PathBuf::from("runs").join("experiments").join(&preset.name));
    if emit.is_some() && args.collect.is_some() {
        bail!("--emit writes the jobs that collect later: use one of --emit and --collect");
    }
    let only = match &args.only {
        None => None,
        Some(names) => Some(
            names
                .iter()
                .map(|n| n.parse::<Algorithm>().map_err(anyhow::Error::msg))
                .collect::<anyhow::Result<Vec<_>>>()?,
        ),
    };
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!(jobs >= 1, "--jobs must be at least 1");
    let device_choice: DeviceChoice = args.device.parse().map_err(anyhow::Error::msg)?;
    let options = ExperimentOptions {
        preset_arg: args.preset.clone(),
        preset,
        out,
        seeds: args.seeds,
        only,
        episodes,
        resume: args.resume,
        jobs,
        // The device is the jobs' business when the plan runs elsewhere.
        device: if emit.is_some() {
            tch::Device::Cpu
        } else {
            device(device_choice).map_err(anyhow::Error::msg)?
        },
        device_arg: args.device.clone(),
    };
    // One writer per folder: the plan's folder is held from before its runs are read until
    // the products are written (each run's folder is held by its trainer too). A dry run
    // writes nothing and may look at a plan that another process trains.
    let _lock = if args.dry_run && emit.is_none() && args.collect.is_none() {
        None
    } else {
        Some(terrasweep_core::lock::FolderLock::acquire(&options.out)?)
    };
    let plan = Plan::new(name, &options)?;
    let command = std::iter::once("terrasweep".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");

    if emit.is_some() {
        let mut pass_on = vec!["--seeds".to_string(), args.seeds.to_string()];
        pass_on.extend(["--episodes".into(), episodes.to_string()]);
        if let Some(only) = &args.only {
            pass_on.extend(["--only".into(), only.join(",")]);
        }
        let e = experiment::slurm::emit(&plan, &options, &pass_on)?;
        println!(
            "{} training task(s) and a collection job written to {}",
            e.tasks,
            e.dir.display()
        );
        println!("submit them with: bash {}", e.submit.display());
        return Ok(());
    }

    // One bar over the whole plan: the episodes to train, then the products (each weighed
    // as a hundredth of the training, at least one step).
    let bar = terrasweep::cli::progress(plan.products.len() as u64, "");
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "[{bar:30}] {percent}% of the plan ({elapsed} so far, {eta} to go) {msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let mut episodes = 0;
    if args.collect.is_none() {
        let pending = plan.pending(&options);
        let estimate = experiment::estimate(&pending, &options)?;
        println!(
            "experiment {name}, preset {}: {} training run(s) of {} episodes, {} still to \
             train; then {}",
            options.preset.name,
            plan.runs.len(),
            options.episodes,
            pending.len(),
            plan.products
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(", ")
        );
        for (run, state, s) in &estimate.per_run {
            let state = match state {
                RunState::New => "new".to_string(),
                RunState::Partial(e) => format!("resumes after episode {e}"),
                RunState::Complete => "complete".to_string(),
            };
            println!("  {:<34} {state:<26} about {}", run.label(), minutes(*s));
        }
        for s in &estimate.sources {
            println!("  ({s})");
        }
        println!(
            "estimated training time on this machine: {} with {} job(s) ({} of training in \
             all), plus the evaluations and the cheap products",
            minutes(estimate.wall_s(options.jobs)),
            options.jobs,
            minutes(estimate.total_s())
        );
        if args.dry_run {
            return Ok(());
        }
        episodes = pending
            .iter()
            .map(|(_, s)| match s {
                RunState::Partial(e) => options.episodes.saturating_sub(*e),
                _ => options.episodes,
            })
            .sum();
        bar.set_length(episodes + product_steps(episodes) * plan.products.len() as u64);
        let _ = ctrlc::set_handler(|| {
            if INTERRUPTS.fetch_add(1, Ordering::SeqCst) >= 1 {
                eprintln!("\nquitting without new checkpoints; the last ones are kept");
                std::process::exit(130);
            }
            STOP.store(true, Ordering::SeqCst);
            eprintln!(
                "\nstopping every run after its episode, with a checkpoint (Ctrl-C again to \
                 quit now)"
            );
        });
        let progress = Bar(bar.clone());
        experiment::train(&pending, &options, &STOP, &progress)?;
        if STOP.load(Ordering::SeqCst) {
            bar.finish_and_clear();
            println!(
                "interrupted: every run is checkpointed; continue with the same command and \
                 --resume"
            );
            return Ok(());
        }
    }
    let say = |m: &str| Bar(bar.clone()).message(m);
    let collector = Collector::new(&options, Provenance::now(command), &say)?;
    let steps = product_steps(episodes);
    let written = collector.collect(&plan.products, &|_| bar.inc(steps));
    bar.finish_and_clear();
    let written = written.context("some products could not be built")?;
    for path in written {
        println!("{}", path.display());
    }
    let missing = experiment::collect::missing(&plan, &options);
    if !missing.is_empty() {
        println!(
            "not yet complete, left out of the products: {}",
            missing.join(", ")
        );
    }
    Ok(())
}
