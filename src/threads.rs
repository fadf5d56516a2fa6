//! The worker threads of the parallel stages. A thread count is an explicit input: a
//! [`WorkerPool`] of that many threads is built once per simulation (or command), the
//! work that parallelises runs inside [`WorkerPool::install`], and the count itself is
//! passed to what sizes its work by it (the FCM backend's block split). Nothing runs on
//! rayon's global pool, so two simulations with different counts can share a process.
//! A count is at least 1 and at most [`THREADS_PER_CORE`] times the cores this process
//! may use: more threads than that only add scheduling cost to the heavy stages, and an
//! unchecked count (`--threads 99999999999`) would start threads until the machine
//! stalls. The default count ([`default_threads`]) is every core this process may use.

use std::sync::Arc;

/// Threads per available core a run may be given at most.
pub const THREADS_PER_CORE: usize = 4;

/// The cores this process may use (1 if the system cannot say).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The thread count of a simulation or command that names none: one per core.
pub fn default_threads() -> usize {
    cores()
}

/// The most threads a run may be given on this machine.
pub fn max_threads() -> usize {
    cores().saturating_mul(THREADS_PER_CORE)
}

/// `threads` if it is in range, else why not (the caller names the option or field:
/// `--threads = N: ...`).
pub fn check(threads: usize) -> Result<usize, String> {
    let max = max_threads();
    if (1..=max).contains(&threads) {
        Ok(threads)
    } else {
        Err(format!(
            "must be between 1 and {max} ({THREADS_PER_CORE} per core of the {} this \
             process may use)",
            cores()
        ))
    }
}

/// A pool of worker threads of a checked size; clones share the pool.
#[derive(Clone)]
pub struct WorkerPool {
    threads: usize,
    pool: Arc<rayon::ThreadPool>,
}

impl WorkerPool {
    /// A pool of `threads` workers; the error says why the count cannot be used.
    pub fn new(threads: usize) -> Result<Self, String> {
        check(threads)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("wormsim-worker-{i}"))
            .build()
            .map_err(|e| e.to_string())?;
        Ok(Self {
            threads,
            pool: Arc::new(pool),
        })
    }

    /// Its number of workers.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Run `work` in this pool: rayon's parallel iterators inside it use these workers.
    pub fn install<R: Send>(&self, work: impl FnOnce() -> R + Send) -> R {
        self.pool.install(work)
    }
}

impl std::fmt::Debug for WorkerPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkerPool")
            .field("threads", &self.threads)
            .finish()
    }
}
