//! Draw one frame of a run as a PNG, the way `wormsim render --movie` draws its movie
//! frames: `cargo run --release --example swarm_frame -- RUN_DIR FRAME SIZE OUT.png`.
//! It needs no analysis, so it also draws runs shorter than a period (the README's
//! picture of `scenes/swarm.ron` at its start).

use std::path::PathBuf;
use wormsim::render::movie::Movie;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [run, frame, size, out] = args.as_slice() else {
        return Err("usage: swarm_frame RUN_DIR FRAME SIZE OUT.png".into());
    };
    let movie = Movie::load(&PathBuf::from(run), size.parse()?)?;
    let index: usize = frame.parse()?;
    if index >= movie.len() {
        return Err(format!("frame {index}: the run has {} frames", movie.len()).into());
    }
    let (picture, _) = movie.frame(index).map_err(|e| e.to_string())?;
    picture
        .write_png(&PathBuf::from(out))
        .map_err(|e| e.to_string())?;
    Ok(())
}
