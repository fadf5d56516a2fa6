//! The gait classifier of `wormsim analyze`: from the reference worm's centre-of-mass
//! path in a square pillar lattice, one of the eight gaits of Majmudar et al. (2012,
//! figure 7) or "unclassified" (MODEL.md section 5, "Gaits"). The path is written in
//! lattice units (cells along the two lattice axes from a pillar centre); over a window
//! of K whole beats it measures the displacement per beat d_n, the smallest repeat m
//! (beats) after which d_n repeats, the displacement per repeat, the winding of the
//! heading of the one-beat displacement (turns), and the offset of the path from the
//! nearest pillar line across its direction of travel. The criteria, applied in order:
//! 1. mean |d_n| below [`IN_PLACE_CELLS`] cells: undulating in place;
//! 2. |winding| of at least [`LOOP_TURNS`]: loops;
//! 3. no repeat m <= min([`MAX_REPEAT`], K/2) with every |d_(n+m) - d_n| within
//!    [`REPEAT_CELLS`]: non-periodic switching;
//! 4. the displacement per repeat within [`LATTICE_CELLS`] of a lattice vector (s_u, s_v):
//!    |s_u| = |s_v| = 1 in one beat: diagonal in one stroke (1-1); |s_u| = |s_v| < m:
//!    diagonal in several strokes; {|s_u|, |s_v|} = {2k, k}: 2-1 diagonal; one of them 0:
//!    along a column, weaving (mode "cells-beats", e.g. 2-1) when the path runs within
//!    [`COLUMN_OFFSET_CELLS`] of a pillar line, between rows otherwise;
//! 5. a displacement per repeat that is no lattice vector but runs along a lattice axis
//!    (across it within [`LATTICE_CELLS`]) off the pillar lines: between rows
//!    (unlocked in the channel);
//! 6. anything else: unclassified.

use std::f64::consts::TAU;

/// Mean path per beat (cells) below which the worm undulates in place.
pub const IN_PLACE_CELLS: f64 = 0.1;
/// Winding (turns of the one-beat displacement's heading) from which the path loops.
pub const LOOP_TURNS: f64 = 1.0;
/// The longest repeat (beats) looked for.
pub const MAX_REPEAT: u32 = 4;
/// Beat displacements that differ by at most this many cells (each axis) repeat.
pub const REPEAT_CELLS: f64 = 0.1;
/// A displacement within this many cells (each axis) of a lattice vector is one: a gait
/// locked to the lattice repeats exactly once settled, so 1 % of a cell separates a lock
/// (V = sqrt(2) q f within 1 % for the 1-1 diagonal) from a slow slip.
pub const LATTICE_CELLS: f64 = 0.01;
/// A path whose mean offset from the nearest pillar line is at most this many cells
/// runs along that line (weaving through the column); otherwise between two lines.
pub const COLUMN_OFFSET_CELLS: f64 = 0.25;
/// One-beat displacements shorter than this (cells) have no heading for the winding.
const HEADING_CELLS: f64 = 0.02;
/// A heading change between two frames larger than this (radians) is a reversal.
const REVERSAL: f64 = std::f64::consts::FRAC_PI_2;

/// The eight gaits of the paper's figure 7, and "unclassified".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Gait {
    /// One lattice diagonal per beat (V = sqrt(2) q f).
    DiagonalOneStroke,
    /// One lattice diagonal in m > 1 beats.
    DiagonalSeveralStrokes,
    /// Along one column of pillars, weaving through it.
    WeavingColumn,
    /// Two cells along one axis and one along the other per repeat.
    DiagonalTwoOne,
    /// Along a lattice axis in the channel between two pillar lines.
    BetweenRows,
    /// The heading winds by a full turn or more.
    Loops,
    /// The centre of mass hardly moves.
    InPlace,
    /// No repeat of the beat displacements: switching between gaits.
    Switching,
    /// None of the above.
    Unclassified,
}

impl Gait {
    /// Every gait, in the order of the paper's list.
    pub const ALL: [Gait; 9] = [
        Gait::DiagonalOneStroke,
        Gait::DiagonalSeveralStrokes,
        Gait::WeavingColumn,
        Gait::DiagonalTwoOne,
        Gait::BetweenRows,
        Gait::Loops,
        Gait::InPlace,
        Gait::Switching,
        Gait::Unclassified,
    ];

    /// The name written to `analysis.parquet`.
    pub fn name(self) -> &'static str {
        match self {
            Gait::DiagonalOneStroke => "diagonal_one_stroke",
            Gait::DiagonalSeveralStrokes => "diagonal_several_strokes",
            Gait::WeavingColumn => "weaving_column",
            Gait::DiagonalTwoOne => "diagonal_2_1",
            Gait::BetweenRows => "between_rows",
            Gait::Loops => "loops",
            Gait::InPlace => "in_place",
            Gait::Switching => "switching",
            Gait::Unclassified => "unclassified",
        }
    }

    /// The words a plot's legend uses.
    pub fn label(self) -> &'static str {
        match self {
            Gait::DiagonalOneStroke => "diagonal, one stroke (1-1)",
            Gait::DiagonalSeveralStrokes => "diagonal, several strokes",
            Gait::WeavingColumn => "weaving along a column",
            Gait::DiagonalTwoOne => "2-1 diagonal",
            Gait::BetweenRows => "between rows",
            Gait::Loops => "loops",
            Gait::InPlace => "undulating in place",
            Gait::Switching => "switching (non-periodic)",
            Gait::Unclassified => "unclassified",
        }
    }
}

/// A centre-of-mass path in lattice units: frame times and (u, v) in cells along the
/// lattice axes a1, a2 from a pillar centre (pillar lines at integer u and v).
#[derive(Debug, Clone)]
pub struct CellPath {
    /// Frame times, increasing.
    pub times: Vec<f64>,
    /// (u, v) at each frame.
    pub cells: Vec<[f64; 2]>,
    /// The beat period T.
    pub period: f64,
}

impl CellPath {
    /// The path of centres `xy` (plane of motion) at `times` in a square lattice of
    /// spacing q with a pillar at `origin` and a nearest-neighbour bond along the unit
    /// vector `axis`.
    pub fn from_plane(
        times: Vec<f64>,
        xy: &[[f64; 2]],
        period: f64,
        origin: [f64; 2],
        axis: [f64; 2],
        spacing: f64,
    ) -> Self {
        let normal = [-axis[1], axis[0]];
        let cells = xy
            .iter()
            .map(|&[x, y]| {
                let (dx, dy) = (x - origin[0], y - origin[1]);
                [
                    (dx * axis[0] + dy * axis[1]) / spacing,
                    (dx * normal[0] + dy * normal[1]) / spacing,
                ]
            })
            .collect();
        Self {
            times,
            cells,
            period,
        }
    }

    /// The position at the frame nearest time `t`.
    fn at(&self, t: f64) -> [f64; 2] {
        let after = self.times.partition_point(|&s| s < t);
        let frame = match after {
            0 => 0,
            n if n == self.times.len() => n - 1,
            n if t - self.times[n - 1] <= self.times[n] - t => n - 1,
            n => n,
        };
        self.cells[frame]
    }
}

/// What the classifier measured over its window, and its verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct GaitMetrics {
    /// The gait.
    pub gait: Gait,
    /// Weaving mode "cells-beats" (cells along the column per repeat, repeat in beats).
    pub mode: Option<String>,
    /// Whole beats K in the window.
    pub beats: u32,
    /// Mean displacement per beat (cells along a1, a2).
    pub cells_per_beat: [f64; 2],
    /// Mean length of the beat displacements |d_n| (cells).
    pub path_per_beat: f64,
    /// The smallest repeat m of the beat displacements, if any.
    pub repeat_beats: Option<u32>,
    /// Mean displacement per repeat (cells), with a repeat.
    pub repeat_cells: Option<[f64; 2]>,
    /// Turns of the one-beat displacement's heading over the window (signed).
    pub winding_turns: f64,
    /// Mean offset (cells, in [0, 0.5]) of the path from the nearest pillar line across
    /// the axis it travels along most.
    pub line_offset_cells: f64,
}

/// `x` wrapped into (-pi, pi].
fn wrap_angle(x: f64) -> f64 {
    let r = x.rem_euclid(TAU);
    if r > std::f64::consts::PI { r - TAU } else { r }
}

/// The signed turns of the heading of the one-beat displacement p(t) - p(t - T),
/// sampled at every frame in [t_start + T, t_end], skipping those shorter than
/// [`HEADING_CELLS`]; a change of more than [`REVERSAL`] between two samples is the
/// displacement passing through zero (a reversal), not a turn, and counts nothing.
fn winding(path: &CellPath, t_start: f64, t_end: f64) -> f64 {
    let slack = 1e-9 * path.period;
    let mut previous: Option<f64> = None;
    let mut turned = 0.0;
    for &t in path
        .times
        .iter()
        .filter(|&&t| t >= t_start + path.period - slack && t <= t_end + slack)
    {
        let (now, before) = (path.at(t), path.at(t - path.period));
        let (du, dv) = (now[0] - before[0], now[1] - before[1]);
        if du.hypot(dv) < HEADING_CELLS {
            continue;
        }
        let angle = dv.atan2(du);
        if let Some(p) = previous {
            let change = wrap_angle(angle - p);
            if change.abs() <= REVERSAL {
                turned += change;
            }
        }
        previous = Some(angle);
    }
    turned / TAU
}

/// Mean distance (cells, in [0, 0.5]) of `values` from the nearest integer, as a
/// circular mean (so that a path crossing a line is not averaged to the channel).
fn circular_offset(values: impl Iterator<Item = f64>) -> f64 {
    let (mut c, mut s) = (0.0, 0.0);
    for v in values {
        c += (TAU * v).cos();
        s += (TAU * v).sin();
    }
    let mean = s.atan2(c) / TAU;
    (mean - mean.round()).abs()
}

/// The smallest m <= `longest` after which every beat displacement repeats.
fn repeat(steps: &[[f64; 2]], longest: usize) -> Option<usize> {
    (1..=longest).find(|&m| {
        steps.iter().zip(&steps[m..]).all(|(a, b)| {
            (a[0] - b[0]).abs() <= REPEAT_CELLS && (a[1] - b[1]).abs() <= REPEAT_CELLS
        })
    })
}

/// The lattice vector within [`LATTICE_CELLS`] of `d`, if any.
fn lattice_vector(d: [f64; 2]) -> Option<[i64; 2]> {
    let r = d.map(f64::round);
    (d.iter()
        .zip(&r)
        .all(|(x, n)| (x - n).abs() <= LATTICE_CELLS))
    .then(|| r.map(|x| x as i64))
}

/// Classify `path` over the window of `beats` whole beats starting at `t_start`.
pub fn classify(path: &CellPath, t_start: f64, beats: u32) -> GaitMetrics {
    let t = |n: u32| t_start + f64::from(n) * path.period;
    let points: Vec<[f64; 2]> = (0..=beats).map(|n| path.at(t(n))).collect();
    let steps: Vec<[f64; 2]> = points
        .windows(2)
        .map(|w| [w[1][0] - w[0][0], w[1][1] - w[0][1]])
        .collect();
    let k = f64::from(beats.max(1));
    let (first, last) = (points[0], points[points.len() - 1]);
    let cells_per_beat = [(last[0] - first[0]) / k, (last[1] - first[1]) / k];
    let path_per_beat = steps.iter().map(|d| d[0].hypot(d[1])).sum::<f64>() / k;
    let winding_turns = winding(path, t_start, t(beats));
    let across = usize::from(cells_per_beat[0].abs() >= cells_per_beat[1].abs());
    let slack = 1e-9 * path.period;
    let line_offset_cells = circular_offset(
        path.times
            .iter()
            .zip(&path.cells)
            .filter(|(s, _)| **s >= t_start - slack && **s <= t(beats) + slack)
            .map(|(_, c)| c[across]),
    );
    let longest = (MAX_REPEAT as usize).min(steps.len() / 2);
    let repeat_beats = repeat(&steps, longest);
    let repeat_cells = repeat_beats.map(|m| {
        let whole = steps.len() / m;
        let end = points[whole * m];
        [0, 1].map(|i| (end[i] - first[i]) / whole as f64)
    });
    let mut metrics = GaitMetrics {
        gait: Gait::Unclassified,
        mode: None,
        beats,
        cells_per_beat,
        path_per_beat,
        repeat_beats: repeat_beats.map(|m| m as u32),
        repeat_cells,
        winding_turns,
        line_offset_cells,
    };
    let on_line = line_offset_cells <= COLUMN_OFFSET_CELLS;
    metrics.gait = if path_per_beat < IN_PLACE_CELLS {
        Gait::InPlace
    } else if winding_turns.abs() >= LOOP_TURNS {
        Gait::Loops
    } else if let (Some(m), Some(d)) = (repeat_beats, repeat_cells) {
        let m = m as i64;
        match lattice_vector(d).map(|s| s.map(i64::abs)) {
            Some([1, 1]) if m == 1 => Gait::DiagonalOneStroke,
            Some([a, b]) if a == b && a > 0 && m > a => Gait::DiagonalSeveralStrokes,
            Some([a, b]) if a > 0 && b > 0 && (a == 2 * b || b == 2 * a) => Gait::DiagonalTwoOne,
            Some([a, b]) if (a == 0) != (b == 0) => {
                if on_line {
                    metrics.mode = Some(format!("{}-{m}", a + b));
                    Gait::WeavingColumn
                } else {
                    Gait::BetweenRows
                }
            }
            Some(_) => Gait::Unclassified,
            None if d[across].abs() <= LATTICE_CELLS && !on_line => Gait::BetweenRows,
            None => Gait::Unclassified,
        }
    } else {
        Gait::Switching
    };
    metrics
}

/// Consecutive stretches of one gait: the gait of each window of `window` beats
/// starting at every whole beat of the path, given to that window's first beat (the
/// last window to its every beat), with equal neighbours merged: (t_from, t_to, gait).
pub fn segments(path: &CellPath, window: u32) -> Vec<(f64, f64, Gait)> {
    let (Some(&t0), Some(&t1)) = (path.times.first(), path.times.last()) else {
        return Vec::new();
    };
    let total = ((t1 - t0) / path.period + 1e-6).floor() as u32;
    if total < window || window == 0 {
        return Vec::new();
    }
    let t = |n: u32| t0 + f64::from(n) * path.period;
    let mut out: Vec<(f64, f64, Gait)> = Vec::new();
    for n in 0..=total - window {
        let gait = classify(path, t(n), window).gait;
        let to = if n == total - window {
            t(total)
        } else {
            t(n + 1)
        };
        match out.last_mut() {
            Some(last) if last.2 == gait => last.1 = to,
            _ => out.push((t(n), to, gait)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path sampled 20 times per beat (T = 1) for `beats` beats from position(t).
    fn sampled(beats: u32, position: impl Fn(f64) -> [f64; 2]) -> CellPath {
        let n = 20 * beats as usize;
        let times: Vec<f64> = (0..=n).map(|i| i as f64 / 20.0).collect();
        let cells = times.iter().map(|&t| position(t)).collect();
        CellPath {
            times,
            cells,
            period: 1.0,
        }
    }

    /// The within-beat wiggle of an undulating worm's centre of mass (zero at whole
    /// beats, so that it does not change the beat displacements).
    fn wiggle(t: f64) -> f64 {
        0.05 * (TAU * t).sin()
    }

    /// A path through the lattice vectors `pattern`, one per beat, repeated, starting at
    /// `start`, each beat's move smooth.
    fn stepping(beats: u32, start: [f64; 2], pattern: &[[f64; 2]]) -> CellPath {
        sampled(beats, |t| {
            let whole = t.floor() as usize;
            let mut p = start;
            for n in 0..whole {
                let d = pattern[n % pattern.len()];
                p = [p[0] + d[0], p[1] + d[1]];
            }
            let d = pattern[whole % pattern.len()];
            let s = t - t.floor();
            let ease = s - (TAU * s).sin() / TAU;
            [p[0] + ease * d[0] + wiggle(t), p[1] + ease * d[1]]
        })
    }

    fn gait_of(path: &CellPath) -> GaitMetrics {
        let beats = ((path.times.last().unwrap() / path.period) + 1e-9).floor() as u32;
        classify(path, 0.0, beats)
    }

    #[test]
    fn one_lattice_diagonal_per_beat_is_the_one_stroke_diagonal() {
        let m = gait_of(&stepping(12, [0.5, 0.5], &[[1.0, -1.0]]));
        assert_eq!(m.gait, Gait::DiagonalOneStroke, "{m:?}");
        assert_eq!(m.repeat_beats, Some(1));
        assert!(
            (m.cells_per_beat[0] - 1.0).abs() < 1e-12 && (m.cells_per_beat[1] + 1.0).abs() < 1e-12
        );
        assert!(m.winding_turns.abs() < 0.01, "{m:?}");
    }

    #[test]
    fn one_diagonal_in_two_beats_is_several_strokes() {
        let m = gait_of(&stepping(12, [0.5, 0.5], &[[0.7, 0.3], [0.3, 0.7]]));
        assert_eq!(m.gait, Gait::DiagonalSeveralStrokes, "{m:?}");
        assert_eq!(m.repeat_beats, Some(2));
    }

    #[test]
    fn along_a_pillar_line_is_weaving_with_its_mode() {
        // Two cells in one beat along u, the path on the pillar line v = 3.
        let m = gait_of(&stepping(12, [0.2, 3.02], &[[2.0, 0.0]]));
        assert_eq!(m.gait, Gait::WeavingColumn, "{m:?}");
        assert_eq!(m.mode.as_deref(), Some("2-1"));
        // A 2-2 mode: two cells in two unequal beats along v, on the line u = -1.
        let m = gait_of(&stepping(12, [-1.0, 0.4], &[[0.0, 1.4], [0.0, 0.6]]));
        assert_eq!(m.gait, Gait::WeavingColumn, "{m:?}");
        assert_eq!(m.mode.as_deref(), Some("2-2"));
        assert!(m.line_offset_cells < 0.06, "{m:?}");
    }

    #[test]
    fn two_cells_along_one_axis_and_one_along_the_other_is_the_2_1_diagonal() {
        let m = gait_of(&stepping(12, [0.5, 0.5], &[[1.2, 0.4], [0.8, 0.6]]));
        assert_eq!(m.gait, Gait::DiagonalTwoOne, "{m:?}");
        assert_eq!(m.repeat_cells.map(|d| d.map(f64::round)), Some([2.0, 1.0]));
    }

    #[test]
    fn along_a_channel_is_between_rows_locked_or_not() {
        // Locked: one cell per beat, in the channel v = 0.5.
        let m = gait_of(&stepping(12, [0.0, 0.5], &[[1.0, 0.0]]));
        assert_eq!(m.gait, Gait::BetweenRows, "{m:?}");
        // Unlocked: 0.37 cells per beat, no lattice vector per repeat.
        let m = gait_of(&sampled(12, |t| [0.37 * t + wiggle(t), 1.5]));
        assert_eq!(m.gait, Gait::BetweenRows, "{m:?}");
        assert!((m.line_offset_cells - 0.5).abs() < 1e-9, "{m:?}");
    }

    #[test]
    fn circling_is_loops_with_its_winding() {
        // A circle of radius 0.8 cells every 3 beats, 12 beats: 4 turns, minus the
        // first beat's third that the one-beat heading needs.
        let m = gait_of(&sampled(12, |t| {
            let phase = TAU * t / 3.0;
            [1.5 + 0.8 * phase.cos(), 1.5 + 0.8 * phase.sin()]
        }));
        assert_eq!(m.gait, Gait::Loops, "{m:?}");
        assert!((m.winding_turns - 11.0 / 3.0).abs() < 0.02, "{m:?}");
    }

    #[test]
    fn a_centre_of_mass_that_only_wiggles_is_in_place() {
        let m = gait_of(&sampled(12, |t| [0.5 + wiggle(t), 0.5 + 0.3 * wiggle(t)]));
        assert_eq!(m.gait, Gait::InPlace, "{m:?}");
        assert!(m.path_per_beat < 1e-9, "{m:?}");
    }

    #[test]
    fn beats_that_never_repeat_are_switching() {
        // One cell along u, then a diagonal, then two beats along v, then ... : the beat
        // displacements follow no repeat of up to four beats.
        let pattern = [
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.2],
            [1.0, 1.0],
            [0.3, 0.0],
            [0.0, 0.8],
            [1.0, 0.2],
            [0.6, 0.6],
        ];
        let m = gait_of(&stepping(10, [0.5, 0.5], &pattern));
        assert_eq!(m.gait, Gait::Switching, "{m:?}");
        assert_eq!(m.repeat_beats, None);
    }

    #[test]
    fn a_periodic_motion_matching_no_gait_is_unclassified() {
        // Three cells along u and one along v per beat: periodic, a lattice vector, no gait.
        let m = gait_of(&stepping(12, [0.5, 0.5], &[[3.0, 1.0]]));
        assert_eq!(m.gait, Gait::Unclassified, "{m:?}");
        // Back and forth by a cell: a repeat of two beats with no net displacement.
        let m = gait_of(&stepping(12, [0.5, 0.5], &[[1.0, 0.0], [-1.0, 0.0]]));
        assert_eq!(m.gait, Gait::Unclassified, "{m:?}");
    }

    #[test]
    fn segments_follow_a_change_of_gait() {
        // Eight beats of 2-1 diagonal, then eight along the channel v = 0.5 (+ 4 cells).
        let path = sampled(16, |t| {
            let diagonal = stepping(8, [0.0, 0.5], &[[1.2, 0.4], [0.8, 0.6]]);
            if t <= 8.0 {
                diagonal.at(t)
            } else {
                let end = diagonal.at(8.0);
                [end[0] + 0.5 * (t - 8.0) + wiggle(t), end[1]]
            }
        });
        let found = segments(&path, 4);
        let gaits: Vec<Gait> = found.iter().map(|s| s.2).collect();
        assert_eq!(gaits.first(), Some(&Gait::DiagonalTwoOne), "{found:?}");
        assert_eq!(gaits.last(), Some(&Gait::BetweenRows), "{found:?}");
        assert_eq!(found.first().unwrap().0, 0.0);
        assert!((found.last().unwrap().1 - 16.0).abs() < 1e-9);
        // The diagonal stretch ends where the first window reaching past beat 8 starts.
        assert!((found[0].1 - 5.0).abs() < 1e-9, "{found:?}");
    }
}
