//! `localization.png`: each robot's estimate error (estimate less truth)
//! in x and y against time, inside its ±3-sigma band, one panel a robot
//! (the first six), from `estimate.csv` (issue #18). A consistent filter
//! keeps its error inside the band nearly all the time; dead reckoning's
//! error walks out of it.

use std::path::Path;

use plotters::prelude::*;

use crate::data::RunData;
use crate::figure::{self, Size, DOUBLE_COLUMN_IN};
use crate::plots::{palette, panel, panel_legend, Line};
use crate::VizError;

/// The most robots drawn, one panel each.
const MOST: usize = 6;

/// Draws `localization.png` into `dir` if the run has estimates: whether
/// it did.
pub fn localization(data: &RunData, dir: &Path) -> Result<bool, VizError> {
    if data.estimates.is_empty() {
        return Ok(false);
    }
    let mut ids: Vec<u32> = data.estimates.iter().map(|r| r.id).collect();
    ids.sort_unstable();
    ids.dedup();
    let shown = ids.len().min(MOST);
    let rows = shown.div_ceil(2);
    let (cx, cy) = (palette(0), palette(1));
    let light = |c: RGBColor| RGBColor(c.0 / 2 + 128, c.1 / 2 + 128, c.2 / 2 + 128);
    let panels: Vec<(u32, Vec<Line>)> = ids[..shown]
        .iter()
        .map(|&id| {
            let rows: Vec<_> = data.estimates.iter().filter(|r| r.id == id).collect();
            let series = |f: &dyn Fn(&formica_scenario::output::EstimateRow) -> f64| {
                rows.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>()
            };
            let lines: Vec<Line> = vec![
                (
                    "±3σ band, x".into(),
                    light(cx),
                    series(&|r| 3.0 * r.est_sd_x),
                ),
                (String::new(), light(cx), series(&|r| -3.0 * r.est_sd_x)),
                (
                    "±3σ band, y".into(),
                    light(cy),
                    series(&|r| 3.0 * r.est_sd_y),
                ),
                (String::new(), light(cy), series(&|r| -3.0 * r.est_sd_y)),
                ("x error".into(), cx, series(&|r| r.err_x)),
                ("y error".into(), cy, series(&|r| r.err_y)),
            ];
            (id, lines)
        })
        .collect();
    let legend = panel_legend(&panels[0].1, false, None);
    let wu = (DOUBLE_COLUMN_IN * figure::UNITS_PER_IN) as u32;
    let size = Size {
        width_in: DOUBLE_COLUMN_IN,
        height_in: rows as f64 * 1.6
            + figure::legend_height(&legend, wu) as f64 / figure::UNITS_PER_IN,
    };
    let stem = crate::LOCALIZATION_PNG.trim_end_matches(".png");
    figure::write(dir, stem, size, false, |root| {
        let (w, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h - figure::legend_height(&legend, w));
        figure::legend(&bottom, &legend)?;
        for (area, (id, lines)) in top.split_evenly((rows, 2)).iter().zip(&panels) {
            let title = format!("robot {id}: estimate less truth, in its 3σ band");
            panel(area, &title, "error (m)", lines, &[], &[], false)?;
        }
        Ok(())
    })?;
    Ok(true)
}
