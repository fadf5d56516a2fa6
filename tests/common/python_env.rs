//! The Python environment the Parquet read-back tests run their checkers in: a virtual
//! environment with the pinned packages of a requirements file, made at most once however
//! many tests (threads of one test binary, or several test processes) ask for it at the
//! same time. A maker takes an exclusive lock on `<dir>.lock`, looks again, and if the
//! environment is still missing, broken or made from other requirements, builds a new one
//! in `<dir>.partial`, checks that it imports every pinned package, writes the
//! requirements it was made from into it and only then renames it to `<dir>`. So `<dir>`
//! is either absent or complete, a maker killed half-way leaves only a `.partial` that
//! the next maker replaces, and the lock (released by the kernel when its holder dies)
//! can never go stale.

use std::ffi::OsStr;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Name of the file inside a finished environment holding the requirements it was made from.
const STAMP: &str = "wormsim-requirements.txt";

/// What [`ensure`] did to hand out a working interpreter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The environment was complete and up to date: nothing was installed.
    Reused,
    /// This caller made the environment (venv and pip install).
    Made,
}

/// The interpreter of the virtual environment `dir` holding the packages pinned in
/// `requirements`, made with the base interpreter `base` (e.g. `python3`) if it is missing,
/// broken (an interpreter that does not start or cannot import a pinned package) or was
/// made from other requirements. The error is one line that says what failed and what to
/// do instead.
pub fn ensure(dir: &Path, requirements: &Path, base: &OsStr) -> Result<(PathBuf, Outcome), String> {
    let pinned = fs::read_to_string(requirements)
        .map_err(|e| format!("cannot read {}: {e}", requirements.display()))?;
    let interpreter = dir.join("bin/python");
    if is_ready(dir, &pinned) {
        return Ok((interpreter, Outcome::Reused));
    }
    let lock_path = sibling(dir, "lock");
    if let Some(parent) = dir.parent() {
        fs::create_dir_all(parent).map_err(|e| failure(dir, &format!("mkdir: {e}")))?;
    }
    let lock = File::create(&lock_path)
        .map_err(|e| failure(dir, &format!("cannot open {}: {e}", lock_path.display())))?;
    lock.lock()
        .map_err(|e| failure(dir, &format!("cannot lock {}: {e}", lock_path.display())))?;
    // Another maker may have finished while this one waited for the lock.
    if is_ready(dir, &pinned) {
        return Ok((interpreter, Outcome::Reused));
    }
    let partial = sibling(dir, "partial");
    remove(&partial).map_err(|e| failure(dir, &e))?;
    make(&partial, requirements, &pinned, base).map_err(|e| failure(dir, &e))?;
    remove(dir).map_err(|e| failure(dir, &e))?;
    fs::rename(&partial, dir).map_err(|e| failure(dir, &format!("publish: {e}")))?;
    if !is_ready(dir, &pinned) {
        return Err(failure(
            dir,
            "the published environment does not import its packages",
        ));
    }
    Ok((interpreter, Outcome::Made))
}

/// Build a complete environment in `partial`: venv, pinned install, import check, stamp.
fn make(partial: &Path, requirements: &Path, pinned: &str, base: &OsStr) -> Result<(), String> {
    let mut venv = Command::new(base);
    venv.arg("-m").arg("venv").arg(partial);
    run(&mut venv, &format!("`{} -m venv`", base.to_string_lossy()))?;
    let mut pip = Command::new(partial.join("bin/python"));
    pip.args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
        "-r",
    ])
    .arg(requirements);
    run(&mut pip, "`pip install -r requirements.txt`")?;
    if !imports_all(partial, pinned) {
        return Err("the new environment does not import its pinned packages".into());
    }
    fs::write(partial.join(STAMP), pinned).map_err(|e| format!("write stamp: {e}"))
}

/// Run `command`, turning a failure into one line with the last line it printed.
fn run(command: &mut Command, what: &str) -> Result<(), String> {
    let output = command
        .output()
        .map_err(|e| format!("{what} could not start: {e}"))?;
    if output.status.success() {
        return Ok(());
    }
    let stderr = String::from_utf8_lossy(&output.stderr);
    let last = stderr
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    Err(format!(
        "{what} failed ({}): {}",
        output.status,
        last.trim()
    ))
}

/// Whether `dir` is a finished environment made from `pinned` that imports every package.
fn is_ready(dir: &Path, pinned: &str) -> bool {
    fs::read_to_string(dir.join(STAMP)).is_ok_and(|stamp| stamp == pinned)
        && imports_all(dir, pinned)
}

/// Whether the interpreter of `dir` imports every module named in `pinned`.
fn imports_all(dir: &Path, pinned: &str) -> bool {
    let modules = module_names(pinned);
    let probe = if modules.is_empty() {
        "import sys".to_string()
    } else {
        format!("import {}", modules.join(", "))
    };
    Command::new(dir.join("bin/python"))
        .args(["-c", &probe])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The import names of the packages pinned in a requirements text: each line's name
/// before its version specifier, lower case, `-` read as `_` (true of every package
/// the tests pin).
pub fn module_names(pinned: &str) -> Vec<String> {
    pinned
        .lines()
        .map(|line| line.split('#').next().unwrap_or("").trim())
        .filter(|line| !line.is_empty())
        .map(|line| {
            let end = line
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.'))
                .unwrap_or(line.len());
            line[..end].to_ascii_lowercase().replace('-', "_")
        })
        .collect()
}

/// `dir` with `.suffix` appended to its last component.
fn sibling(dir: &Path, suffix: &str) -> PathBuf {
    let mut name = dir.file_name().unwrap_or(OsStr::new("py-venv")).to_owned();
    name.push(".");
    name.push(suffix);
    dir.with_file_name(name)
}

/// Remove a directory tree if it exists.
fn remove(dir: &Path) -> Result<(), String> {
    match fs::remove_dir_all(dir) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(format!("cannot remove {}: {e}", dir.display())),
    }
}

/// The one-line failure message, with what to do instead.
fn failure(dir: &Path, what: &str) -> String {
    format!(
        "cannot make the Python test environment {}: {what}; set WORMSIM_PYTHON to a \
         Python 3 interpreter that has the packages of tests/python/requirements.txt",
        dir.display()
    )
}
