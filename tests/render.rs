//! `wormsim render` on a real run of the real binary (a six-bead worm among four pillars
//! in a periodic box, 3 periods, 31 frames): the pictures written are the ones the
//! library draws, of the promised sizes, with the bead colour at the last instant's
//! beads; `--movie` writes a GIF with one frame per `beads/` frame whose frames match the
//! library's frames, show the worm where it is and differ from the frame before where
//! the worm moved, while a pillar far from it stays as it was; bad movie options and a
//! missing `ffmpeg` are errors naming them (exit 2).

use std::path::{Path, PathBuf};
use std::process::Command;
use wormsim::analysis::data::RunData;
use wormsim::render::movie::Movie;
use wormsim::render::picture::Picture;
use wormsim::render::runs::{Beads, outline_picture};
use wormsim::render::style::BEAD;

/// `tests/scenes/tiny_lattice.ron` with a frame every 6 steps.
fn lattice_scene() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/tiny_lattice.ron"),
    )
    .unwrap()
    .replace(
        "hydrodynamics: Rpy,",
        "hydrodynamics: Rpy,\n    output: (frame_interval: Steps(6)),",
    )
}
/// Frames of the run: 180 steps, one every 6, and the initial one.
const FRAMES: usize = 31;
/// Movie frame side.
const MOVIE_SIZE: u32 = 300;

fn wormsim(args: &[&str], path_env: Option<&Path>) -> (i32, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_wormsim"));
    command.args(args);
    if let Some(path) = path_env {
        command.env("PATH", path);
    }
    let output = command.output().unwrap();
    let text = String::from_utf8_lossy(&output.stdout).into_owned()
        + &String::from_utf8_lossy(&output.stderr);
    (output.status.code().unwrap_or(-1), text)
}

/// The run, made once per test under its own name.
fn lattice_run(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.ron");
    std::fs::write(&scene, lattice_scene()).unwrap();
    let run = dir.join("run");
    let (code, text) = wormsim(
        &[
            "run",
            scene.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(code, 0, "{text}");
    run
}

fn decode_png(path: &Path) -> Picture {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buffer).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    buffer.truncate(info.buffer_size());
    Picture {
        width: info.width,
        height: info.height,
        rgb: buffer,
    }
}

/// Every frame of a GIF as the full picture shown (each frame is a rectangle drawn over
/// the one before), and the frame delays in 10 ms.
fn decode_gif(path: &Path) -> (Vec<Picture>, Vec<u16>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(path).unwrap())
        .unwrap();
    let (width, height) = (u32::from(decoder.width()), u32::from(decoder.height()));
    let mut shown = Picture {
        width,
        height,
        rgb: vec![0; 3 * (width * height) as usize],
    };
    let (mut frames, mut delays) = (Vec::new(), Vec::new());
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        for y in 0..u32::from(frame.height) {
            for x in 0..u32::from(frame.width) {
                let source = 4 * (y * u32::from(frame.width) + x) as usize;
                let (px, py) = (x + u32::from(frame.left), y + u32::from(frame.top));
                let target = 3 * (py * width + px) as usize;
                shown.rgb[target..target + 3].copy_from_slice(&frame.buffer[source..source + 3]);
            }
        }
        frames.push(shown.clone());
        delays.push(frame.delay);
    }
    (frames, delays)
}

/// Whether pixel `p` of `picture` is within `tolerance` (summed over channels) of `rgb`.
fn is_colour(picture: &Picture, p: (i32, i32), rgb: [u8; 3], tolerance: i32) -> bool {
    picture.pixel(p.0, p.1).is_some_and(|q| {
        (0..3)
            .map(|k| (i32::from(q[k]) - i32::from(rgb[k])).abs())
            .sum::<i32>()
            <= tolerance
    })
}

#[test]
fn pictures_are_the_drawn_ones_with_the_worm_where_it_is() {
    let run = lattice_run("render_pictures");
    let (code, text) = wormsim(&["render", run.to_str().unwrap()], None);
    assert_eq!(code, 0, "{text}");
    let folder = run.join("render");
    for (name, size) in [
        ("outline.png", (800, 800)),
        ("trajectory.png", (800, 800)),
        ("speed.png", (800, 500)),
    ] {
        let picture = decode_png(&folder.join(name));
        assert_eq!((picture.width, picture.height), size, "{name}");
    }
    let svg = std::fs::read_to_string(folder.join("speed.svg")).unwrap();
    assert!(
        svg.contains("\nt / T\n") && svg.contains("\nV / (f L)\n"),
        "axis names"
    );

    let data = RunData::load(&run).unwrap();
    let beads = Beads::load(&data).unwrap();
    assert_eq!(beads.frames.len(), FRAMES);
    let (drawn, last_beads) = outline_picture(&data, &beads).unwrap();
    assert_eq!(decode_png(&folder.join("outline.png")), drawn);
    assert_eq!(last_beads.len(), 6);
    let bead = [BEAD.0, BEAD.1, BEAD.2];
    for &p in &last_beads {
        assert!(is_colour(&drawn, p, bead, 0), "no bead colour at {p:?}");
    }
    let bead_pixels = drawn.rgb.chunks(3).filter(|q| *q == bead).count();
    assert!(bead_pixels > 6 * 20, "{bead_pixels} bead-coloured pixels");
}

#[test]
fn the_movie_has_a_frame_per_output_frame_showing_the_worm_moving() {
    let run = lattice_run("render_movie");
    let size = MOVIE_SIZE.to_string();
    let args = [
        "render",
        run.to_str().unwrap(),
        "--movie",
        "--fps",
        "10",
        "--size",
        &size,
    ];
    let (code, text) = wormsim(&args, None);
    assert_eq!(code, 0, "{text}");
    let (frames, delays) = decode_gif(&run.join("render/movie.gif"));
    assert_eq!(frames.len(), FRAMES);
    assert!(delays.iter().all(|&d| d == 10), "{delays:?}");

    let movie = Movie::load(&run, MOVIE_SIZE).unwrap();
    assert_eq!(movie.len(), FRAMES);
    let bead = [BEAD.0, BEAD.1, BEAD.2];
    let mut previous: Option<(Picture, Vec<(i32, i32)>)> = None;
    for (i, shown) in frames.iter().enumerate() {
        let (drawn, centres) = movie.frame(i).unwrap();
        assert_eq!((shown.width, shown.height), (MOVIE_SIZE, MOVIE_SIZE));
        // The GIF frame is the drawn frame up to colour quantisation, with the worm.
        let error: u64 = drawn
            .rgb
            .iter()
            .zip(&shown.rgb)
            .map(|(a, b)| u64::from(a.abs_diff(*b)))
            .sum();
        let mean = error as f64 / drawn.rgb.len() as f64;
        assert!(mean < 2.0, "frame {i}: mean channel error {mean}");
        for &p in &centres {
            assert!(is_colour(shown, p, bead, 40), "frame {i}: no bead at {p:?}");
        }
        if let Some((before, before_centres)) = &previous {
            // Below the caption (the top 48 rows: t/T and V/(fL)), the drawn frame changed
            // only around the worm, a frame ago or now (its beads' box widened by 20
            // pixels: a bead's radius; the trail's new piece lies inside the box), and
            // somewhere a bead now covers a pixel that no bead covered before.
            let around: Vec<(i32, i32)> = centres.iter().chain(before_centres).copied().collect();
            let lo = (
                around.iter().map(|p| p.0).min().unwrap() - 20,
                around.iter().map(|p| p.1).min().unwrap() - 20,
            );
            let hi = (
                around.iter().map(|p| p.0).max().unwrap() + 20,
                around.iter().map(|p| p.1).max().unwrap() + 20,
            );
            let (mut changed, mut new_bead) = (0, 0);
            for y in 48..MOVIE_SIZE as i32 {
                for x in 0..MOVIE_SIZE as i32 {
                    if drawn.pixel(x, y) == before.pixel(x, y) {
                        continue;
                    }
                    changed += 1;
                    let inside = (lo.0..=hi.0).contains(&x) && (lo.1..=hi.1).contains(&y);
                    assert!(
                        inside,
                        "frame {i}: pixel {x},{y} changed away from the worm"
                    );
                    if is_colour(&drawn, (x, y), bead, 0) && !is_colour(before, (x, y), bead, 40) {
                        new_bead += 1;
                    }
                }
            }
            assert!(
                changed > 0 && new_bead > 0,
                "frame {i}: the worm did not move"
            );
        }
        previous = Some((drawn, centres));
    }
}

#[test]
fn bad_movie_options_and_a_missing_ffmpeg_are_named() {
    let run = lattice_run("render_movie_errors");
    let path = run.to_str().unwrap();
    let (code, text) = wormsim(&["render", path, "--movie", "--size", "301"], None);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("--size = 301"), "{text}");
    let (code, text) = wormsim(&["render", path, "--movie", "--fps", "0"], None);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("--fps = 0"), "{text}");
    let empty = run.join("no-programs");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, text) = wormsim(&["render", path, "--movie", "--mp4"], Some(&empty));
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("ffmpeg") && text.contains("movie.mp4"),
        "{text}"
    );
}

/// Needs `ffmpeg` and `ffprobe` on the PATH: `cargo test --release --test render --
/// --ignored`.
#[test]
#[ignore = "needs ffmpeg and ffprobe on the PATH"]
fn the_mp4_has_a_frame_per_output_frame() {
    let run = lattice_run("render_mp4");
    let size = MOVIE_SIZE.to_string();
    let args = [
        "render",
        run.to_str().unwrap(),
        "--movie",
        "--mp4",
        "--fps",
        "10",
        "--size",
        &size,
    ];
    let (code, text) = wormsim(&args, None);
    assert_eq!(code, 0, "{text}");
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=width,height,nb_read_frames,r_frame_rate",
        ])
        .args(["-of", "csv=p=0"])
        .arg(run.join("render/movie.mp4"))
        .output()
        .expect("ffprobe on the PATH");
    let fields = String::from_utf8_lossy(&probe.stdout).trim().to_string();
    assert_eq!(fields, format!("{MOVIE_SIZE},{MOVIE_SIZE},10/1,{FRAMES}"));
}
