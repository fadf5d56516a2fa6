//! A run's data as the analysis and the plots use it: its settings, the centre-of-mass
//! path of the reference worm (unwrapped, one point per frame), and the pillars of the
//! first frame (pillars are fixed) with the lattice they form.

use super::AnalysisError;
use super::gait::CellPath;
use super::lattice::{self, Lattice, LatticeKind};
use super::settings::RunSettings;
use super::tables::read_table;
use std::path::{Path, PathBuf};

/// A pillar in the plane of motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pillar {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Radius R.
    pub radius: f64,
}

/// What analysing or plotting one run needs.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The run directory.
    pub path: PathBuf,
    /// The resolved settings.
    pub settings: RunSettings,
    /// The worm the period refers to (the first with a `Wave` gait).
    pub worm: usize,
    /// The reference period 1/f.
    pub period: f64,
    /// The reference worm's length L.
    pub length: f64,
    /// Frame times, increasing.
    pub times: Vec<f64>,
    /// The reference worm's centre of mass at each frame (unwrapped).
    pub coms: Vec<[f64; 3]>,
    /// Pillars (empty without any).
    pub pillars: Vec<Pillar>,
    /// The pillars' lattice, when they form one.
    pub lattice: Option<Lattice>,
}

impl RunData {
    /// Read the run in `dir`.
    pub fn load(dir: &Path) -> Result<Self, AnalysisError> {
        let worms_dir = dir.join("worms");
        let worms = read_table(&worms_dir, &["time", "worm", "com_x", "com_y", "com_z"])?;
        let settings = RunSettings::from_metadata(&worms.metadata, &worms_dir)?;
        let worm = settings.reference_worm();
        let period = settings.period.ok_or_else(|| {
            AnalysisError::new(dir, "no worm has a Wave gait, so the run has no period")
        })?;
        let length = settings
            .worms
            .get(worm)
            .map(|w| w.length)
            .ok_or_else(|| AnalysisError::new(dir, "the settings list no worms"))?;
        let [time, index, x, y, z] = &worms.columns[..] else {
            unreachable!("five columns were read")
        };
        let mut rows: Vec<(f64, [f64; 3])> = (0..time.len())
            .filter(|&r| index[r] as usize == worm)
            .map(|r| (time[r], [x[r], y[r], z[r]]))
            .collect();
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (times, coms) = rows.into_iter().unzip();
        let pillars = read_pillars(dir)?;
        let centres: Vec<[f64; 2]> = pillars.iter().map(|p| [p.x, p.y]).collect();
        let box_xy = settings.periodic_box.map(|[lx, ly, _]| [lx, ly]);
        let lattice = lattice::infer(&centres, box_xy);
        Ok(Self {
            path: dir.to_path_buf(),
            settings,
            worm,
            period,
            length,
            times,
            coms,
            pillars,
            lattice,
        })
    }

    /// The frequency f = 1/period.
    pub fn frequency(&self) -> f64 {
        1.0 / self.period
    }

    /// The mean velocity of the centre of mass between frames `from` and `to`.
    pub fn mean_velocity(&self, from: usize, to: usize) -> [f64; 3] {
        let dt = self.times[to] - self.times[from];
        let (a, b) = (self.coms[from], self.coms[to]);
        [0, 1, 2].map(|k| (b[k] - a[k]) / dt)
    }

    /// The centre-of-mass path in cells of the pillars' lattice, when it is square.
    pub fn cell_path(&self) -> Option<CellPath> {
        let lattice = self.lattice.filter(|l| l.kind == LatticeKind::Square)?;
        let xy: Vec<[f64; 2]> = self.coms.iter().map(|c| [c[0], c[1]]).collect();
        Some(CellPath::from_plane(
            self.times.clone(),
            &xy,
            self.period,
            lattice.origin,
            lattice.axis,
            lattice.spacing,
        ))
    }

    /// The frame whose time is nearest `t`.
    pub fn frame_at(&self, t: f64) -> usize {
        let after = self.times.partition_point(|&s| s < t);
        match after {
            0 => 0,
            n if n == self.times.len() => n - 1,
            n if t - self.times[n - 1] <= self.times[n] - t => n - 1,
            n => n,
        }
    }
}

/// The pillars of the first frame of `pillars/`, if the run has that table.
fn read_pillars(dir: &Path) -> Result<Vec<Pillar>, AnalysisError> {
    let table_dir = dir.join("pillars");
    if !table_dir.is_dir() {
        return Ok(Vec::new());
    }
    let table = read_table(&table_dir, &["frame", "x", "y", "radius"])?;
    let [frame, x, y, radius] = &table.columns[..] else {
        unreachable!("four columns were read")
    };
    let first = frame.iter().copied().fold(f64::INFINITY, f64::min);
    Ok((0..frame.len())
        .filter(|&r| frame[r] == first)
        .map(|r| Pillar {
            x: x[r],
            y: y[r],
            radius: radius[r],
        })
        .collect())
}
