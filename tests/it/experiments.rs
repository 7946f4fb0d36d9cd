//! `terrasweep experiment` with a preset small enough to train in seconds: a plan trained and
//! collected, complete runs reused, unfinished ones resumed only when asked, the baselines'
//! policies flown like FA-EIMARL's, and clear errors.

use crate::common::{Scratch, terrasweep, terrasweep_fails, terrasweep_json};

const TINY: &str = "tests/data/tiny-preset.toml";

fn ok(args: &[&str]) -> String {
    let out = terrasweep(args);
    assert!(
        out.status.success(),
        "terrasweep {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn an_experiment_trains_every_algorithm_builds_its_products_and_reuses_complete_runs() {
    let scratch = Scratch::new("experiment");
    let out = scratch.0.to_str().unwrap();
    let args = [
        "experiment",
        "table3",
        "--preset",
        TINY,
        "--episodes",
        "2",
        "--out",
        out,
        "--jobs",
        "2",
    ];
    let first = ok(&args);
    assert!(first.contains("5 still to train"), "{first}");
    assert!(first.contains("estimated training time"), "{first}");
    for ext in ["csv", "md", "png"] {
        assert!(
            scratch.path(&format!("table3.{ext}")).is_file(),
            "table3.{ext}"
        );
    }
    let md = std::fs::read_to_string(scratch.path("table3.md")).unwrap();
    for label in [
        "FA-EIMARL",
        "MATD3",
        "MADDPG",
        "MASAC",
        "MAPPO",
        "lawnmower",
        "bound",
    ] {
        assert!(
            md.contains(&format!("| {label}")),
            "{label} missing from\n{md}"
        );
    }
    assert!(
        md.contains("| 1236 |") && md.contains("> 2000"),
        "the paper's column: {md}"
    );
    assert!(md.contains("Budget: every run trains 2 episodes"), "{md}");
    let csv = std::fs::read_to_string(scratch.path("table3.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 5 + 2, "{csv}");

    // The product records what it was made from, and `experiment check` holds it to today's
    // preset and terrain: a changed fingerprint or a missing record fails, naming it.
    let checked = ok(&["experiment", "check", out]);
    assert!(checked.contains("all 1 products match"), "{checked}");
    let record = scratch.path("table3.made-from.json");
    let text = std::fs::read_to_string(&record).unwrap();
    let mut made: serde_json::Value = serde_json::from_str(&text).unwrap();
    made["terrain"]["fuji:8"] = serde_json::json!("0000000000000000");
    std::fs::write(&record, made.to_string()).unwrap();
    let err = terrasweep_fails(&["experiment", "check", out]);
    assert!(
        err.contains("fuji:8 changed") && err.contains("1 of the 1"),
        "{err}"
    );
    std::fs::remove_file(&record).unwrap();
    let err = terrasweep_fails(&["experiment", "check", out]);
    assert!(err.contains("no table3.made-from.json"), "{err}");
    std::fs::write(&record, text).unwrap();
    let metrics = scratch.path("runs/mappo/seed-0/metrics.csv");
    let before = std::fs::read_to_string(&metrics).unwrap();

    // Collected for a budget its runs were not trained to, it names the one they hold (the
    // README walk's `experiment fig7 --collect runs/exp` after a bounded table3 said only
    // "no complete run").
    let err = terrasweep_fails(&[
        "experiment",
        "fig7",
        "--preset",
        TINY,
        "--collect",
        out,
        "--episodes",
        "3",
    ]);
    assert!(
        err.contains("complete for 3 episodes: its runs hold 2") && err.contains("--episodes 2"),
        "{err}"
    );

    // Again: nothing to train, the same runs, the same table (but for its date).
    let second = ok(&args);
    assert!(second.contains("0 still to train"), "{second}");
    assert_eq!(std::fs::read_to_string(&metrics).unwrap(), before);

    // Every baseline's policy flies where FA-EIMARL's does.
    for algo in ["maddpg", "masac", "mappo"] {
        let policy = scratch.path(&format!("runs/{algo}/seed-0"));
        let report = terrasweep_json(&[
            "eval",
            "--policy",
            policy.to_str().unwrap(),
            "--tiles",
            "8",
            "--episodes",
            "1",
            "--json",
        ]);
        assert_eq!(report["algorithm"], algo);
        let bench = terrasweep_json(&[
            "bench", "policy", "--algo", algo, "--preset", TINY, "--json",
        ]);
        assert!(bench["inference_ms"].as_f64().unwrap() > 0.0);
        assert!(bench["updates_per_s"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn the_committed_products_match_todays_presets_and_terrain() {
    // Every table and figure committed under results/experiments/ was made from the preset and
    // the task spaces it would be made from today (its NAME.made-from.json): a change to either
    // makes this fail until the product is made again.
    for dir in ["results/experiments/quick", "results/experiments/sweep"] {
        let checked = ok(&["experiment", "check", dir]);
        assert!(checked.contains("products match"), "{checked}");
    }
}

#[test]
fn an_unfinished_plan_resumes_from_its_checkpoints_only_when_asked() {
    let scratch = Scratch::new("experiment-resume");
    let out = scratch.0.to_str().unwrap();
    let run = scratch.path("runs/mappo/seed-0");
    ok(&[
        "train",
        "--algo",
        "mappo",
        "--preset",
        TINY,
        "--episodes",
        "1",
        "--out",
        run.to_str().unwrap(),
    ]);
    let plan = [
        "experiment",
        "table3",
        "--preset",
        TINY,
        "--episodes",
        "2",
        "--out",
        out,
        "--only",
        "mappo",
    ];
    let err = terrasweep_fails(&plan);
    assert!(err.contains("--resume") && err.contains("seed-0"), "{err}");
    let resumed = ok(&[&plan[..], &["--resume"]].concat());
    assert!(resumed.contains("resumes after episode 1"), "{resumed}");
    let rows = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(rows.lines().count(), 3, "{rows}");
}

#[test]
fn experiment_mistakes_are_one_clear_error() {
    for (args, expected) in [
        (vec!["experiment", "table9"], "expected table3"),
        (vec!["experiment", "table3", "--emit", "pbs"], "slurm only"),
        (vec!["experiment", "table3", "--seeds", "0"], "--seeds"),
        (
            vec!["experiment", "table3", "--only", "ddpg"],
            "unknown algorithm",
        ),
        (
            vec!["experiment", "table3", "--out", "a", "--collect", "b"],
            "different folders",
        ),
    ] {
        let err = terrasweep_fails(&args);
        assert!(err.contains(expected), "{args:?}: {err}");
    }
}
