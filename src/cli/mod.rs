//! The command line's own modules, used by `main.rs` only: its exit codes and the
//! process handling of `wormsim sweep` and `wormsim boundary` (child `wormsim run`s
//! started, watched, passed signals and read back from their directories). The library starts no process and
//! picks no exit code.

pub mod boundary;
pub mod child_run;
pub mod runs;
pub mod sweep;

/// Exit code of a run that failed (and of a sweep with a failed variant, a failed
/// validation).
pub const RUN_FAILED: u8 = 1;
/// Exit code for bad input: the scene, the options, an occupied, unwritable or too-small
/// output location, an unusable checkpoint.
pub const BAD_INPUT: u8 = 2;
