//! The analysis table: one row per run, the swept fields first, then the metrics, each
//! column with its unit. The same columns are printed as an aligned text table and
//! written to `OUT/analysis.parquet` (the unit in each field's metadata under `unit`, as
//! in the run tables; `q` is the lattice spacing, `period` a beat); a null (no lattice,
//! no V0, no gait off a square lattice) prints as `-`.

use super::AnalysisError;
use super::completeness::Completeness;
use super::gait::GaitMetrics;
use super::metrics::Metrics;
use super::runs::{FieldValue, RunDir};
use arrow_array::{ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// The analysis file written into the analysed directory.
pub const ANALYSIS_FILE: &str = "analysis.parquet";

/// One run's row.
#[derive(Debug, Clone)]
pub struct Row {
    /// The run directory relative to the analysed directory (`.` for itself).
    pub run: String,
    /// The swept fields of its path.
    pub fields: Vec<(String, FieldValue)>,
    /// Its metrics.
    pub metrics: Metrics,
    /// Whether its output is whole and the run finished.
    pub completeness: Completeness,
    /// V/V0, when V0 is known.
    pub speed_over_free: Option<f64>,
}

impl Row {
    /// The row of `run` (found under `root`), with V0/(f L) if known.
    pub fn new(
        root: &Path,
        run: RunDir,
        metrics: Metrics,
        completeness: Completeness,
        free_speed_over_fl: Option<f64>,
    ) -> Self {
        let relative = run.path.strip_prefix(root).unwrap_or(&run.path);
        let run_name = match relative.as_os_str().is_empty() {
            true => ".".to_string(),
            false => relative.display().to_string(),
        };
        Self {
            run: run_name,
            fields: run.fields,
            speed_over_free: free_speed_over_fl.map(|v0| metrics.speed_over_fl / v0),
            metrics,
            completeness,
        }
    }

    /// What is printed about this run besides its numbers: a warning for gaps (when
    /// they were allowed), a note when the run is unfinished.
    pub fn notes(&self) -> Vec<String> {
        let mut notes = Vec::new();
        if self.completeness.has_gaps() {
            notes.push(format!(
                "warning: run {}: {}; its numbers are from the frames present",
                self.run,
                self.completeness.gaps()
            ));
        }
        if !self.completeness.finished {
            notes.push(format!(
                "note: run {} is unfinished (its checkpoint does not say it reached its last \
                 step): its numbers cover the part written so far",
                self.run
            ));
        }
        notes
    }
}

/// The cells of one column.
enum Cells {
    Text(Vec<Option<String>>),
    Number(Vec<Option<f64>>, Precision),
    Count(Vec<u32>),
    Flag(Vec<Option<bool>>),
}

/// How a number column prints.
#[derive(Clone, Copy)]
enum Precision {
    /// As written (swept values).
    AsIs,
    /// With this many significant digits.
    Significant(usize),
}

/// `x` with `digits` significant digits, in scientific notation when tiny or huge.
fn significant(x: f64, digits: usize) -> String {
    let magnitude = x.abs();
    if x == 0.0 || !x.is_finite() {
        x.to_string()
    } else if (1e-3..1e6).contains(&magnitude) {
        let decimals = (digits as i32 - 1 - magnitude.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.prec$e}", prec = digits - 1)
    }
}

/// A named column with its unit.
struct Column {
    name: String,
    unit: &'static str,
    cells: Cells,
}

fn number(name: &str, unit: &'static str, values: Vec<Option<f64>>) -> Column {
    Column {
        name: name.into(),
        unit,
        cells: Cells::Number(values, Precision::Significant(5)),
    }
}

/// A text column from the rows' gait (null without one).
fn text(name: &str, rows: &[Row], f: fn(&GaitMetrics) -> Option<String>) -> Column {
    Column {
        name: name.into(),
        unit: "1",
        cells: Cells::Text(
            rows.iter()
                .map(|r| r.metrics.gait.as_ref().and_then(f))
                .collect(),
        ),
    }
}

/// A count column from the rows' completeness (saturating at u32::MAX).
fn count(name: &str, rows: &[Row], f: fn(&Completeness) -> u64) -> Column {
    Column {
        name: name.into(),
        unit: "1",
        cells: Cells::Count(
            rows.iter()
                .map(|r| u32::try_from(f(&r.completeness)).unwrap_or(u32::MAX))
                .collect(),
        ),
    }
}

/// The swept fields' names in order of first appearance.
fn field_names(rows: &[Row]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for (name, _) in rows.iter().flat_map(|r| &r.fields) {
        if !names.contains(name) {
            names.push(name.clone());
        }
    }
    names
}

/// A swept field's column: numbers if every value is one, text otherwise.
fn field_column(rows: &[Row], name: &str) -> Column {
    let values: Vec<Option<&FieldValue>> = rows
        .iter()
        .map(|r| r.fields.iter().find(|(n, _)| n == name).map(|(_, v)| v))
        .collect();
    let numeric = values
        .iter()
        .flatten()
        .all(|v| matches!(v, FieldValue::Number(_)));
    let cells = if numeric {
        let numbers = values
            .iter()
            .map(|v| match v {
                Some(FieldValue::Number(x)) => Some(*x),
                _ => None,
            })
            .collect();
        Cells::Number(numbers, Precision::AsIs)
    } else {
        Cells::Text(values.iter().map(|v| v.map(|v| v.to_string())).collect())
    };
    Column {
        name: name.into(),
        unit: "1",
        cells,
    }
}

/// The metric columns' names (a swept field may not reuse one).
const METRIC_COLUMNS: [&str; 28] = [
    "run",
    "finished",
    "missing_frames",
    "missing_steps",
    "periods",
    "t_start",
    "t_end",
    "speed_over_fl",
    "speed_over_free",
    "heading_degrees",
    "lattice",
    "folded_heading_degrees",
    "spacing_over_length",
    "locked_speed_over_fl",
    "locked",
    "dissipation",
    "efficiency",
    "gait",
    "gait_mode",
    "gait_beats",
    "cells_per_beat_u",
    "cells_per_beat_v",
    "path_per_beat_cells",
    "repeat_beats",
    "repeat_cells_u",
    "repeat_cells_v",
    "winding_turns",
    "line_offset_cells",
];

fn columns(rows: &[Row], root: &Path) -> Result<Vec<Column>, AnalysisError> {
    let m = |f: fn(&Metrics) -> Option<f64>| rows.iter().map(|r| f(&r.metrics)).collect();
    let g = |f: fn(&GaitMetrics) -> Option<f64>| {
        rows.iter()
            .map(|r| r.metrics.gait.as_ref().and_then(f))
            .collect()
    };
    let mut out = vec![Column {
        name: "run".into(),
        unit: "1",
        cells: Cells::Text(rows.iter().map(|r| Some(r.run.clone())).collect()),
    }];
    for name in field_names(rows) {
        if METRIC_COLUMNS.contains(&name.as_str()) {
            return Err(AnalysisError::new(
                root,
                format!("swept field `{name}` has the name of an analysis column"),
            ));
        }
        out.push(field_column(rows, &name));
    }
    out.push(Column {
        name: "periods".into(),
        unit: "1",
        cells: Cells::Count(rows.iter().map(|r| r.metrics.periods).collect()),
    });
    out.extend([
        number("t_start", "time", m(|x| Some(x.t_start))),
        number("t_end", "time", m(|x| Some(x.t_end))),
        number("speed_over_fl", "1", m(|x| Some(x.speed_over_fl))),
        number(
            "speed_over_free",
            "1",
            rows.iter().map(|r| r.speed_over_free).collect(),
        ),
        number("heading_degrees", "degree", m(|x| Some(x.heading_degrees))),
        Column {
            name: "lattice".into(),
            unit: "1",
            cells: Cells::Text(
                rows.iter()
                    .map(|r| r.metrics.lattice.map(|l| l.kind.name().to_string()))
                    .collect(),
            ),
        },
        number(
            "folded_heading_degrees",
            "degree",
            m(|x| x.folded_heading_degrees),
        ),
        number("spacing_over_length", "1", m(|x| x.spacing_over_length)),
        number("locked_speed_over_fl", "1", m(|x| x.locked_speed_over_fl)),
        Column {
            name: "locked".into(),
            unit: "1",
            cells: Cells::Flag(rows.iter().map(|r| r.metrics.locked).collect()),
        },
        number(
            "dissipation",
            "force*length/time",
            m(|x| Some(x.dissipation)),
        ),
        number("efficiency", "1", m(|x| Some(x.efficiency))),
        text("gait", rows, |g| Some(g.gait.name().to_string())),
        text("gait_mode", rows, |g| g.mode.clone()),
        number("gait_beats", "period", g(|x| Some(f64::from(x.beats)))),
        number("cells_per_beat_u", "q", g(|x| Some(x.cells_per_beat[0]))),
        number("cells_per_beat_v", "q", g(|x| Some(x.cells_per_beat[1]))),
        number("path_per_beat_cells", "q", g(|x| Some(x.path_per_beat))),
        number(
            "repeat_beats",
            "period",
            g(|x| x.repeat_beats.map(f64::from)),
        ),
        number("repeat_cells_u", "q", g(|x| x.repeat_cells.map(|d| d[0]))),
        number("repeat_cells_v", "q", g(|x| x.repeat_cells.map(|d| d[1]))),
        number("winding_turns", "1", g(|x| Some(x.winding_turns))),
        number("line_offset_cells", "q", g(|x| Some(x.line_offset_cells))),
        Column {
            name: "finished".into(),
            unit: "1",
            cells: Cells::Flag(rows.iter().map(|r| Some(r.completeness.finished)).collect()),
        },
        count("missing_frames", rows, |c| c.missing_frames),
        count("missing_steps", rows, |c| c.missing_steps),
    ]);
    Ok(out)
}

impl Cells {
    fn text(&self, row: usize) -> String {
        let dash = || "-".to_string();
        match self {
            Self::Text(v) => v[row].clone().unwrap_or_else(dash),
            Self::Number(v, Precision::AsIs) => v[row].map(|x| x.to_string()).unwrap_or_else(dash),
            Self::Number(v, Precision::Significant(digits)) => {
                v[row].map(|x| significant(x, *digits)).unwrap_or_else(dash)
            }
            Self::Count(v) => v[row].to_string(),
            Self::Flag(v) => v[row].map(|b| b.to_string()).unwrap_or_else(dash),
        }
    }

    fn array(&self) -> (DataType, ArrayRef) {
        match self {
            Self::Text(v) => (DataType::Utf8, Arc::new(StringArray::from(v.clone()))),
            Self::Number(v, _) => (DataType::Float64, Arc::new(Float64Array::from(v.clone()))),
            Self::Count(v) => (DataType::UInt32, Arc::new(UInt32Array::from(v.clone()))),
            Self::Flag(v) => (DataType::Boolean, Arc::new(BooleanArray::from(v.clone()))),
        }
    }
}

/// The rows as an aligned text table, a header line first.
pub fn format_table(rows: &[Row], root: &Path) -> Result<String, AnalysisError> {
    let columns = columns(rows, root)?;
    let cells: Vec<Vec<String>> = columns
        .iter()
        .map(|c| {
            std::iter::once(c.name.clone())
                .chain((0..rows.len()).map(|r| c.cells.text(r)))
                .collect()
        })
        .collect();
    Ok(align_columns(&cells))
}

/// Columns of text (each its header, then its cells, all of one length) as lines, each
/// column right-aligned to its widest entry, two spaces apart.
pub fn align_columns(cells: &[Vec<String>]) -> String {
    let widths: Vec<usize> = cells
        .iter()
        .map(|c| c.iter().map(String::len).max().unwrap_or(0))
        .collect();
    let lines = cells.first().map_or(0, Vec::len);
    (0..lines)
        .map(|line| {
            cells
                .iter()
                .zip(&widths)
                .map(|(c, w)| format!("{:>w$}", c[line]))
                .collect::<Vec<_>>()
                .join("  ")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Write the rows to `root/analysis.parquet`.
pub fn write_parquet(rows: &[Row], root: &Path) -> Result<(), AnalysisError> {
    let path = root.join(ANALYSIS_FILE);
    let fail = |e: &dyn std::fmt::Display| AnalysisError::new(&path, format!("cannot write: {e}"));
    let columns = columns(rows, root)?;
    let (fields, arrays): (Vec<Field>, Vec<ArrayRef>) = columns
        .iter()
        .map(|c| {
            let (data_type, array) = c.cells.array();
            let field = Field::new(&c.name, data_type, true)
                .with_metadata(HashMap::from([("unit".to_string(), c.unit.to_string())]));
            (field, array)
        })
        .unzip();
    let schema = Arc::new(Schema::new(fields));
    let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|e| fail(&e))?;
    let file = std::fs::File::create(&path).map_err(|e| fail(&e))?;
    let mut writer = ArrowWriter::try_new(file, schema, None).map_err(|e| fail(&e))?;
    writer.write(&batch).map_err(|e| fail(&e))?;
    writer.close().map_err(|e| fail(&e))?;
    Ok(())
}
