//! Crashes: `terrasweep train`, and the app training in the background, killed with SIGKILL at
//! 30 seeded moments each, half of them in the middle of writing a checkpoint, and resumed
//! after each, end with what a run straight through has.

use crate::common::{Scratch, terrasweep};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const PRESET: &str = "tests/data/kill-preset.toml";
const EPISODES: usize = 8;
const KILLS: usize = 30;

/// `metrics.csv`'s rows without its two wall-clock columns, `ei_overhead_s` and `wall_s`
/// (what a resumed run may write otherwise).
fn rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap_or_default();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let clock = |i: &usize| matches!(header.get(*i), Some(&"ei_overhead_s") | Some(&"wall_s"));
    lines
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !clock(i))
                .map(|(_, c)| c)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

/// Whether `path` is a whole safetensors file: its header parses and its tensors' data ends
/// exactly where the file does (a file cut short anywhere fails one or the other).
fn whole_safetensors(path: &Path) -> Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let len = u64::from_le_bytes(
        bytes
            .get(..8)
            .ok_or("shorter than its header length")?
            .try_into()
            .map_err(|_| "header length")?,
    ) as usize;
    let header = bytes.get(8..8 + len).ok_or("cut inside its header")?;
    let header: serde_json::Value =
        serde_json::from_slice(header).map_err(|e| format!("header: {e}"))?;
    let end = header
        .as_object()
        .ok_or("header is not an object")?
        .iter()
        .filter(|(k, _)| *k != "__metadata__")
        .filter_map(|(_, v)| v["data_offsets"][1].as_u64())
        .max()
        .unwrap_or(0) as usize;
    if 8 + len + end == bytes.len() {
        Ok(())
    } else {
        Err(format!(
            "data ends at {} but the file at {}",
            8 + len + end,
            bytes.len()
        ))
    }
}

/// The checkpoint's episode, from the JSON meta it keeps as a u8 tensor.
fn checkpoint_episode(path: &Path) -> Option<u64> {
    let bytes = std::fs::read(path).ok()?;
    let len = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?) as usize;
    let header: serde_json::Value = serde_json::from_slice(bytes.get(8..8 + len)?).ok()?;
    let meta = &header.as_object()?.get("meta.json")?;
    let [start, end] = [0, 1].map(|i| meta["data_offsets"][i].as_u64().unwrap_or(0) as usize);
    let json: serde_json::Value =
        serde_json::from_slice(bytes.get(8 + len + start..8 + len + end)?).ok()?;
    json["episode"].as_u64()
}

/// A small seeded generator (SplitMix64): the kill moments are the same on every run.
struct Moments(u64);

impl Moments {
    fn next_ms(&mut self, below: u64) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) % below
    }
}

/// `terrasweep train` into `run`, from its checkpoint if `resume`.
fn train_args(run: &str, resume: bool) -> Vec<String> {
    let mut args = vec!["train", "--preset", PRESET, "--out", run];
    if resume {
        args.push("--resume");
    }
    args.into_iter().map(String::from).collect()
}

/// The app, offscreen, training into `run` in the background and quitting when it has ended.
fn app_args(run: &str, resume: bool) -> Vec<String> {
    crate::common::app_training_args(run, PRESET, resume)
}

#[test]
fn a_training_killed_thirty_times_and_resumed_ends_as_one_run_straight_through() {
    // A run killed (SIGKILL) at any moment, a checkpoint half-written included, and resumed
    // from its last checkpoint ends with the same metrics rows (but for their wall-clock
    // columns, bit for bit) and the same policy file as a run straight through; after every
    // kill metrics.csv holds episodes 1..k once each, each as the straight run wrote it, and
    // the checkpoint and the policy under their own names are whole files.
    killed_and_resumed_ends_as_straight_through("kills", train_args, 18);
}

#[test]
fn the_apps_training_killed_thirty_times_and_resumed_ends_as_one_run_straight_through() {
    // The same rule for the app's background training (the app killed with it): every resume
    // continues as the run straight through, nothing lost, nothing repeated, no file
    // half-written under its name.
    killed_and_resumed_ends_as_straight_through("app-kills", app_args, 21);
}

/// Runs `command` straight through, then killed at 30 seeded moments and resumed until each
/// run ends, checking what survives each kill.
fn killed_and_resumed_ends_as_straight_through(
    name: &str,
    command: fn(&str, bool) -> Vec<String>,
    seed: u64,
) {
    let scratch = Scratch::new(name);
    let straight = scratch.path("straight");
    let out = terrasweep(
        &command(straight.to_str().unwrap(), false)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference = rows(&straight);
    assert_eq!(reference.len(), EPISODES);

    let mut moments = Moments(seed);
    let (mut kills, mut mid_write, mut starts, mut rounds) = (0, 0, 0, 0);
    // Rounds: a fresh run killed until it finishes; again until 30 kills have landed.
    while kills < KILLS {
        rounds += 1;
        let run = scratch.path(&format!("killed-{rounds}"));
        let run_s = run.to_str().unwrap();
        let checkpoint = run.join("checkpoint.safetensors");
        loop {
            starts += 1;
            assert!(starts < 200, "no end after {starts} starts");
            let args = command(run_s, checkpoint.is_file());
            let rows_before = rows(&run).len();
            // Its messages go to a file: a pipe nobody reads fills and stalls the process.
            let log = scratch.path(&format!("start-{starts}.log"));
            let mut child = Command::new(env!("CARGO_BIN_EXE_terrasweep"))
                .args(&args)
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(&log).unwrap())
                .spawn()
                .unwrap();
            let temp = run.join(format!(".checkpoint.safetensors.tmp-{}", child.id()));
            // Every other kill waits for this process's checkpoint to be half-written (its
            // temp file there); the rest come a seeded 0-1.5 s after its first episode ended.
            let in_write = kills < KILLS && kills % 2 == 1;
            let delay = Duration::from_millis(moments.next_ms(1500));
            let mut episode_ended: Option<Instant> = None;
            let killed = loop {
                if let Some(status) = child.try_wait().unwrap() {
                    let err = std::fs::read_to_string(&log).unwrap_or_default();
                    assert!(status.success(), "start {starts} ({args:?}) failed: {err}");
                    break false;
                }
                if kills >= KILLS {
                    std::thread::sleep(Duration::from_millis(20));
                } else if in_write {
                    if temp.exists() {
                        break true;
                    }
                    std::thread::sleep(Duration::from_micros(200));
                } else {
                    if episode_ended.is_none() && rows(&run).len() > rows_before {
                        episode_ended = Some(Instant::now());
                    }
                    if episode_ended.is_some_and(|t| t.elapsed() >= delay) {
                        break true;
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
            };
            if killed {
                child.kill().unwrap();
                let _ = child.wait();
                kills += 1;
                mid_write += usize::from(in_write);
            }
            // What survives: episodes 1..k once each, as the straight run wrote them, and
            // whole files under the final names.
            let now = rows(&run);
            assert!(now.len() <= EPISODES, "{now:?}");
            assert_eq!(now[..], reference[..now.len()], "after kill {kills}");
            for file in ["checkpoint.safetensors", "policy.safetensors"] {
                let path = run.join(file);
                if path.exists() {
                    whole_safetensors(&path)
                        .unwrap_or_else(|e| panic!("{file} after kill {kills}: {e}"));
                }
            }
            if let Some(episode) = checkpoint_episode(&checkpoint) {
                assert!(
                    episode as usize <= now.len(),
                    "checkpoint after {episode}, rows {now:?}"
                );
            }
            if !killed {
                break;
            }
        }
        // Finished: as the straight run, and no temporary file of a killed writer left.
        assert_eq!(rows(&run), reference, "round {rounds}");
        assert_eq!(
            std::fs::read(run.join("policy.safetensors")).unwrap(),
            std::fs::read(straight.join("policy.safetensors")).unwrap(),
            "round {rounds}: the policy differs from the straight run's"
        );
        let temporary: Vec<_> = std::fs::read_dir(&run)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect();
        assert!(temporary.is_empty(), "round {rounds}: {temporary:?}");
    }
    assert_eq!(kills, KILLS);
    assert_eq!(mid_write, KILLS / 2, "kills in a checkpoint's write");
}
