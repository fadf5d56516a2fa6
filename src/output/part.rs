//! One output table as a directory of Parquet parts (DESIGN.md, "Output"): rows are
//! appended as Arrow record batches into `part-NNNNN.parquet.tmp`, and when a part is
//! closed it is finished, synced and renamed to `part-NNNNN.parquet` (the directory
//! synced after the rename), so a reader globbing `*.parquet` only ever sees complete
//! files and a killed run, or a machine that lost power, keeps every closed part. A
//! resumed run first clears what its checkpoint does not cover (see `verify`). Each
//! closed part leaves a [`PartRecord`] (rows, first and last step) that the checkpoint
//! keeps, so a resume can verify the parts it continues.

use arrow_array::{Array, RecordBatch, UInt64Array};
use arrow_schema::SchemaRef;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use thiserror::Error;

/// An output file could not be written.
#[derive(Debug, Error)]
pub enum OutputError {
    /// A filesystem operation failed.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The Parquet writer failed.
    #[error("{path}: {source}")]
    Parquet {
        path: String,
        #[source]
        source: parquet::errors::ParquetError,
    },
    /// The flow field of a frame could not be sampled.
    #[error("flow output: {0}")]
    Flow(String),
    /// A batch without the `step` column every table carries.
    #[error("{path}: a batch has no u64 `step` column")]
    NoStepColumn { path: String },
}

/// What one closed part holds, as the checkpoint records it: its row count and the step
/// numbers of its first and last rows (every table has a `step` column).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PartRecord {
    /// Rows in the part.
    pub rows: u64,
    /// The `step` of its first row.
    pub first_step: u64,
    /// The `step` of its last row.
    pub last_step: u64,
}

impl PartRecord {
    /// The record of `batch` alone; `None` if it has no rows or no u64 `step` column.
    pub(super) fn of(batch: &RecordBatch) -> Option<Self> {
        let steps = step_column(batch)?;
        let rows = steps.len();
        (rows > 0).then(|| Self {
            rows: rows as u64,
            first_step: steps.value(0),
            last_step: steps.value(rows - 1),
        })
    }

    /// This part followed by the rows of `next`.
    pub(super) fn extended(self, next: Self) -> Self {
        Self {
            rows: self.rows + next.rows,
            first_step: self.first_step,
            last_step: next.last_step,
        }
    }
}

/// The `step` column of `batch`, if it has one of type u64.
pub fn step_column(batch: &RecordBatch) -> Option<&UInt64Array> {
    batch
        .column_by_name("step")?
        .as_any()
        .downcast_ref::<UInt64Array>()
}

/// The open part of a table.
struct OpenPart {
    /// Behind a mutex only to make the writer `Sync` (it is used from one thread).
    writer: Mutex<ArrowWriter<File>>,
    temporary: PathBuf,
    finished: PathBuf,
    /// What was written so far (`None` before the first row).
    record: Option<PartRecord>,
}

/// A table written as numbered Parquet parts in one directory.
pub struct PartWriter {
    directory: PathBuf,
    schema: SchemaRef,
    metadata: Vec<KeyValue>,
    /// The closed parts, in order: part `k` is `closed[k]`.
    closed: Vec<PartRecord>,
    open: Option<OpenPart>,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl PartWriter {
    /// A table in `directory` (created if missing) that already holds the closed parts
    /// `closed` (none for a new run); the next part is numbered `closed.len()`.
    pub fn create(
        directory: PathBuf,
        schema: SchemaRef,
        metadata: &[(String, String)],
        closed: Vec<PartRecord>,
    ) -> Result<Self, OutputError> {
        std::fs::create_dir_all(&directory).map_err(io_error(&directory))?;
        Ok(Self {
            directory,
            schema,
            metadata: metadata
                .iter()
                .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
                .collect(),
            closed,
            open: None,
        })
    }

    /// Append rows, opening a new part if none is open.
    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), OutputError> {
        if self.open.is_none() {
            self.open = Some(self.open_part()?);
        }
        if let Some(open) = self.open.as_mut() {
            let path = || open.temporary.display().to_string();
            let Some(added) = PartRecord::of(batch) else {
                return Err(OutputError::NoStepColumn { path: path() });
            };
            let writer = open.writer.get_mut().unwrap_or_else(|p| p.into_inner());
            writer.write(batch).map_err(|source| OutputError::Parquet {
                path: path(),
                source,
            })?;
            open.record = Some(match open.record {
                Some(record) => record.extended(added),
                None => added,
            });
        }
        Ok(())
    }

    fn open_part(&mut self) -> Result<OpenPart, OutputError> {
        let name = part_name(self.closed.len());
        let finished = self.directory.join(&name);
        let temporary = self.directory.join(format!("{name}.tmp"));
        let file = File::create(&temporary).map_err(io_error(&temporary))?;
        let properties = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_created_by(format!("wormsim {}", env!("CARGO_PKG_VERSION")))
            .set_key_value_metadata(Some(self.metadata.clone()))
            .build();
        let writer = ArrowWriter::try_new(file, self.schema.clone(), Some(properties)).map_err(
            |source| OutputError::Parquet {
                path: temporary.display().to_string(),
                source,
            },
        )?;
        Ok(OpenPart {
            writer: Mutex::new(writer),
            temporary,
            finished,
            record: None,
        })
    }

    /// Finish the open part (if any) and rename it into place.
    pub fn close_part(&mut self) -> Result<(), OutputError> {
        let Some(open) = self.open.take() else {
            return Ok(());
        };
        let OpenPart {
            writer,
            temporary,
            finished,
            record,
        } = open;
        let writer = writer.into_inner().unwrap_or_else(|p| p.into_inner());
        let file = writer.into_inner().map_err(|source| OutputError::Parquet {
            path: temporary.display().to_string(),
            source,
        })?;
        file.sync_all().map_err(io_error(&temporary))?;
        std::fs::rename(&temporary, &finished).map_err(io_error(&finished))?;
        // Make the rename durable before a checkpoint can count this part as closed.
        File::open(&self.directory)
            .and_then(|d| d.sync_all())
            .map_err(io_error(&self.directory))?;
        // A part is only opened to take rows, so it always has a record.
        self.closed.extend(record);
        Ok(())
    }

    /// The closed parts so far.
    pub fn closed(&self) -> &[PartRecord] {
        &self.closed
    }
}

/// The file name of part `number`.
pub fn part_name(number: usize) -> String {
    format!("part-{number:05}.parquet")
}

/// The number of a closed part from its file name, if it is one.
pub fn part_number(name: &str) -> Option<usize> {
    name.strip_prefix("part-")?
        .strip_suffix(".parquet")?
        .parse()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn part_names_round_trip() {
        assert_eq!(part_number(&part_name(42)), Some(42));
        assert_eq!(part_number("part-00042.parquet.tmp"), None);
        assert_eq!(part_number("notes.txt"), None);
    }
}
