//! formica-viz: pictures of a finished run, made from its files alone.
//!
//! - [`plots`] draws `trajectories` (the paper's Fig. 7), `curves`,
//!   `posture_error`, `lyapunov` and `formation_error`, each as PNG and
//!   SVG, sized for a two-column paper ([`figure`]);
//! - [`anim`] draws `animation.gif`;
//! - [`html`] writes `viewer.html`, one self-contained file that replays
//!   the run.
//!
//! Text is drawn with DejaVu Sans, compiled in (its licence, which allows
//! redistribution, is in `assets/`), so pictures render on a machine with
//! no fonts at all.

pub mod anim;
pub mod boxplot;
pub mod data;
pub mod figure;
pub mod html;
pub mod localization;
pub mod plots;

use std::path::Path;
use std::sync::Once;

pub use data::RunData;

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("cannot read {0}: {1}")]
    Read(String, String),
    #[error("malformed run files: {0}")]
    Format(String),
    #[error("cannot draw: {0}")]
    Draw(String),
    #[error("cannot write {0}: {1}")]
    Write(String, String),
}

/// Where an output is drawn before it is complete: `name` with `.tmp`
/// before its extension (the backends pick the format by extension).
pub(crate) fn tmp_path(dir: &Path, name: &str) -> std::path::PathBuf {
    let (stem, ext) = name.rsplit_once('.').unwrap_or((name, ""));
    dir.join(format!("{stem}.tmp.{ext}"))
}

/// Renames a finished output into place.
pub(crate) fn finish(dir: &Path, name: &str) -> Result<(), VizError> {
    let to = dir.join(name);
    std::fs::rename(tmp_path(dir, name), &to)
        .map_err(|e| VizError::Write(to.display().to_string(), e.to_string()))
}

pub(crate) fn draw_err<E: std::fmt::Display>(e: E) -> VizError {
    VizError::Draw(e.to_string())
}

pub(crate) static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the bundled font as "sans-serif" (once).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font; failure would be a build bug.
        let _ =
            plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT);
    });
}

/// What to render, and how.
#[derive(Clone, Debug)]
pub struct Options {
    /// Make `animation.gif` (the slowest output).
    pub gif: bool,
    pub anim: anim::AnimOptions,
    /// Draw each follower's line to its slot in `trajectories` (off: they
    /// swamp where the formation forms).
    pub slot_lines: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            gif: true,
            anim: anim::AnimOptions::default(),
            slot_lines: false,
        }
    }
}

/// With `[localization]`: each robot's estimate error in its band.
pub const LOCALIZATION_PNG: &str = "localization.png";

/// The files [`render`] writes, in order: each figure as PNG (300 dpi)
/// and SVG (text as outlines), the viewer, the animation.
pub const OUTPUTS: [&str; 12] = [
    "trajectories.png",
    "trajectories.svg",
    "curves.png",
    "curves.svg",
    "posture_error.png",
    "posture_error.svg",
    "lyapunov.png",
    "lyapunov.svg",
    "formation_error.png",
    "formation_error.svg",
    "viewer.html",
    "animation.gif",
];

/// Renders every picture of the run in `dir` into `dir`; `progress` is
/// told the name of each output as it starts, and the GIF's frame count.
pub fn render(
    dir: &Path,
    opts: &Options,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<Vec<String>, VizError> {
    register_font();
    let data = RunData::read(dir)?;
    type Step<'a> = &'a dyn Fn() -> Result<(), VizError>;
    let steps: [(&str, Step); 5] = [
        ("trajectories", &|| {
            plots::trajectories(&data, dir, opts.slot_lines)
        }),
        ("curves", &|| plots::curves(&data, dir)),
        ("posture_error", &|| plots::posture(&data, dir)),
        ("formation_error", &|| plots::formation_error(&data, dir)),
        ("viewer.html", &|| html::viewer(&data, dir)),
    ];
    let mut written: Vec<String> = Vec::new();
    for (name, f) in steps {
        progress(name, 0, 0);
        f()?;
    }
    written.extend(OUTPUTS[..11].iter().map(|s| s.to_string()));
    if !data.estimates.is_empty() {
        progress(LOCALIZATION_PNG, 0, 0);
    }
    if localization::localization(&data, dir)? {
        written.push(LOCALIZATION_PNG.into());
    }
    if opts.gif {
        anim::animation(&data, dir, &opts.anim, |k, n| {
            progress("animation.gif", k, n)
        })?;
        written.push("animation.gif".into());
    }
    Ok(written)
}
