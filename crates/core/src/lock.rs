//! One writer per folder: a command that writes a folder as a whole (a training, an
//! experiment's plan and runs, a recording) holds an OS advisory lock on a file inside it,
//! [`LOCK_FILE`], from before it reads or writes anything there until it ends. A second
//! process is refused at once ([`LockError::Held`], naming the folder and the process that
//! holds it), having changed nothing. The lock is the kernel's (`flock`, through
//! [`std::fs::File::try_lock`]): it goes with its holder, so a folder whose writer was killed
//! is free at once; the process id written into the file is only information for the message.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The file in a folder that its writer holds locked (its process id inside, as text).
pub const LOCK_FILE: &str = ".terrasweep.lock";

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "{} is in use: {} writes there (it holds {LOCK_FILE}); wait for it to end, or choose \
         another folder",
        dir.display(),
        holder(*pid)
    )]
    Held { dir: PathBuf, pid: Option<u32> },
    #[error("cannot lock {}: {source}", dir.display())]
    Io {
        dir: PathBuf,
        source: std::io::Error,
    },
}

fn holder(pid: Option<u32>) -> String {
    match pid {
        Some(pid) => format!("process {pid}"),
        None => "another process".to_string(),
    }
}

/// A folder held by this process until the value is dropped (or the process ends).
#[derive(Debug)]
pub struct FolderLock {
    dir: PathBuf,
    /// Locked while it is open (none in a folder nothing can be written to).
    _file: Option<File>,
}

impl FolderLock {
    /// Takes the lock of `dir`, creating the folder (and its parents) first if it is not
    /// there. Held by another process: [`LockError::Held`], and nothing in `dir` changed.
    pub fn acquire(dir: &Path) -> Result<FolderLock, LockError> {
        let io = |source| LockError::Io {
            dir: dir.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let path = dir.join(LOCK_FILE);
        // Opened without truncating: the holder's process id stays until the lock is ours.
        let writable = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path);
        let mut file = match writable {
            Ok(f) => Some(f),
            // A folder this process cannot write (read-only, full, another user's) is locked
            // through a lock file already there (a lock needs no write access), or not at
            // all: then nothing can be written there, and the first write says why.
            Err(e) if cannot_write(&e) => File::open(&path).ok(),
            Err(e) => return Err(io(e)),
        };
        if let Some(f) = file.as_mut() {
            match f.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    return Err(LockError::Held {
                        dir: dir.to_path_buf(),
                        pid: holder_pid(f),
                    });
                }
                Err(TryLockError::Error(e)) => return Err(io(e)),
            }
            // The process id is information only: a lock whose id cannot be written (a full
            // disk) holds all the same.
            let own = format!("{}\n", std::process::id());
            let _ = f
                .set_len(0)
                .and_then(|()| f.seek(SeekFrom::Start(0)))
                .and_then(|_| f.write_all(own.as_bytes()));
        }
        Ok(FolderLock {
            dir: dir.to_path_buf(),
            _file: file,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

fn cannot_write(e: &std::io::Error) -> bool {
    use std::io::ErrorKind;
    matches!(
        e.kind(),
        ErrorKind::ReadOnlyFilesystem | ErrorKind::PermissionDenied | ErrorKind::StorageFull
    )
}

/// The process id the holder wrote, if it has written it yet.
fn holder_pid(file: &mut File) -> Option<u32> {
    let mut text = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.take(32).read_to_string(&mut text).ok()?;
    text.trim().parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("terrasweep-lock-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_held_folder_is_refused_naming_its_holder_and_free_once_dropped() {
        // Rule: while one FolderLock holds a folder, a second is refused with the holder's
        // process id, and the folder's files are as the holder left them; once it is dropped
        // the folder can be taken again.
        let dir = scratch("held").join("run");
        let first = FolderLock::acquire(&dir).unwrap();
        assert!(dir.is_dir(), "the folder is made");
        std::fs::write(dir.join("metrics.csv"), "episode\n1\n").unwrap();
        let err = FolderLock::acquire(&dir).unwrap_err();
        match &err {
            LockError::Held { pid, .. } => assert_eq!(*pid, Some(std::process::id())),
            other => panic!("{other}"),
        }
        let text = err.to_string();
        assert!(
            text.contains(&dir.display().to_string())
                && text.contains(&format!("process {}", std::process::id())),
            "{text}"
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("metrics.csv")).unwrap(),
            "episode\n1\n"
        );
        assert_eq!(
            std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap(),
            format!("{}\n", std::process::id()),
            "the refused attempt left the holder's id"
        );
        drop(first);
        let again = FolderLock::acquire(&dir).unwrap();
        assert_eq!(again.dir(), dir);
        let _ = std::fs::remove_dir_all(dir.parent().unwrap());
    }

    #[test]
    fn a_stale_process_id_in_the_file_is_no_obstacle() {
        // A killed holder's lock goes with it: its process id left in the file stops nobody,
        // and the new holder's replaces it.
        let dir = scratch("stale");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(LOCK_FILE), "4000000000000\n").unwrap();
        let lock = FolderLock::acquire(&dir).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap(),
            format!("{}\n", std::process::id())
        );
        drop(lock);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_folder_that_cannot_be_made_is_an_error_naming_it() {
        let file = scratch("file");
        std::fs::write(&file, "x").unwrap();
        let err = FolderLock::acquire(&file.join("run")).unwrap_err();
        assert!(matches!(err, LockError::Io { .. }), "{err}");
        assert!(err.to_string().contains("cannot lock"), "{err}");
        let _ = std::fs::remove_file(&file);
    }
}
