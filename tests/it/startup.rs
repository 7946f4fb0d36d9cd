//! Start-up: the `terrasweep` binary links only the core, and hands the commands that need the
//! learners (libtorch) or the app (Bevy) to `terrasweep-full` beside it.

use crate::common::Scratch;
use std::process::{Command, Output};

fn run(binary: &std::path::Path, args: &[&str]) -> Output {
    Command::new(binary)
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the binary runs")
}

#[test]
fn the_core_binary_alone_runs_core_commands_and_names_what_the_others_need() {
    // Without terrasweep-full beside it, terrasweep runs every core command, and a learning or
    // app command fails with one error line naming what it needs and how to build it.
    let scratch = Scratch::new("startup-alone");
    let alone = scratch.path("terrasweep");
    std::fs::copy(env!("CARGO_BIN_EXE_terrasweep"), &alone).unwrap();

    let version = run(&alone, &["--version"]);
    assert!(version.status.success());
    assert!(String::from_utf8_lossy(&version.stdout).starts_with("terrasweep "));
    let flown = run(
        &alone,
        &["simulate", "--terrain", "flat", "--uavs", "2", "--json"],
    );
    assert!(
        flown.status.success(),
        "{}",
        String::from_utf8_lossy(&flown.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&flown.stdout).unwrap();
    assert_eq!(v["planner"], "lawnmower");
    // eval with a classical planner is a core command, paired with the lawnmower.
    let evaluated = run(
        &alone,
        &[
            "eval",
            "--planner",
            "hold",
            "--terrain",
            "flat",
            "--uavs",
            "2",
            "--episodes",
            "2",
            "--json",
        ],
    );
    assert!(
        evaluated.status.success(),
        "{}",
        String::from_utf8_lossy(&evaluated.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&evaluated.stdout).unwrap();
    assert_eq!(
        (v["pilot"].as_str(), v["uavs"].as_u64()),
        (Some("hold"), Some(2))
    );
    let slower = v["paired_to_lawnmower"][0]["completion_time_s"]["lo"]
        .as_f64()
        .unwrap();
    assert!(slower > 0.0, "hold is slower than the lawnmower: {v}");

    let handed_over: [&[&str]; 7] = [
        &[],
        &["app", "--render", "offscreen", "--out", "x.png"],
        &["train", "--preset", "quick", "--out", "runs/never"],
        &["experiment", "table3", "--dry-run"],
        &["simulate", "--planner", "policy:results/quick/fa-eimarl"],
        &["eval", "--planner", "policy:results/quick/fa-eimarl"],
        &["eval", "--policy", "results/quick/fa-eimarl"],
    ];
    for args in handed_over {
        let out = run(&alone, args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("error: this command needs ")
                && stderr.contains("terrasweep-full")
                && stderr.contains("cargo build --workspace"),
            "{args:?}: {stderr}"
        );
    }
    let never = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("runs/never");
    assert!(!never.exists(), "nothing was trained");
}

#[test]
fn the_core_binary_links_no_libtorch_and_no_graphics_stack() {
    // terrasweep's dynamic dependencies hold no libtorch, Vulkan or X11 library.
    let out = Command::new("ldd")
        .arg(env!("CARGO_BIN_EXE_terrasweep"))
        .output()
        .expect("ldd (libc-bin) is installed");
    assert!(out.status.success());
    let listing = String::from_utf8_lossy(&out.stdout);
    // Only the libraries' names: the load addresses beside them are random hex, and
    // "0x...fec1000" once read as "c10".
    let names: Vec<&str> = listing
        .lines()
        .filter_map(|line| line.split_whitespace().next())
        .collect();
    assert!(
        names.iter().any(|name| name.starts_with("libc.so")),
        "{listing}"
    );
    for library in ["torch", "c10", "vulkan", "libX11", "xkbcommon", "wayland"] {
        assert!(
            !names.iter().any(|name| name.contains(library)),
            "{library}: {listing}"
        );
    }
}
