//! Runs of the paper's figure scenes that once failed, through the real binary: each must
//! now run to its end (docs/paper.md, "Runs that failed").

use std::path::Path;
use std::process::Command;

fn wormsim(args: &[&str]) -> (i32, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout).into_owned()
        + &String::from_utf8_lossy(&output.stderr);
    (output.status.code().unwrap_or(-1), text)
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Figure 6 at W = 11, q/L = 0.47 with RPY stalled at t = 2.28 T (step 685, also in 16
/// substeps) with its kinematic residual stuck at 2.6e-5: a bead-pillar pair's
/// separation crossed half the box there, where the nearest image, and with it the RPY
/// mobility, jumped, so the step had no root. With the images blended across half the
/// box (systems/hydro/rpy.rs) it runs on.
#[test]
fn figure_6_at_w_11_and_q_047_with_rpy_runs_past_its_old_stall() {
    let out = scratch("fig6_w11_q047");
    let (code, text) = wormsim(&[
        "run",
        "scenes/paper/fig6.ron",
        "--set",
        "worms[0].bending.WormNumber=11.0",
        "--set",
        "pillars[0].spacing_over_length=0.47",
        "--set",
        "hydrodynamics=Rpy",
        "--set",
        "time.duration=Periods(2.6)",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("done: 780 steps"), "{text}");
}
