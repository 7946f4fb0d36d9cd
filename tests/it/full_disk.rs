//! A full disk and a read-only folder: training, simulating with a trajectory, exporting and
//! recording into them end in one clear error, with the previous checkpoint, trajectory, plan
//! and recording intact and no partial file under a final name. The file systems are tmpfs mounts made by the test,
//! which needs root (CI runs as root); elsewhere it says so and checks nothing.

use crate::common::{Scratch, terrasweep, terrasweep_fails};
use std::path::{Path, PathBuf};
use std::process::Command;

const TINY: &str = "tests/data/tiny-preset.toml";
/// How the OS says a write failed on each file system.
const FULL_DISK: [&str; 3] = ["No space left", "no space", "os error 28"];
const READ_ONLY: [&str; 2] = ["Read-only file system", "os error 30"];

/// Runs terrasweep and expects it to succeed (the set-up of a test).
fn succeeds(args: &[&str]) {
    let out = terrasweep(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A file is as it was; metrics.csv may have gained the episodes trained before a checkpoint
/// failed (the next --resume drops them), but the rows it had stay as they were.
fn kept_as_before(path: &Path, before: &[u8]) -> bool {
    let now = std::fs::read(path).unwrap();
    if path.ends_with("metrics.csv") {
        now.starts_with(before)
    } else {
        now == before
    }
}

/// A tmpfs mounted at `path` (read-only after `fill` if asked), unmounted when dropped.
struct Mount(PathBuf);

impl Mount {
    fn tmpfs(path: &Path, size: &str) -> Option<Mount> {
        std::fs::create_dir_all(path).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(path)
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| Mount(path.to_path_buf()))
    }

    fn read_only(&self) {
        let ok = Command::new("mount")
            .args(["-o", "remount,ro"])
            .arg(&self.0)
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "remount {} read-only", self.0.display());
    }

    /// Fills the file system to the last block, then frees `free_kb`.
    fn fill_leaving(&self, free_kb: u64) {
        let filler = self.0.join("filler");
        let mut f = std::fs::File::create(&filler).unwrap();
        let chunk = vec![0u8; 64 * 1024];
        while std::io::Write::write_all(&mut f, &chunk).is_ok() {}
        drop(f);
        let len = std::fs::metadata(&filler).unwrap().len();
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&filler)
            .unwrap();
        f.set_len(len.saturating_sub(free_kb * 1024)).unwrap();
    }
}

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// Files under `dir` whose names say they are a writer's temporary file.
fn temporary_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.contains(".tmp-"))
                .collect()
        })
        .unwrap_or_default()
}

/// The failure ends in one `error:` line (progress lines may come before it) that says why.
fn one_error_line(err: &str, why: &[&str]) {
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(
        why.iter().any(|w| err.contains(w)),
        "expected one of {why:?} in {err}"
    );
}

/// A full and a read-only tmpfs of `size` in a scratch folder of `name`; None (said why) where
/// mounting needs a root this test does not have or is refused. The mounts go before the
/// scratch folder (fields drop in order).
struct Disks {
    full: Mount,
    ro: Mount,
    scratch: Scratch,
}

fn disks(name: &str, size: &str) -> Option<Disks> {
    if !is_root() {
        eprintln!("skipping: mounting the test's tmpfs needs root (CI runs as root)");
        return None;
    }
    let scratch = Scratch::new(name);
    let (Some(full), Some(ro)) = (
        Mount::tmpfs(&scratch.path("full"), size),
        Mount::tmpfs(&scratch.path("ro"), size),
    ) else {
        eprintln!("skipping: mount -t tmpfs is refused here");
        return None;
    };
    Some(Disks { full, ro, scratch })
}

#[test]
fn a_full_disk_or_a_read_only_folder_is_one_clear_error_and_loses_nothing() {
    // Writing into a full file system or a read-only one fails with one error line that says
    // why, exits non-zero, and leaves the previous checkpoint, policy, trajectory and plan as
    // they were, with no temporary file left behind.
    let Some(disks) = disks("full-disk", "2m") else {
        return;
    };
    let (full, ro, scratch) = (&disks.full, &disks.ro, &disks.scratch);

    // What is there before: a trained run (3 episodes), a flight and its plan, in each.
    let setup = scratch.path("setup");
    let setup_s = setup.to_str().unwrap();
    succeeds(&[
        "train",
        "--preset",
        TINY,
        "--episodes",
        "3",
        "--out",
        setup_s,
    ]);
    let flight = scratch.path("flight.csv");
    succeeds(&[
        "simulate",
        "--terrain",
        "fuji:3",
        "--uavs",
        "2",
        "--trajectory",
        flight.to_str().unwrap(),
    ]);
    for mount in [&full, &ro] {
        let run = mount.0.join("run");
        let copied = Command::new("cp")
            .arg("-r")
            .arg(&setup)
            .arg(&run)
            .status()
            .unwrap();
        assert!(copied.success());
        std::fs::copy(&flight, mount.0.join("flight.csv")).unwrap();
        let plan = mount.0.join("mission.plan");
        succeeds(&[
            "export",
            "--trajectory",
            flight.to_str().unwrap(),
            "--format",
            "qgc",
            "--out",
            plan.to_str().unwrap(),
        ]);
    }
    full.fill_leaving(64);
    ro.read_only();

    for (mount, why) in [(&full, &FULL_DISK[..]), (&ro, &READ_ONLY[..])] {
        let dir = &mount.0;
        let run = dir.join("run");
        let before: Vec<(PathBuf, Vec<u8>)> = [
            run.join("checkpoint.safetensors"),
            run.join("policy.safetensors"),
            run.join("metrics.csv"),
            dir.join("flight.csv"),
        ]
        .into_iter()
        .chain(
            std::fs::read_dir(dir)
                .unwrap()
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "plan")),
        )
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
        // Training on: its next checkpoint (about 300 KB) does not fit, or nothing may be
        // written at all.
        let err = terrasweep_fails(&[
            "train",
            "--preset",
            TINY,
            "--episodes",
            "9",
            "--resume",
            "--out",
            run.to_str().unwrap(),
        ]);
        one_error_line(&err, why);
        // A new flight's trajectory over the old one, and its plan over the old plan.
        let err = terrasweep_fails(&[
            "simulate",
            "--terrain",
            "fuji:5",
            "--uavs",
            "2",
            "--trajectory",
            dir.join("flight.csv").to_str().unwrap(),
        ]);
        one_error_line(&err, why);
        let err = terrasweep_fails(&[
            "export",
            "--trajectory",
            flight.to_str().unwrap(),
            "--format",
            "qgc",
            "--out",
            dir.join("mission.plan").to_str().unwrap(),
        ]);
        one_error_line(&err, why);
        // A run that cannot even start.
        let err = terrasweep_fails(&[
            "train",
            "--preset",
            TINY,
            "--episodes",
            "3",
            "--out",
            dir.join("new-run").to_str().unwrap(),
        ]);
        one_error_line(&err, why);
        for (path, bytes) in &before {
            assert!(kept_as_before(path, bytes), "{} changed", path.display());
        }
        for d in [dir.to_path_buf(), run.clone()] {
            assert!(
                temporary_files(&d).is_empty(),
                "{}: {:?}",
                d.display(),
                temporary_files(&d)
            );
        }
    }
}

#[test]
fn the_apps_training_on_a_full_disk_or_a_read_only_folder_ends_in_one_error_and_keeps_its_checkpoint()
 {
    // The app's background training into a full file system or a read-only one ends with one
    // error line (the Training panel shows it, the log keeps it; `--quit-when-trained` turns
    // it into the exit status), the checkpoint, policy and rows it had intact, and no
    // temporary file left.
    let Some(disks) = disks("full-disk-app-training", "2m") else {
        return;
    };
    let (full, ro, scratch) = (&disks.full, &disks.ro, &disks.scratch);
    for mount in [&full, &ro] {
        let run = mount.0.join("run");
        succeeds(&[
            "train",
            "--preset",
            TINY,
            "--episodes",
            "3",
            "--out",
            run.to_str().unwrap(),
        ]);
    }
    full.fill_leaving(64);
    ro.read_only();
    for (mount, why) in [(&full, &FULL_DISK[..]), (&ro, &READ_ONLY[..])] {
        let run = mount.0.join("run");
        let kept = [
            "checkpoint.safetensors",
            "policy.safetensors",
            "metrics.csv",
        ];
        let before: Vec<Vec<u8>> = kept
            .iter()
            .map(|f| std::fs::read(run.join(f)).unwrap())
            .collect();
        let shot = scratch.path("shot.png");
        let err = terrasweep_fails(&[
            "app",
            "--render",
            "offscreen",
            "--terrain",
            "flat",
            "--size",
            "320x240",
            "--frames",
            "100000000",
            "--out",
            shot.to_str().unwrap(),
            "--train",
            "--preset",
            TINY,
            "--train-out",
            run.to_str().unwrap(),
            "--resume",
            "--episodes",
            "9",
            "--quit-when-trained",
        ]);
        one_error_line(&err, why);
        // Mid-run (the full disk: the next checkpoint does not fit) or at once (read-only:
        // the resume cannot rewrite metrics.csv).
        assert!(
            err.contains("the training failed")
                || err.contains("the training ended before its first episode"),
            "{err}"
        );
        assert!(
            err.lines()
                .any(|l| l.contains("ERROR") && l.contains("the training stopped")),
            "the log keeps the training's error: {err}"
        );
        for (name, bytes) in kept.iter().zip(&before) {
            assert!(kept_as_before(&run.join(name), bytes), "{name} changed");
        }
        assert!(
            temporary_files(&run).is_empty(),
            "{:?}",
            temporary_files(&run)
        );
    }
}

/// The frame files of a recording folder, sorted.
fn frames_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("frame_"))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

fn record(dir: &Path, frames: u32) -> std::process::Output {
    terrasweep(&[
        "app",
        "--render",
        "offscreen",
        "--terrain",
        "flat",
        "--size",
        "320x240",
        "--frames",
        &frames.to_string(),
        "--record",
        dir.to_str().unwrap(),
    ])
}

#[test]
fn a_recording_into_a_full_disk_or_a_read_only_folder_stops_with_one_error() {
    // A recording that cannot write its next frame stops there with one error line and exit
    // 1, keeps the frames it wrote (each whole) and leaves no temporary file and no MP4; a
    // folder that already holds a recording is refused, so the earlier one stays as it was.
    let Some(disks) = disks("full-disk-recording", "4m") else {
        return;
    };
    let (full, ro) = (&disks.full, &disks.ro);
    for mount in [&full, &ro] {
        let out = record(&mount.0.join("earlier"), 3);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // Room for a few frames (each about 60-100 KB at 320x240), not for 200.
    full.fill_leaving(400);
    ro.read_only();

    for (mount, why) in [(&full, &FULL_DISK[..]), (&ro, &READ_ONLY[..])] {
        let earlier = mount.0.join("earlier");
        // The recording's files (the folder's lock file holds whoever holds it last).
        let before: Vec<(String, Vec<u8>)> = std::fs::read_dir(&earlier)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name() != terrasweep_core::lock::LOCK_FILE)
            .map(|e| {
                let bytes = std::fs::read(e.path()).unwrap();
                (e.file_name().to_string_lossy().into_owned(), bytes)
            })
            .collect();
        assert!(before.iter().any(|(n, _)| n == "mission.mp4"), "{before:?}");

        // Over the earlier recording: refused before a frame is drawn.
        let out = record(&earlier, 3);
        assert_eq!(out.status.code(), Some(1));
        let err = String::from_utf8_lossy(&out.stderr);
        one_error_line(&err, &["already holds a recording"]);

        // Into a new folder: stops at the first frame that does not fit.
        let new = mount.0.join("new");
        let out = record(&new, 200);
        assert_eq!(out.status.code(), Some(1), "{out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        one_error_line(&err, why);
        if new.exists() {
            let written = frames_in(&new);
            assert!(written.len() < 200, "{} frames fitted", written.len());
            for name in &written {
                let bytes = std::fs::read(new.join(name)).unwrap();
                assert!(image_is_whole(&bytes), "{name} is cut short");
            }
            assert!(
                !new.join("mission.mp4").exists(),
                "an MP4 of a broken recording"
            );
            assert!(
                temporary_files(&new).is_empty(),
                "{:?}",
                temporary_files(&new)
            );
        }
        for (name, bytes) in &before {
            assert_eq!(
                &std::fs::read(earlier.join(name)).unwrap(),
                bytes,
                "{name} changed"
            );
        }
    }
}

/// A PNG that ends with its IEND chunk.
fn image_is_whole(bytes: &[u8]) -> bool {
    bytes.starts_with(b"\x89PNG")
        && bytes.len() > 12
        && &bytes[bytes.len() - 8..bytes.len() - 4] == b"IEND"
}
