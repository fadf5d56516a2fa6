//! One child `wormsim run` of a sweep: started from this program's own executable with
//! its output (stdout and stderr) appended to the variant's log, in its own process
//! group (a terminal's Ctrl-C reaches it once, from the sweep), with `PR_SET_PDEATHSIG`
//! so that the kernel sends it SIGTERM (a clean stop with a checkpoint) when the sweep
//! dies, however it dies. Its exit is classified by code; what it computed is read back
//! from its directory, never from what it printed.

use std::ffi::OsString;
use std::fs::OpenOptions;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;
use wormsim::signals::Signal;

/// A child run in progress.
pub struct ChildRun {
    child: Child,
    /// The run's directory.
    pub directory: PathBuf,
    /// The log its output goes to.
    pub log: PathBuf,
    /// When it was started.
    pub started: Instant,
}

/// How a child run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Exit code 0: the run finished.
    Finished,
    /// Stopped cleanly by SIGINT or SIGTERM (exit 130 or 143), its checkpoint written.
    Stopped,
    /// Any other exit code, or `None` when a signal killed it.
    Failed(Option<i32>),
}

impl ChildRun {
    /// Start `wormsim ARGUMENTS` for the run in `directory`, its output appended to
    /// `log`.
    pub fn spawn(arguments: &[OsString], directory: &Path, log: &Path) -> Result<Self, String> {
        let exe = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
        let io = |e: std::io::Error| format!("{}: {e}", log.display());
        std::fs::create_dir_all(directory).map_err(io)?;
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .map_err(io)?;
        let mut command = Command::new(exe);
        command.args(arguments);
        let sweep_pid = std::process::id();
        // SAFETY: the closure runs in the forked child before exec and calls only
        // prctl(2) and getppid(2), which are async-signal-safe, and allocates nothing.
        unsafe {
            command.pre_exec(move || {
                // The run gets SIGTERM (a clean stop with a checkpoint) when the sweep
                // dies, however it dies, so no run outlives its sweep.
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // A sweep that died before the prctl would never send it.
                if u32::try_from(libc::getppid()) != Ok(sweep_pid) {
                    return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
                }
                Ok(())
            });
        }
        let child = command
            .stdin(Stdio::null())
            .stderr(file.try_clone().map_err(io)?)
            .stdout(file)
            // Its own process group: a terminal's Ctrl-C reaches the run once, from here.
            .process_group(0)
            .spawn()
            .map_err(|e| format!("cannot start the run: {e}"))?;
        Ok(Self {
            child,
            directory: directory.to_path_buf(),
            log: log.to_path_buf(),
            started: Instant::now(),
        })
    }

    /// How it ended, if it has (a status that cannot be read counts as killed).
    pub fn exited(&mut self) -> Option<Exit> {
        match self.child.try_wait() {
            Ok(None) => None,
            Ok(Some(status)) => Some(Exit::of_code(status.code())),
            Err(_) => Some(Exit::Failed(None)),
        }
    }

    /// Pass `signal` on to the run.
    pub fn forward(&self, signal: Signal) {
        if let Ok(pid) = libc::pid_t::try_from(self.child.id()) {
            // SAFETY: kill(2) takes plain integers and touches no memory of this process.
            unsafe {
                libc::kill(pid, signal.number());
            }
        }
    }
}

impl Exit {
    /// The exit of a run whose exit code is `code` (`None`: killed by a signal).
    pub fn of_code(code: Option<i32>) -> Self {
        let stopped = |code: i32| {
            [Signal::Interrupt, Signal::Terminate]
                .iter()
                .any(|s| i32::from(s.exit_code()) == code)
        };
        match code {
            Some(0) => Self::Finished,
            Some(code) if stopped(code) => Self::Stopped,
            other => Self::Failed(other),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_are_classified() {
        assert_eq!(Exit::of_code(Some(0)), Exit::Finished);
        assert_eq!(Exit::of_code(Some(130)), Exit::Stopped);
        assert_eq!(Exit::of_code(Some(143)), Exit::Stopped);
        assert_eq!(Exit::of_code(Some(1)), Exit::Failed(Some(1)));
        assert_eq!(Exit::of_code(Some(2)), Exit::Failed(Some(2)));
        assert_eq!(Exit::of_code(None), Exit::Failed(None));
    }
}
