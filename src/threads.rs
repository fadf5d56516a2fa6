//! The worker-thread count a user may ask for (`--threads`): at least 1 and at most
//! [`THREADS_PER_CORE`] times the cores this process may use. More threads than that
//! only add scheduling cost to the heavy stages, and an unchecked count
//! (`--threads 99999999999`) would start threads until the machine stalls.

/// Threads per available core a run may be given at most.
pub const THREADS_PER_CORE: usize = 4;

/// The cores this process may use (1 if the system cannot say).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The most threads a run may be given on this machine.
pub fn max_threads() -> usize {
    cores().saturating_mul(THREADS_PER_CORE)
}

/// `threads` if it is in range, else the message naming the option and the value.
pub fn check(threads: usize) -> Result<usize, String> {
    let max = max_threads();
    if (1..=max).contains(&threads) {
        Ok(threads)
    } else {
        Err(format!(
            "--threads = {threads}: must be between 1 and {max} ({THREADS_PER_CORE} per core \
             of the {} this process may use)",
            cores()
        ))
    }
}
