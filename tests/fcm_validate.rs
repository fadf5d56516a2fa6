//! `run_validation`, the table behind `wormsim validate`: every row passes, the table
//! prints a row per case and a closing count, and a row judges itself honestly.

use wormsim::threads::{WorkerPool, default_threads};
use wormsim::validate::{ValidationRow, ValidationTable, run_validation};

#[test]
fn quick_validation_passes_and_prints_a_table() {
    let rows = run_validation(true, &WorkerPool::new(default_threads()).expect("pool"));
    let table = ValidationTable(&rows).to_string();
    println!("{table}");
    assert!(rows.len() >= 12);
    for row in &rows {
        assert!(row.passed(), "failed: {row}");
    }
    assert_eq!(table.lines().count(), rows.len() + 2);
    assert!(table.ends_with(&format!("{} passed, 0 failed", rows.len())));
}

#[test]
fn rows_judge_relative_error_and_non_finite_values() {
    let row = |reference, measured| ValidationRow {
        case: "c".into(),
        reference,
        measured,
        tolerance: 1e-3,
    };
    assert!(row(2.0, 2.001).passed());
    assert!(!row(2.0, 2.01).passed());
    assert!((row(2.0, 2.01).relative_error() - 5e-3).abs() < 1e-12);
    // A zero reference compares the measured value itself.
    assert!(row(0.0, 5e-4).passed() && !row(0.0, 2e-3).passed());
    assert!(!row(1.0, f64::NAN).passed());
    assert!(row(1.0, 1.5).to_string().contains("FAIL"));
}
