//! The run's Parquet output (DESIGN.md, "Output"): `beads/`, `worms/`, `steps/` and, with
//! pillars or spheres, `pillars/` and `spheres/`, each a directory of parts closed every `frames_per_part` frames.
//! Every file carries the scene text, the engine version and the resolved settings in its
//! key-value metadata. The [`Recorder`] resource owns the writers; the `Output` stage
//! appends a steps row every step and a frame every `frame_every` steps. Its
//! [`OutputCounters`] (frames written, the closed parts of each table) go into every
//! checkpoint, so a resumed run verifies the parts it continues ([`verify`]) and continues
//! the numbering after the last closed part.

pub mod flow;
pub mod part;
pub mod tables;
pub mod verify;

use crate::Vec3;
use crate::components::{
    AngularVelocity, BeadOf, Beads, Fixed, Holding, Position, Radius, Sphere, Tangent, Velocity,
    WormIndex,
};
use crate::failure::StepFailure;
use crate::resources::{Failure, SimClock, StepDiagnostics};
use crate::scene::ResolvedScene;
use crate::scene::schema::FlowOutputSpec;
use bevy_ecs::prelude::*;
pub use part::{OutputError, PartRecord, PartWriter};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use tables::{Cell, Rows};

/// The tables a run may write, each a directory of the run directory.
pub const TABLES: [&str; 6] = ["beads", "worms", "steps", "pillars", "spheres", "flow"];

/// How far a run's output has got: what a resumed recorder continues from.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct OutputCounters {
    /// Frames written so far (the next frame's number).
    pub frames_written: u64,
    /// Per table, its closed parts in order (tables absent have none yet).
    pub parts: BTreeMap<String, Vec<PartRecord>>,
}

impl OutputCounters {
    /// The closed parts of `table`.
    pub fn parts(&self, table: &str) -> &[PartRecord] {
        self.parts.get(table).map_or(&[], Vec::as_slice)
    }

    /// The next part of `table`.
    pub fn next_part(&self, table: &str) -> usize {
        self.parts(table).len()
    }
}

/// One table: its name, its writer and its row buffer.
struct Table {
    name: &'static str,
    writer: PartWriter,
    rows: Rows,
}

impl Table {
    fn create(
        directory: &Path,
        name: &'static str,
        schema: arrow_schema::SchemaRef,
        metadata: &[(String, String)],
        counters: &OutputCounters,
    ) -> Result<Self, OutputError> {
        let closed = counters.parts(name).to_vec();
        Ok(Self {
            name,
            writer: PartWriter::create(directory.join(name), schema.clone(), metadata, closed)?,
            rows: Rows::new(schema),
        })
    }

    fn flush(&mut self) -> Result<(), OutputError> {
        if !self.rows.is_empty() {
            self.writer.write(&self.rows.take_batch())?;
        }
        Ok(())
    }
}

/// The output writers of a run.
#[derive(Resource)]
pub struct Recorder {
    beads: Table,
    worms: Table,
    pillars: Option<Table>,
    spheres: Option<Table>,
    flow: Option<(Table, FlowOutputSpec)>,
    steps: Table,
    frame_every: u64,
    frames_per_part: usize,
    frames_in_part: usize,
    frames_written: u64,
    /// Whether parts were closed since [`Recorder::take_part_boundary`] last looked.
    part_boundary: bool,
}

/// Key-value metadata every output file carries.
pub fn file_metadata(scene: &ResolvedScene) -> Vec<(String, String)> {
    vec![
        ("wormsim.version".into(), env!("CARGO_PKG_VERSION").into()),
        ("wormsim.scene".into(), scene.source_text.clone()),
        (
            "wormsim.scene_path".into(),
            scene.source_path.display().to_string(),
        ),
        ("wormsim.settings".into(), scene.settings_ron()),
    ]
}

impl Recorder {
    /// Writers for a new run of `scene` under `directory`.
    pub fn create(directory: &Path, scene: &ResolvedScene) -> Result<Self, OutputError> {
        Self::resume(directory, scene, &OutputCounters::default())
    }

    /// Writers that continue a run of `scene` under `directory` from `counters`: the next
    /// frame is numbered `counters.frames_written`, each table continues after its closed
    /// parts.
    pub fn resume(
        directory: &Path,
        scene: &ResolvedScene,
        counters: &OutputCounters,
    ) -> Result<Self, OutputError> {
        let metadata = file_metadata(scene);
        let table = |name, schema| Table::create(directory, name, schema, &metadata, counters);
        Ok(Self {
            beads: table("beads", tables::bead_schema())?,
            worms: table("worms", tables::worm_schema())?,
            pillars: if scene.pillars.is_empty() {
                None
            } else {
                Some(table("pillars", tables::pillar_schema())?)
            },
            spheres: if scene.spheres.is_empty() {
                None
            } else {
                Some(table("spheres", tables::sphere_schema())?)
            },
            flow: match &scene.flow {
                Some(spec) => Some((table("flow", tables::flow_schema())?, spec.clone())),
                None => None,
            },
            steps: table("steps", tables::step_schema())?,
            frame_every: scene.frame_every,
            frames_per_part: scene.frames_per_part,
            frames_in_part: 0,
            frames_written: counters.frames_written,
            part_boundary: false,
        })
    }

    fn tables(&self) -> impl Iterator<Item = &Table> {
        [&self.beads, &self.worms, &self.steps]
            .into_iter()
            .chain(self.pillars.as_ref())
            .chain(self.spheres.as_ref())
            .chain(self.flow.as_ref().map(|(t, _)| t))
    }

    fn tables_mut(&mut self) -> impl Iterator<Item = &mut Table> {
        [&mut self.beads, &mut self.worms, &mut self.steps]
            .into_iter()
            .chain(self.pillars.as_mut())
            .chain(self.spheres.as_mut())
            .chain(self.flow.as_mut().map(|(t, _)| t))
    }

    /// Flush every buffer and close every open part (the run's end, or its failure).
    pub fn close(&mut self) -> Result<(), OutputError> {
        let mut first_error = None;
        for table in self.tables_mut() {
            if let Err(e) = table.flush().and_then(|_| table.writer.close_part()) {
                first_error.get_or_insert(e);
            }
        }
        self.frames_in_part = 0;
        match first_error {
            Some(e) => Err(e),
            None => {
                self.part_boundary = true;
                Ok(())
            }
        }
    }

    /// Frames written so far.
    pub fn frames_written(&self) -> u64 {
        self.frames_written
    }

    /// Whether every table closed its parts since the last call (a checkpoint may be
    /// taken now: everything written so far is in closed parts).
    pub fn take_part_boundary(&mut self) -> bool {
        std::mem::take(&mut self.part_boundary)
    }

    /// The counters a resumed recorder needs to continue from here.
    pub fn counters(&self) -> OutputCounters {
        let parts = self
            .tables()
            .map(|t| (t.name.to_string(), t.writer.closed().to_vec()))
            .collect();
        OutputCounters {
            frames_written: self.frames_written,
            parts,
        }
    }
}

/// Append the frame of the world's current state to the recorder's buffers and, when a
/// part is full, close it.
pub fn record_frame(world: &mut World) -> Result<(), OutputError> {
    let clock = *world.resource::<SimClock>();
    let mut beads = world.query::<(&BeadOf, &Position, &Tangent, &Velocity, &AngularVelocity)>();
    let mut bead_rows: Vec<_> = beads
        .iter(world)
        .map(|(of, y, t, v, w)| (of.worm_index, of.index, y.0, t.0, v.0, w.0))
        .collect();
    bead_rows.sort_by_key(|row| (row.0, row.1));
    let mut worms = world.query::<(&WormIndex, &Beads)>();
    let mut positions = world.query::<&Position>();
    let mut worm_rows: Vec<(usize, Vec3, Vec3)> = worms
        .iter(world)
        .map(|(index, beads)| {
            let ys: Vec<Vec3> = beads
                .0
                .iter()
                .filter_map(|e| positions.get(world, *e).ok().map(|p| p.0))
                .collect();
            let com = ys.iter().sum::<Vec3>() / ys.len().max(1) as f64;
            (index.0, com, ys.first().copied().unwrap_or(com))
        })
        .collect();
    worm_rows.sort_by_key(|row| row.0);
    let mut pillars = world.query::<(&Fixed, &Position, &Radius, &Holding)>();
    let mut pillar_rows: Vec<_> = pillars
        .iter(world)
        .map(|(f, p, r, h)| (f.pillar_index, p.0, r.0, h.force, h.torque))
        .collect();
    pillar_rows.sort_by_key(|row| row.0);
    let mut spheres = world.query::<(&Sphere, &Position, &Velocity, &AngularVelocity)>();
    let mut sphere_rows: Vec<_> = spheres
        .iter(world)
        .map(|(s, y, v, w)| (s.sphere_index, y.0, v.0, w.0))
        .collect();
    sphere_rows.sort_by_key(|row| row.0);

    let flow_spec = world
        .resource::<Recorder>()
        .flow
        .as_ref()
        .map(|(_, spec)| spec.clone())
        .filter(|spec| {
            // The first frame precedes every solve: there is no flow to sample yet.
            let frame = world.resource::<Recorder>().frames_written;
            clock.step > 0 && frame.is_multiple_of(spec.every_frames as u64)
        });
    let flow_field = match flow_spec {
        Some(spec) => {
            Some(flow::sample(world, &spec).map_err(|e| OutputError::Flow(e.to_string()))?)
        }
        None => None,
    };

    let mut recorder = world.resource_mut::<Recorder>();
    let frame = recorder.frames_written;
    let head = [
        Cell::U64(frame),
        Cell::U64(clock.step),
        Cell::F64(clock.time),
    ];
    for (worm, bead, y, t, v, w) in bead_rows {
        let mut cells = head.to_vec();
        cells.extend([Cell::U32(worm as u32), Cell::U32(bead as u32)]);
        cells.extend(
            [y, t, v, w]
                .iter()
                .flat_map(|vec| vec.iter().map(|c| Cell::F64(*c))),
        );
        recorder.beads.rows.push(&cells);
    }
    for (worm, com, first) in worm_rows {
        let mut cells = head.to_vec();
        cells.push(Cell::U32(worm as u32));
        cells.extend(
            [com, first]
                .iter()
                .flat_map(|vec| vec.iter().map(|c| Cell::F64(*c))),
        );
        recorder.worms.rows.push(&cells);
    }
    if let Some(table) = recorder.pillars.as_mut() {
        for (pillar, p, r, force, torque) in pillar_rows {
            let mut cells = head.to_vec();
            cells.push(Cell::U32(pillar as u32));
            cells.extend(p.iter().map(|c| Cell::F64(*c)));
            cells.push(Cell::F64(r));
            cells.extend(force.iter().chain(torque.iter()).map(|c| Cell::F64(*c)));
            table.rows.push(&cells);
        }
    }
    if let Some(table) = recorder.spheres.as_mut() {
        for (sphere, y, v, w) in sphere_rows {
            let mut cells = head.to_vec();
            cells.push(Cell::U32(sphere as u32));
            cells.extend(
                [y, v, w]
                    .iter()
                    .flat_map(|vec| vec.iter().map(|c| Cell::F64(*c))),
            );
            table.rows.push(&cells);
        }
    }
    if let (Some((table, _)), Some(field)) = (recorder.flow.as_mut(), flow_field) {
        for cells in flow::rows(&head, &field) {
            table.rows.push(&cells);
        }
    }
    recorder.frames_written += 1;
    recorder.frames_in_part += 1;
    for table in recorder.tables_mut() {
        table.flush()?;
    }
    if recorder.frames_in_part >= recorder.frames_per_part {
        recorder.close()?;
    }
    Ok(())
}

/// The `Output` stage: a steps row every step, a frame every `frame_every` steps.
pub fn write_output(world: &mut World) {
    let clock = *world.resource::<SimClock>();
    let diagnostics = world.resource::<StepDiagnostics>().clone();
    let Some(mut recorder) = world.get_resource_mut::<Recorder>() else {
        return;
    };
    recorder.steps.rows.push(&[
        Cell::U64(clock.step),
        Cell::F64(clock.time),
        Cell::U32(diagnostics.iterations as u32),
        Cell::U32(diagnostics.mobility_solves as u32),
        Cell::F64(diagnostics.max_residual_over_dl),
        Cell::U32(diagnostics.substeps),
        Cell::F64(diagnostics.pillar_slip),
        Cell::F64List(diagnostics.residual_history),
        Cell::F64(diagnostics.wall.as_secs_f64()),
        Cell::F64(diagnostics.dissipation),
        Cell::U32(diagnostics.hydrodynamics_iterations as u32),
    ]);
    // Steps rows between far-apart frames are written in batches, not held to the frame.
    let result = if clock.step.is_multiple_of(recorder.frame_every) {
        record_frame(world)
    } else if recorder.steps.rows.len() >= STEP_ROWS_PER_BATCH {
        recorder.steps.flush()
    } else {
        Ok(())
    };
    if let Err(e) = result {
        world.resource_mut::<Failure>().0 = Some(StepFailure::Output(e.to_string()));
    }
}

/// Steps rows buffered before they are written out between frames.
const STEP_ROWS_PER_BATCH: usize = 4096;
