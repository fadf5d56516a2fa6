//! One output table as a directory of Parquet parts (DESIGN.md, "Output"): rows are
//! appended as Arrow record batches into `part-NNNNN.parquet.tmp`, and when a part is
//! closed it is finished and renamed to `part-NNNNN.parquet`, so a reader globbing
//! `*.parquet` only ever sees complete files and a killed run keeps every closed part.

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
        let name = format!("part-{:05}.parquet", self.next_part);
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
        Ok(())
    }

    /// Number of the next part to be opened.
    pub fn next_part(&self) -> usize {
        self.next_part
    }
}
