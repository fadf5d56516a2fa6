//! What a resume checks before it writes: every part a checkpoint counts (its
//! [`OutputCounters`]) exists, opens, holds the recorded rows and step range and carries
//! the checkpoint's scene in its `wormsim.scene` metadata; every other file of a table
//! directory is either an unfinished `.tmp` part or a closed part provably written after
//! the checkpoint (same scene, first step after the checkpoint's step), and only those
//! may be removed. Anything else is reported, never deleted or written over.

use super::part::{self, PartRecord};
use super::{OutputCounters, TABLES};
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::fs::File;
use std::path::{Path, PathBuf};

/// The metadata key of the scene text every output file carries.
const SCENE_KEY: &str = "wormsim.scene";

/// What a part on disk holds, read back from it.
struct PartContents {
    record: Option<PartRecord>,
    scene: Option<String>,
}

/// Read `path` back: its row count and step range (decoding the whole `step` column,
/// so a damaged page is found too) and its scene metadata.
fn read_part(path: &Path) -> Result<PartContents, String> {
    let file = File::open(path).map_err(|e| format!("cannot open it: {e}"))?;
    let unreadable = |e: parquet::errors::ParquetError| format!("not readable Parquet: {e}");
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(unreadable)?;
    let scene = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .into_iter()
        .flatten()
        .find(|kv| kv.key == SCENE_KEY)
        .and_then(|kv| kv.value.clone());
    let step = builder
        .schema()
        .index_of("step")
        .map_err(|_| "it has no `step` column".to_string())?;
    let mask = ProjectionMask::roots(builder.parquet_schema(), [step]);
    let reader = builder.with_projection(mask).build().map_err(unreadable)?;
    let mut record: Option<PartRecord> = None;
    for batch in reader {
        let batch = batch.map_err(|e| format!("not readable Parquet: {e}"))?;
        if part::step_column(&batch).is_none() {
            return Err("its `step` column is not u64".into());
        }
        if let Some(added) = PartRecord::of(&batch) {
            record = Some(match record {
                Some(r) => r.extended(added),
                None => added,
            });
        }
    }
    Ok(PartContents { record, scene })
}

/// How a part's content differs from its record, if it does.
fn mismatch(found: Option<PartRecord>, expected: &PartRecord) -> Option<String> {
    let describe =
        |r: &PartRecord| format!("{} rows, steps {}..={}", r.rows, r.first_step, r.last_step);
    match found {
        Some(found) if found == *expected => None,
        Some(found) => Some(format!(
            "holds {}, the checkpoint recorded {}",
            describe(&found),
            describe(expected)
        )),
        None => Some(format!(
            "holds no rows, the checkpoint recorded {}",
            describe(expected)
        )),
    }
}

/// Check the run in `directory` against the checkpoint's `counters`, taken at step
/// `checkpoint_step` of a run of `scene_text`. Returns the files a resume may remove
/// (unfinished parts and parts written after the checkpoint), or every problem found,
/// one line each, naming the file.
pub fn verify(
    directory: &Path,
    counters: &OutputCounters,
    scene_text: &str,
    checkpoint_step: u64,
) -> Result<Vec<PathBuf>, Vec<String>> {
    let mut problems = Vec::new();
    let mut removable = Vec::new();
    for table in TABLES {
        let table_dir = directory.join(table);
        let counted = counters.parts(table);
        for (number, expected) in counted.iter().enumerate() {
            let path = table_dir.join(part::part_name(number));
            let problem = match read_part(&path) {
                Err(e) if !path.exists() => Some(format!("missing ({e})")),
                Err(e) => Some(e),
                Ok(found) if found.scene.as_deref() != Some(scene_text) => {
                    Some("written by another scene than the checkpoint's".into())
                }
                Ok(found) => mismatch(found.record, expected),
            };
            if let Some(problem) = problem {
                problems.push(format!("{}: {problem}", path.display()));
            }
        }
        let entries = match std::fs::read_dir(&table_dir) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => {
                problems.push(format!("{}: cannot list it: {e}", table_dir.display()));
                continue;
            }
        };
        let mut names: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        names.sort();
        for path in names {
            let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            if name.ends_with(".parquet.tmp") {
                removable.push(path);
                continue;
            }
            let Some(number) = part::part_number(name).filter(|&n| n >= counted.len()) else {
                continue;
            };
            let later = match read_part(&path) {
                Err(e) => Err(e),
                Ok(found) if found.scene.as_deref() != Some(scene_text) => {
                    Err("written by another scene than the checkpoint's".into())
                }
                Ok(found) => match found.record {
                    Some(r) if r.first_step > checkpoint_step => Ok(()),
                    Some(r) => Err(format!(
                        "starts at step {}, not after the checkpoint's step {checkpoint_step}",
                        r.first_step
                    )),
                    None => Err("holds no rows".into()),
                },
            };
            match later {
                Ok(()) => removable.push(path),
                Err(e) => problems.push(format!(
                    "{}: part {number} is not counted by the checkpoint (it counts {}) and is \
                     not provably written after it: {e}",
                    path.display(),
                    counted.len()
                )),
            }
        }
    }
    if problems.is_empty() {
        Ok(removable)
    } else {
        Err(problems)
    }
}
