//! `formica render`: the pictures of a finished run.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use formica_viz::anim::AnimOptions;
use formica_viz::Options;

use crate::BadInput;

#[derive(clap::Args)]
pub struct RenderOptions {
    /// Skip the animated GIF (the slowest picture).
    #[arg(long)]
    pub no_gif: bool,
    /// Frames per second of the GIF.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=50))]
    pub gif_fps: u32,
    /// Length of the GIF in seconds (the run is sped up or slowed to fit).
    #[arg(long, default_value_t = 10.0)]
    pub gif_seconds: f64,
    /// Width of the GIF in pixels.
    #[arg(long, default_value_t = 800, value_parser = clap::value_parser!(u32).range(200..=4000))]
    pub gif_width: u32,
    /// Draw each follower's line to its slot in trajectories.png.
    #[arg(long)]
    pub slot_lines: bool,
}

#[derive(clap::Args)]
pub struct RenderArgs {
    /// A run folder written by `formica run`.
    pub dir: PathBuf,
    #[command(flatten)]
    pub options: RenderOptions,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn render(dir: &Path, o: &RenderOptions, quiet: bool) -> Result<()> {
    let tty = !quiet && std::io::stderr().is_terminal();
    let start = Instant::now();
    let written = render_files(dir, o, |name, k, n| {
        if tty {
            if n > 0 {
                eprint!("\rrendering {name}: frame {k}/{n} ");
            } else {
                eprint!("\rrendering {name}...{}", " ".repeat(20));
            }
        }
    })?;
    if tty {
        eprint!("\r{}\r", " ".repeat(60));
    }
    if !quiet {
        println!(
            "  pictures in {:.1} s: {}",
            start.elapsed().as_secs_f64(),
            written.join(", ")
        );
    }
    Ok(())
}

/// The pictures of the finished run in `dir`, into `dir`: the names of
/// the files written. `progress` is told each picture as it starts (and
/// the GIF's frames). A folder that is not a finished run is refused
/// ([`BadInput`]).
pub fn render_files(
    dir: &Path,
    o: &RenderOptions,
    progress: impl FnMut(&str, usize, usize),
) -> Result<Vec<String>> {
    if !(o.gif_seconds.is_finite() && o.gif_seconds > 0.0 && o.gif_seconds <= 600.0) {
        return Err(BadInput(format!(
            "--gif-seconds {}: expected a length in (0, 600] s",
            formica_scenario::number(o.gif_seconds)
        ))
        .into());
    }
    let trace = dir.join("trace.csv").exists() || dir.join("trace.bin").exists();
    if !trace || !dir.join("world.json").exists() {
        return Err(BadInput(format!(
            "{}: no trace (trace.csv or trace.bin) and world.json: not a run folder",
            dir.display()
        ))
        .into());
    }
    if !dir.join("summary.json").exists() {
        // Written last: without it the run did not finish, and its files
        // may be partial or an earlier run's.
        return Err(BadInput(format!(
            "{}: no summary.json: not a finished run",
            dir.display()
        ))
        .into());
    }
    let opts = Options {
        gif: !o.no_gif,
        anim: AnimOptions {
            fps: o.gif_fps,
            seconds: o.gif_seconds,
            width: o.gif_width,
            ..AnimOptions::default()
        },
        slot_lines: o.slot_lines,
    };
    formica_viz::render(dir, &opts, progress)
        .with_context(|| format!("cannot render {}", dir.display()))
}
