//! Memory before and after a run: an estimate of what a scene needs
//! ([`estimated_memory_bytes`]), checked against the memory the kernel reports available
//! (`MemAvailable` of /proc/meminfo) before the first step, and the peak resident set of
//! the process (`VmHWM` of /proc/self/status) for the closing summary. Where /proc is
//! missing the check is skipped and no peak is reported.

use crate::hydrodynamics::{backend_memory, scene_pillars};
use crate::output::tables;
use crate::scene::ResolvedScene;
use crate::scene::schema::{FlowRegionSpec, HydrodynamicsSpec};
use crate::systems::hydro::fcm::held_lattice_cells;
use thiserror::Error;

/// The estimate exceeds the memory available.
#[derive(Debug, Error, PartialEq)]
#[error(
    "the run needs about {} but only {} is available (MemAvailable in /proc/meminfo); \
     free memory, shrink the scene or pass --force to start anyway",
    mebibytes(*.estimated), mebibytes(*.available)
)]
pub struct MemoryError {
    /// Estimated need in bytes.
    pub estimated: u64,
    /// Available memory in bytes.
    pub available: u64,
}

/// `bytes` as "12.3 MiB".
pub fn mebibytes(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / (1024.0 * 1024.0))
}

/// Per bead: the solver arrays (12 vectors, radius, entity), the bead entity's
/// components, and the checkpoint's copy of its state with that copy's RON text.
const BYTES_PER_BEAD: u64 = 12 * 24 + 16 + 184 + 96 + 300;
/// Per link: multiplier, residual, three steps of history, the checkpoint's copy.
const BYTES_PER_LINK: u64 = 5 * 24 + 4 * 24 + 100;
/// Rows the Parquet writer holds before it writes a row group (its default maximum).
const ROW_GROUP_ROWS: u64 = 1024 * 1024;
/// The Parquet writer's buffers (pages, dictionaries) over the raw values it holds:
/// measured about 2.2 with the run's tables written as one part.
const WRITER_OVER_RAW: u64 = 2;

/// The memory a run of `scene` needs beyond the program itself, in bytes: the bead and
/// link arrays, each worm's dense initial Jacobian with its Cholesky factor and the
/// Broyden updates of one step, and the rows each output table holds in memory until a
/// part (or row group) is written, the held pillars' block (`held_block_bytes`) and a
/// flow frame on the backend's grid; the backend adds its own workspace (FCM: its grid
/// and FFT buffers) from its static estimate through `hydrodynamics::backend_memory`.
pub fn estimated_memory_bytes(scene: &ResolvedScene) -> u64 {
    let beads = (scene.bead_count() + scene.spheres.len()) as u64;
    let links: u64 = scene.worms.iter().map(|w| w.beads as u64 - 1).sum();
    let arrays = beads * BYTES_PER_BEAD + links * BYTES_PER_LINK;
    let implicit = scene.scene.solver.scheme.is_implicit();
    // FCM's five stresslet coordinates per bead join the unknowns of an implicit step.
    let stresslets_in_step = matches!(
        &scene.scene.hydrodynamics,
        HydrodynamicsSpec::Fcm(settings) if settings.stresslets && settings.stresslets_in_step
    );
    // Explicit: the multipliers; implicit: positions, rotations and multipliers (and
    // stresslets).
    let unknowns: Vec<u64> = scene
        .worms
        .iter()
        .map(|w| {
            let beads = w.beads as u64;
            match (implicit, stresslets_in_step) {
                (true, true) => 14 * beads - 3,
                (true, false) => 9 * beads - 3,
                (false, _) => 3 * (beads - 1),
            }
        })
        .collect();
    let jacobians: u64 = unknowns.iter().map(|u| 2 * u * u * 8).sum();
    let backend = backend_memory(scene);
    let hydrodynamics = backend.bytes;
    let flow_nodes = match (backend.grid, scene.flow.as_ref().map(|f| &f.region)) {
        (Some(cells), Some(FlowRegionSpec::Grid)) => {
            cells.iter().fold(1u64, |n, &c| n.saturating_mul(c))
        }
        (Some(cells), Some(FlowRegionSpec::PlaneZ(_))) => cells[0].saturating_mul(cells[1]),
        _ => 0,
    };
    let pillar_block = held_block_bytes(scene);
    // A flow frame: the sampled field and its buffered rows.
    let flow = flow_nodes.saturating_mul(8 * (6 + tables::flow_schema().fields().len() as u64));
    // Two vectors of every unknown per Broyden update, up to the iteration limit.
    let broyden = 2 * unknowns.iter().sum::<u64>() * 8 * scene.scene.solver.max_iterations as u64;
    // A part holds frames_per_part frames, or the whole run if that is shorter.
    let frames = (scene.frames_per_part as u64).min(scene.steps / scene.frame_every + 1);
    let buffered =
        |rows: u64, columns: usize| rows.min(ROW_GROUP_ROWS) * columns as u64 * 8 * WRITER_OVER_RAW;
    let output = buffered(frames * beads, tables::bead_schema().fields().len())
        + buffered(
            frames * scene.worms.len() as u64,
            tables::worm_schema().fields().len(),
        )
        + buffered(
            frames * scene.pillars.len() as u64,
            tables::pillar_schema().fields().len(),
        )
        + buffered(
            frames * scene.spheres.len() as u64,
            tables::sphere_schema().fields().len(),
        )
        + buffered(
            (frames * scene.frame_every).min(scene.steps),
            tables::step_schema().fields().len(),
        );
    [
        arrays,
        jacobians,
        broyden,
        output,
        hydrodynamics,
        pillar_block,
        flow,
    ]
    .into_iter()
    .fold(0, u64::saturating_add)
}

/// The held pillars' block: M_pp and its inverse, 6P x 6P each; for FCM pillars that fill
/// a lattice, held inside the solve, an 11 x 11 complex block and a real one per cell.
fn held_block_bytes(scene: &ResolvedScene) -> u64 {
    let pillars = scene_pillars(scene);
    let lattice = match (&scene.scene.hydrodynamics, scene.periodic_box) {
        (HydrodynamicsSpec::Fcm(_), Some(edges)) => {
            held_lattice_cells(pillars.centres(), pillars.radii(), edges)
        }
        _ => None,
    };
    let pillars = pillars.len() as u64;
    match lattice {
        Some(_) => pillars * 11 * 11 * (16 + 8),
        None => 2 * (6 * pillars).pow(2) * 8,
    }
}

/// The value in bytes of a `Key:   123 kB` line of a /proc file.
fn kib_field(text: &str, key: &str) -> Option<u64> {
    text.lines().find_map(|line| {
        let rest = line.strip_prefix(key)?.strip_prefix(':')?;
        let kib: u64 = rest.trim().strip_suffix("kB")?.trim().parse().ok()?;
        Some(kib * 1024)
    })
}

fn proc_field(file: &str, key: &str) -> Option<u64> {
    kib_field(&std::fs::read_to_string(file).ok()?, key)
}

/// Memory available for new work (`MemAvailable`), if the kernel reports it.
pub fn available_memory_bytes() -> Option<u64> {
    proc_field("/proc/meminfo", "MemAvailable")
}

/// The peak resident set of this process so far (`VmHWM`), if the kernel reports it.
pub fn peak_resident_bytes() -> Option<u64> {
    proc_field("/proc/self/status", "VmHWM")
}

/// Refuse a scene whose estimate exceeds the available memory, unless `force`.
pub fn check_memory(scene: &ResolvedScene, force: bool) -> Result<(), MemoryError> {
    compare(
        estimated_memory_bytes(scene),
        available_memory_bytes(),
        force,
    )
}

/// The decision of [`check_memory`]: unknown availability passes.
fn compare(estimated: u64, available: Option<u64>, force: bool) -> Result<(), MemoryError> {
    match available {
        Some(available) if !force && estimated > available => Err(MemoryError {
            estimated,
            available,
        }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene;
    use std::path::Path;

    fn scene_with(beads: usize, frames_per_part: usize) -> ResolvedScene {
        let text = format!(
            "Scene(worms: [(beads: {beads}, bending: Modulus(2000.0),
                 gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)))],
               time: (step: StepsPerPeriod(4000), duration: Periods(1.0)),
               output: (frame_interval: Steps(10), frames_per_part: {frames_per_part}))"
        );
        let source = scene::parse(&text, Path::new("<test>")).unwrap();
        scene::resolve::resolve(&source).unwrap()
    }

    #[test]
    fn proc_lines_are_read_in_bytes() {
        let text = "MemTotal:       24571028 kB\nMemAvailable:    2048 kB\n";
        assert_eq!(kib_field(text, "MemAvailable"), Some(2048 * 1024));
        assert_eq!(kib_field(text, "MemFree"), None);
        assert_eq!(kib_field("MemAvailableX: 1 kB", "MemAvailable"), None);
    }

    /// The estimate grows with the beads and with the rows a part buffers.
    #[test]
    fn the_estimate_grows_with_beads_and_part_size() {
        let small = estimated_memory_bytes(&scene_with(10, 10));
        assert!(estimated_memory_bytes(&scene_with(20, 10)) > small);
        assert!(estimated_memory_bytes(&scene_with(10, 100)) > small);
    }

    #[test]
    fn more_than_available_is_refused_unless_forced() {
        let refused = compare(3 << 20, Some(2 << 20), false);
        assert_eq!(
            refused,
            Err(MemoryError {
                estimated: 3 << 20,
                available: 2 << 20
            })
        );
        assert!(refused.unwrap_err().to_string().contains("--force"));
        assert_eq!(compare(3 << 20, Some(2 << 20), true), Ok(()));
        assert_eq!(compare(1 << 20, Some(2 << 20), false), Ok(()));
        assert_eq!(compare(3 << 20, None, false), Ok(()));
    }

    #[test]
    fn a_small_scene_fits() {
        let scene = scene_with(10, 10);
        if let Some(available) = available_memory_bytes() {
            assert!(available > estimated_memory_bytes(&scene));
        }
        assert_eq!(check_memory(&scene, false), Ok(()));
    }
}
