//! Where a training goes when no folder is named (the app's `--train` without `--train-out`,
//! and the Training panel's default): a new folder per run under [`TRAINING_DIR`], named after
//! the moment it starts (`runs/training/2025-12-23_17-18-00`, UTC, as Hydra and TensorBoard
//! name theirs), so a second run never meets the first; and `--resume` without a folder
//! continues the latest of them.

use super::{CHECKPOINT, RUN_DESCRIPTION};
use crate::clock::UtcTime;
use crate::config::Algorithm;
use crate::preset::Preset;
use anyhow::{Context, bail};
use std::path::{Path, PathBuf};

/// Where a training started from the app writes its runs, a folder each, unless told
/// otherwise.
pub const TRAINING_DIR: &str = "runs/training";

/// Two runs started within the same second: the second takes `-2`, then `-3`, ...
const MOST_RUNS_A_SECOND: u32 = 1000;

/// The folder a training writes: `named` as it is; without one, the latest run under
/// [`TRAINING_DIR`] to `resume`, else a new one there.
pub fn run_folder(named: Option<&Path>, resume: bool) -> anyhow::Result<PathBuf> {
    match (named, resume) {
        (Some(dir), _) => Ok(dir.to_path_buf()),
        (None, true) => latest_run(Path::new(TRAINING_DIR)),
        (None, false) => new_run(Path::new(TRAINING_DIR), UtcTime::now()),
    }
}

/// A new, empty folder under `parent` named after `started` (made here, so that two runs
/// started together take two names).
pub fn new_run(parent: &Path, started: UtcTime) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(parent)
        .with_context(|| format!("cannot create {}", parent.display()))?;
    let stamp = format!(
        "{}_{:02}-{:02}-{:02}",
        started.date(),
        started.hour,
        started.minute,
        started.second
    );
    for k in 1..=MOST_RUNS_A_SECOND {
        let name = if k == 1 {
            stamp.clone()
        } else {
            format!("{stamp}-{k}")
        };
        let dir = parent.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("cannot create {}", dir.display())),
        }
    }
    bail!(
        "{} already holds {MOST_RUNS_A_SECOND} runs started at {stamp}",
        parent.display()
    )
}

/// The latest run under `parent` that holds a checkpoint: the last by name (the names sort by
/// when the runs started), or `parent` itself where it holds one (a run of the single default
/// folder of earlier versions).
pub fn latest_run(parent: &Path) -> anyhow::Result<PathBuf> {
    let mut runs: Vec<(String, u32, PathBuf)> = std::fs::read_dir(parent)
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.join(CHECKPOINT).is_file())
                .filter_map(|p| {
                    let name = p.file_name()?.to_str()?.to_string();
                    let (stamp, k) = match name.rsplit_once('-') {
                        Some((stamp, k)) if stamp.len() == 19 => {
                            (stamp.to_string(), k.parse().ok()?)
                        }
                        _ => (name.clone(), 1),
                    };
                    Some((stamp, k, p))
                })
                .collect()
        })
        .unwrap_or_default();
    runs.sort();
    if let Some((_, _, latest)) = runs.pop() {
        return Ok(latest);
    }
    if parent.join(CHECKPOINT).is_file() {
        return Ok(parent.to_path_buf());
    }
    bail!(
        "--resume: {} holds no training with a checkpoint to resume (start one without \
         --resume, or name its folder)",
        parent.display()
    )
}

/// The algorithm and the preset (as it was then) the run in `out` started with, from the
/// run.json it wrote: what a `--resume` naming neither goes on with. None where `out` holds no
/// run.json.
pub fn started_with(out: &Path) -> anyhow::Result<Option<(Algorithm, Preset)>> {
    #[derive(serde::Deserialize)]
    struct Started {
        algorithm: Algorithm,
        preset: Preset,
    }
    let path = out.join(RUN_DESCRIPTION);
    if !path.is_file() {
        return Ok(None);
    }
    let text = terrasweep_core::io::read_text(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let started: Started = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not a training's run description (name the preset and algorithm with \
             --preset and --algo)",
            path.display()
        )
    })?;
    Ok(Some((started.algorithm, started.preset)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(second: u32) -> UtcTime {
        UtcTime {
            year: 2025,
            month: 12,
            day: 23,
            hour: 17,
            minute: 18,
            second,
        }
    }

    #[test]
    fn each_run_gets_a_folder_of_its_own_and_resume_finds_the_latest() {
        // Rule: a new run never lands in an earlier run's folder, even started in the same
        // second; --resume without a folder continues the last started that has a checkpoint.
        let parent = std::env::temp_dir().join(format!("terrasweep-runs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&parent);
        assert!(latest_run(&parent).is_err(), "nothing to resume yet");
        let first = new_run(&parent, at(0)).unwrap();
        assert_eq!(first, parent.join("2025-12-23_17-18-00"));
        let runs: Vec<PathBuf> = (0..11).map(|_| new_run(&parent, at(5)).unwrap()).collect();
        assert_eq!(runs[0], parent.join("2025-12-23_17-18-05"));
        assert_eq!(runs[1], parent.join("2025-12-23_17-18-05-2"));
        assert_eq!(runs[10], parent.join("2025-12-23_17-18-05-11"));
        let err = latest_run(&parent).unwrap_err().to_string();
        assert!(err.contains("no training with a checkpoint"), "{err}");
        for run in [&first, &runs[1], &runs[10]] {
            std::fs::write(run.join(CHECKPOINT), b"x").unwrap();
        }
        // -11 after -2: by number, not by text.
        assert_eq!(latest_run(&parent).unwrap(), runs[10]);
        let later = new_run(&parent, at(9)).unwrap();
        assert_eq!(latest_run(&parent).unwrap(), runs[10], "no checkpoint yet");
        std::fs::write(later.join(CHECKPOINT), b"x").unwrap();
        assert_eq!(latest_run(&parent).unwrap(), later);
        let _ = std::fs::remove_dir_all(&parent);
    }

    #[test]
    fn an_earlier_versions_single_folder_is_resumed_when_it_is_the_only_run() {
        let parent =
            std::env::temp_dir().join(format!("terrasweep-runs-old-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&parent);
        std::fs::create_dir_all(&parent).unwrap();
        std::fs::write(parent.join(CHECKPOINT), b"x").unwrap();
        assert_eq!(latest_run(&parent).unwrap(), parent);
        let named = run_folder(Some(Path::new("elsewhere")), true).unwrap();
        assert_eq!(named, PathBuf::from("elsewhere"));
        let _ = std::fs::remove_dir_all(&parent);
    }
}
