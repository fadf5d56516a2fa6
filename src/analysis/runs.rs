//! Finding runs: a run directory is one holding a `worms/` table; a sweep root holds run
//! directories below it in hive-style partitions `ROOT/field=value/field2=value2/`, and
//! every `k=v` path segment between the root and a run names a swept field (a number
//! when the value parses as one, text otherwise). A run below a sweep root whose last
//! attempt failed (its directory keeps the error, `run::FAILURE_FILE`) is left out of the
//! root's analysis and plots, since its numbers would be those of a partial run;
//! [`failed_runs`] lists them so that the commands can say so.

use super::AnalysisError;
use std::cmp::Ordering;
use std::path::{Path, PathBuf};

/// The value of a swept field.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldValue {
    /// A value that parses as a number.
    Number(f64),
    /// Any other value, as written.
    Text(String),
}

impl std::fmt::Display for FieldValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Number(x) => write!(f, "{x}"),
            Self::Text(s) => f.write_str(s),
        }
    }
}

/// One run directory and the swept fields of its path.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The run directory.
    pub path: PathBuf,
    /// `(field, value)` of each `field=value` segment below the root, outermost first.
    pub fields: Vec<(String, FieldValue)>,
}

/// Whether `dir` is a run directory.
pub fn is_run(dir: &Path) -> bool {
    dir.join("worms").is_dir()
}

impl RunDir {
    /// `dir` itself as a run, or an error saying it is not one.
    pub fn single(dir: &Path) -> Result<Self, AnalysisError> {
        if !is_run(dir) {
            return Err(AnalysisError::new(
                dir,
                "not a run directory (it has no worms/ table)",
            ));
        }
        Ok(Self {
            path: dir.to_path_buf(),
            fields: Vec::new(),
        })
    }
}

/// The runs at or below `root`, in path order, less the failed runs below a sweep root.
pub fn find_runs(root: &Path) -> Result<Vec<RunDir>, AnalysisError> {
    if !root.is_dir() {
        return Err(AnalysisError::new(root, "no such directory"));
    }
    let mut found = Vec::new();
    collect(root, &mut Vec::new(), &mut found)?;
    if found.is_empty() {
        return Err(AnalysisError::new(
            root,
            "not a run directory (no worms/ table) and no run directory below it",
        ));
    }
    let failed = failed_runs(root);
    found.retain(|run| !failed.iter().any(|(path, _)| *path == run.path));
    if found.is_empty() {
        return Err(AnalysisError::new(
            root,
            format!("every run below it failed ({} runs)", failed.len()),
        ));
    }
    Ok(found)
}

/// The runs below the sweep root `root` (not `root` itself) whose last attempt failed,
/// with the error each recorded, in path order.
pub fn failed_runs(root: &Path) -> Vec<(PathBuf, String)> {
    let mut found = Vec::new();
    if collect(root, &mut Vec::new(), &mut found).is_err() {
        return Vec::new();
    }
    found
        .into_iter()
        .filter(|run| run.path != root)
        .filter_map(|run| crate::run::recorded_failure(&run.path).map(|e| (run.path, e)))
        .collect()
}

/// One note per failed run below `root`, saying that it was left out and why.
pub fn failed_run_notes(root: &Path) -> Vec<String> {
    failed_runs(root)
        .into_iter()
        .map(|(path, error)| {
            format!(
                "note: {} is left out: the run failed ({error}); rerun it with `wormsim run \
                 --resume` or `--overwrite`",
                path.display()
            )
        })
        .collect()
}

fn collect(
    dir: &Path,
    fields: &mut Vec<(String, FieldValue)>,
    found: &mut Vec<RunDir>,
) -> Result<(), AnalysisError> {
    if is_run(dir) {
        found.push(RunDir {
            path: dir.to_path_buf(),
            fields: fields.clone(),
        });
        return Ok(());
    }
    let entries = std::fs::read_dir(dir)
        .map_err(|e| AnalysisError::new(dir, format!("cannot list the directory: {e}")))?;
    let mut children: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    children.sort();
    for child in children {
        let segment = child
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let field = segment
            .split_once('=')
            .map(|(k, v)| (k.to_string(), parse_value(v)));
        let pushed = field.is_some();
        fields.extend(field);
        collect(&child, fields, found)?;
        if pushed {
            fields.pop();
        }
    }
    Ok(())
}

/// A partition value: a number if it parses as `f64`, else the text.
pub fn parse_value(text: &str) -> FieldValue {
    text.parse::<f64>()
        .map(FieldValue::Number)
        .unwrap_or_else(|_| FieldValue::Text(text.to_string()))
}

/// Order runs by their swept fields, field by field (numbers numerically).
pub fn compare_fields(a: &[(String, FieldValue)], b: &[(String, FieldValue)]) -> Ordering {
    for ((name_a, value_a), (name_b, value_b)) in a.iter().zip(b) {
        let order = name_a.cmp(name_b).then_with(|| match (value_a, value_b) {
            (FieldValue::Number(x), FieldValue::Number(y)) => x.total_cmp(y),
            (FieldValue::Number(_), FieldValue::Text(_)) => Ordering::Less,
            (FieldValue::Text(_), FieldValue::Number(_)) => Ordering::Greater,
            (FieldValue::Text(x), FieldValue::Text(y)) => x.cmp(y),
        });
        if order != Ordering::Equal {
            return order;
        }
    }
    a.len().cmp(&b.len())
}
