//! Files: output that never leaves a half-written file behind, and text input that never
//! hangs on a pipe or reads a device without end.

use std::io::{Read, Write};
use std::path::Path;

/// The largest text file terrasweep reads (scenarios, presets, trajectories, DQPN models).
pub const MAX_TEXT_BYTES: u64 = 256 * 1024 * 1024;

/// The metadata of `path` when it is a regular file. A FIFO would block whoever opens it, a
/// device like /dev/zero never ends, a directory is no file: each is an error, "not a regular
/// file", before anything is opened.
pub fn regular_file(path: &Path) -> std::io::Result<std::fs::Metadata> {
    let metadata = std::fs::metadata(path)?;
    if metadata.is_file() {
        Ok(metadata)
    } else {
        Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ))
    }
}

/// Reads a text file a user named. Only a regular file is opened (a FIFO would block, a device
/// like /dev/zero never ends), and only up to [`MAX_TEXT_BYTES`].
pub fn read_text(path: &Path) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind};
    let too_long = || {
        Error::new(
            ErrorKind::InvalidData,
            format!("longer than the {MAX_TEXT_BYTES} bytes a text file may have"),
        )
    };
    if regular_file(path)?.len() > MAX_TEXT_BYTES {
        return Err(too_long());
    }
    // A file that grows after the check is still read no further than the limit.
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(MAX_TEXT_BYTES + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > MAX_TEXT_BYTES {
        return Err(too_long());
    }
    Ok(text)
}

/// Makes a named pipe at `path` (replacing one an earlier run left), for the tests that check
/// readers refuse it.
#[cfg(test)]
pub(crate) fn make_fifo(path: &Path) {
    let _ = std::fs::remove_file(path);
    let made = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .expect("mkfifo runs");
    assert!(made.success(), "mkfifo {}", path.display());
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so the
/// file is either the old one or the complete new one.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other(format!("{} is not a file name", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Removes the temporary files that [`write_atomically`] (and the checkpoint writer, which
/// names them the same way) left in `dir` when their process died before the rename:
/// `.NAME.tmp-PID` for a PID that no longer runs. Returns how many it removed. Where there is
/// no `/proc` to tell, it removes none.
pub fn remove_stale_temporary_files(dir: &Path) -> usize {
    let proc = Path::new("/proc");
    if !proc.is_dir() {
        return 0;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let Some(pid) = name
            .strip_prefix('.')
            .and_then(|rest| rest.rsplit_once(".tmp-"))
            .and_then(|(_, pid)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id()
            && !proc.join(pid.to_string()).exists()
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dead_writers_temporary_files_are_removed_and_a_live_ones_kept() {
        // Only `.NAME.tmp-PID` files of processes that no longer run are removed.
        let dir = std::env::temp_dir().join(format!("terrasweep-io-stale-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let dead = u32::MAX - 7;
        let own = std::process::id();
        for name in [
            format!(".checkpoint.safetensors.tmp-{dead}"),
            format!(".metrics.csv.tmp-{own}"),
            "policy.safetensors".to_string(),
            ".notes.tmp-abc".to_string(),
        ] {
            std::fs::write(dir.join(name), b"x").unwrap();
        }
        assert_eq!(remove_stale_temporary_files(&dir), 1);
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(
            left,
            [
                format!(".metrics.csv.tmp-{own}"),
                ".notes.tmp-abc".to_string(),
                "policy.safetensors".to_string()
            ]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn writes_and_replaces_leaving_no_temporary_file() {
        let dir = std::env::temp_dir().join(format!("terrasweep-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("out.txt");
        write_atomically(&path, b"one").unwrap();
        write_atomically(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        let leftovers = std::fs::read_dir(&dir).unwrap().count();
        assert_eq!(leftovers, 1);
        assert!(write_atomically(&dir.join("missing/out.txt"), b"x").is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn text_is_read_only_from_regular_files() {
        // A device never ends and a FIFO blocks whoever opens it: both are refused unopened.
        let dir = std::env::temp_dir().join(format!("terrasweep-io-text-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("scenario.toml");
        make_fifo(&fifo);
        for path in [Path::new("/dev/zero"), dir.as_path(), fifo.as_path()] {
            let err = read_text(path).unwrap_err();
            assert_eq!(err.to_string(), "not a regular file", "{}", path.display());
        }
        let file = dir.join("ok.toml");
        std::fs::write(&file, "a = 1").unwrap();
        assert_eq!(read_text(&file).unwrap(), "a = 1");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
