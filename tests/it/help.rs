//! Help that cannot drift (issue 36): every subcommand's `--help` is snapshotted under
//! `tests/snapshots/help/`, every flag a command line of README.md uses is one its command's
//! help names, and every such line parses (flags and values) as the command line reads it. `TERRASWEEP_UPDATE_SNAPSHOTS=1 cargo test --test it help::` writes the
//! snapshots anew after a deliberate change (review the diff).

use crate::common::terrasweep;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn snapshot_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/help")
}

/// The help text of `path` (the subcommands, from the top).
fn help_of(path: &[String]) -> String {
    let mut args: Vec<&str> = path.iter().map(String::as_str).collect();
    args.push("--help");
    let out = terrasweep(&args);
    assert!(
        out.status.success(),
        "terrasweep {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The subcommands a help text lists under "Commands:" (clap's `help` left out).
fn subcommands_in(help: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut inside = false;
    for line in help.lines() {
        if line.trim_end() == "Commands:" {
            inside = true;
            continue;
        }
        if inside {
            if !line.starts_with("  ") {
                break;
            }
            // Only the names at the first indent: continuation lines are indented further.
            let trimmed = line.trim_start();
            if line.len() - trimmed.len() != 2 {
                continue;
            }
            if let Some(name) = trimmed.split_whitespace().next()
                && name != "help"
            {
                out.push(name.to_string());
            }
        }
    }
    out
}

/// Every command path and its help, from the top down.
fn every_help() -> BTreeMap<Vec<String>, String> {
    let mut all = BTreeMap::new();
    let mut todo = vec![Vec::<String>::new()];
    while let Some(path) = todo.pop() {
        let help = help_of(&path);
        for sub in subcommands_in(&help) {
            let mut next = path.clone();
            next.push(sub);
            todo.push(next);
        }
        all.insert(path, help);
    }
    all
}

fn snapshot_name(path: &[String]) -> String {
    if path.is_empty() {
        "terrasweep.txt".into()
    } else {
        format!("terrasweep-{}.txt", path.join("-"))
    }
}

#[test]
fn every_commands_help_is_its_snapshot() {
    // The rule: a help text changes only with its snapshot, and every snapshot is a command's.
    let dir = snapshot_dir();
    let all = every_help();
    assert!(all.len() > 12, "{} commands", all.len());
    let update = std::env::var_os("TERRASWEEP_UPDATE_SNAPSHOTS").is_some();
    if update {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
    }
    let mut stale = Vec::new();
    for (path, help) in &all {
        let file = dir.join(snapshot_name(path));
        if update {
            std::fs::write(&file, help).unwrap();
            continue;
        }
        match std::fs::read_to_string(&file) {
            Ok(saved) if &saved == help => {}
            Ok(_) => stale.push(format!("{} differs", file.display())),
            Err(_) => stale.push(format!("{} is missing", file.display())),
        }
    }
    let known: Vec<String> = all.keys().map(|p| snapshot_name(p)).collect();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if !known.contains(&name) {
            stale.push(format!("{name} is no command's help"));
        }
    }
    assert!(
        stale.is_empty(),
        "help changed without its snapshot (TERRASWEEP_UPDATE_SNAPSHOTS=1 writes them): {stale:#?}"
    );
}

/// README's command lines (in code blocks, continuations joined, comments cut): the words
/// after `terrasweep` or `bash scripts/run`.
fn readme_command_lines() -> Vec<Vec<String>> {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let mut lines = Vec::new();
    let mut in_code = false;
    let mut pending = String::new();
    for line in readme.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            pending.clear();
            continue;
        }
        if !in_code {
            continue;
        }
        let code = line.split(" #").next().unwrap_or("").trim_end();
        if let Some(head) = code.strip_suffix('\\') {
            pending.push_str(head);
            pending.push(' ');
            continue;
        }
        pending.push_str(code);
        let whole = std::mem::take(&mut pending);
        let words: Vec<String> = whole.split_whitespace().map(str::to_string).collect();
        let rest = match words.as_slice() {
            [first, rest @ ..] if first == "terrasweep" => rest.to_vec(),
            [bash, run, rest @ ..] if bash == "bash" && run == "scripts/run" => rest.to_vec(),
            _ => continue,
        };
        lines.push(rest);
    }
    lines
}

#[test]
fn every_flag_a_readme_command_uses_is_one_its_command_names() {
    // The rule: each `--flag` on a README command line appears in that command's `--help`.
    let all = every_help();
    let lines = readme_command_lines();
    assert!(lines.len() > 30, "{} README command lines", lines.len());
    let mut unknown = Vec::new();
    for words in &lines {
        // The longest run of leading words that is a command path.
        let mut path: Vec<String> = Vec::new();
        for w in words {
            let mut next = path.clone();
            next.push(w.clone());
            if all.contains_key(&next) {
                path = next;
            } else {
                break;
            }
        }
        let help = &all[&path];
        for w in words.iter().filter(|w| w.starts_with("--")) {
            let flag = w.split('=').next().unwrap();
            let named = help.match_indices(flag).any(|(at, _)| {
                let after = help[at + flag.len()..].chars().next();
                matches!(after, Some(' ' | ',' | '\n' | '=' | '[' | '<') | None)
            });
            if !named {
                unknown.push(format!("terrasweep {}: {flag}", words.join(" ")));
            }
        }
    }
    assert!(
        unknown.is_empty(),
        "README uses flags its commands do not name: {unknown:#?}"
    );
}

#[test]
fn every_readme_command_line_parses() {
    // The rule: every command line README.md shows parses as the command line reads it (its
    // flags and their values), without being run.
    use clap::Parser;
    // The parse is strict: a bad value or an unknown flag is refused.
    for bad in [
        &["simulate", "--uavs", "many"][..],
        &["eval", "--no-such-flag"],
    ] {
        let argv = std::iter::once("terrasweep").chain(bad.iter().copied());
        assert!(
            terrasweep::cli::Cli::try_parse_from(argv).is_err(),
            "{bad:?}"
        );
    }
    let mut refused = Vec::new();
    for words in readme_command_lines() {
        let argv = std::iter::once("terrasweep".to_string()).chain(words.iter().cloned());
        if let Err(e) = terrasweep::cli::Cli::try_parse_from(argv) {
            let first = e.to_string().lines().next().unwrap_or_default().to_string();
            refused.push(format!("terrasweep {}: {first}", words.join(" ")));
        }
    }
    assert!(
        refused.is_empty(),
        "README command lines that do not parse: {refused:#?}"
    );
}

/// Why a README command line is not run by [`the_readmes_quick_command_lines_run`] (None: it
/// is run): each is run elsewhere, or needs what a test cannot hold for it.
fn not_run_because(words: &[String]) -> Option<&'static str> {
    let has = |flag: &str| words.iter().any(|w| w == flag);
    let first = words.first().map(String::as_str).unwrap_or("");
    let second = words.get(1).map(String::as_str).unwrap_or("");
    match first {
        "" => Some("the app's window (tests/it/app.rs runs one under Xvfb)"),
        "app" if !has("offscreen") => Some("a window (tests/it/app.rs runs one under Xvfb)"),
        "bench" => Some("a measurement (results/measured), not a check"),
        "train" | "pretrain" => Some("a training (tests/it/learn.rs trains)"),
        "experiment" if !has("--dry-run") => Some("an experiment (tests/it/experiments.rs)"),
        "upload" => Some("a vehicle to upload to (tests/it/mavlink.rs flies one)"),
        "terrain" if second == "info" && words.iter().any(|w| w == "some_dem.tif") => {
            Some("a placeholder DEM's name")
        }
        _ if has("--train") => Some("a training (tests/it/app.rs trains in the app)"),
        _ if has("--realtime") || has("--mavlink") => {
            Some("real time over MAVLink (tests/it/mavlink.rs)")
        }
        _ if words
            .iter()
            .any(|w| w.contains("runs/fa") || w.contains("runs/exp")) =>
        {
            Some("a training's output")
        }
        _ => None,
    }
}

#[test]
fn the_readmes_quick_command_lines_run() {
    // The rule: every README command line that a test can run here runs, as written, to a
    // success, within a short budget (those that need a window, a vehicle or a training are
    // left to the tests that have them, each with its reason). Files one writes and another
    // reads (flight.csv, survey.csv) are made first: exports run last.
    let dir = crate::common::Scratch::new("readme-run");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for shared in ["scenarios", "results", "terrain", "assets"] {
        std::os::unix::fs::symlink(root.join(shared), dir.path(shared)).unwrap();
    }
    let lines = readme_command_lines();
    let (exports, others): (Vec<_>, Vec<_>) = lines
        .into_iter()
        .filter(|w| not_run_because(w).is_none())
        .partition(|w| w.first().is_some_and(|c| c == "export"));
    assert!(
        others.len() >= 10 && exports.len() >= 3,
        "{} lines to run, {} exports",
        others.len(),
        exports.len()
    );
    const BUDGET: std::time::Duration = std::time::Duration::from_secs(240);
    let mut failed = Vec::new();
    for words in others.iter().chain(&exports) {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_terrasweep"))
            .args(words)
            .current_dir(dir.path(""))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let started = std::time::Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break Some(status);
            }
            if started.elapsed() > BUDGET {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        };
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        match status {
            Some(s) if s.success() => {}
            Some(s) => failed.push(format!(
                "terrasweep {}: {s}: {}",
                words.join(" "),
                err.lines().last().unwrap_or_default()
            )),
            None => failed.push(format!(
                "terrasweep {}: still running after {} s",
                words.join(" "),
                BUDGET.as_secs()
            )),
        }
    }
    assert!(
        failed.is_empty(),
        "README command lines that fail: {failed:#?}"
    );
}
