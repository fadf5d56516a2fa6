//! The test suite's Python environment is made once, whoever asks for it at the same
//! time: three threads of this binary and two child processes (this binary again, running
//! the ignored `child_maker` test) race to make an environment in an empty directory;
//! each must end with a working interpreter and exactly one of them may have installed.
//! Then a changed requirements file and a broken interpreter each make it again, and a
//! base interpreter that cannot make a venv fails with one line naming `WORMSIM_PYTHON`.
//! The requirements file pins nothing (a comment), so the test needs no network: what it
//! tests is the locking and publishing, not pip.

mod common;

use common::python_env::{Outcome, ensure, module_names};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::thread;

/// Environment variable naming the directory a child maker works on.
const CHILD_DIR: &str = "WORMSIM_TEST_PYTHON_ENV_DIR";

fn requirements(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("requirements.txt");
    std::fs::write(&path, text).unwrap();
    path
}

fn works(interpreter: &Path) -> bool {
    Command::new(interpreter)
        .args(["-c", "import json; print(json.dumps(1))"])
        .output()
        .is_ok_and(|o| o.status.success() && o.stdout == b"1\n")
}

#[test]
fn concurrent_makers_install_once_and_all_get_a_working_interpreter() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("python_env_race");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let pinned = requirements(
        &root,
        "# nothing pinned: the test is about making it once\n",
    );
    let venv = root.join("venv");

    let children: Vec<_> = (0..2)
        .map(|_| {
            Command::new(std::env::current_exe().unwrap())
                .args(["child_maker", "--exact", "--ignored", "--nocapture"])
                .env(CHILD_DIR, &root)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let threads: Vec<_> = (0..3)
        .map(|_| {
            let (venv, pinned) = (venv.clone(), pinned.clone());
            thread::spawn(move || ensure(&venv, &pinned, OsStr::new("python3")))
        })
        .collect();

    let mut made = 0;
    for handle in threads {
        let (interpreter, outcome) = handle.join().unwrap().unwrap_or_else(|e| panic!("{e}"));
        assert!(
            works(&interpreter),
            "{} does not run",
            interpreter.display()
        );
        made += usize::from(outcome == Outcome::Made);
    }
    for child in children {
        let output = child.wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(output.status.success(), "child maker failed: {stdout}");
        if stdout.contains("outcome: Made") {
            made += 1;
        } else {
            assert!(stdout.contains("outcome: Reused"), "{stdout}");
        }
    }
    assert_eq!(made, 1, "the environment must be installed exactly once");
    assert!(
        !root.join("venv.partial").exists(),
        "no half-made environment is left"
    );

    // Changed requirements make it again; so does a broken interpreter.
    let pinned = requirements(&root, "# nothing pinned, second revision\n");
    let (_, outcome) = ensure(&venv, &pinned, OsStr::new("python3")).unwrap();
    assert_eq!(
        outcome,
        Outcome::Made,
        "changed requirements remake the environment"
    );
    let (_, outcome) = ensure(&venv, &pinned, OsStr::new("python3")).unwrap();
    assert_eq!(outcome, Outcome::Reused);
    std::fs::remove_file(venv.join("bin/python")).unwrap();
    let (interpreter, outcome) = ensure(&venv, &pinned, OsStr::new("python3")).unwrap();
    assert_eq!(
        outcome,
        Outcome::Made,
        "a broken interpreter remakes the environment"
    );
    assert!(works(&interpreter));
}

/// One maker in its own process; run only by the race test above.
#[test]
#[ignore = "a child process of concurrent_makers_install_once_and_all_get_a_working_interpreter"]
fn child_maker() {
    let root = PathBuf::from(std::env::var_os(CHILD_DIR).expect("run by the race test"));
    let (interpreter, outcome) = ensure(
        &root.join("venv"),
        &root.join("requirements.txt"),
        OsStr::new("python3"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(works(&interpreter));
    println!("outcome: {outcome:?}");
}

#[test]
fn a_base_interpreter_that_cannot_make_a_venv_fails_in_one_line_naming_wormsim_python() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("python_env_no_base");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let pinned = requirements(&root, "pyarrow==26.0.1\n");
    let error = ensure(
        &root.join("venv"),
        &pinned,
        OsStr::new("/nonexistent/python3"),
    )
    .unwrap_err();
    assert_eq!(error.lines().count(), 1, "{error}");
    assert!(
        error.contains("-m venv") && error.contains("WORMSIM_PYTHON"),
        "{error}"
    );
    assert!(
        !root.join("venv").exists(),
        "nothing half-made is published"
    );
}

#[test]
fn pinned_names_are_read_as_import_names() {
    let names =
        module_names("# a comment\npyarrow==26.0.1\n\nPolars==1.44.2  # pinned\nmy-pkg>=1\n");
    assert_eq!(names, ["pyarrow", "polars", "my_pkg"]);
}
