//! The swimming metrics of one run over a window of its last K whole periods (MODEL.md
//! section 5): the mean speed V = |com(t_end) - com(t_start)| / (t_end - t_start) as
//! V/(f L), the heading of the mean displacement (from +x, and folded by the lattice's
//! symmetry), the locking test against V/(f L) = sqrt(2) q/L along a square lattice's
//! diagonal, and the efficiency E = eta L V^2 / D with D the mean dissipation rate of the
//! window's steps; on a square lattice, the gait over the same window
//! ([`super::gait`]).

use super::AnalysisError;
use super::data::RunData;
use super::gait::{self, GaitMetrics};
use super::lattice::{Lattice, LatticeKind};
use super::tables::read_table;
use std::path::Path;

/// Locked: heading within this many degrees of the lattice diagonal ...
pub const LOCK_HEADING_DEGREES: f64 = 10.0;
/// ... and speed within this fraction of sqrt(2) q/L.
pub const LOCK_SPEED_FRACTION: f64 = 0.05;

/// Periods counted as whole up to this fraction of a period (frame times are sums of dt).
const WHOLE_PERIOD_SLACK: f64 = 1e-6;

/// The metrics of one run.
#[derive(Debug, Clone)]
pub struct Metrics {
    /// Whole periods averaged over.
    pub periods: u32,
    /// Window start and end (frame times).
    pub t_start: f64,
    /// See `t_start`.
    pub t_end: f64,
    /// V/(f L).
    pub speed_over_fl: f64,
    /// Heading of the mean displacement from +x, degrees in (-180, 180].
    pub heading_degrees: f64,
    /// The lattice the pillars form, if any.
    pub lattice: Option<Lattice>,
    /// q/L.
    pub spacing_over_length: Option<f64>,
    /// Heading folded by the lattice's symmetry (45 = a square lattice's diagonal).
    pub folded_heading_degrees: Option<f64>,
    /// sqrt(2) q/L, the locked speed V/(f L) of a square lattice.
    pub locked_speed_over_fl: Option<f64>,
    /// Whether the worm is locked on the diagonal (square lattices only).
    pub locked: Option<bool>,
    /// Mean dissipation rate D over the window's steps.
    pub dissipation: f64,
    /// E = eta L V^2 / D.
    pub efficiency: f64,
    /// The gait over the window (square lattices only).
    pub gait: Option<GaitMetrics>,
}

/// The window of the last `periods` whole periods of `run` (default: the second half of
/// the run rounded down to whole periods, at least one): (K, first frame, last frame).
pub fn window(run: &RunData, periods: Option<u32>) -> Result<(u32, usize, usize), AnalysisError> {
    let (Some(&t0), Some(&t1)) = (run.times.first(), run.times.last()) else {
        return Err(AnalysisError::new(
            &run.path.join("worms"),
            "the table has no rows",
        ));
    };
    let available = ((t1 - t0) / run.period + WHOLE_PERIOD_SLACK).floor();
    if available < 1.0 {
        return Err(AnalysisError::new(
            &run.path,
            format!(
                "the run is too short: it covers {:.4} periods, the analysis needs at least one",
                (t1 - t0) / run.period
            ),
        ));
    }
    let k = match periods {
        Some(k) if f64::from(k) > available => {
            return Err(AnalysisError::new(
                &run.path,
                format!("--periods = {k}: the run covers only {available} whole periods"),
            ));
        }
        Some(k) => k,
        None => ((available / 2.0).floor() as u32).max(1),
    };
    let last = run.times.len() - 1;
    let first = run.frame_at(t1 - f64::from(k) * run.period);
    Ok((k, first, last))
}

/// The heading of (dx, dy) in degrees from +x.
fn heading_degrees(dx: f64, dy: f64) -> f64 {
    dy.atan2(dx).to_degrees()
}

/// Analyse the run in `dir`.
pub fn analyze_run(dir: &Path, periods: Option<u32>) -> Result<Metrics, AnalysisError> {
    let run = RunData::load(dir)?;
    let (k, first, last) = window(&run, periods)?;
    let (t_start, t_end) = (run.times[first], run.times[last]);
    let velocity = run.mean_velocity(first, last);
    let speed = velocity[0].hypot(velocity[1]).hypot(velocity[2]);
    let speed_over_fl = speed / (run.frequency() * run.length);
    let heading = heading_degrees(velocity[0], velocity[1]);
    let dissipation = mean_dissipation(dir, t_start, t_end)?;
    let efficiency = run.settings.viscosity * run.length * speed * speed / dissipation;
    let lattice = run.lattice;
    let spacing_over_length = lattice.map(|l| l.spacing / run.length);
    let folded = lattice.map(|l| l.kind.fold(heading));
    let square = lattice.filter(|l| l.kind == LatticeKind::Square);
    let locked_speed = square.map(|l| std::f64::consts::SQRT_2 * l.spacing / run.length);
    let locked = locked_speed.zip(folded).map(|(v_lock, folded)| {
        (folded - 45.0).abs() <= LOCK_HEADING_DEGREES
            && (speed_over_fl - v_lock).abs() <= LOCK_SPEED_FRACTION * v_lock
    });
    let gait = run
        .cell_path()
        .map(|path| gait::classify(&path, t_start, k));
    Ok(Metrics {
        periods: k,
        t_start,
        t_end,
        speed_over_fl,
        heading_degrees: heading,
        lattice,
        spacing_over_length,
        folded_heading_degrees: folded,
        locked_speed_over_fl: locked_speed,
        locked,
        dissipation,
        efficiency,
        gait,
    })
}

/// Mean of `steps.dissipation` over the steps ending in (t_start, t_end].
fn mean_dissipation(dir: &Path, t_start: f64, t_end: f64) -> Result<f64, AnalysisError> {
    let steps_dir = dir.join("steps");
    let table = read_table(&steps_dir, &["time", "dissipation"])?;
    let [time, dissipation] = &table.columns[..] else {
        unreachable!("two columns were read")
    };
    let slack = 1e-9 * (t_end - t_start);
    let window: Vec<f64> = (0..time.len())
        .filter(|&r| time[r] > t_start + slack && time[r] <= t_end + slack)
        .map(|r| dissipation[r])
        .collect();
    if window.is_empty() {
        return Err(AnalysisError::new(
            &steps_dir,
            format!("no steps between t = {t_start} and t = {t_end}"),
        ));
    }
    Ok(window.iter().sum::<f64>() / window.len() as f64)
}
