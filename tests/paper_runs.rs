//! Runs of the paper's figure scenes that once failed, through the real binary: each must
//! now run to its end (docs/paper.md, "Runs that failed"); a start that cannot be run is
//! refused by `check`, with the reason.

mod common;

use common::wormsim;
use std::path::Path;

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

/// Figure 4d at q/L = 0.42, W = 11.3 (0.09 a of room either side of the straight worm in
/// its channel) failed within the first beat: a bead grazed a pillar ("centre distance
/// 6.840963 < a + R = 6.841000") and every overlap of a pillar stopped the run. The
/// seed's barrier holds inside contact too; an overlap ends the run only once a bead's
/// centre is inside the pillar. With the seed's model (the scene's default) it runs all
/// its 8 periods.
#[test]
fn figure_4d_at_the_tightest_channel_runs_to_its_end() {
    let out = scratch("fig4d_q042");
    let (code, text) = wormsim(&[
        "run",
        "scenes/paper/fig4d.ron",
        "--set",
        "pillars[0].spacing_over_length=0.42",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("done: 2400 steps"), "{text}");
}

/// At q/L = 0.37 and R/L = 0.177 the gap between two pillars (0.53 a) is narrower than a
/// bead: `check` refuses the start before any step, saying why.
#[test]
fn check_refuses_a_channel_narrower_than_a_bead() {
    let (code, text) = wormsim(&[
        "check",
        "scenes/paper/fig4d.ron",
        "--set",
        "pillars[0].spacing_over_length=0.37",
    ]);
    assert_eq!(code, 2, "{text}");
    for expected in [
        "scenes/paper/fig4d.ron:",
        "worms[0].placement",
        "starts inside pillars",
        "0.5280, is narrower than a bead (2 a = 2.0000)",
        "cannot be run",
    ] {
        assert!(text.contains(expected), "{expected:?} in {text}");
    }
}
