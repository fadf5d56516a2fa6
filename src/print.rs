//! Printing that cannot panic. `println!` and `eprintln!` panic when their stream is
//! closed or full (`wormsim run .. > /dev/full`), which would turn a finished run into
//! exit 101. Here a reader that went away (`| head`) is not an error, any other failure
//! to write standard output is returned so the command can end with
//! [`OUTPUT_FAILED`] once its data are safe, and a failure to write standard error (the
//! channel that would report it) is dropped.

use std::io::Write;

/// Exit code when a command did its work but could not print its result.
pub const OUTPUT_FAILED: u8 = 3;

/// Write `text` and a newline to standard output; a closed pipe counts as written.
pub fn stdout_line(text: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e),
        _ => Ok(()),
    }
}

/// Write `text` and a newline to standard error, ignoring failure.
pub fn stderr_line(text: &str) {
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// `eprintln!` that cannot panic (see [`stderr_line`]).
#[macro_export]
macro_rules! note {
    ($($arg:tt)*) => {
        $crate::print::stderr_line(&format!($($arg)*))
    };
}
