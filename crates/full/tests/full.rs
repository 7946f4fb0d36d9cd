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
