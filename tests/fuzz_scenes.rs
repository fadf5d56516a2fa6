//! A mutation fuzzer of the scene parser, validator and locator on the stable toolchain
//! (cargo-fuzz needs nightly). It starts from the shipped scenes (`scenes/*.ron`), the
//! committed corpus (`tests/scenes/fuzz_corpus/*.ron`) and the malformed scenes, applies
//! random byte and token mutations (deletions, insertions of RON punctuation and of words
//! from the seeds, interesting numbers, duplicated and deeply bracketed ranges, splices of
//! two inputs, truncation, stray bytes) and requires, for every input, that
//! `scene::parse` + `resolve::resolve` (and the locator on the raw text) neither panic nor
//! take longer than [`PER_INPUT_LIMIT`], and that every error says where it is. Inputs
//! that reach an outcome not seen before (a new kind of syntax error, a new problem
//! field) join the pool, so mutation reaches deeper than one step from the seeds.
//!
//! By default a fixed number of cases ([`DEFAULT_CASES`], 15-30 s in release) run
//! from a fixed seed, so a run is reproducible. `WORMSIM_FUZZ_SECONDS=60` runs for that
//! long instead; `WORMSIM_FUZZ_SEED=n` picks another sequence (for a longer search:
//! `WORMSIM_FUZZ_SECONDS=60 cargo test --release --test fuzz_scenes`). A failing input is
//! written to `$CARGO_TARGET_TMPDIR/fuzz_failures/` and named in the failure message; once
//! fixed, add it to the corpus.

use std::collections::HashSet;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::time::{Duration, Instant};
use wormsim::scene::locate::SourceMap;
use wormsim::scene::{self, SceneError, resolve};

/// The longest any one input may take to parse, resolve and locate. A valid scene at the
/// particle limit takes well under a second; anything near this is a hang.
const PER_INPUT_LIMIT: Duration = Duration::from_secs(5);
/// Cases of a default run.
const DEFAULT_CASES: u64 = 300_000;
/// The seed of a default run.
const DEFAULT_SEED: u64 = 0x5eed_f00d;
/// Mutated inputs are cut to this many bytes.
const MAX_INPUT_BYTES: usize = 1 << 16;
/// Inputs kept for further mutation beyond the seeds.
const MAX_POOL: usize = 4096;

/// The label parse errors carry; every message must point into it.
const LABEL: &str = "fuzz.ron";

/// Parse, resolve and locate `text`; returns a summary of the outcome (the kind of
/// error, with numbers and quoted text left out) and panics if a message lacks its place.
fn exercise(text: &str) -> String {
    SourceMap::scan(text);
    let source = match scene::parse(text, Path::new(LABEL)) {
        Ok(source) => source,
        Err(error) => return summarise(&error),
    };
    match resolve::resolve(&source) {
        Ok(resolved) => {
            assert!(!resolved.settings_ron().is_empty());
            "resolved".into()
        }
        Err(error) => summarise(&error),
    }
}

/// The outcome of a failed load, checked for its file:line:col and reduced to its kind.
fn summarise(error: &SceneError) -> String {
    match error {
        SceneError::Syntax {
            file,
            line,
            column,
            message,
        } => {
            assert!(file == LABEL && *line >= 1 && *column >= 1, "{error}");
            format!("syntax {}", kind_of(message))
        }
        SceneError::Invalid(problems) => {
            assert!(!problems.is_empty());
            let mut kinds: Vec<String> = problems
                .iter()
                .map(|p| {
                    assert!(points_into_the_file(&p.location), "no file:line:col in {p}");
                    let said = [&p.field, &p.value, &p.reason];
                    assert!(said.iter().all(|s| !s.is_empty()), "{p}");
                    format!("{} {}", kind_of(&p.field), kind_of(&p.reason))
                })
                .collect();
            kinds.sort();
            kinds.dedup();
            format!("invalid {}", kinds.join("; "))
        }
        SceneError::Io { .. } => panic!("parsing text cannot fail to read: {error}"),
    }
}

/// Whether `location` is `fuzz.ron:LINE:COLUMN` with both at least 1.
fn points_into_the_file(location: &str) -> bool {
    let Some(place) = location
        .strip_prefix(LABEL)
        .and_then(|p| p.strip_prefix(':'))
    else {
        return false;
    };
    let numbers: Vec<Option<usize>> = place.split(':').map(|n| n.parse().ok()).collect();
    matches!(numbers[..], [Some(line), Some(column)] if line >= 1 && column >= 1)
}

/// What kind of error a message is: its text before any quoted excerpt, digits removed.
fn kind_of(message: &str) -> String {
    let stable = message.split(['`', '"']).next().unwrap_or_default();
    stable.chars().filter(|c| !c.is_ascii_digit()).collect()
}

/// The outcome of one input.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// It returned this summary.
    Finished(String),
    /// It panicked with this message.
    Panicked(String),
    /// It did not finish within the limit.
    TimedOut,
}

/// A thread that runs the target on one input at a time, so a hang can be timed out.
struct Worker {
    inputs: Sender<String>,
    results: Receiver<Result<String, String>>,
}

impl Worker {
    fn spawn(target: fn(&str) -> String) -> Self {
        let (inputs, next_input) = channel::<String>();
        let (send_result, results) = channel();
        std::thread::spawn(move || {
            for input in next_input {
                let result = catch_unwind(AssertUnwindSafe(|| target(&input))).map_err(|payload| {
                    payload
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_else(|| "non-string panic payload".into())
                });
                if send_result.send(result).is_err() {
                    return;
                }
            }
        });
        Self { inputs, results }
    }

    fn run(&self, input: String, limit: Duration) -> Outcome {
        if self.inputs.send(input).is_err() {
            return Outcome::Panicked("the worker thread is gone".into());
        }
        match self.results.recv_timeout(limit) {
            Ok(Ok(summary)) => Outcome::Finished(summary),
            Ok(Err(message)) => Outcome::Panicked(message),
            Err(RecvTimeoutError::Timeout) => Outcome::TimedOut,
            Err(RecvTimeoutError::Disconnected) => {
                Outcome::Panicked("the worker thread died".into())
            }
        }
    }
}

/// SplitMix64: small, fast and reproducible.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in 0..n (n > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Numbers that sit on limits, overflow or are not numbers at all.
const INTERESTING_NUMBERS: &[&str] = &[
    "0",
    "-0.0",
    "1",
    "-1",
    "2",
    "1.5",
    "2.2",
    "999",
    "1000",
    "1001",
    "10000",
    "10001",
    "1000000000000",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775808",
    "1e308",
    "-1e308",
    "1e309",
    "5e-324",
    "1e-300",
    "1e-9",
    "NaN",
    "inf",
    "-inf",
    "+1",
    "0x10",
    "1_000",
    "1e",
    ".5",
    "1.",
    "0.0000001",
];

/// Punctuation and pieces of RON syntax, including ones that open strings and comments.
const PIECES: &[&str] = &[
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "\"",
    "'",
    "/*",
    "*/",
    "//",
    "\n",
    " ",
    "r#\"",
    "\"#",
    "#![enable(implicit_some)]",
    "Some(",
    "None",
    "true",
    "b\"",
    "\\",
    "\u{feff}",
    "\u{1F41B}",
    "\u{e9}",
    "\r\n",
    "\t",
    "\0",
];

/// The mutation engine: the seeds, the pool of interesting inputs and the words to use.
struct Mutator {
    rng: Rng,
    pool: Vec<Vec<u8>>,
    seeds: usize,
    words: Vec<String>,
}

impl Mutator {
    fn new(seed: u64, seeds: Vec<Vec<u8>>) -> Self {
        let mut words: Vec<String> = seeds
            .iter()
            .flat_map(|s| {
                String::from_utf8_lossy(s)
                    .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .filter(|w| !w.is_empty())
                    .map(String::from)
                    .collect::<Vec<_>>()
            })
            .collect();
        words.sort();
        words.dedup();
        Self {
            rng: Rng(seed),
            seeds: seeds.len(),
            pool: seeds,
            words,
        }
    }

    /// Keep `input` for further mutation (replacing an earlier find once the pool is full).
    fn keep(&mut self, input: Vec<u8>) {
        if self.pool.len() < self.seeds + MAX_POOL {
            self.pool.push(input);
        } else {
            let slot = self.seeds + self.rng.below(MAX_POOL);
            self.pool[slot] = input;
        }
    }

    /// A pool entry, the shorter of two drawn: short inputs mutate and run faster.
    fn pick_short(&mut self) -> Vec<u8> {
        let a = self.rng.below(self.pool.len());
        let b = self.rng.below(self.pool.len());
        let shorter = if self.pool[a].len() <= self.pool[b].len() {
            a
        } else {
            b
        };
        self.pool[shorter].clone()
    }

    /// A new input: a pool entry with one to four mutations.
    fn next_input(&mut self) -> Vec<u8> {
        let mut input = self.pick_short();
        for _ in 0..=self.rng.below(4) {
            self.mutate(&mut input);
        }
        input.truncate(MAX_INPUT_BYTES);
        input
    }

    fn mutate(&mut self, input: &mut Vec<u8>) {
        let len = input.len();
        let at = self.rng.below(len + 1);
        let span = (1 + self.rng.below(32)).min(len - at);
        match self.rng.below(11) {
            0 => {
                input.drain(at..at + span);
            }
            1 => {
                let piece = self.rng.pick(PIECES).as_bytes();
                input.splice(at..at, piece.iter().copied());
            }
            2 => {
                let word = self.rng.pick(&self.words).clone();
                input.splice(at..at, word.bytes());
            }
            3 => {
                let (start, end) = word_around(input, at);
                let number = self.rng.pick(INTERESTING_NUMBERS).as_bytes();
                input.splice(start..end, number.iter().copied());
            }
            4 => {
                let (start, end) = word_around(input, at);
                let word = self.rng.pick(&self.words).clone();
                input.splice(start..end, word.bytes());
            }
            5 => {
                let copy: Vec<u8> = input[at..at + span].to_vec();
                let to = self.rng.below(len + 1);
                let most = if self.rng.below(8) == 0 { 1000 } else { 3 };
                let times = 1 + self.rng.below(most);
                input.splice(
                    to..to,
                    copy.iter().copied().cycle().take(copy.len() * times),
                );
            }
            6 => input.truncate(at),
            7 => {
                let other = self.pick_short();
                let from = self.rng.below(other.len() + 1);
                input.truncate(at);
                input.extend_from_slice(&other[from..]);
            }
            8 => {
                if at < len {
                    input[at] = self.rng.next() as u8;
                }
            }
            9 => {
                let (open, close) = *self.rng.pick(&[(b'(', b')'), (b'[', b']'), (b'{', b'}')]);
                let depth = 1 + self.rng.below(300);
                input.splice(at + span..at + span, std::iter::repeat_n(close, depth));
                input.splice(at..at, std::iter::repeat_n(open, depth));
            }
            _ => {
                let piece = self.rng.pick(PIECES).as_bytes();
                let (start, end) = (at, at + span);
                input.splice(start..end, piece.iter().copied());
            }
        }
    }
}

/// The word (identifier or number) containing byte `at`, or an empty range there.
fn word_around(input: &[u8], at: usize) -> (usize, usize) {
    let is_word = |b: &u8| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'-' | b'+');
    let start = input[..at]
        .iter()
        .rposition(|b| !is_word(b))
        .map_or(0, |k| k + 1);
    let end = input[at..]
        .iter()
        .position(|b| !is_word(b))
        .map_or(input.len(), |k| at + k);
    (start, end)
}

/// The `.ron` files of `dir`, sorted by name, with their bytes.
fn ron_files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| path.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (path, bytes)
        })
        .collect()
}

/// Write a failing input where it can be picked up, and return the path.
fn save_failure(input: &[u8]) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz_failures");
    let hash = input.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3)
    });
    let path = dir.join(format!("failure-{hash:016x}.ron"));
    std::fs::create_dir_all(&dir)
        .and_then(|()| std::fs::write(&path, input))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    path
}

/// How long or how many cases to run.
enum Budget {
    Cases(u64),
    Time(Duration),
}

fn env_number(name: &str) -> Option<u64> {
    let value = std::env::var(name).ok()?;
    Some(
        value
            .trim()
            .parse()
            .unwrap_or_else(|e| panic!("{name}={value:?}: {e}")),
    )
}

#[test]
fn no_input_makes_check_panic_or_hang() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut seeds = ron_files(&root.join("scenes"));
    seeds.extend(ron_files(&root.join("tests/scenes/fuzz_corpus")));
    seeds.extend(ron_files(&root.join("tests/scenes/malformed")));
    assert!(seeds.len() > 10, "the fuzz seeds are missing");
    let worker = Worker::spawn(exercise);
    let run = |input: &[u8]| {
        let text = String::from_utf8_lossy(input).into_owned();
        let outcome = worker.run(text, PER_INPUT_LIMIT);
        if let Outcome::Finished(summary) = outcome {
            return summary;
        }
        let saved = save_failure(input);
        panic!("{outcome:?} on the input saved in {}", saved.display());
    };

    let mut seen: HashSet<String> = seeds.iter().map(|(_, bytes)| run(bytes)).collect();

    let seed = env_number("WORMSIM_FUZZ_SEED").unwrap_or(DEFAULT_SEED);
    let budget = match env_number("WORMSIM_FUZZ_SECONDS") {
        Some(seconds) => Budget::Time(Duration::from_secs(seconds)),
        None => Budget::Cases(DEFAULT_CASES),
    };
    let mut mutator = Mutator::new(seed, seeds.into_iter().map(|(_, bytes)| bytes).collect());
    let started = Instant::now();
    let mut cases = 0u64;
    while match budget {
        Budget::Cases(n) => cases < n,
        Budget::Time(limit) => started.elapsed() < limit,
    } {
        let input = mutator.next_input();
        if seen.insert(run(&input)) {
            mutator.keep(input);
        }
        cases += 1;
    }
    eprintln!(
        "fuzz_scenes: seed {seed}, {cases} cases in {:.1} s, {} distinct outcomes, pool {}",
        started.elapsed().as_secs_f64(),
        seen.len(),
        mutator.pool.len()
    );
    assert!(
        seen.len() > 50,
        "the mutations reach too few outcomes: {seen:#?}"
    );
}

#[test]
fn the_largest_scene_allowed_resolves_within_the_input_limit() {
    // Fifty worms of MAX_BEADS_PER_WORM beads, side by side: MAX_PARTICLES beads, every
    // near pair of them checked for overlap.
    let worms: Vec<String> = (0..resolve::MAX_PARTICLES / resolve::MAX_BEADS_PER_WORM)
        .map(|i| {
            let y = 10 * i;
            format!("(beads: 1000, bending: Modulus(1.0), placement: (head: (0.0, {y}.0, 0.0)))")
        })
        .collect();
    let text = format!(
        "Scene(worms: [{}], time: (step: Dt(0.001), duration: Time(0.01)), \
         output: (frame_interval: Steps(1)))",
        worms.join(", ")
    );
    let source = scene::parse(&text, Path::new(LABEL)).unwrap_or_else(|e| panic!("{e}"));
    let resolved = resolve::resolve(&source).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(resolved.bead_count(), resolve::MAX_PARTICLES);
    let outcome = Worker::spawn(exercise).run(text, PER_INPUT_LIMIT);
    assert_eq!(outcome, Outcome::Finished("resolved".into()));
}

#[test]
fn the_harness_reports_panics_and_hangs() {
    let panicking = Worker::spawn(|_| panic!("boom"));
    assert_eq!(
        panicking.run(String::new(), PER_INPUT_LIMIT),
        Outcome::Panicked("boom".into())
    );
    let hanging = Worker::spawn(|_| {
        std::thread::sleep(Duration::from_secs(2));
        String::new()
    });
    assert_eq!(
        hanging.run(String::new(), Duration::from_millis(50)),
        Outcome::TimedOut
    );
    let fine = Worker::spawn(exercise);
    let outcome = fine.run("Scene(".into(), PER_INPUT_LIMIT);
    assert!(
        matches!(&outcome, Outcome::Finished(s) if s.starts_with("syntax the file ends inside")),
        "{outcome:?}"
    );
}

#[test]
fn mutations_are_reproducible_from_the_seed() {
    let seeds = vec![
        b"Scene(worms: [(beads: 15)])".to_vec(),
        b"(a: 1.0)".to_vec(),
    ];
    let mut first = Mutator::new(7, seeds.clone());
    let mut second = Mutator::new(7, seeds);
    for _ in 0..1000 {
        assert_eq!(first.next_input(), second.next_input());
    }
}
