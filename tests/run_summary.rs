//! A finished run's summary is read back from its directory alone (what `wormsim sweep`
//! reports for each variant): `run::finished_summary` returns the very summary
//! `run_to_end` returned, speeds and counts bit for bit, and says why when the directory
//! holds no finished run.

mod common;

use common::*;
use wormsim::run::{self, Existing, RunOutcome, Start, finished_summary, run_to_end};
use wormsim::signals::Stop;

#[test]
fn the_summary_read_back_from_the_directory_is_the_runs_own() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("run_summary");
    let _ = std::fs::remove_dir_all(&dir);
    let resolved = scene(
        r#"Scene(
            worms: [(beads: 8, bending: WormNumber(20.0),
                     gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75))),
                    (beads: 6, bending: WormNumber(15.0),
                     gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)),
                     placement: (head: (0.0, 30.0, 0.0)))],
            hydrodynamics: Rpy,
            time: (step: StepsPerPeriod(100), duration: Periods(1.5)),
        )"#,
    );
    let missing = finished_summary(&dir).unwrap_err();
    assert!(missing.contains("no checkpoint"), "{missing}");
    let Start::Ready(mut started) = run::start(resolved, &dir, Existing::Refuse, false, 1).unwrap()
    else {
        panic!("a fresh directory holds no finished run")
    };
    let RunOutcome::Finished(summary) = run_to_end(&mut started, Stop::never(), |_| {}).unwrap()
    else {
        panic!("the run did not finish")
    };
    assert_eq!(summary.steps, 150);
    assert_eq!(summary.speeds_over_fl.len(), 2);
    println!("V/(f L): {:?}", summary.speeds_over_fl);
    assert!(
        summary
            .speeds_over_fl
            .iter()
            .all(|v| v.is_some_and(|v| v > 1e-3))
    );
    assert_eq!(finished_summary(&dir).unwrap(), summary);
}
