//! The plan of `wormsim sweep`: every combination of the values of the swept fields
//! (the scene's `sweep` block, then `--set FIELD=V1,V2,..`, which adds a field or
//! replaces a block entry's values) is a variant, run with `--set` overrides in the
//! hive-style directory `OUT/<field>=<value>/<field>=<value>/..` (fields dotted,
//! `worms.0.gait.phase`, so that glob patterns pass through them). Every variant is
//! resolved before any starts, so a bad value fails at once naming its variant, and its
//! directory is looked at: a finished run of the same scene (its checkpoint says so) is
//! skipped, one with an unfinished checkpoint resumed, one without a checkpoint started
//! afresh. The plan lists its variants in the root's [`PLAN_FILE`] for `wormsim status`.
//! Running the variants (child processes, their signals and exit codes, their results
//! read back from their directories) is the command line's work (`src/cli/`); a Slurm
//! array of them is [`crate::slurm`]'s.

use crate::checkpoint;
use crate::run;
use crate::scene::locate::SourceMap;
use crate::scene::overrides::{self, FieldPath, Override};
use crate::scene::{self, schema::SweepSpec};
use crate::slurm::SlurmOptions;
use crate::status::PLAN_FILE;
use std::path::{Path, PathBuf};

/// Variants in one sweep at most.
pub const MAX_VARIANTS: usize = 10_000;
/// Each variant's log file.
pub const LOG_FILE: &str = "wormsim.log";

/// What `wormsim sweep` was asked.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The scene file.
    pub scene: PathBuf,
    /// `--set FIELD=V1,V2,..` arguments.
    pub set: Vec<String>,
    /// The sweep's root directory (default: the scene's output directory).
    pub out: Option<PathBuf>,
    /// Runs at once (default: the number of cores, at most the number of runs).
    pub jobs: Option<usize>,
    /// Worker threads of each run (default: cores / jobs, at least 1).
    pub threads: Option<usize>,
    /// Write (and optionally submit) a Slurm job array instead of running here.
    pub slurm: Option<SlurmOptions>,
}

/// One swept field and its values (RON text).
#[derive(Debug, Clone)]
pub struct Axis {
    /// The field.
    pub field: FieldPath,
    /// Its values, RON text.
    pub values: Vec<String>,
}

/// A scene file read for a sweep: its path, its text and its parsed `sweep` block.
#[derive(Debug, Clone)]
pub struct SweptScene {
    /// The scene file.
    pub path: PathBuf,
    /// Its text.
    pub text: String,
    /// The parsed scene.
    pub source: scene::SceneSource,
}

impl SweptScene {
    /// Read and parse the scene file.
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read the scene: {e}", path.display()))?;
        let source = scene::parse(&text, path).map_err(|e| e.to_string())?;
        Ok(Self {
            path: path.to_path_buf(),
            text,
            source,
        })
    }

    /// The variant at the field values `chosen` (fields with their RON values), in
    /// `root` (None: the scene's output directory, which is then returned as the root),
    /// with what its directory holds.
    pub fn variant(
        &self,
        chosen: &[(&FieldPath, &str)],
        root: Option<&Path>,
    ) -> Result<(Variant, PathBuf), String> {
        let label: Vec<String> = chosen
            .iter()
            .map(|(f, v)| format!("{}={}", f.dotted(), directory_value(v)))
            .collect();
        let label = label.join("/");
        let mut arguments: Vec<String> = chosen.iter().map(|(f, v)| format!("{f}={v}")).collect();
        if !self.source.scene.sweep.is_empty() {
            arguments.push("sweep=[]".into());
        }
        let resolved = arguments
            .iter()
            .map(|a| Override::parse(a))
            .collect::<Result<Vec<_>, _>>()
            .and_then(|o| overrides::resolve(&self.text, &self.path, &o))
            .map_err(|e| format!("variant {label}: {e}"))?;
        let root = root.map_or_else(|| resolved.output_directory.clone(), Path::to_path_buf);
        let directory = root.join(&label);
        let state = state(&directory, &resolved.source_text)
            .map_err(|e| format!("variant {label}: {e}"))?;
        Ok((
            Variant {
                label,
                directory,
                arguments,
                state,
            },
            root,
        ))
    }

    /// The scene's `sweep` block, then the command line's `--set FIELD=V1,V2,..`
    /// (replacing a block entry's values).
    pub fn axes(&self, set: &[String]) -> Result<Vec<Axis>, String> {
        axes(&self.path, set, &self.text, &self.source.scene.sweep)
    }
}

/// What a variant's directory holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// No run: start one.
    Fresh,
    /// A finished run of the variant's scene: skip it.
    Finished,
    /// An unfinished run with a checkpoint: resume it.
    Unfinished,
    /// Run output without a checkpoint (killed before its first one): start afresh.
    Uncheckpointed,
}

/// One combination of values.
#[derive(Debug, Clone)]
pub struct Variant {
    /// The partition path under the sweep's root, `a=1/b=2`.
    pub label: String,
    /// Its run directory.
    pub directory: PathBuf,
    /// The `--set` arguments of its run.
    pub arguments: Vec<String>,
    /// What its directory held when the sweep was planned.
    pub state: State,
}

/// A validated sweep.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The scene file.
    pub scene: PathBuf,
    /// The scene file's text (before the variants' overrides).
    pub scene_text: String,
    /// The sweep's root directory.
    pub root: PathBuf,
    /// Every variant, the last swept field varying fastest.
    pub variants: Vec<Variant>,
    /// Runs at once.
    pub jobs: usize,
    /// Worker threads of each run.
    pub threads: usize,
}

/// Resolve every variant, look at its directory and list the variants in the root's
/// [`PLAN_FILE`]; every problem with the sweep is reported at once.
pub fn prepare(options: &SweepOptions) -> Result<Plan, String> {
    let plan = plan(options)?;
    write_plan_file(&plan)?;
    Ok(plan)
}

/// List the variants in the root's [`PLAN_FILE`], for `wormsim status`.
fn write_plan_file(plan: &Plan) -> Result<(), String> {
    let path = plan.root.join(PLAN_FILE);
    let mut text: String = plan
        .variants
        .iter()
        .map(|v| format!("{}\n", v.label))
        .collect();
    if text.is_empty() {
        text.push('\n');
    }
    if std::fs::read_to_string(&path).is_ok_and(|old| old == text) {
        // Unchanged: a repeated start touches no file.
        return Ok(());
    }
    std::fs::create_dir_all(&plan.root)
        .and_then(|()| std::fs::write(&path, text))
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Split a `--set` value list at its top-level commas: `[1, 2]`, `Wave((a: 1, b: 2))`
/// and `"a,b"` stay whole.
pub fn split_values(text: &str) -> Vec<&str> {
    let (mut depth, mut start) = (0i64, 0);
    let mut parts = Vec::new();
    for (i, c) in overrides::unquoted_chars(text) {
        match c {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(text[start..i].trim());
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(text[start..].trim());
    parts
}

/// A value as a directory name: characters that paths or glob patterns treat specially
/// are percent-encoded (numbers never are, so they read back as numeric columns).
fn directory_value(value: &str) -> String {
    value
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-+(),:;".contains(c) {
                c.to_string()
            } else {
                let mut bytes = [0u8; 4];
                c.encode_utf8(&mut bytes)
                    .bytes()
                    .map(|b| format!("%{b:02X}"))
                    .collect()
            }
        })
        .collect()
}

/// The block's entries, then the command line's (replacing a block entry's values).
fn axes(path: &Path, set: &[String], text: &str, block: &[SweepSpec]) -> Result<Vec<Axis>, String> {
    let file = path.display();
    let map = SourceMap::scan(text);
    let place = |path: String| match map.find(&path) {
        Some(p) => format!("{file}:{}:{}: {path}", p.line, p.column),
        None => format!("{file}: {path}"),
    };
    let mut axes = Vec::new();
    for (i, entry) in block.iter().enumerate() {
        let field = FieldPath::parse(&entry.field)
            .map_err(|e| format!("{}: {e}", place(format!("sweep[{i}].field"))))?;
        if entry.values.is_empty() {
            return Err(format!(
                "{} = []: give at least one value",
                place(format!("sweep[{i}].values"))
            ));
        }
        let values = entry.values.iter().map(|v| v.ron()).collect();
        axes.push(Axis { field, values });
    }
    for argument in set {
        let malformed = |reason: String| format!("--set {argument}: {reason}");
        let (field, values) = argument
            .split_once('=')
            .ok_or_else(|| malformed("expected FIELD=V1,V2,..".into()))?;
        let field = FieldPath::parse(field).map_err(malformed)?;
        let values: Vec<String> = split_values(values).iter().map(|v| v.to_string()).collect();
        if values.iter().any(|v| v.is_empty()) {
            return Err(malformed(
                "a value is empty (values are separated by commas)".into(),
            ));
        }
        match axes.iter_mut().find(|a| a.field == field) {
            Some(axis) => axis.values = values,
            None => axes.push(Axis { field, values }),
        }
    }
    if axes.is_empty() {
        return Err(format!(
            "{file}: nothing to sweep: give --set FIELD=V1,V2,.. or a `sweep` block in the scene"
        ));
    }
    Ok(axes)
}

/// Every combination of the axes' values (the last axis varies fastest), as indices.
pub fn combinations(axes: &[Axis]) -> Result<Vec<Vec<usize>>, String> {
    let count = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
        .filter(|&n| n <= MAX_VARIANTS)
        .ok_or_else(|| format!("the sweep has more than {MAX_VARIANTS} variants"))?;
    Ok((0..count)
        .map(|mut k| {
            let mut indices = vec![0; axes.len()];
            for (index, axis) in indices.iter_mut().zip(axes).rev() {
                *index = k % axis.values.len();
                k /= axis.values.len();
            }
            indices
        })
        .collect())
}

/// What `directory` holds, for a variant whose scene text is `text`.
fn state(directory: &Path, text: &str) -> Result<State, String> {
    if !run::holds_run(directory) {
        return Ok(State::Fresh);
    }
    match checkpoint::read(directory).map_err(|e| e.to_string())? {
        None => Ok(State::Uncheckpointed),
        Some(saved) if saved.scene_text != text => Err(format!(
            "{}: holds a run of another scene (the scene file or the sweep changed since); \
             remove it or sweep into another --out",
            directory.display()
        )),
        Some(saved) if saved.finished => Ok(State::Finished),
        Some(_) => Ok(State::Unfinished),
    }
}

/// Resolve every variant and look at its directory; every problem is reported at once.
fn plan(options: &SweepOptions) -> Result<Plan, String> {
    let scene = SweptScene::read(&options.scene)?;
    let axes = scene.axes(&options.set)?;
    if options.jobs == Some(0) {
        return Err("--jobs = 0: must be at least 1".into());
    }
    if let Some(threads) = options.threads {
        crate::threads::check(threads)
            .map_err(|reason| format!("--threads = {threads}: {reason}"))?;
    }
    let mut variants = Vec::new();
    let mut problems = Vec::new();
    let mut root = options.out.clone();
    for indices in combinations(&axes)? {
        let chosen: Vec<(&FieldPath, &str)> = axes
            .iter()
            .zip(indices)
            .map(|(a, i)| (&a.field, a.values[i].as_str()))
            .collect();
        match scene.variant(&chosen, root.as_deref()) {
            Ok((variant, _)) if variants.iter().any(|v: &Variant| v.label == variant.label) => {
                problems.push(format!(
                    "variant {} appears more than once (a value is repeated); give each \
                     value once",
                    variant.label
                ));
            }
            Ok((variant, variant_root)) => {
                root.get_or_insert(variant_root);
                variants.push(variant);
            }
            Err(e) => problems.push(e),
        }
    }
    if !problems.is_empty() {
        return Err(problems.join("\nerror: "));
    }
    let cores = crate::threads::cores();
    let to_run = variants
        .iter()
        .filter(|v| v.state != State::Finished)
        .count();
    let jobs = options.jobs.unwrap_or(cores).min(to_run).max(1);
    let root = root.ok_or_else(|| "the sweep has no variants".to_string())?;
    Ok(Plan {
        scene: scene.path,
        scene_text: scene.text,
        root,
        variants,
        jobs,
        threads: options.threads.unwrap_or((cores / jobs).max(1)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_split_at_top_level_commas_only() {
        assert_eq!(
            split_values("1, [1, 2],Wave((a: 1, b: 2)), \"x,y\""),
            ["1", "[1, 2]", "Wave((a: 1, b: 2))", "\"x,y\""]
        );
        assert_eq!(split_values("0.37"), ["0.37"]);
    }

    #[test]
    fn directory_values_keep_numbers_and_encode_path_characters() {
        assert_eq!(directory_value("-1.5e-3"), "-1.5e-3");
        assert_eq!(directory_value("\"a/b\" [x]"), "%22a%2Fb%22%20%5Bx%5D");
    }

    #[test]
    fn combinations_vary_the_last_field_fastest() {
        let axis = |n: usize| Axis {
            field: FieldPath::parse("a").unwrap(),
            values: vec![String::new(); n],
        };
        assert_eq!(
            combinations(&[axis(2), axis(3)]).unwrap(),
            [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]
        );
        assert!(combinations(&[axis(1000), axis(1000)]).is_err());
    }
}
