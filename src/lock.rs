//! An advisory lock on a directory, so that one process at a time writes a run: the
//! file `wormsim.lock` in it, locked with `flock(2)` and holding the locking process's
//! id (for the message another process gets). The kernel drops the lock when its
//! holder exits, however it exits, so a lock left by a killed process is stale by
//! construction and the next [`DirectoryLock::acquire`] takes it over; a lock whose
//! holder is alive is refused, naming that process.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The lock file's name in the locked directory.
pub const FILE_NAME: &str = "wormsim.lock";

/// A held lock; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct DirectoryLock {
    /// The open, locked file (closing it releases the lock).
    _file: File,
}

/// The lock could not be taken.
#[derive(Debug, Error)]
pub enum LockError {
    /// Another live process holds it.
    #[error(
        "{path}: another wormsim process ({holder}) is writing this run; wait for it to \
         end or stop it, then try again"
    )]
    Held { path: PathBuf, holder: String },
    /// The lock file could not be opened, locked or written.
    #[error("{path}: cannot lock the run directory: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl DirectoryLock {
    /// Lock the existing directory `directory`, or say who holds it.
    pub fn acquire(directory: &Path) -> Result<Self, LockError> {
        let path = directory.join(FILE_NAME);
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
        // SAFETY: flock(2) on a descriptor this function owns; no memory is shared.
        let locked = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if locked != 0 {
            let error = std::io::Error::last_os_error();
            if error.kind() != std::io::ErrorKind::WouldBlock {
                return Err(io(error));
            }
            let mut text = String::new();
            let holder = match file.read_to_string(&mut text) {
                Ok(_) if !text.trim().is_empty() => format!("pid {}", text.trim()),
                _ => "pid unknown".to_string(),
            };
            return Err(LockError::Held { path, holder });
        }
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        writeln!(file, "{}", std::process::id()).map_err(io)?;
        Ok(Self { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A second lock on the same directory is refused while the first is held, naming
    /// this process, and granted once the first is dropped.
    #[test]
    fn one_holder_at_a_time() {
        let directory = std::env::temp_dir().join(format!("wormsim-lock-{}", std::process::id()));
        std::fs::create_dir_all(&directory).unwrap();
        let first = DirectoryLock::acquire(&directory).unwrap();
        match DirectoryLock::acquire(&directory) {
            Err(LockError::Held { holder, .. }) => {
                assert_eq!(holder, format!("pid {}", std::process::id()))
            }
            other => panic!("expected Held, got {other:?}"),
        }
        drop(first);
        assert!(DirectoryLock::acquire(&directory).is_ok());
        std::fs::remove_dir_all(&directory).unwrap();
    }
}
