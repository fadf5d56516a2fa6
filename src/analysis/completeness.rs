//! Whether a run's output is whole before numbers are read from it: the frame numbers
//! of `worms/` and the step numbers of `steps/` must run without gaps up to what the
//! run's checkpoint says was written (frames written, step reached), and the checkpoint
//! says whether the run reached its end. A run without a checkpoint (killed before its
//! first part closed, or made by hand) is judged from its tables alone and counts as
//! unfinished.

use super::AnalysisError;
use super::tables::read_table;
use crate::checkpoint;
use std::collections::BTreeSet;
use std::path::Path;

/// How whole a run's output is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Completeness {
    /// Whether the checkpoint says the run reached its last step.
    pub finished: bool,
    /// Frame numbers below the frames written that `worms/` does not hold.
    pub missing_frames: u64,
    /// Step numbers from 1 to the step reached that `steps/` does not hold.
    pub missing_steps: u64,
}

impl Completeness {
    /// Whether frames or steps are missing.
    pub fn has_gaps(&self) -> bool {
        self.missing_frames > 0 || self.missing_steps > 0
    }

    /// What is missing, in words.
    pub fn gaps(&self) -> String {
        format!(
            "{} frame(s) missing from worms/ and {} step(s) missing from steps/",
            self.missing_frames, self.missing_steps
        )
    }
}

/// The distinct whole numbers of `column` of the table `dir`.
fn distinct(dir: &Path, column: &str) -> Result<BTreeSet<u64>, AnalysisError> {
    let table = read_table(dir, &[column])?;
    Ok(table
        .columns
        .iter()
        .flatten()
        .map(|&value| value as u64)
        .collect())
}

/// How many of `expected` are not in `present`.
fn missing(present: &BTreeSet<u64>, expected: std::ops::Range<u64>) -> u64 {
    let held = present.range(expected.clone()).count() as u64;
    expected
        .end
        .saturating_sub(expected.start)
        .saturating_sub(held)
}

/// Look at the run in `dir`.
pub fn of_run(dir: &Path) -> Result<Completeness, AnalysisError> {
    let saved = checkpoint::read(dir)
        .map_err(|e| AnalysisError::new(dir, format!("its checkpoint: {e}")))?;
    let frames = distinct(&dir.join("worms"), "frame")?;
    let steps = distinct(&dir.join("steps"), "step")?;
    let last = |set: &BTreeSet<u64>| set.last().copied().unwrap_or(0);
    let (finished, frames_written, step_reached) = match &saved {
        Some(saved) => (
            saved.finished,
            saved.output.frames_written,
            saved.snapshot.step,
        ),
        None => (false, last(&frames).saturating_add(1), last(&steps)),
    };
    Ok(Completeness {
        finished,
        missing_frames: missing(&frames, 0..frames_written),
        missing_steps: missing(&steps, 1..step_reached.saturating_add(1)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_counts_the_numbers_of_the_range_not_held() {
        let present: BTreeSet<u64> = [0, 1, 3, 7].into();
        assert_eq!(missing(&present, 0..4), 1);
        assert_eq!(missing(&present, 0..8), 4);
        assert_eq!(missing(&present, 1..2), 0);
        assert_eq!(missing(&present, 5..5), 0);
    }
}
