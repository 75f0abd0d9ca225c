//! `localization.png`: each robot's estimate error (estimate less truth)
//! in x and y against time, inside its ±3-sigma band, one panel a robot
//! (the first six), from `estimate.csv` (issue #18). A consistent filter
//! keeps its error inside the band nearly all the time; dead reckoning's
//! error walks out of it.

use std::path::Path;

use plotters::prelude::*;

use crate::data::RunData;
use crate::plots::{palette, panel, Line};
use crate::{draw_err, finish, tmp_path, VizError};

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
    let path = tmp_path(dir, crate::LOCALIZATION_PNG);
    let rows = shown.div_ceil(2);
    let root = BitMapBackend::new(&path, (1400, 300 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let areas = root.split_evenly((rows, 2));
    let (cx, cy) = (palette(0), palette(1));
    let light = |c: RGBColor| RGBColor(c.0 / 2 + 128, c.1 / 2 + 128, c.2 / 2 + 128);
    for (area, &id) in areas.iter().zip(&ids[..shown]) {
        let rows: Vec<_> = data.estimates.iter().filter(|r| r.id == id).collect();
        let series = |f: &dyn Fn(&formica_scenario::output::EstimateRow) -> f64| {
            rows.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>()
        };
        let lines: Vec<Line> = vec![
            ("+3 sd x".into(), light(cx), series(&|r| 3.0 * r.est_sd_x)),
            (String::new(), light(cx), series(&|r| -3.0 * r.est_sd_x)),
            ("+3 sd y".into(), light(cy), series(&|r| 3.0 * r.est_sd_y)),
            (String::new(), light(cy), series(&|r| -3.0 * r.est_sd_y)),
            ("x error".into(), cx, series(&|r| r.err_x)),
            ("y error".into(), cy, series(&|r| r.err_y)),
        ];
        let title = format!("robot {id}: estimate error and its 3-sigma band");
        panel(area, &title, "error (m)", &lines, &[], &[], false)?;
    }
    root.present().map_err(draw_err)?;
    drop(root);
    finish(dir, crate::LOCALIZATION_PNG)?;
    Ok(true)
}
