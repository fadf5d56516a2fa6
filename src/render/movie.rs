//! `wormsim render OUT --movie`: an animation of a run, one picture per frame of the
//! `beads/` table: the worm's beads at their radius a, the pillars with their periodic
//! images, the centre-of-mass trail so far, and t/T with the mean V/(f L) since the
//! start. The view is fixed (equal aspect, around every bead of the run), so the worm
//! moves across it. Written as `render/movie.gif` (each frame stores only the rectangle
//! that changed, so the file stays small) and, when asked, `render/movie.mp4` through
//! `ffmpeg` from the PATH.

use super::map::{MapView, bounds};
use super::picture::{Area, Backend, DrawResult, Picture};
use super::runs::{Beads, bead_radius};
use super::style::{BEAD, TRAIL};
use super::{drawing_error, render_dir};
use crate::analysis::AnalysisError;
use crate::analysis::data::RunData;
use plotters::prelude::WHITE;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// How the movie is made.
#[derive(Debug, Clone, PartialEq)]
pub struct MovieOptions {
    /// Frames per second of the movie.
    pub fps: u32,
    /// Width and height of a frame in pixels.
    pub size: u32,
    /// Also write an MP4 with `ffmpeg`.
    pub mp4: bool,
}

impl Default for MovieOptions {
    fn default() -> Self {
        Self {
            fps: 20,
            size: 600,
            mp4: false,
        }
    }
}

/// The smallest and largest frame side in pixels.
pub const SIZE_RANGE: std::ops::RangeInclusive<u32> = 200..=2000;
/// The largest frame rate (a GIF frame's delay is a whole number of 10 ms).
pub const MAX_FPS: u32 = 50;

impl MovieOptions {
    /// Check the options; the error names the flag and its value.
    pub fn check(&self) -> Result<(), String> {
        if !SIZE_RANGE.contains(&self.size) || !self.size.is_multiple_of(2) {
            return Err(format!(
                "--size = {}: the frame side must be an even number of pixels in {}..={}",
                self.size,
                SIZE_RANGE.start(),
                SIZE_RANGE.end()
            ));
        }
        if !(1..=MAX_FPS).contains(&self.fps) {
            return Err(format!(
                "--fps = {}: the frame rate must be in 1..={MAX_FPS} frames per second",
                self.fps
            ));
        }
        Ok(())
    }
}

/// A run ready to be drawn frame by frame.
pub struct Movie {
    run: RunData,
    beads: Beads,
    view: MapView,
    size: u32,
}

impl Movie {
    /// Read the run in `dir` for frames `size` pixels square.
    pub fn load(dir: &Path, size: u32) -> Result<Self, AnalysisError> {
        let run = RunData::load(dir)?;
        let beads = Beads::load(&run)?;
        let margin = 0.15 * run.length;
        let (x, y) = bounds(beads.positions(), margin);
        let view = MapView::new(x, y, (size, size), &run.pillars, run.settings.periodic_box);
        Ok(Self {
            run,
            beads,
            view,
            size,
        })
    }

    /// The number of frames.
    pub fn len(&self) -> usize {
        self.beads.frames.len()
    }

    /// Whether there are no frames (never, for a loaded run).
    pub fn is_empty(&self) -> bool {
        self.beads.frames.is_empty()
    }

    /// Frame `i` and the pixel centre of each of its beads.
    pub fn frame(&self, i: usize) -> DrawResult<(Picture, Vec<(i32, i32)>)> {
        Picture::draw(self.size, self.size, |area| self.draw(area, i))
    }

    /// The caption of frame `i`: t/T, and V/(f L) of the centre of mass since frame 0.
    fn caption(&self, i: usize) -> String {
        let run = &self.run;
        let t = self.beads.times[i];
        let (start, now) = (0, run.frame_at(t));
        let speed = if now > start {
            let v = run.mean_velocity(start, now);
            format!(
                "{:.3}",
                v[0].hypot(v[1]).hypot(v[2]) / (run.frequency() * run.length)
            )
        } else {
            "–".to_string()
        };
        format!(
            "t/T = {:.2}    V/(fL) since the start = {speed}",
            t / run.period
        )
    }

    fn draw<DB: Backend>(&self, area: &Area<DB>, i: usize) -> DrawResult<Vec<(i32, i32)>> {
        area.fill(&WHITE)?;
        let map = self.view.draw(area, &self.caption(i))?;
        let now = self.run.frame_at(self.beads.times[i]);
        map.path(self.run.coms[..=now].iter().map(|c| [c[0], c[1]]), TRAIL, 2)?;
        let mut centres = Vec::new();
        for &(w, p) in &self.beads.frames[i] {
            map.disc(p, bead_radius(&self.run, w), BEAD)?;
            centres.push(map.pixel(p));
        }
        Ok(centres)
    }
}

/// The smallest rectangle (left, top, width, height) holding every pixel where `a` and
/// `b` differ, or None when they are equal.
pub fn changed_rectangle(a: &Picture, b: &Picture) -> Option<(u32, u32, u32, u32)> {
    let width = a.width as usize;
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for (i, (pa, pb)) in a.rgb.chunks(3).zip(b.rgb.chunks(3)).enumerate() {
        if pa != pb {
            let (x, y) = (i % width, i / width);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    }
    (x0 != usize::MAX).then(|| {
        (
            x0 as u32,
            y0 as u32,
            (x1 - x0 + 1) as u32,
            (y1 - y0 + 1) as u32,
        )
    })
}

/// The pixels of `picture` inside the rectangle (left, top, width, height).
fn crop(picture: &Picture, (left, top, width, height): (u32, u32, u32, u32)) -> Vec<u8> {
    let row = 3 * picture.width as usize;
    (top..top + height)
        .flat_map(|y| {
            let start = y as usize * row + 3 * left as usize;
            picture.rgb[start..start + 3 * width as usize]
                .iter()
                .copied()
        })
        .collect()
}

/// Writes frames to a GIF, each as the rectangle changed since the one before.
struct GifWriter {
    encoder: gif::Encoder<std::io::BufWriter<std::fs::File>>,
    previous: Option<Picture>,
    delay: u16,
}

impl GifWriter {
    fn create(path: &Path, size: u32, fps: u32) -> DrawResult<Self> {
        let file = std::io::BufWriter::new(std::fs::File::create(path)?);
        let side = u16::try_from(size)?;
        let mut encoder = gif::Encoder::new(file, side, side, &[])?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        let delay = u16::try_from((100 + fps / 2) / fps)?;
        Ok(Self {
            encoder,
            previous: None,
            delay,
        })
    }

    fn push(&mut self, picture: Picture) -> DrawResult<()> {
        let rectangle = match &self.previous {
            None => (0, 0, picture.width, picture.height),
            Some(previous) => changed_rectangle(previous, &picture).unwrap_or((0, 0, 1, 1)),
        };
        let (left, top, width, height) = rectangle;
        let pixels = crop(&picture, rectangle);
        let mut frame =
            gif::Frame::from_rgb_speed(u16::try_from(width)?, u16::try_from(height)?, &pixels, 10);
        frame.left = u16::try_from(left)?;
        frame.top = u16::try_from(top)?;
        frame.delay = self.delay;
        frame.dispose = gif::DisposalMethod::Keep;
        self.encoder.write_frame(&frame)?;
        self.previous = Some(picture);
        Ok(())
    }

    /// Write the GIF trailer and flush the file.
    fn finish(self) -> DrawResult<()> {
        self.encoder.into_inner()?.flush()?;
        Ok(())
    }
}

/// An `ffmpeg` process that encodes raw RGB frames from its standard input to H.264.
struct Mp4Writer {
    child: std::process::Child,
}

impl Mp4Writer {
    fn spawn(path: &Path, size: u32, fps: u32) -> Result<Self, String> {
        let child = Command::new("ffmpeg")
            .args([
                "-loglevel",
                "error",
                "-y",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
            ])
            .args([
                "-s",
                &format!("{size}x{size}"),
                "-r",
                &fps.to_string(),
                "-i",
                "-",
            ])
            .args(["-pix_fmt", "yuv420p", "-movflags", "+faststart"])
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                format!("--mp4 needs `ffmpeg` on the PATH, which cannot be started: {e}")
            })?;
        Ok(Self { child })
    }

    fn push(&mut self, picture: &Picture) -> DrawResult<()> {
        let stdin = self
            .child
            .stdin
            .as_mut()
            .ok_or("ffmpeg has no standard input")?;
        stdin.write_all(&picture.rgb)?;
        Ok(())
    }

    fn finish(mut self) -> DrawResult<()> {
        drop(self.child.stdin.take());
        let output = self.child.wait_with_output()?;
        if !output.status.success() {
            let message = String::from_utf8_lossy(&output.stderr);
            return Err(format!("ffmpeg failed ({}): {}", output.status, message.trim()).into());
        }
        Ok(())
    }
}

/// Write the movie of the run in `dir` into `<dir>/render/`, calling `progress(done,
/// total)` after each frame; the paths written.
pub fn render_movie(
    dir: &Path,
    options: &MovieOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Vec<PathBuf>, AnalysisError> {
    let movie = Movie::load(dir, options.size)?;
    let folder = render_dir(dir)?;
    let gif_path = folder.join("movie.gif");
    let mp4_path = folder.join("movie.mp4");
    let mut gif = GifWriter::create(&gif_path, options.size, options.fps)
        .map_err(|e| drawing_error(&gif_path, &e))?;
    let mut mp4 = match options.mp4 {
        true => Some(
            Mp4Writer::spawn(&mp4_path, options.size, options.fps)
                .map_err(|e| AnalysisError::new(&mp4_path, e))?,
        ),
        false => None,
    };
    let total = movie.len() as u64;
    for i in 0..movie.len() {
        let (picture, _) = movie.frame(i).map_err(|e| drawing_error(&gif_path, &e))?;
        if let Some(mp4) = &mut mp4 {
            mp4.push(&picture)
                .map_err(|e| drawing_error(&mp4_path, &e))?;
        }
        gif.push(picture)
            .map_err(|e| drawing_error(&gif_path, &e))?;
        progress(i as u64 + 1, total);
    }
    gif.finish().map_err(|e| drawing_error(&gif_path, &e))?;
    let mut written = vec![gif_path];
    if let Some(mp4) = mp4 {
        mp4.finish().map_err(|e| drawing_error(&mp4_path, &e))?;
        written.push(mp4_path);
    }
    Ok(written)
}
