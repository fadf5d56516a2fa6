//! The output tables' schemas and row builders (README, "Output schema"): long format,
//! one row per bead (or worm, pillar, sphere, step) per frame, snake_case columns, each column's
//! unit in its field metadata under the key `unit`.

use arrow_array::builder::{Float64Builder, ListBuilder};
use arrow_array::{ArrayRef, Float64Array, RecordBatch, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use std::collections::HashMap;
use std::sync::Arc;

/// A column's element type.
#[derive(Clone, Copy)]
enum Kind {
    U64,
    U32,
    F64,
    F64List,
}

/// The element field of list columns.
fn list_item() -> Arc<Field> {
    Arc::new(Field::new("item", DataType::Float64, false))
}

fn field(name: &str, kind: Kind, unit: &str) -> Field {
    let data_type = match kind {
        Kind::U64 => DataType::UInt64,
        Kind::U32 => DataType::UInt32,
        Kind::F64 => DataType::Float64,
        Kind::F64List => DataType::List(list_item()),
    };
    Field::new(name, data_type, false)
        .with_metadata(HashMap::from([("unit".to_string(), unit.to_string())]))
}

const FRAME: [(&str, Kind, &str); 3] = [
    ("frame", Kind::U64, "1"),
    ("step", Kind::U64, "1"),
    ("time", Kind::F64, "time"),
];

fn schema(columns: &[(&str, Kind, &str)]) -> SchemaRef {
    Arc::new(Schema::new(
        columns
            .iter()
            .map(|(name, kind, unit)| field(name, *kind, unit))
            .collect::<Vec<_>>(),
    ))
}

fn with_frame(
    rest: &[(&'static str, Kind, &'static str)],
) -> Vec<(&'static str, Kind, &'static str)> {
    FRAME.iter().chain(rest).copied().collect()
}

/// `beads/`: frame, step, time, worm, bead, position, tangent, velocity, angular velocity.
pub fn bead_schema() -> SchemaRef {
    schema(&with_frame(&[
        ("worm", Kind::U32, "1"),
        ("bead", Kind::U32, "1"),
        ("x", Kind::F64, "length"),
        ("y", Kind::F64, "length"),
        ("z", Kind::F64, "length"),
        ("tx", Kind::F64, "1"),
        ("ty", Kind::F64, "1"),
        ("tz", Kind::F64, "1"),
        ("vx", Kind::F64, "length/time"),
        ("vy", Kind::F64, "length/time"),
        ("vz", Kind::F64, "length/time"),
        ("wx", Kind::F64, "1/time"),
        ("wy", Kind::F64, "1/time"),
        ("wz", Kind::F64, "1/time"),
    ]))
}

/// `worms/`: frame, step, time, worm, centre of mass, head position.
pub fn worm_schema() -> SchemaRef {
    schema(&with_frame(&[
        ("worm", Kind::U32, "1"),
        ("com_x", Kind::F64, "length"),
        ("com_y", Kind::F64, "length"),
        ("com_z", Kind::F64, "length"),
        ("head_x", Kind::F64, "length"),
        ("head_y", Kind::F64, "length"),
        ("head_z", Kind::F64, "length"),
    ]))
}

/// `pillars/`: frame, step, time, pillar, centre, radius, holding force and torque.
pub fn pillar_schema() -> SchemaRef {
    schema(&with_frame(&[
        ("pillar", Kind::U32, "1"),
        ("x", Kind::F64, "length"),
        ("y", Kind::F64, "length"),
        ("z", Kind::F64, "length"),
        ("radius", Kind::F64, "length"),
        ("fx", Kind::F64, "force"),
        ("fy", Kind::F64, "force"),
        ("fz", Kind::F64, "force"),
        ("tx", Kind::F64, "force*length"),
        ("ty", Kind::F64, "force*length"),
        ("tz", Kind::F64, "force*length"),
    ]))
}

/// `spheres/`: frame, step, time, sphere, centre, velocity, angular velocity.
pub fn sphere_schema() -> SchemaRef {
    schema(&with_frame(&[
        ("sphere", Kind::U32, "1"),
        ("x", Kind::F64, "length"),
        ("y", Kind::F64, "length"),
        ("z", Kind::F64, "length"),
        ("vx", Kind::F64, "length/time"),
        ("vy", Kind::F64, "length/time"),
        ("vz", Kind::F64, "length/time"),
        ("wx", Kind::F64, "1/time"),
        ("wy", Kind::F64, "1/time"),
        ("wz", Kind::F64, "1/time"),
    ]))
}

/// `flow/`: frame, step, time, node indices, node position, fluid velocity.
pub fn flow_schema() -> SchemaRef {
    schema(&with_frame(&[
        ("i", Kind::U32, "1"),
        ("j", Kind::U32, "1"),
        ("k", Kind::U32, "1"),
        ("x", Kind::F64, "length"),
        ("y", Kind::F64, "length"),
        ("z", Kind::F64, "length"),
        ("ux", Kind::F64, "length/time"),
        ("uy", Kind::F64, "length/time"),
        ("uz", Kind::F64, "length/time"),
    ]))
}

/// `steps/`: one row per accepted step with the constraint solve's diagnostics.
pub fn step_schema() -> SchemaRef {
    schema(&[
        ("step", Kind::U64, "1"),
        ("time", Kind::F64, "time"),
        ("iterations", Kind::U32, "1"),
        ("mobility_solves", Kind::U32, "1"),
        ("max_residual_over_dl", Kind::F64, "1"),
        ("substeps", Kind::U32, "1"),
        ("pillar_slip", Kind::F64, "1"),
        ("residual_history", Kind::F64List, "1"),
        ("wall_seconds", Kind::F64, "s"),
        ("dissipation", Kind::F64, "force*length/time"),
        ("hydrodynamics_iterations", Kind::U32, "1"),
    ])
}

/// Column buffers for one batch of a table, filled row by row.
pub struct Rows {
    schema: SchemaRef,
    columns: Vec<Column>,
}

enum Column {
    U64(Vec<u64>),
    U32(Vec<u32>),
    F64(Vec<f64>),
    F64List(Vec<Vec<f64>>),
}

/// One cell of a row.
#[derive(Clone)]
pub enum Cell {
    /// An unsigned 64-bit count.
    U64(u64),
    /// An unsigned 32-bit index.
    U32(u32),
    /// A real number.
    F64(f64),
    /// A list of real numbers.
    F64List(Vec<f64>),
}

impl Rows {
    /// Empty buffers for `schema`.
    pub fn new(schema: SchemaRef) -> Self {
        let columns = schema
            .fields()
            .iter()
            .map(|f| match f.data_type() {
                DataType::UInt64 => Column::U64(Vec::new()),
                DataType::UInt32 => Column::U32(Vec::new()),
                DataType::List(_) => Column::F64List(Vec::new()),
                _ => Column::F64(Vec::new()),
            })
            .collect();
        Self { schema, columns }
    }

    /// Append a row; cells in schema order, of the schema's types.
    pub fn push(&mut self, cells: &[Cell]) {
        debug_assert_eq!(cells.len(), self.columns.len());
        for (column, cell) in self.columns.iter_mut().zip(cells) {
            match (column, cell) {
                (Column::U64(c), Cell::U64(v)) => c.push(*v),
                (Column::U32(c), Cell::U32(v)) => c.push(*v),
                (Column::F64(c), Cell::F64(v)) => c.push(*v),
                (Column::F64List(c), Cell::F64List(v)) => c.push(v.clone()),
                _ => debug_assert!(false, "cell type does not match the schema"),
            }
        }
    }

    /// Rows buffered.
    pub fn len(&self) -> usize {
        match self.columns.first() {
            Some(Column::U64(c)) => c.len(),
            Some(Column::U32(c)) => c.len(),
            Some(Column::F64(c)) => c.len(),
            Some(Column::F64List(c)) => c.len(),
            None => 0,
        }
    }

    /// Whether no rows are buffered.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Move the buffered rows into a record batch, leaving the buffers empty.
    pub fn take_batch(&mut self) -> RecordBatch {
        let arrays: Vec<ArrayRef> = self
            .columns
            .iter_mut()
            .map(|column| -> ArrayRef {
                match column {
                    Column::U64(c) => Arc::new(UInt64Array::from(std::mem::take(c))),
                    Column::U32(c) => Arc::new(UInt32Array::from(std::mem::take(c))),
                    Column::F64(c) => Arc::new(Float64Array::from(std::mem::take(c))),
                    Column::F64List(c) => {
                        let mut builder =
                            ListBuilder::new(Float64Builder::new()).with_field(list_item());
                        for list in std::mem::take(c) {
                            builder.values().append_slice(&list);
                            builder.append(true);
                        }
                        Arc::new(builder.finish())
                    }
                }
            })
            .collect();
        RecordBatch::try_new(self.schema.clone(), arrays)
            .expect("columns are built from the schema, so lengths and types agree")
    }
}
