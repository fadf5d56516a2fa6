//! Checkpoints: everything needed to continue a run exactly, written as
//! `checkpoint.ron` in the run directory whenever every table has just closed its parts
//! (and when a run ends or is stopped by a signal). It holds the scene text and path (a
//! resumed run re-resolves the scene from this text, not from a file that may have been
//! edited since), the simulation's [`Snapshot`], the output's [`OutputCounters`] and the
//! run's totals for its summary. It is written atomically: `checkpoint.ron.tmp`, fsync,
//! rename over `checkpoint.ron`, fsync of the directory; so a kill at any moment leaves
//! the previous checkpoint or the new one, never a torn file. Its last line is a
//! checksum of everything before it (FNV-1a, 64 bits), so an edited or damaged
//! checkpoint is refused rather than trusted.

use crate::engine::Simulation;
use crate::output::OutputCounters;
use crate::run::RunTotals;
use crate::scene::{self, ResolvedScene, SceneError};
use crate::snapshot::Snapshot;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The checkpoint's file name in the run directory.
pub const FILE_NAME: &str = "checkpoint.ron";

/// The layout version of the checkpoint file; bumped when fields change incompatibly.
pub const FORMAT: u32 = 3;

/// What the checksum line starts with (a RON comment, so the file stays RON).
const CHECKSUM_PREFIX: &str = "// checksum fnv1a64 ";

/// A run's state at a part boundary (or its end).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`FORMAT`] of the writer.
    pub format: u32,
    /// The engine version that wrote it (a resume needs the same one to be exact).
    pub engine_version: String,
    /// Whether the run reached its last step.
    pub finished: bool,
    /// The scene file the run started from (for messages and metadata).
    pub scene_path: PathBuf,
    /// The scene text the run started from.
    pub scene_text: String,
    /// The output's progress: frames written, next part of each table.
    pub output: OutputCounters,
    /// The run's running totals (for the closing summary).
    pub totals: RunTotals,
    /// The simulation's complete dynamical state.
    pub snapshot: Snapshot,
}

/// A checkpoint could not be written, read or used.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// A filesystem operation failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The checkpoint could not be put into RON.
    #[error("{path}: cannot write the checkpoint: {message}")]
    Encode { path: PathBuf, message: String },
    /// The file is not a checkpoint this version can read.
    #[error("{path}: not a readable checkpoint: {message}")]
    Parse { path: PathBuf, message: String },
    /// The file's content does not match its checksum line.
    #[error(
        "{path}: the checkpoint is damaged or was edited ({message}); it cannot be trusted: \
         start the run again with `wormsim run SCENE --out DIR --overwrite`"
    )]
    Corrupt { path: PathBuf, message: String },
    /// The checkpoint was written by another engine version or format.
    #[error(
        "{path}: written by wormsim {found} (checkpoint format {found_format}); this is \
         wormsim {expected} (format {expected_format}), which cannot continue it exactly"
    )]
    Incompatible {
        path: PathBuf,
        found: String,
        found_format: u32,
        expected: String,
        expected_format: u32,
    },
}

impl Checkpoint {
    /// The checkpoint of `simulation`, a run of `scene`, now.
    pub fn capture(
        scene: &ResolvedScene,
        simulation: &Simulation,
        totals: &RunTotals,
        finished: bool,
    ) -> Self {
        Self {
            format: FORMAT,
            engine_version: env!("CARGO_PKG_VERSION").to_string(),
            finished,
            scene_path: scene.source_path.clone(),
            scene_text: scene.source_text.clone(),
            output: simulation.output_counters().unwrap_or_default(),
            totals: totals.clone(),
            snapshot: simulation.snapshot(),
        }
    }

    /// The scene the run started from, resolved again from the stored text.
    pub fn scene(&self) -> Result<ResolvedScene, SceneError> {
        scene::resolve::resolve(&scene::parse(&self.scene_text, &self.scene_path)?)
    }

    /// Refuse a checkpoint this engine cannot continue bit for bit.
    pub fn check_compatible(&self, path: &Path) -> Result<(), CheckpointError> {
        let expected = env!("CARGO_PKG_VERSION");
        if self.format == FORMAT && self.engine_version == expected {
            return Ok(());
        }
        Err(CheckpointError::Incompatible {
            path: path.to_path_buf(),
            found: self.engine_version.clone(),
            found_format: self.format,
            expected: expected.to_string(),
            expected_format: FORMAT,
        })
    }
}

/// The checkpoint path of the run directory `directory`.
pub fn path(directory: &Path) -> PathBuf {
    directory.join(FILE_NAME)
}

fn temporary_path(directory: &Path) -> PathBuf {
    directory.join(format!("{FILE_NAME}.tmp"))
}

/// Write `checkpoint` into `directory` atomically.
pub fn write(directory: &Path, checkpoint: &Checkpoint) -> Result<(), CheckpointError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CheckpointError::Io { path, source }
    };
    let final_path = path(directory);
    let temporary = temporary_path(directory);
    let pretty = ron::ser::PrettyConfig::default().compact_arrays(true);
    // Streamed to the file with its checksum taken on the way, so that a large run's
    // checkpoint never exists as a whole string in memory.
    let file = std::fs::File::create(&temporary).map_err(io(&temporary))?;
    let mut out = ChecksummedWriter::new(std::io::BufWriter::new(file));
    let encoded = ron::ser::to_writer_pretty(&mut out, checkpoint, pretty);
    if let Some(source) = out.failure.take() {
        return Err(io(&temporary)(source));
    }
    encoded.map_err(|e| CheckpointError::Encode {
        path: final_path.clone(),
        message: e.to_string(),
    })?;
    let checksum = format!("\n{CHECKSUM_PREFIX}{:016x}\n", out.hash);
    let mut file = out.inner;
    file.write_all(checksum.as_bytes())
        .map_err(io(&temporary))?;
    let file = file
        .into_inner()
        .map_err(|e| io(&temporary)(e.into_error()))?;
    file.sync_all().map_err(io(&temporary))?;
    drop(file);
    std::fs::rename(&temporary, &final_path).map_err(io(&final_path))?;
    // Make the rename itself durable.
    std::fs::File::open(directory)
        .and_then(|d| d.sync_all())
        .map_err(io(directory))
}

/// Read the checkpoint of `directory`; `None` if it has none.
pub fn read(directory: &Path) -> Result<Option<Checkpoint>, CheckpointError> {
    let path = path(directory);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(CheckpointError::Io { path, source }),
    };
    let content = verified_content(&text).map_err(|message| CheckpointError::Corrupt {
        path: path.clone(),
        message,
    })?;
    ron::from_str(content)
        .map(Some)
        .map_err(|e| CheckpointError::Parse {
            path,
            message: e.to_string(),
        })
}

/// The checkpoint text before its checksum line, if the checksum matches it.
fn verified_content(text: &str) -> Result<&str, String> {
    let body = text.strip_suffix('\n').unwrap_or(text);
    let (content, last_line) = body
        .rsplit_once('\n')
        .ok_or_else(|| "it has no checksum line".to_string())?;
    let written = last_line
        .strip_prefix(CHECKSUM_PREFIX)
        .and_then(|hex| u64::from_str_radix(hex, 16).ok())
        .ok_or_else(|| format!("its last line is not a checksum: {last_line:?}"))?;
    let actual = fnv1a64(content.as_bytes());
    if actual == written {
        Ok(content)
    } else {
        Err(format!(
            "checksum {actual:016x} of its content, {written:016x} written"
        ))
    }
}

/// FNV-1a's starting value.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// The 64-bit FNV-1a hash of `bytes` (an integrity check against damage and edits).
fn fnv1a64(bytes: &[u8]) -> u64 {
    fnv1a64_continue(FNV_OFFSET, bytes)
}

/// FNV-1a of `bytes` appended to text whose hash so far is `hash`.
fn fnv1a64_continue(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |hash, &byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The serializer's text on its way to a file: written through, hashed as it passes, and
/// the first I/O error kept (the formatter only sees that writing failed).
struct ChecksummedWriter<W: Write> {
    inner: W,
    hash: u64,
    failure: Option<std::io::Error>,
}

impl<W: Write> ChecksummedWriter<W> {
    fn new(inner: W) -> Self {
        Self {
            inner,
            hash: FNV_OFFSET,
            failure: None,
        }
    }
}

impl<W: Write> std::fmt::Write for ChecksummedWriter<W> {
    fn write_str(&mut self, text: &str) -> std::fmt::Result {
        if self.failure.is_some() {
            return Err(std::fmt::Error);
        }
        match self.inner.write_all(text.as_bytes()) {
            Ok(()) => {
                self.hash = fnv1a64_continue(self.hash, text.as_bytes());
                Ok(())
            }
            Err(e) => {
                self.failure = Some(e);
                Err(std::fmt::Error)
            }
        }
    }
}

/// Remove the checkpoint of `directory` (and a leftover temporary), if any.
pub fn remove(directory: &Path) -> Result<(), CheckpointError> {
    for path in [path(directory), temporary_path(directory)] {
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(CheckpointError::Io { path, source: e });
            }
            _ => {}
        }
    }
    Ok(())
}
