//! One output table as a directory of Parquet parts (DESIGN.md, "Output"): rows are
//! appended as Arrow record batches into `part-NNNNN.parquet.tmp`, and when a part is
//! closed it is finished, synced and renamed to `part-NNNNN.parquet` (the directory
//! synced after the rename), so a reader globbing `*.parquet` only ever sees complete
//! files and a killed run, or a machine that lost power, keeps every closed part. A
//! resumed run first clears what its checkpoint does not cover ([`discard_from`]).

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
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
}

/// The open part of a table.
struct OpenPart {
    /// Behind a mutex only to make the writer `Sync` (it is used from one thread).
    writer: Mutex<ArrowWriter<File>>,
    temporary: PathBuf,
    finished: PathBuf,
}

/// A table written as numbered Parquet parts in one directory.
pub struct PartWriter {
    directory: PathBuf,
    schema: SchemaRef,
    metadata: Vec<KeyValue>,
    next_part: usize,
    open: Option<OpenPart>,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl PartWriter {
    /// A table in `directory` (created if missing), parts numbered from `first_part`.
    pub fn create(
        directory: PathBuf,
        schema: SchemaRef,
        metadata: &[(String, String)],
        first_part: usize,
    ) -> Result<Self, OutputError> {
        std::fs::create_dir_all(&directory).map_err(io_error(&directory))?;
        Ok(Self {
            directory,
            schema,
            metadata: metadata
                .iter()
                .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
                .collect(),
            next_part: first_part,
            open: None,
        })
    }

    /// Append rows, opening a new part if none is open.
    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), OutputError> {
        if self.open.is_none() {
            self.open = Some(self.open_part()?);
        }
        if let Some(open) = self.open.as_mut() {
            let writer = open.writer.get_mut().unwrap_or_else(|p| p.into_inner());
            writer.write(batch).map_err(|source| OutputError::Parquet {
                path: open.temporary.display().to_string(),
                source,
            })?;
        }
        Ok(())
    }

    fn open_part(&mut self) -> Result<OpenPart, OutputError> {
        let name = part_name(self.next_part);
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
        self.next_part += 1;
        Ok(OpenPart {
            writer: Mutex::new(writer),
            temporary,
            finished,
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
            .map_err(io_error(&self.directory))
    }

    /// Number of the next part to be opened.
    pub fn next_part(&self) -> usize {
        self.next_part
    }
}

/// The file name of part `number`.
fn part_name(number: usize) -> String {
    format!("part-{number:05}.parquet")
}

/// The number of a closed part from its file name, if it is one.
fn part_number(name: &str) -> Option<usize> {
    name.strip_prefix("part-")?
        .strip_suffix(".parquet")?
        .parse()
        .ok()
}

/// Remove from the table directory `directory` every unfinished part (`*.parquet.tmp`)
/// and every closed part numbered `first` or later, returning the paths removed. A
/// missing directory holds nothing to remove.
pub fn discard_from(directory: &Path, first: usize) -> Result<Vec<PathBuf>, OutputError> {
    let entries = match std::fs::read_dir(directory) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_error(directory)(e)),
    };
    let mut removed = Vec::new();
    for entry in entries {
        let path = entry.map_err(io_error(directory))?.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        let stale = name.ends_with(".parquet.tmp") || part_number(name).is_some_and(|n| n >= first);
        if stale {
            std::fs::remove_file(&path).map_err(io_error(&path))?;
            removed.push(path);
        }
    }
    removed.sort();
    Ok(removed)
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

    /// Unfinished parts and parts from `first` on go; earlier parts and other files stay.
    #[test]
    fn discard_from_keeps_the_parts_before_first() {
        let directory =
            std::env::temp_dir().join(format!("wormsim-discard-{}", std::process::id()));
        std::fs::create_dir_all(&directory).unwrap();
        for name in [
            "part-00000.parquet",
            "part-00001.parquet",
            "part-00002.parquet",
            "part-00003.parquet.tmp",
            "notes.txt",
        ] {
            std::fs::write(directory.join(name), b"x").unwrap();
        }
        let removed = discard_from(&directory, 2).unwrap();
        let names: Vec<_> = removed
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["part-00002.parquet", "part-00003.parquet.tmp"]);
        assert!(directory.join("part-00001.parquet").exists());
        assert!(directory.join("notes.txt").exists());
        std::fs::remove_dir_all(&directory).unwrap();
        assert!(discard_from(&directory, 0).unwrap().is_empty());
    }
}
