//! The pictures, the viewer and the command line, from Python: a pip-only
//! user's `formica.render`, `Result._repr_html_` and the wheel's `formica`
//! command.

use std::path::PathBuf;

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

/// The command line with `argv` (the program's name first), the GIL
/// released: its exit code (what the wheel's `formica` command runs).
#[pyfunction]
pub(crate) fn cli(py: Python<'_>, argv: Vec<String>) -> u8 {
    py.detach(|| formica_cli::main_with(argv))
}

/// The pictures of the finished run in `dir` (as `formica render`): the
/// names of the files written. A folder that is not a finished run raises
/// ValueError; a failure to draw or write, OSError.
#[pyfunction]
#[pyo3(signature = (dir, gif=true, gif_fps=10, gif_seconds=10.0, gif_width=800))]
pub(crate) fn render(
    py: Python<'_>,
    dir: PathBuf,
    gif: bool,
    gif_fps: u32,
    gif_seconds: f64,
    gif_width: u32,
) -> PyResult<Vec<String>> {
    if !(1..=50).contains(&gif_fps) || !(200..=4000).contains(&gif_width) {
        return Err(PyValueError::new_err(format!(
            "gif_fps = {gif_fps}, gif_width = {gif_width}: expected 1 to 50 frames a second and 200 to 4000 pixels"
        )));
    }
    let o = formica_cli::render::RenderOptions {
        no_gif: !gif,
        gif_fps,
        gif_seconds,
        gif_width,
        slot_lines: false,
    };
    py.detach(|| formica_cli::render::render_files(&dir, &o, |_, _, _| {}))
        .map_err(|e| match e.downcast_ref::<formica_cli::BadInput>() {
            Some(b) => PyValueError::new_err(b.to_string()),
            None => PyOSError::new_err(format!("{e:#}")),
        })
}

/// The replay viewer of the finished run in `dir`, as one HTML page.
#[pyfunction]
pub(crate) fn viewer_html(py: Python<'_>, dir: PathBuf) -> PyResult<String> {
    py.detach(|| formica_viz::RunData::read(&dir).map(|d| formica_viz::html::viewer_page(&d)))
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", dir.display())))
}
