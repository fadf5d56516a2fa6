//! Scene loading: RON text -> [`schema::Scene`] (syntax and type errors with
//! file:line:col) -> [`resolve::ResolvedScene`] (semantic validation, every problem named
//! by field, value and place, and the dimensional numbers the engine runs on).

pub mod locate;
mod overlap;
pub mod overrides;
pub mod resolve;
pub mod schema;
pub mod swarm;
mod syntax;

use std::fmt;
use std::path::{Path, PathBuf};
use thiserror::Error;

pub use resolve::{ResolvedPillar, ResolvedScene, ResolvedWorm};
pub use schema::Scene;

/// One semantic problem in a scene: which field, what value, why, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Field path, e.g. `worms[0].bead_radius`.
    pub field: String,
    /// The offending value as written or derived.
    pub value: String,
    /// What is wrong and, where useful, what would be right.
    pub reason: String,
    /// `file:line:col` of the field (or of its nearest written ancestor).
    pub location: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} = {}: {}",
            self.location, self.field, self.value, self.reason
        )
    }
}

/// Why a scene could not be loaded.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{file}: cannot read the scene: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// RON syntax or type error (unknown field, wrong type, unknown enum variant, ...).
    #[error("{file}:{line}:{column}: {message}")]
    Syntax {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// The scene parses but describes something the engine cannot run.
    #[error("{}", format_problems(.0))]
    Invalid(Vec<Problem>),
}

fn format_problems(problems: &[Problem]) -> String {
    let lines: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
    lines.join("\n")
}

/// A scene as read from its file, with the text kept for the output metadata.
#[derive(Debug, Clone)]
pub struct SceneSource {
    /// The file the scene came from (or a label such as `<inline>`).
    pub path: PathBuf,
    /// The RON text.
    pub text: String,
    /// The parsed scene.
    pub scene: Scene,
    /// The `--set` overrides applied to the file's text (none for a plain parse).
    pub edits: overrides::Edits,
}

/// The RON dialect of scene files: implicit `Some` so optional fields read naturally.
pub fn ron_options() -> ron::Options {
    ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
}

/// Parse scene text; `label` names the source in error messages. A leading UTF-8
/// byte-order mark (which some editors write) is dropped.
pub fn parse(text: &str, label: &Path) -> Result<SceneSource, SceneError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let scene: Scene = ron_options()
        .from_str(text)
        .map_err(|e| SceneError::Syntax {
            file: label.display().to_string(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: syntax::describe(text, &e),
        })?;
    Ok(SceneSource {
        path: label.to_path_buf(),
        text: text.to_string(),
        scene,
        edits: overrides::Edits::default(),
    })
}

/// Read and parse a scene file.
pub fn read(path: &Path) -> Result<SceneSource, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        file: path.display().to_string(),
        source,
    })?;
    parse(&text, path)
}

/// Read, parse and resolve a scene file.
pub fn load(path: &Path) -> Result<ResolvedScene, SceneError> {
    resolve::resolve(&read(path)?)
}
