//! The plan and the bookkeeping of `wormsim boundary`: for every combination of the
//! swept fields (the scene's `sweep` block and `--set FIELD=V1,V2,..`, the `along` field
//! left out), a line along one numeric field (`--along FIELD=LOW,HIGH`, e.g. q/L) on which
//! the classified gait of the runs changes, and the bisection that brackets the change
//! to the user's tolerance: the two ends are run, then the midpoint of the bracket,
//! which replaces the end whose gait it shares, until the bracket is no wider than the
//! tolerance. Each probe is a run in the hive directory
//! `ROOT/<field>=<value>/../<along>=<value>` (as a sweep lays it out, so `status`,
//! `analyze` and a grid sweep's finished runs are shared), and the bisection is
//! deterministic, so a rerun replays it from the finished runs and continues where it
//! stopped. The result is the table [`BOUNDARY_FILE`] in the root: per line the
//! bracket, the gaits either side, the midpoint as the boundary and the probes run.
//! Running the probes (child processes, their gaits read back) is the command line's
//! work (`src/cli/boundary.rs`).

use crate::scene::overrides::FieldPath;
use crate::sweep::{Axis, SweptScene, combinations};
use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The table of boundaries in the root.
pub const BOUNDARY_FILE: &str = "boundary.parquet";

/// Probes one line may take at most (a bracket of 1 halved 40 times is below 1e-12).
const MAX_PROBES: usize = 42;

/// What `wormsim boundary` was asked.
#[derive(Debug, Clone)]
pub struct BoundaryOptions {
    /// The scene file.
    pub scene: PathBuf,
    /// `FIELD=LOW,HIGH`: the field bisected along and its range.
    pub along: String,
    /// The width of the final bracket, in the field's units.
    pub tolerance: f64,
    /// `--set FIELD=V1,V2,..` arguments: the lines.
    pub set: Vec<String>,
    /// The root directory (default: the scene's output directory with `_boundary`).
    pub out: Option<PathBuf>,
    /// Runs at once (default: the number of cores, at most two per line).
    pub jobs: Option<usize>,
    /// Worker threads of each run (default: cores / jobs, at least 1).
    pub threads: Option<usize>,
    /// Run only this line's probes (a Slurm array task's); the table still shows every
    /// line as its finished probes have it.
    pub line: Option<usize>,
    /// Write (and optionally submit) a Slurm job array, one task per unfinished line,
    /// instead of running here.
    pub slurm: Option<crate::slurm::SlurmOptions>,
}

/// The bisection along one line.
#[derive(Debug, Clone, PartialEq)]
pub struct Bisection {
    /// The bracket's ends and the gaits found there (None: not known yet).
    pub low: (f64, Option<String>),
    /// See `low`.
    pub high: (f64, Option<String>),
    /// The bracket width at which it stops.
    tolerance: f64,
    /// Decimals the probed values are written with.
    decimals: usize,
    /// Probes whose gait is known.
    pub probes: usize,
    /// Why the line stopped early (a probe's run failed or could not be classified).
    pub failed: Option<String>,
}

/// Where a line stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Probes are still wanted.
    Pending,
    /// The gait changes between `low` and `high` (no wider than the tolerance).
    Bracketed,
    /// Both ends have this gait: no change found on the line.
    NoChange(String),
    /// The line stopped: the reason.
    Failed(String),
}

impl Bisection {
    /// A bisection of [low, high] to `tolerance`.
    pub fn new(low: f64, high: f64, tolerance: f64) -> Result<Self, String> {
        if !(low.is_finite() && high.is_finite() && low < high) {
            return Err(format!(
                "the range {low}, {high} must be two finite numbers, the lower first"
            ));
        }
        if !(tolerance.is_finite() && tolerance > 0.0 && tolerance < high - low) {
            return Err(format!(
                "--tolerance = {tolerance}: must be positive and below the range's width {}",
                high - low
            ));
        }
        // Enough decimals that every midpoint down to a quarter of the tolerance is
        // written exactly.
        let decimals = ((-tolerance.log10()).ceil().max(0.0) as usize + 3).min(15);
        Ok(Self {
            low: (low, None),
            high: (high, None),
            tolerance,
            decimals,
            probes: 0,
            failed: None,
        })
    }

    /// A value as the RON text of its run (always with a decimal point).
    pub fn text(&self, value: f64) -> String {
        let mut text = format!("{value:.*}", self.decimals);
        while text.ends_with('0') && !text.ends_with(".0") {
            text.pop();
        }
        text
    }

    /// The value a run's text stands for.
    fn rounded(&self, value: f64) -> f64 {
        self.text(value).parse().unwrap_or(value)
    }

    /// The values whose gaits are wanted now: the unknown ends, else the midpoint (none
    /// once the line has an outcome).
    pub fn wanted(&self) -> Vec<f64> {
        if self.outcome() != Outcome::Pending {
            return Vec::new();
        }
        let ends: Vec<f64> = [&self.low, &self.high]
            .iter()
            .filter(|(_, gait)| gait.is_none())
            .map(|(v, _)| *v)
            .collect();
        if !ends.is_empty() {
            return ends;
        }
        vec![self.rounded(0.5 * (self.low.0 + self.high.0))]
    }

    /// The gait found at `value` (one of [`Self::wanted`]).
    pub fn record(&mut self, value: f64, gait: &str) {
        self.probes += 1;
        let gait = Some(gait.to_string());
        if value == self.low.0 && self.low.1.is_none() {
            self.low.1 = gait;
        } else if value == self.high.0 && self.high.1.is_none() {
            self.high.1 = gait;
        } else if gait == self.low.1 {
            self.low = (value, gait);
        } else {
            // Another gait than the low end's: the change nearest the low end lies below.
            self.high = (value, gait);
        }
    }

    /// Where the line stands.
    pub fn outcome(&self) -> Outcome {
        if let Some(reason) = &self.failed {
            return Outcome::Failed(reason.clone());
        }
        match (&self.low.1, &self.high.1) {
            (Some(a), Some(b)) if a == b && self.probes == 2 => Outcome::NoChange(a.clone()),
            (Some(_), Some(_)) if self.high.0 - self.low.0 <= self.tolerance => Outcome::Bracketed,
            (Some(_), Some(_)) if self.probes >= MAX_PROBES => Outcome::Failed(format!(
                "the bracket [{}, {}] did not narrow to the tolerance in {MAX_PROBES} runs",
                self.low.0, self.high.0
            )),
            _ => Outcome::Pending,
        }
    }
}

/// One line: the other fields' values, and its bisection.
#[derive(Debug, Clone)]
pub struct Line {
    /// The fixed fields and their RON values.
    pub fixed: Vec<(FieldPath, String)>,
    /// The bisection along the `along` field.
    pub bisection: Bisection,
}

impl Line {
    /// `field=value/..` of the fixed fields (empty for the only line of a scene without
    /// other swept fields).
    pub fn label(&self) -> String {
        let parts: Vec<String> = self
            .fixed
            .iter()
            .map(|(f, v)| format!("{}={v}", f.dotted()))
            .collect();
        parts.join("/")
    }
}

/// The validated plan: the scene, the field bisected along, its lines and the root.
#[derive(Debug, Clone)]
pub struct BoundaryPlan {
    /// The scene.
    pub scene: SweptScene,
    /// The field bisected along.
    pub along: FieldPath,
    /// Its place among the fields of a probe's directory: where the scene's `sweep`
    /// block (or `--set`) has it, so that a grid sweep's runs are found; else last.
    pub along_position: usize,
    /// Every line, the last swept field varying fastest.
    pub lines: Vec<Line>,
    /// The root directory.
    pub root: PathBuf,
    /// Runs at once.
    pub jobs: usize,
    /// Worker threads of each run.
    pub threads: usize,
}

impl BoundaryPlan {
    /// The variant of line `line` at `value` of the `along` field (resolved, with what its
    /// directory holds).
    pub fn probe(&self, line: usize, value: f64) -> Result<crate::sweep::Variant, String> {
        let text = self.lines[line].bisection.text(value);
        let mut chosen: Vec<(&FieldPath, &str)> = self.lines[line]
            .fixed
            .iter()
            .map(|(f, v)| (f, v.as_str()))
            .collect();
        chosen.insert(self.along_position, (&self.along, &text));
        self.scene
            .variant(&chosen, Some(&self.root))
            .map(|(variant, _)| variant)
    }
}

/// Check the options and lay out the lines; every probe's scene resolves (the two ends
/// of every line are resolved here), so a bad value fails before any run.
pub fn plan(options: &BoundaryOptions) -> Result<BoundaryPlan, String> {
    let scene = SweptScene::read(&options.scene)?;
    let malformed = |reason: String| format!("--along {}: {reason}", options.along);
    let (field, range) = options
        .along
        .split_once('=')
        .ok_or_else(|| malformed("expected FIELD=LOW,HIGH".into()))?;
    let along = FieldPath::parse(field).map_err(malformed)?;
    let ends: Vec<f64> = crate::sweep::split_values(range)
        .iter()
        .map(|v| v.parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| malformed(format!("the range must be two numbers: {e}")))?;
    let [low, high] = ends[..] else {
        return Err(malformed(format!(
            "give two numbers, LOW,HIGH, not {}",
            ends.len()
        )));
    };
    let template = Bisection::new(low, high, options.tolerance).map_err(malformed)?;
    let mut axes: Vec<Axis> = scene.axes(&options.set).or_else(|e| {
        if e.contains("nothing to sweep") {
            Ok(Vec::new())
        } else {
            Err(e)
        }
    })?;
    let along_position = axes
        .iter()
        .position(|a| a.field == along)
        .unwrap_or(axes.len());
    axes.retain(|a| a.field != along);
    if options.jobs == Some(0) {
        return Err("--jobs = 0: must be at least 1".into());
    }
    if let Some(threads) = options.threads {
        crate::threads::check(threads)
            .map_err(|reason| format!("--threads = {threads}: {reason}"))?;
    }
    if let Some(line) = options.line {
        let count = combinations(&axes)?.len();
        if line >= count {
            return Err(format!(
                "--line = {line}: the lines are numbered 0 to {}",
                count - 1
            ));
        }
    }
    let lines: Vec<Line> = combinations(&axes)?
        .into_iter()
        .map(|indices| Line {
            fixed: axes
                .iter()
                .zip(indices)
                .map(|(a, i)| (a.field.clone(), a.values[i].clone()))
                .collect(),
            bisection: template.clone(),
        })
        .collect();
    // The root: --out, else the scene's output directory with `_boundary`.
    let first = &lines[0];
    let mut chosen: Vec<(&FieldPath, &str)> =
        first.fixed.iter().map(|(f, v)| (f, v.as_str())).collect();
    let low_text = template.text(low);
    chosen.insert(along_position, (&along, &low_text));
    let (_, scene_root) = scene.variant(&chosen, options.out.as_deref())?;
    let root = match &options.out {
        Some(out) => out.clone(),
        None => {
            let mut name = scene_root.file_name().unwrap_or_default().to_os_string();
            name.push("_boundary");
            scene_root.with_file_name(name)
        }
    };
    let cores = crate::threads::cores();
    let jobs = options.jobs.unwrap_or(cores).min(2 * lines.len()).max(1);
    let plan = BoundaryPlan {
        scene,
        along,
        along_position,
        lines,
        root,
        jobs,
        threads: options.threads.unwrap_or((cores / jobs).max(1)),
    };
    let problems: Vec<String> = (0..plan.lines.len())
        .flat_map(|l| [low, high].map(|v| plan.probe(l, v)))
        .filter_map(Result::err)
        .collect();
    if !problems.is_empty() {
        return Err(problems.join("\nerror: "));
    }
    Ok(plan)
}

/// The lines as a table: the fixed fields (dotted names, RON values), then `low`, `high`,
/// `boundary` (the bracket's midpoint, null without a change), `low_gait`, `high_gait`,
/// `runs` and `outcome`.
fn columns(plan: &BoundaryPlan) -> Vec<(String, ArrayRef)> {
    let mut columns: Vec<(String, ArrayRef)> = Vec::new();
    let fields = plan.lines.first().map_or(0, |l| l.fixed.len());
    for k in 0..fields {
        let name = plan.lines[0].fixed[k].0.dotted();
        let texts: Vec<&str> = plan.lines.iter().map(|l| l.fixed[k].1.as_str()).collect();
        let numbers: Option<Vec<f64>> = texts.iter().map(|t| t.parse().ok()).collect();
        let array: ArrayRef = match numbers {
            Some(numbers) => Arc::new(Float64Array::from(numbers)),
            None => Arc::new(StringArray::from(texts)),
        };
        columns.push((name, array));
    }
    fn b(l: &Line) -> &Bisection {
        &l.bisection
    }
    let bracketed = |l: &Line| b(l).outcome() == Outcome::Bracketed;
    let number = |f: &dyn Fn(&Line) -> Option<f64>| -> ArrayRef {
        Arc::new(Float64Array::from(
            plan.lines.iter().map(f).collect::<Vec<_>>(),
        ))
    };
    let text = |f: &dyn Fn(&Line) -> Option<String>| -> ArrayRef {
        Arc::new(StringArray::from(
            plan.lines.iter().map(f).collect::<Vec<_>>(),
        ))
    };
    let along = plan.along.dotted();
    columns.push((format!("{along}.low"), number(&|l| Some(b(l).low.0))));
    columns.push((format!("{along}.high"), number(&|l| Some(b(l).high.0))));
    columns.push((
        format!("{along}.boundary"),
        number(&|l| bracketed(l).then(|| 0.5 * (b(l).low.0 + b(l).high.0))),
    ));
    columns.push(("low_gait".into(), text(&|l| b(l).low.1.clone())));
    columns.push(("high_gait".into(), text(&|l| b(l).high.1.clone())));
    columns.push((
        "runs".into(),
        Arc::new(UInt32Array::from(
            plan.lines
                .iter()
                .map(|l| u32::try_from(b(l).probes).unwrap_or(u32::MAX))
                .collect::<Vec<_>>(),
        )),
    ));
    columns.push((
        "outcome".into(),
        text(&|l| {
            Some(match b(l).outcome() {
                Outcome::Pending => "pending".into(),
                Outcome::Bracketed => "bracketed".into(),
                Outcome::NoChange(gait) => format!("no change ({gait} at both ends)"),
                Outcome::Failed(reason) => format!("failed: {reason}"),
            })
        }),
    ));
    columns
}

/// The table as text, one line per line of the plan.
pub fn format_table(plan: &BoundaryPlan) -> String {
    let columns = columns(plan);
    let cells: Vec<Vec<String>> = columns
        .iter()
        .map(|(name, array)| {
            let mut cells = vec![name.clone()];
            for r in 0..array.len() {
                cells.push(cell_text(array, r));
            }
            cells
        })
        .collect();
    crate::analysis::report::align_columns(&cells)
}

fn cell_text(array: &ArrayRef, row: usize) -> String {
    use arrow_array::Array;
    if array.is_null(row) {
        return "-".into();
    }
    let any = array.as_any();
    if let Some(a) = any.downcast_ref::<Float64Array>() {
        format!("{}", a.value(row))
    } else if let Some(a) = any.downcast_ref::<StringArray>() {
        a.value(row).to_string()
    } else if let Some(a) = any.downcast_ref::<UInt32Array>() {
        a.value(row).to_string()
    } else {
        String::new()
    }
}

/// Write the table to `ROOT/boundary.parquet` (through a temporary file, renamed).
pub fn write_table(plan: &BoundaryPlan) -> Result<PathBuf, String> {
    let path = plan.root.join(BOUNDARY_FILE);
    // The array's tasks write the table side by side: each through its own file.
    let partial = plan
        .root
        .join(format!("{BOUNDARY_FILE}.{}.partial", std::process::id()));
    let fail = |e: &dyn std::fmt::Display| format!("{}: cannot write: {e}", path.display());
    let (fields, arrays): (Vec<Field>, Vec<ArrayRef>) = columns(plan)
        .into_iter()
        .map(|(name, array)| {
            let data_type: DataType = array.data_type().clone();
            (Field::new(name, data_type, true), array)
        })
        .unzip();
    let schema = Arc::new(Schema::new(fields));
    let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|e| fail(&e))?;
    std::fs::create_dir_all(&plan.root).map_err(|e| fail(&e))?;
    let file = std::fs::File::create(&partial).map_err(|e| fail(&e))?;
    let mut writer = ArrowWriter::try_new(file, schema, None).map_err(|e| fail(&e))?;
    writer.write(&batch).map_err(|e| fail(&e))?;
    writer.close().map_err(|e| fail(&e))?;
    std::fs::rename(&partial, &path).map_err(|e| fail(&e))?;
    Ok(path)
}

/// A boundary read back for drawing: the field its lines are of, the field bisected
/// along, and per bracketed line (line value, boundary).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// The name it is drawn with (its root's last two folders).
    pub name: String,
    /// The first numeric field the lines are of (dotted).
    pub line_field: String,
    /// The field bisected along (dotted).
    pub along_field: String,
    /// (line value, boundary) of every bracketed line, in table order.
    pub points: Vec<(f64, f64)>,
}

/// The boundary of the table in `root` (a root of `wormsim boundary`).
pub fn read_curve(root: &Path) -> Result<Curve, String> {
    use arrow_array::Array;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let path = root.join(BOUNDARY_FILE);
    let unreadable = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::File::open(&path).map_err(|e| unreadable(&e))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| unreadable(&e))?;
    // The root's last two folders name it: `rpy/fig6_boundary` and `full/fig6_boundary`
    // stay apart.
    let mut name: Vec<String> = root
        .components()
        .rev()
        .take(2)
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    name.reverse();
    let mut curve = Curve {
        name: name.join("/"),
        line_field: String::new(),
        along_field: String::new(),
        points: Vec::new(),
    };
    for batch in reader {
        let batch = batch.map_err(|e| unreadable(&e))?;
        let schema = batch.schema();
        let numbers = |index: usize| batch.column(index).as_any().downcast_ref::<Float64Array>();
        let (b, boundary_name) = schema
            .fields()
            .iter()
            .enumerate()
            .find_map(|(k, f)| {
                let along = f.name().strip_suffix(".boundary")?;
                Some((k, along.to_string()))
            })
            .ok_or_else(|| unreadable(&"no boundary column"))?;
        let boundary = numbers(b).ok_or_else(|| unreadable(&"a boundary column not of numbers"))?;
        let (l, line) = (0..schema.fields().len())
            .filter(|&k| {
                !schema
                    .field(k)
                    .name()
                    .starts_with(&format!("{boundary_name}."))
            })
            .find_map(|k| Some((k, numbers(k)?)))
            .ok_or_else(|| unreadable(&"no numeric field the lines are of"))?;
        curve.line_field = schema.field(l).name().clone();
        curve.along_field = boundary_name;
        for r in 0..batch.num_rows() {
            if !boundary.is_null(r) && !line.is_null(r) {
                curve.points.push((line.value(r), boundary.value(r)));
            }
        }
    }
    Ok(curve)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A gait that changes at `edge`: "1-1" below, "switching" above.
    fn gait(value: f64, edge: f64) -> &'static str {
        if value < edge { "1-1" } else { "switching" }
    }

    #[test]
    fn the_bisection_brackets_the_change_to_the_tolerance() {
        for edge in [0.4512, 0.47, 0.5, 0.5333, 0.5499] {
            let mut line = Bisection::new(0.45, 0.55, 0.005).unwrap();
            assert_eq!(line.wanted(), vec![0.45, 0.55]);
            while line.outcome() == Outcome::Pending {
                for value in line.wanted() {
                    line.record(value, gait(value, edge));
                }
            }
            assert_eq!(line.outcome(), Outcome::Bracketed, "edge {edge}");
            let (low, high) = (line.low.0, line.high.0);
            assert!(low < edge && edge <= high, "{edge} in [{low}, {high}]");
            assert!(high - low <= 0.005);
            assert_eq!(line.probes, 2 + 5, "a bracket of 0.1 halves five times");
            assert_eq!(line.low.1.as_deref(), Some("1-1"));
            assert_eq!(line.high.1.as_deref(), Some("switching"));
        }
    }

    #[test]
    fn values_are_written_exactly_and_no_change_is_reported() {
        let line = Bisection::new(0.45, 0.55, 0.005).unwrap();
        assert_eq!(line.text(0.5), "0.5");
        assert_eq!(line.text(0.45 + 0.1 / 32.0), "0.453125");
        assert_eq!(line.text(20.0), "20.0");
        let mut same = Bisection::new(1.0, 2.0, 0.1).unwrap();
        same.record(1.0, "loops");
        same.record(2.0, "loops");
        assert_eq!(same.outcome(), Outcome::NoChange("loops".into()));
        assert!(same.wanted().is_empty());
        assert!(Bisection::new(0.5, 0.4, 0.01).is_err());
        assert!(Bisection::new(0.4, 0.5, 0.2).is_err());
        assert!(Bisection::new(0.4, 0.5, f64::NAN).is_err());
    }
}
