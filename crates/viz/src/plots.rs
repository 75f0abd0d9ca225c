//! The paper's figures, drawn from a run's files: trajectories (Fig. 7),
//! the three curves (range, target and leader orientation), posture
//! errors, Lyapunov values, and the formation error.

use formica_core::simulation::Role;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::data::{Frame, RunData, Shape};
use crate::{draw_err, finish, tmp_path, VizError};

pub const LEADER: RGBColor = RGBColor(30, 80, 220);
pub const FOLLOWER: RGBColor = RGBColor(20, 150, 40);
pub const TARGET: RGBColor = RGBColor(220, 30, 30);
pub const OBSTACLE: RGBColor = RGBColor(110, 110, 110);
/// A robot out of action (as the viewer draws it).
pub const LOST: RGBColor = RGBColor(0, 0, 0);

/// The colour a robot of `role` is drawn in.
fn role_color(role: Role) -> RGBColor {
    match role {
        Role::Leader => LEADER,
        Role::Follower => FOLLOWER,
        Role::Lost => LOST,
    }
}
const FONT: &str = "sans-serif";

/// Distinct colours for per-robot curves.
pub fn palette(i: usize) -> RGBColor {
    const P: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    P[i % P.len()]
}

/// A polygon approximating a disc, in data coordinates.
pub fn disc(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..24)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 24.0;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

/// A labelled curve: label, colour, (t, y) points.
pub type Line = (String, RGBColor, Vec<(f64, f64)>);

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Pixel size and data ranges with equal aspect (metres square) for the
/// world of `data`, `width` pixels wide.
pub fn world_frame(data: &RunData, width: u32) -> (u32, u32, (f64, f64), (f64, f64)) {
    // Room the chart takes around its plotting area, pixels.
    const SIDE: f64 = 2.0 * 12.0 + 44.0;
    const TOPBOT: f64 = 2.0 * 12.0 + 36.0 + 34.0;
    let ((x0, x1), (y0, y1)) = data.bounds();
    let (w, h) = (x1 - x0, y1 - y0);
    let plot_w = width as f64 - SIDE;
    let s = (plot_w / w).min(1000.0 / h);
    let w2 = plot_w / s;
    let plot_h = (h * s).max(260.0);
    let h2 = plot_h / s;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (
        width,
        (plot_h + TOPBOT) as u32,
        (cx - w2 / 2.0, cx + w2 / 2.0),
        (cy - h2 / 2.0, cy + h2 / 2.0),
    )
}

/// Obstacles, filled.
pub fn draw_obstacles<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    data: &RunData,
) -> Result<(), VizError> {
    for o in &data.obstacles {
        match o {
            Shape::Circle { center, radius } => chart.draw_series(std::iter::once(Polygon::new(
                disc(*center, *radius),
                OBSTACLE.mix(0.7).filled(),
            ))),
            Shape::Polygon(p) => chart.draw_series(std::iter::once(Polygon::new(
                p.clone(),
                OBSTACLE.mix(0.7).filled(),
            ))),
            Shape::Segment(a, b) => chart.draw_series(std::iter::once(PathElement::new(
                vec![*a, *b],
                OBSTACLE.stroke_width(3),
            ))),
        }
        .map_err(draw_err)?;
    }
    Ok(())
}

/// A robot as an oriented disc: filled, with a heading tick.
pub fn draw_robot<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    x: f64,
    y: f64,
    theta: f64,
    r: f64,
    color: RGBColor,
    alpha: f64,
) -> Result<(), VizError> {
    chart
        .draw_series(std::iter::once(Polygon::new(
            disc((x, y), r),
            color.mix(alpha).filled(),
        )))
        .map_err(draw_err)?;
    let tip = (x + 1.6 * r * theta.cos(), y + 1.6 * r * theta.sin());
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(x, y), tip],
            BLACK.mix(alpha).stroke_width(2),
        )))
        .map_err(draw_err)?;
    Ok(())
}

/// The formation at one instant: thin lines from the leader to each
/// follower's slot, and the slots as small rings.
pub fn draw_formation<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    f: &Frame,
    r: f64,
) -> Result<(), VizError> {
    let Some(l) = f.leader(0) else { return Ok(()) };
    for row in f.robots.iter().filter(|x| x.role == Role::Follower) {
        if let Some(g) = row.goal {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(l.x, l.y), g],
                    BLACK.mix(0.25),
                )))
                .map_err(draw_err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    disc(g, r * 0.6)
                        .into_iter()
                        .chain(std::iter::once((g.0 + r * 0.6, g.1)))
                        .collect::<Vec<_>>(),
                    FOLLOWER.mix(0.8),
                )))
                .map_err(draw_err)?;
        }
    }
    Ok(())
}

fn trajectories_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
    (xs, ys): ((f64, f64), (f64, f64)),
    slot_lines: bool,
) -> Result<(), VizError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let title = format!(
        "{}: trajectories",
        data.world["scenario"].as_str().unwrap_or("run")
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(draw_err)?;
    draw_obstacles(&mut chart, data)?;
    let r = data.robot_radius();
    // The followers' residual movement to their slots: thin black traces
    // (asked for: they swamp where the formation forms).
    let n = data.frames.len();
    let every = (n / 60).max(1);
    for f in data.frames.iter().step_by(every).filter(|_| slot_lines) {
        for row in f.robots.iter().filter(|x| x.role == Role::Follower) {
            if let Some(g) = row.goal {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(row.x, row.y), g],
                        BLACK.stroke_width(1),
                    )))
                    .map_err(draw_err)?;
            }
        }
    }
    let tpath: Vec<(f64, f64)> = data
        .targets
        .iter()
        .filter(|t| t.squad == 0)
        .map(|t| (t.x, t.y))
        .collect();
    chart
        .draw_series(LineSeries::new(tpath, TARGET.stroke_width(2)))
        .map_err(draw_err)?
        .label("target")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], TARGET.stroke_width(3)));
    let mut labelled = (false, false);
    for id in data.ids() {
        let s = data.series(id);
        let leader = s.first().is_some_and(|r| r.role == Role::Leader);
        let color = if leader { LEADER } else { FOLLOWER };
        let series = chart
            .draw_series(LineSeries::new(
                s.iter().map(|r| (r.x, r.y)),
                color.stroke_width(if leader { 2 } else { 1 }),
            ))
            .map_err(draw_err)?;
        if leader && !labelled.0 {
            labelled.0 = true;
            series.label("leader").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], LEADER.stroke_width(3))
            });
        } else if !leader && !labelled.1 {
            labelled.1 = true;
            series.label("followers").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], FOLLOWER.stroke_width(3))
            });
        }
    }
    // Oriented discs at regular intervals, and the formation at a few instants.
    let discs = (n / 14).max(1);
    for (k, f) in data.frames.iter().enumerate().step_by(discs) {
        if k % (discs * 3) == 0 {
            draw_formation(&mut chart, f, r)?;
        }
        for row in &f.robots {
            let color = role_color(row.role);
            draw_robot(&mut chart, row.x, row.y, row.theta, r, color, 0.75)?;
        }
        if let Some(t) = data.target_at(0, f.t) {
            draw_robot(&mut chart, t.x, t.y, t.theta, r, TARGET, 0.75)?;
        }
    }
    // Every mark in the legend: what the discs, rings and thin lines are.
    let any_lost = (data.frames.iter()).any(|f| f.robots.iter().any(|x| x.role == Role::Lost));
    let marks: [(&str, ShapeStyle, bool); 5] = [
        (
            "robot every 1/14 of the run",
            FOLLOWER.mix(0.75).filled(),
            true,
        ),
        ("slot", FOLLOWER.mix(0.8).stroke_width(1), true),
        ("leader to slot", BLACK.mix(0.25).stroke_width(1), true),
        ("follower to its slot", BLACK.stroke_width(1), slot_lines),
        (
            "robot lost (an obstacle)",
            LOST.mix(0.75).filled(),
            any_lost,
        ),
    ];
    for (k, (label, style, shown)) in marks.into_iter().enumerate() {
        if !shown {
            continue;
        }
        let s = chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
            .map_err(draw_err)?;
        s.label(label)
            .legend(move |(x, y)| -> DynElement<'static, DB, (i32, i32)> {
                match k {
                    0 | 4 => Circle::new((x + 9, y), 5, style).into_dyn(),
                    1 => Circle::new((x + 9, y), 4, style).into_dyn(),
                    _ => PathElement::new(vec![(x, y), (x + 18, y)], style).into_dyn(),
                }
            });
    }
    let last = data.frames.last().expect("frames");
    draw_formation(&mut chart, last, r)?;
    for row in &last.robots {
        draw_robot(
            &mut chart,
            row.x,
            row.y,
            row.theta,
            r,
            role_color(row.role),
            1.0,
        )?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .label_font((FONT, 15))
        .draw()
        .map_err(draw_err)?;
    root.present().map_err(draw_err)
}

/// `trajectories.png` and `trajectories.svg`: the paper's Fig. 7.
pub fn trajectories(data: &RunData, dir: &Path, slot_lines: bool) -> Result<(), VizError> {
    let (w, h, xs, ys) = world_frame(data, 1400);
    let png = tmp_path(dir, "trajectories.png");
    trajectories_on(
        &BitMapBackend::new(&png, (w, h)).into_drawing_area(),
        data,
        (xs, ys),
        slot_lines,
    )?;
    finish(dir, "trajectories.png")?;
    let svg = tmp_path(dir, "trajectories.svg");
    trajectories_on(
        &SVGBackend::new(&svg, (w, h)).into_drawing_area(),
        data,
        (xs, ys),
        slot_lines,
    )?;
    finish(dir, "trajectories.svg")
}

/// Draws one time-series panel: `lines` are (label, colour, points).
pub(crate) fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    ylabel: &str,
    lines: &[Line],
    shade: &[(f64, f64)],
    marks: &[f64],
    log: bool,
) -> Result<(), VizError> {
    let t1 = lines
        .iter()
        .flat_map(|l| l.2.iter().map(|p| p.0))
        .fold(0.0, f64::max)
        .max(1e-9);
    let ys: Vec<f64> = lines
        .iter()
        .flat_map(|l| l.2.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .collect();
    let (mut lo, mut hi) = (
        ys.iter().copied().fold(f64::INFINITY, f64::min),
        ys.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if log {
        lo = lo.max(1e-6).log10().floor();
        hi = hi.max(1e-5).log10().ceil();
    }
    if hi - lo < 1e-9 {
        hi = lo + 1.0;
    }
    let pad = 0.05 * (hi - lo);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 18))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(58)
        .build_cartesian_2d(0.0..t1, (lo - pad)..(hi + pad))
        .map_err(draw_err)?;
    let ydesc = if log {
        format!("log10 {ylabel}")
    } else {
        ylabel.to_string()
    };
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(ydesc)
        .draw()
        .map_err(draw_err)?;
    for &(a, b) in shade {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, lo - pad), (b, hi + pad)],
                RGBColor(255, 200, 80).mix(0.3).filled(),
            )))
            .map_err(draw_err)?;
    }
    for &m in marks {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(m, lo - pad), (m, hi + pad)],
                BLACK.stroke_width(2),
            )))
            .map_err(draw_err)?;
    }
    let many = lines.len() > 1;
    for (label, color, pts) in lines {
        let pts: Vec<(f64, f64)> = if log {
            pts.iter().map(|&(t, y)| (t, y.max(1e-6).log10())).collect()
        } else {
            pts.clone()
        };
        let s = chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(draw_err)?;
        if many && !label.is_empty() {
            let c = *color;
            s.label(label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(3))
            });
        }
    }
    if many {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, 13))
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

/// `curves.png`: range between target and leader, target orientation,
/// leader orientation, against time; crossing shaded, catch marked.
pub fn curves(data: &RunData, dir: &Path) -> Result<(), VizError> {
    let mut range = Vec::new();
    let mut target = Vec::new();
    let mut leader = Vec::new();
    for f in &data.frames {
        let (Some(l), Some(t)) = (f.leader(0), data.target_at(0, f.t)) else {
            continue;
        };
        range.push((f.t, (l.x - t.x).hypot(l.y - t.y)));
        target.push((f.t, t.theta));
        leader.push((f.t, l.theta));
    }
    let path = tmp_path(dir, "curves.png");
    let root = BitMapBackend::new(&path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let areas = root.split_evenly((3, 1));
    let shade = data.crossings();
    let marks: Vec<f64> = data.catch_time().into_iter().collect();
    panel(
        &areas[0],
        "range between target and leader (crossing shaded, catch marked)",
        "range (m)",
        &[("range".into(), BLACK, range)],
        &shade,
        &marks,
        false,
    )?;
    panel(
        &areas[1],
        "target orientation",
        "theta (rad)",
        &[("target".into(), TARGET, target)],
        &shade,
        &marks,
        false,
    )?;
    panel(
        &areas[2],
        "leader orientation",
        "theta (rad)",
        &[("leader".into(), LEADER, leader)],
        &shade,
        &marks,
        false,
    )?;
    root.present().map_err(draw_err)?;
    drop(root);
    finish(dir, "curves.png")
}

/// Per-robot series of one quantity.
fn per_robot(data: &RunData, f: impl Fn(&crate::data::Row) -> f64) -> Vec<Line> {
    data.ids()
        .into_iter()
        .enumerate()
        .map(|(i, id)| {
            let s = data.series(id);
            let role = s.first().map_or("", |r| r.role.name());
            (
                format!("robot {id} ({role})"),
                palette(i),
                s.iter().map(|r| (r.t, f(r))).collect(),
            )
        })
        .collect()
}

/// `posture_error.png` (x_e, y_e, θ_e per robot) and `lyapunov.png` (V per
/// robot, log scale).
pub fn posture(data: &RunData, dir: &Path) -> Result<(), VizError> {
    let path = tmp_path(dir, "posture_error.png");
    let root = BitMapBackend::new(&path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let areas = root.split_evenly((3, 1));
    let shade = data.crossings();
    panel(
        &areas[0],
        "posture error x_e (eq 4)",
        "x_e (m)",
        &per_robot(data, |r| r.xe),
        &shade,
        &[],
        false,
    )?;
    panel(
        &areas[1],
        "posture error y_e",
        "y_e (m)",
        &per_robot(data, |r| r.ye),
        &shade,
        &[],
        false,
    )?;
    panel(
        &areas[2],
        "posture error theta_e",
        "theta_e (rad)",
        &per_robot(data, |r| r.thetae),
        &shade,
        &[],
        false,
    )?;
    root.present().map_err(draw_err)?;
    drop(root);
    finish(dir, "posture_error.png")?;
    let path = tmp_path(dir, "lyapunov.png");
    let root = BitMapBackend::new(&path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    panel(
        &root,
        "Lyapunov function V per robot",
        "V (m^2)",
        &per_robot(data, |r| r.lyapunov),
        &shade,
        &[],
        true,
    )?;
    root.present().map_err(draw_err)?;
    drop(root);
    finish(dir, "lyapunov.png")
}

/// RMS distance of the followers of squad 0 to their commanded slots at
/// each frame, and the formation they hold.
pub fn formation_error_series(data: &RunData) -> Vec<(f64, f64, String)> {
    data.frames
        .iter()
        .filter_map(|f| {
            let errs: Vec<f64> = f
                .robots
                .iter()
                .filter(|r| r.squad == 0 && r.role == Role::Follower)
                .filter_map(|r| r.goal.map(|g| (r.x - g.0).hypot(r.y - g.1)))
                .collect();
            if errs.is_empty() {
                return None;
            }
            let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
            let form = f
                .robots
                .iter()
                .find(|r| r.role == Role::Follower)
                .map_or(String::new(), |r| r.formation.clone());
            Some((f.t, rms, form))
        })
        .collect()
}

/// `formation_error.png`: the RMS slot error over time, coloured by the
/// formation in force.
pub fn formation_error(data: &RunData, dir: &Path) -> Result<(), VizError> {
    let series = formation_error_series(data);
    let mut names: Vec<String> = series.iter().map(|s| s.2.clone()).collect();
    names.dedup();
    let mut uniq: Vec<String> = Vec::new();
    for n in names {
        if !uniq.contains(&n) {
            uniq.push(n);
        }
    }
    let lines: Vec<Line> = uniq
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let pts = series
                .iter()
                .map(|s| (s.0, if &s.2 == name { s.1 } else { f64::NAN }))
                .collect();
            (format!("holding {name}"), palette(i), pts)
        })
        .collect();
    let path = tmp_path(dir, "formation_error.png");
    let root = BitMapBackend::new(&path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let lines: Vec<_> = lines
        .into_iter()
        .map(|(l, c, p)| (l, c, split_nan(p)))
        .flat_map(|(l, c, parts)| parts.into_iter().map(move |p| (l.clone(), c, p)))
        .collect();
    let mut seen = Vec::new();
    let lines: Vec<_> = lines
        .into_iter()
        .map(|(l, c, p)| {
            let label = if seen.contains(&l) {
                String::new()
            } else {
                seen.push(l.clone());
                l
            };
            (label, c, p)
        })
        .collect();
    panel(
        &root,
        "formation error: RMS distance of followers to their slots",
        "RMS error (m)",
        &lines,
        &data.crossings(),
        &[],
        false,
    )?;
    root.present().map_err(draw_err)?;
    drop(root);
    finish(dir, "formation_error.png")
}

/// Splits a series at NaN gaps into runs.
fn split_nan(p: Vec<(f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for (t, y) in p {
        if y.is_finite() {
            out.last_mut().expect("one").push((t, y));
        } else if !out.last().expect("one").is_empty() {
            out.push(Vec::new());
        }
    }
    out.retain(|v| !v.is_empty());
    out
}
