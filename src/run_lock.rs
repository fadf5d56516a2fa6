//! The advisory lock a process holds on a run directory for as long as it writes it, so
//! that two writers never share one directory (a requeued cluster task racing a slow
//! node, a sweep started twice). The lock is an exclusive `flock` on `DIR/wormsim.lock`,
//! which holds a line naming its holder (host, pid, start time). The kernel releases it
//! when the holder exits however it exits, so a lock left by a killed process never
//! blocks the next run; `flock` also works across the hosts of an NFS v4 mount, so a
//! login node can see that a run on a compute node is going ([`holder`]).

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};
use thiserror::Error;

/// The lock file inside a run directory.
pub const LOCK_FILE: &str = "wormsim.lock";

/// A held lock on a run directory; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct RunLock {
    /// Kept open: the lock lives as long as this descriptor.
    _file: File,
}

/// Why a run directory could not be locked.
#[derive(Debug, Error)]
pub enum LockError {
    /// Another live process writes the directory.
    #[error(
        "{}: another process is writing this run ({holder}); wait for it to end, or stop it \
         (its checkpoint lets a later resume continue)",
        directory.display()
    )]
    Held { directory: PathBuf, holder: String },
    /// The lock file could not be opened or locked.
    #[error("{}: cannot lock the run directory: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Take the lock of `directory` (which must exist), writing this process into it.
pub fn acquire(directory: &Path) -> Result<RunLock, LockError> {
    let path = directory.join(LOCK_FILE);
    let io = |source| LockError::Io {
        path: path.clone(),
        source,
    };
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            return Err(LockError::Held {
                directory: directory.to_path_buf(),
                holder: read_holder(&mut file),
            });
        }
        Err(TryLockError::Error(source)) => return Err(io(source)),
    }
    let started = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let line = format!(
        "pid {} on {}, started at unix time {started}\n",
        std::process::id(),
        host_name()
    );
    file.set_len(0)
        .and_then(|()| file.seek(SeekFrom::Start(0)))
        .and_then(|_| file.write_all(line.as_bytes()))
        .and_then(|()| file.sync_data())
        .map_err(io)?;
    Ok(RunLock { _file: file })
}

/// Who holds the lock of `directory` now, or `None` if nobody does (no lock file, or
/// one whose holder has ended).
pub fn holder(directory: &Path) -> Option<String> {
    let mut file = File::open(directory.join(LOCK_FILE)).ok()?;
    match file.try_lock_shared() {
        Ok(()) => None,
        Err(TryLockError::WouldBlock) => Some(read_holder(&mut file)),
        // A file system without locks cannot say; treat it as not running.
        Err(TryLockError::Error(_)) => None,
    }
}

/// The holder line of an open lock file.
fn read_holder(file: &mut File) -> String {
    let mut text = String::new();
    match file.read_to_string(&mut text) {
        Ok(_) if !text.trim().is_empty() => text.trim().to_string(),
        _ => "a process that has not yet written its name".into(),
    }
}

/// This machine's host name (`/proc/sys/kernel/hostname`, else `HOSTNAME`).
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "an unknown host".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_naming_the_holder_and_released_on_drop() {
        let dir = std::env::temp_dir().join(format!("wormsim-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let first = acquire(&dir).unwrap();
        let refused = acquire(&dir).unwrap_err();
        let message = refused.to_string();
        assert!(
            message.contains(&format!("pid {}", std::process::id())),
            "{message}"
        );
        assert!(holder(&dir).is_some());
        drop(first);
        assert!(holder(&dir).is_none());
        acquire(&dir).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
