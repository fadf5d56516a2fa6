//! Reading a run's tables back: every `part-*.parquet` of a table directory, in part
//! order, the requested columns as `f64` (integer columns converted), and the key-value
//! metadata of the first part (`wormsim.scene`, `wormsim.settings`).

use super::AnalysisError;
use arrow_array::{Array, Float64Array, UInt32Array, UInt64Array};
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Columns read from one table.
pub struct Table {
    /// Each requested column, in the order asked for.
    pub columns: Vec<Vec<f64>>,
    /// The first part's key-value metadata.
    pub metadata: HashMap<String, String>,
}

/// The closed parts of the table directory `dir`, in order.
fn parts(dir: &Path) -> Result<Vec<PathBuf>, AnalysisError> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| AnalysisError::new(dir, format!("cannot read the table: {e}")))?;
    let mut parts: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    parts.sort();
    if parts.is_empty() {
        return Err(AnalysisError::new(dir, "the table has no Parquet parts"));
    }
    Ok(parts)
}

/// Read `columns` of the table in directory `dir`.
pub fn read_table(dir: &Path, columns: &[&str]) -> Result<Table, AnalysisError> {
    let mut out = vec![Vec::new(); columns.len()];
    let mut metadata = None;
    for part in parts(dir)? {
        let unreadable = |e: &dyn std::fmt::Display| {
            AnalysisError::new(&part, format!("unreadable Parquet: {e}"))
        };
        let file = File::open(&part).map_err(|e| unreadable(&e))?;
        let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| unreadable(&e))?;
        let schema = builder.schema().clone();
        let indices = columns
            .iter()
            .map(|name| {
                schema
                    .index_of(name)
                    .map_err(|_| AnalysisError::new(&part, format!("missing column `{name}`")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        metadata.get_or_insert_with(|| {
            builder
                .metadata()
                .file_metadata()
                .key_value_metadata()
                .into_iter()
                .flatten()
                .filter_map(|kv| kv.value.clone().map(|v| (kv.key.clone(), v)))
                .collect::<HashMap<_, _>>()
        });
        let mask = ProjectionMask::roots(builder.parquet_schema(), indices.iter().copied());
        let mut projected: Vec<usize> = indices.clone();
        projected.sort_unstable();
        let reader = builder
            .with_projection(mask)
            .build()
            .map_err(|e| unreadable(&e))?;
        for batch in reader {
            let batch = batch.map_err(|e| unreadable(&e))?;
            for (column, index) in out.iter_mut().zip(&indices) {
                // The projected batch keeps the requested columns in schema order.
                let position = projected.binary_search(index).unwrap_or_default();
                append_f64(column, batch.column(position).as_ref())
                    .map_err(|m| AnalysisError::new(&part, m))?;
            }
        }
    }
    Ok(Table {
        columns: out,
        metadata: metadata.unwrap_or_default(),
    })
}

fn append_f64(out: &mut Vec<f64>, array: &dyn Array) -> Result<(), String> {
    let any = array.as_any();
    if let Some(a) = any.downcast_ref::<Float64Array>() {
        out.extend(a.values().iter().copied());
    } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
        out.extend(a.values().iter().map(|&v| v as f64));
    } else if let Some(a) = any.downcast_ref::<UInt32Array>() {
        out.extend(a.values().iter().map(|&v| f64::from(v)));
    } else {
        return Err(format!(
            "a column has type {}, not a number",
            array.data_type()
        ));
    }
    Ok(())
}
