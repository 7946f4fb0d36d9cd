//! One writer per folder: while a training, an app's training or an experiment holds its
//! folder, a second process into it (with --resume or without) is refused at once with one
//! `error:` line naming the folder and the holder's process id, and the first ends with the
//! files it would have written alone. The first is stopped (SIGSTOP) while the second tries,
//! so the test does not depend on how fast either runs; the kill tests (`kills.rs`) show that
//! a SIGKILLed holder's folder resumes at once.

use crate::common::{Scratch, terrasweep};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const TINY: &str = "tests/data/tiny-preset.toml";
const LOCK_FILE: &str = ".terrasweep.lock";

fn train_args(run: &Path, resume: bool) -> Vec<String> {
    let mut args = vec!["train", "--preset", TINY, "--out", run.to_str().unwrap()];
    if resume {
        args.push("--resume");
    }
    args.into_iter().map(String::from).collect()
}

/// The app, offscreen, training into `run` in the background until it has trained.
fn app_args(run: &Path, resume: bool) -> Vec<String> {
    crate::common::app_training_args(run.to_str().unwrap(), TINY, resume)
}

fn experiment_args(out: &Path) -> Vec<String> {
    [
        "experiment",
        "table3",
        "--preset",
        TINY,
        "--episodes",
        "2",
        "--only",
        "fa-eimarl",
        "--jobs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]
    .into_iter()
    .map(String::from)
    .collect()
}

fn spawn(args: &[String], log: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_terrasweep"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap()
}

fn signal(child: &Child, name: &str) {
    let sent = Command::new("kill")
        .args([name, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success(), "kill {name} {}", child.id());
}

/// Waits until `child` holds `dir`: its process id is in the lock file.
fn wait_until_held(child: &mut Child, dir: &Path, log: &Path) {
    let started = Instant::now();
    let own = child.id().to_string();
    loop {
        let holder = std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap_or_default();
        if holder.trim() == own {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "the first process ended ({status}) before it held {}: {}",
                dir.display(),
                std::fs::read_to_string(log).unwrap_or_default()
            );
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "{} never held",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn wait_ok(mut child: Child, log: &Path) {
    let status = child.wait().unwrap();
    assert!(
        status.success(),
        "the first process failed: {}",
        std::fs::read_to_string(log).unwrap_or_default()
    );
}

/// Every file under `dir` but the lock and wall-clock-dependent ones, by path, with what
/// matters of its bytes: metrics.csv without its wall-clock columns, the rest whole.
fn contents(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(PathBuf, Vec<u8>)>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for path in entries {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if path.is_dir() {
                walk(root, &path, out);
                continue;
            }
            let rel = path.strip_prefix(root).unwrap().to_path_buf();
            let bytes = match name.as_str() {
                // Its process id, and the holder's own times: not the run's work.
                LOCK_FILE | "events.csv" | "run.json" | "report.json" => Vec::new(),
                // Their meta holds the wall time trained (the FEN's its timings too); the
                // policy, the weights, holds none.
                n if n.ends_with(".safetensors") && n != "policy.safetensors" => Vec::new(),
                n if n.ends_with(".md") || n.ends_with(".png") || n.ends_with(".json") => {
                    Vec::new()
                }
                "metrics.csv" | "loss.csv" => without_clock(&path).into_bytes(),
                _ => std::fs::read(&path).unwrap(),
            };
            out.push((rel, bytes));
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out
}

/// A CSV without its wall-clock columns (`wall_s`, `ei_overhead_s`).
fn without_clock(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let clock = |i: usize| matches!(header.get(i), Some(&"wall_s") | Some(&"ei_overhead_s"));
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !clock(*i))
                .map(|(_, c)| c)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The second process is refused at once: exit 1, one `error:` line naming the folder and
/// the holder's process id.
fn refused(args: &[String], dir: &Path, holder: u32) {
    let started = Instant::now();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = terrasweep(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    let line = errors[0];
    assert!(
        line.contains(&dir.display().to_string())
            && line.contains(&format!("process {holder}"))
            && line.contains("is in use"),
        "{line}"
    );
    eprintln!(
        "refused in {:.1} s: {line}",
        started.elapsed().as_secs_f64()
    );
}

/// `first` into `dir` is stopped once it holds it, `second` is refused, `first` goes on and
/// ends with what `first` alone writes into `alone`.
fn second_writer_refused(
    name: &str,
    first: fn(&Path) -> Vec<String>,
    second: fn(&Path) -> Vec<String>,
) {
    let scratch = Scratch::new(name);
    let alone = scratch.path("alone");
    let reference = spawn(&first(&alone), &scratch.path("alone.log"));
    wait_ok(reference, &scratch.path("alone.log"));

    let dir = scratch.path("shared");
    let log = scratch.path("first.log");
    let mut holder = spawn(&first(&dir), &log);
    wait_until_held(&mut holder, &dir, &log);
    signal(&holder, "-STOP");
    let before = contents(&dir);
    refused(&second(&dir), &dir, holder.id());
    same(
        &contents(&dir),
        &before,
        "the refused process changed nothing",
    );
    signal(&holder, "-CONT");
    wait_ok(holder, &log);
    same(
        &contents(&dir),
        &contents(&alone),
        "the first ends with what it writes alone",
    );
}

/// The same files with the same contents; else which differ.
fn same(got: &[(PathBuf, Vec<u8>)], want: &[(PathBuf, Vec<u8>)], what: &str) {
    let names = |c: &[(PathBuf, Vec<u8>)]| c.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(got), names(want), "{what}: the files");
    let differ: Vec<String> = got
        .iter()
        .zip(want)
        .filter(|(a, b)| a.1 != b.1)
        .map(|(a, _)| a.0.display().to_string())
        .collect();
    assert!(differ.is_empty(), "{what}: {differ:?} differ");
}

#[test]
fn issue_30_a_training_resumed_while_it_runs_is_refused_and_the_run_ends_whole() {
    // One writer per folder: `train --resume` into a folder another `train` writes is refused
    // (it was accepted and cut metrics.csv back to its checkpoint under the first), and the
    // first run's files end as a run alone writes them.
    second_writer_refused(
        "lock-train-train",
        |run| train_args(run, false),
        |run| train_args(run, true),
    );
}

#[test]
fn issue_30_an_apps_training_into_a_running_trainings_folder_is_refused() {
    // The same for the app's background training into a folder `train` writes: the app's
    // training ends at once with the refusal (the app, told to quit when trained, with it).
    second_writer_refused(
        "lock-train-app",
        |run| train_args(run, false),
        |run| app_args(run, true),
    );
}

#[test]
fn issue_30_two_apps_training_into_one_folder_the_second_is_refused() {
    second_writer_refused(
        "lock-app-app",
        |run| app_args(run, false),
        |run| app_args(run, false),
    );
}

#[test]
fn issue_30_two_experiments_into_one_folder_the_second_is_refused() {
    second_writer_refused("lock-experiments", experiment_args, experiment_args);
}

#[test]
fn issue_30_a_survey_into_a_folder_another_process_holds_is_refused_and_changes_nothing() {
    // A survey's folder is one writer's too: refused before any planning, nothing written.
    let dir = Scratch::new("lock-survey");
    let out = dir.path("survey");
    let held = terrasweep_core::lock::FolderLock::acquire(&out).unwrap();
    let before = contents(&out);
    let args: Vec<String> = [
        "survey",
        "--terrain",
        "fuji:0",
        "--area",
        "scenarios/areas/fuji-slope.geojson",
        "--camera",
        "mavic3e",
        "--gsd-cm",
        "2.5",
        "--front-overlap",
        "0.8",
        "--side-overlap",
        "0.7",
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec();
    refused(&args, &out, std::process::id());
    same(&contents(&out), &before, "the held survey folder");
    drop(held);
}
