//! Box plots of sweep results: one box per method, for a metric.

use std::path::Path;

use plotters::prelude::*;

use crate::figure::{self, pt, tick, Size, LABEL, TICK};
use crate::plots::{palette, FONT_NAME};
use crate::{draw_err, VizError};

/// Quartiles (min, q1, median, q3, max) of `v` (sorted in place); `None`
/// when empty.
pub fn quartiles(v: &mut [f64]) -> Option<[f64; 5]> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let x = p * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x - x.floor());
        if i + 1 < v.len() {
            v[i] * (1.0 - f) + v[i + 1] * f
        } else {
            v[i]
        }
    };
    Some([v[0], q(0.25), q(0.5), q(0.75), v[v.len() - 1]])
}

/// One panel per metric: (title, unit, per-method values).
pub type Panel = (String, String, Vec<(String, Vec<f64>)>);

/// Writes `name` in `dir`: the panels side by side.
pub fn boxplots(dir: &Path, name: &str, panels: &[Panel]) -> Result<(), VizError> {
    let size = Size {
        width_in: 2.4 * panels.len().max(1) as f64,
        height_in: 2.6,
    };
    let stem = name.trim_end_matches(".png");
    figure::write(dir, stem, size, false, |root| {
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (area, (title, unit, groups)) in areas.iter().zip(panels) {
            let mut stats: Vec<(String, Option<[f64; 5]>, usize)> = groups
                .iter()
                .map(|(m, v)| {
                    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
                    let n = v.len();
                    (m.clone(), quartiles(&mut v), n)
                })
                .collect();
            let lo = stats
                .iter()
                .filter_map(|s| s.1.map(|q| q[0]))
                .fold(f64::INFINITY, f64::min);
            let hi = stats
                .iter()
                .filter_map(|s| s.1.map(|q| q[4]))
                .fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = if lo.is_finite() {
                (lo, hi.max(lo + 1e-9))
            } else {
                (0.0, 1.0)
            };
            let pad = 0.08 * (hi - lo);
            let n = stats.len();
            let mut chart = ChartBuilder::on(area)
                .caption(title.as_str(), (FONT_NAME, LABEL))
                .margin(pt(6.0))
                .x_label_area_size(pt(20.0))
                .y_label_area_size(pt(35.0))
                .build_cartesian_2d(-0.5..(n as f64 - 0.5), (lo - pad)..(hi + pad))
                .map_err(draw_err)?;
            let labels: Vec<String> = stats
                .iter()
                .map(|s| format!("{} (n={})", s.0, s.2))
                .collect();
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(n)
                .x_label_formatter(&|x| {
                    let i = x.round() as usize;
                    if (x - x.round()).abs() < 0.01 && i < labels.len() {
                        labels[i].clone()
                    } else {
                        String::new()
                    }
                })
                .y_label_formatter(&tick)
                .label_style((FONT_NAME, TICK))
                .axis_desc_style((FONT_NAME, LABEL))
                .bold_line_style(BLACK.mix(0.12).stroke_width(pt(0.5)))
                .axis_style(BLACK.mix(0.8).stroke_width(pt(0.8)))
                .set_all_tick_mark_size(pt(3.0))
                .light_line_style(TRANSPARENT)
                .y_desc(unit.as_str())
                .draw()
                .map_err(draw_err)?;
            for (i, s) in stats.iter_mut().enumerate() {
                let Some([mn, q1, md, q3, mx]) = s.1 else {
                    continue;
                };
                let x = i as f64;
                let c = palette(i);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.25, q1), (x + 0.25, q3)],
                        c.mix(0.35).filled(),
                    )))
                    .map_err(draw_err)?;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.25, q1), (x + 0.25, q3)],
                        c.stroke_width(pt(1.0)),
                    )))
                    .map_err(draw_err)?;
                for seg in [
                    vec![(x - 0.25, md), (x + 0.25, md)],
                    vec![(x, q3), (x, mx)],
                    vec![(x, q1), (x, mn)],
                    vec![(x - 0.1, mx), (x + 0.1, mx)],
                    vec![(x - 0.1, mn), (x + 0.1, mn)],
                ] {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            seg,
                            BLACK.stroke_width(pt(1.0)),
                        )))
                        .map_err(draw_err)?;
                }
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_of_a_known_list() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(quartiles(&mut v), Some([1.0, 2.0, 3.0, 4.0, 5.0]));
        assert_eq!(quartiles(&mut []), None);
    }
}
