//! `terrasweep-full` on its own: it runs the core's commands as `terrasweep` does (the same
//! output to the byte), so a user or a script may call either. Being an integration test of
//! this package, it also makes `cargo test` build the `terrasweep-full` binary that
//! `terrasweep` hands the learning and app commands to.

use std::process::{Command, Output};

fn run(binary: &str, args: &[&str]) -> Output {
    Command::new(binary)
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .output()
        .unwrap_or_else(|e| panic!("{binary} runs: {e}"))
}

#[test]
fn terrasweep_full_runs_a_core_command_as_terrasweep_does() {
    // The same command through either binary prints the same bytes and exits the same way.
    let full = env!("CARGO_BIN_EXE_terrasweep-full");
    let core = std::path::Path::new(full).with_file_name("terrasweep");
    assert!(core.is_file(), "{} is built beside it", core.display());
    let core = core.to_str().unwrap_or_default();
    for args in [
        &["simulate", "--terrain", "flat", "--uavs", "2", "--json"][..],
        &["terrain", "tiles", "--json"],
        &["simulate", "--planner", "nonsense"],
    ] {
        let (a, b) = (run(full, args), run(core, args));
        assert_eq!(a.status.code(), b.status.code(), "{args:?}");
        assert_eq!(a.stdout, b.stdout, "{args:?}");
        assert_eq!(a.stderr, b.stderr, "{args:?}");
    }
    let version = run(full, &["--version"]);
    assert!(String::from_utf8_lossy(&version.stdout).starts_with("terrasweep "));
}

/// The help of `--arg` on the command at `path` (subcommand names from the top).
fn arg_help(path: &[&str], arg: &str) -> String {
    use clap::CommandFactory;
    let mut cmd = terrasweep::cli::Cli::command();
    for name in path {
        cmd = cmd
            .find_subcommand(name)
            .unwrap_or_else(|| panic!("no subcommand {name}"))
            .clone();
    }
    let a = cmd
        .get_arguments()
        .find(|a| a.get_id() == arg)
        .unwrap_or_else(|| panic!("{path:?} has no --{arg}"));
    a.get_long_help()
        .or_else(|| a.get_help())
        .map(|h| h.to_string())
        .unwrap_or_default()
}

/// Whether `word` stands in `text` as a word of its own (not inside `map-ppo` for `ppo`).
fn names(text: &str, word: &str) -> bool {
    text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
        .any(|w| w == word)
}

#[test]
fn every_preset_and_algorithm_the_learners_parse_is_named_in_the_help() {
    // The rule: a help that lists presets or algorithms lists every one the learners parse
    // (`preset::BUILT_IN`, `Algorithm::ALL`), so help and parser cannot drift apart.
    let presets: Vec<&str> = terrasweep_learn::preset::BUILT_IN
        .iter()
        .map(|(n, _)| *n)
        .collect();
    for path in [
        &["train"][..],
        &["app"],
        &["experiment"],
        &["pretrain", "dqpn"],
        &["pretrain", "fen"],
        &["bench", "policy"],
    ] {
        let help = arg_help(path, "preset");
        for p in &presets {
            assert!(
                names(&help, p),
                "{path:?} --preset does not name {p}: {help}"
            );
        }
    }
    for path in [&["train"][..], &["app"]] {
        let help = arg_help(path, "algo");
        for a in terrasweep_learn::config::Algorithm::ALL {
            assert!(
                names(&help, a.name()),
                "{path:?} --algo does not name {}: {help}",
                a.name()
            );
        }
    }
}
