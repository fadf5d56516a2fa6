//! Helpers of the `robust_*` tests: the real `wormsim` binary, fresh directories, small
//! scenes, and a run's Parquet tables read back with the `parquet` crate, every data
//! column as raw bits (everything but `wall_seconds`), parts concatenated in order.

#![allow(dead_code)]

use arrow_array::{Array, Float64Array, ListArray, RecordBatch, UInt32Array, UInt64Array};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The binary under test.
pub fn wormsim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wormsim"))
}

/// Run the binary to completion with `args`.
pub fn run<const N: usize>(args: [&OsStr; N]) -> Output {
    wormsim()
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run wormsim {args:?}: {e}"))
}

/// Start the binary with `args`, its output captured.
pub fn spawn<const N: usize>(args: [&OsStr; N]) -> Child {
    wormsim()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start wormsim {args:?}: {e}"))
}

/// `text` as a command-line argument.
pub fn arg(text: &str) -> &OsStr {
    OsStr::new(text)
}

/// Exit code, stdout and stderr as one message for assertions.
pub fn describe(output: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        output.status.code(),
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// An empty directory of this test binary's scratch space.
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    if dir.exists() {
        std::fs::remove_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    }
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// Write `text` as `name` in `dir` and return its path.
pub fn write_scene(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    path
}

/// The text of a scene in `scenes/`.
pub fn shipped_scene(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A 10-bead swimmer with `Rpy` and the default `Bdf2` scheme: `periods` periods of 300
/// steps, a frame every 2 steps, 50 frames to a part (so a part closes every 100 steps).
pub fn small_swimmer(periods: f64) -> String {
    format!(
        "Scene(
    name: \"small_swimmer\",
    worms: [(beads: 10, bending: WormNumber(20.0),
             gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)))],
    hydrodynamics: Rpy,
    time: (step: StepsPerPeriod(300), duration: Periods({periods:?})),
    output: (frame_interval: Steps(2), frames_per_part: 50),
)
"
    )
}

/// Poll until `path` exists; panics after `limit` (a hung run, not a slow one).
pub fn wait_for(path: &Path, child: &mut Child, limit: Duration) {
    let start = Instant::now();
    while !path.exists() {
        if let Ok(Some(status)) = child.try_wait() {
            panic!(
                "wormsim ended ({status}) before {} appeared",
                path.display()
            );
        }
        assert!(
            start.elapsed() < limit,
            "{} did not appear within {limit:?}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A pseudo-random duration below `limit`, seeded from the clock; printed so a failure
/// can be replayed by hand.
pub fn random_delay(limit: Duration) -> Duration {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos() as u64)
        .unwrap_or(0);
    // One round of splitmix64 so consecutive seeds spread out.
    let mut z = nanos.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    let delay = Duration::from_micros(z % limit.as_micros().max(1) as u64);
    eprintln!("random delay: {delay:?} (seed {nanos})");
    delay
}

/// One table: column name -> every value as raw bits, all parts in order.
pub type Columns = BTreeMap<String, Vec<u64>>;

fn bits(array: &dyn Array) -> Vec<u64> {
    let any = array.as_any();
    if let Some(a) = any.downcast_ref::<Float64Array>() {
        a.values().iter().map(|v| v.to_bits()).collect()
    } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
        a.values().to_vec()
    } else if let Some(a) = any.downcast_ref::<UInt32Array>() {
        a.values().iter().map(|&v| v as u64).collect()
    } else if let Some(a) = any.downcast_ref::<ListArray>() {
        // Row by row, its length then its values: comparable whatever the part boundaries.
        (0..a.len())
            .flat_map(|row| {
                let values = bits(a.value(row).as_ref());
                std::iter::once(values.len() as u64).chain(values)
            })
            .collect()
    } else {
        panic!("unexpected column type {:?}", array.data_type())
    }
}

/// Every record batch of one Parquet file (panics if it is not readable).
pub fn read_part(path: &Path) -> Vec<RecordBatch> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .collect::<Result<Vec<_>, _>>()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The files of a table directory, sorted by name.
pub fn files(table: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(table)
        .unwrap_or_else(|e| panic!("{}: {e}", table.display()))
        .map(|e| e.map(|e| e.path()).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    files.sort();
    files
}

/// The closed parts of a table, checking that they are numbered 0, 1, 2, ...
pub fn parts(table: &Path) -> Vec<PathBuf> {
    let parts: Vec<PathBuf> = files(table)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    for (n, part) in parts.iter().enumerate() {
        let expected = format!("part-{n:05}.parquet");
        assert!(
            part.ends_with(&expected),
            "{}: expected {expected}",
            part.display()
        );
    }
    parts
}

/// One table of a run: its closed parts read back and concatenated.
pub fn read_table(table: &Path) -> Columns {
    let mut columns = Columns::new();
    for part in parts(table) {
        for batch in read_part(&part) {
            for (field, array) in batch.schema().fields().iter().zip(batch.columns()) {
                if field.name() != "wall_seconds" {
                    columns
                        .entry(field.name().clone())
                        .or_default()
                        .extend(bits(array.as_ref()));
                }
            }
        }
    }
    columns
}

/// Every table of the run directory `out`.
pub fn read_run(out: &Path) -> BTreeMap<String, Columns> {
    ["beads", "worms", "steps", "pillars"]
        .into_iter()
        .filter(|t| out.join(t).exists())
        .map(|t| (t.to_string(), read_table(&out.join(t))))
        .collect()
}

/// Leftover unfinished parts anywhere in the run directory `out`.
pub fn temporary_files(out: &Path) -> Vec<PathBuf> {
    ["beads", "worms", "steps", "pillars"]
        .into_iter()
        .map(|t| out.join(t))
        .filter(|t| t.exists())
        .flat_map(|t| files(&t))
        .filter(|p| p.extension().is_some_and(|e| e == "tmp"))
        .collect()
}

/// Assert two runs hold the same tables with bit-identical data columns.
pub fn assert_same_data(left: &Path, right: &Path) {
    let (a, b) = (read_run(left), read_run(right));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "tables differ"
    );
    assert!(
        a.contains_key("beads"),
        "{}: no beads table",
        left.display()
    );
    for (table, columns) in &a {
        let other = &b[table];
        assert_eq!(
            columns.keys().collect::<Vec<_>>(),
            other.keys().collect::<Vec<_>>(),
            "{table}: columns differ"
        );
        for (name, values) in columns {
            assert!(!values.is_empty(), "{table}.{name}: no rows");
            let theirs = &other[name];
            assert_eq!(
                values.len(),
                theirs.len(),
                "{table}.{name}: {} vs {} rows",
                values.len(),
                theirs.len()
            );
            if let Some(row) = values.iter().zip(theirs).position(|(x, y)| x != y) {
                panic!(
                    "{table}.{name} differs first at row {row}: {:#x} vs {:#x}",
                    values[row], theirs[row]
                );
            }
        }
    }
}

/// The largest value of an integer column (a step or frame number).
pub fn column_max(columns: &Columns, name: &str) -> u64 {
    columns[name].iter().copied().max().unwrap_or(0)
}
