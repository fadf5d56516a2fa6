//! The command line as a user meets it: `wormsim validate` runs the FCM validation cases
//! and passes them all; `wormsim check` on an FCM scene reports the grid the spacing rule
//! chose and the Gaussian support; every shipped scene checks clean.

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

#[test]
fn validate_passes_every_case() {
    let (code, text) = wormsim(&["validate"]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("self-mobility vs Hasimoto, a/L = 0.1"),
        "{text}"
    );
    assert!(text.contains(" 0 failed"), "{text}");
    assert!(!text.contains("FAIL"), "{text}");
}

#[test]
fn check_reports_the_fcm_grid_of_the_lattice_box() {
    let (code, text) = wormsim(&[
        "check",
        "scenes/fcm/free_swimmer_lattice_box.ron",
        "--set",
        "hydrodynamics=Fcm(())",
    ]);
    assert_eq!(code, 0, "{text}");
    // dx <= (2/3) sigma_X(a) = 0.3032 a: 46.53 / 0.3032 = 153.5 -> 160 and
    // 12.1472 / 0.3032 = 40.1 -> 45 (the next 2^i 3^j 5^k).
    assert!(text.contains("160 x 160 x 45 cells"), "{text}");
    assert!(text.contains("Gaussians cut below 1e-7 of peak"), "{text}");
    assert!(text.contains("bending is implicit"), "{text}");
}

#[test]
fn every_shipped_scene_checks_clean() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut paths: Vec<_> = std::fs::read_dir(&scenes)
        .unwrap()
        .chain(std::fs::read_dir(scenes.join("fcm")).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 7, "{paths:?}");
    for path in paths {
        let (code, text) = wormsim(&["check", path.to_str().unwrap()]);
        assert_eq!(code, 0, "{}: {text}", path.display());
    }
}
