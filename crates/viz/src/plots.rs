//! The paper's figures, drawn from a run's files: trajectories (Fig. 7),
//! the three curves (range, target and leader orientation), posture
//! errors, Lyapunov values, and the formation error.

use formica_core::simulation::Role;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::data::{Frame, RunData, Shape, TargetRow};
use crate::figure::{
    self, pt, tick, Entry, Mark, Size, DOUBLE_COLUMN_IN, LABEL, PT, SINGLE_COLUMN_IN, TICK,
};
use crate::{draw_err, VizError};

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
/// The bundled font's registered name.
pub(crate) const FONT_NAME: &str = "sans-serif";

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

/// Sides of the polygon a disc is drawn as (round at print size).
const SIDES: usize = 72;

/// A polygon approximating a disc, in data coordinates.
pub fn disc(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..SIDES)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / SIDES as f64;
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
/// `lw`: units a pixel's line width (1 on a bitmap).
pub fn draw_obstacles<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    data: &RunData,
    lw: u32,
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
                OBSTACLE.stroke_width(3 * lw),
            ))),
        }
        .map_err(draw_err)?;
    }
    Ok(())
}

/// A robot as an oriented disc: filled, with a heading tick.
pub fn draw_robot<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    (x, y, theta): (f64, f64, f64),
    r: f64,
    color: RGBColor,
    alpha: f64,
    lw: u32,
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
            BLACK.mix(alpha).stroke_width(2 * lw),
        )))
        .map_err(draw_err)?;
    Ok(())
}

/// The formation at one instant: thin lines from each squad's leader to
/// each of its followers' slots, and the slots as small rings.
pub fn draw_formation<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    f: &Frame,
    r: f64,
    lw: u32,
) -> Result<(), VizError> {
    // Each squad's leader, by squad (one pass: a frame may hold 10^5).
    let mut leaders: Vec<Option<(f64, f64)>> = Vec::new();
    for l in f.robots.iter().filter(|x| x.role == Role::Leader) {
        let k = l.squad as usize;
        if leaders.len() <= k {
            leaders.resize(k + 1, None);
        }
        leaders[k] = Some((l.x, l.y));
    }
    for row in f.robots.iter().filter(|x| x.role == Role::Follower) {
        let Some(&Some(l)) = leaders.get(row.squad as usize) else {
            continue;
        };
        if let Some(g) = row.goal {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![l, g],
                    BLACK.mix(0.25).stroke_width(lw),
                )))
                .map_err(draw_err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    disc(g, r * 0.6)
                        .into_iter()
                        .chain(std::iter::once((g.0 + r * 0.6, g.1)))
                        .collect::<Vec<_>>(),
                    FOLLOWER.mix(0.8).stroke_width(lw),
                )))
                .map_err(draw_err)?;
        }
    }
    Ok(())
}

/// Chart room around a plotting area, units: margin, y tick labels and
/// axis label, x tick labels and axis label.
const MARGIN: u32 = 6 * PT as u32;
const Y_AREA: u32 = 34 * PT as u32;
const X_AREA: u32 = 22 * PT as u32;
/// Room a 9 pt title takes, units.
const TITLE: u32 = (2.0 * LABEL) as u32;

/// The axes in print style: ticks with no needless digits ([`tick`], or
/// powers of ten on a log axis), a light grid, 8 pt ticks and 9 pt labels.
fn style_mesh<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    (xdesc, ydesc): (&str, &str),
    log_y: bool,
    (xn, yn): (usize, usize),
) -> Result<(), VizError> {
    let ylab: &dyn Fn(&f64) -> String = if log_y { &pow10 } else { &tick };
    chart
        .configure_mesh()
        .x_desc(xdesc)
        .y_desc(ydesc)
        .x_labels(xn)
        .y_labels(yn)
        .x_label_formatter(&tick)
        .y_label_formatter(ylab)
        .label_style((FONT_NAME, TICK))
        .axis_desc_style((FONT_NAME, LABEL))
        .bold_line_style(BLACK.mix(0.12).stroke_width(pt(0.5)))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.mix(0.8).stroke_width(pt(0.8)))
        .set_all_tick_mark_size(pt(3.0))
        .draw()
        .map_err(draw_err)
}

/// A log axis's tick at 10^v: "10⁻³" at whole v, nothing between.
pub fn pow10(v: &f64) -> String {
    if (v - v.round()).abs() > 1e-6 {
        return String::new();
    }
    let sup = |c: char| match c {
        '-' => '⁻',
        '0' => '⁰',
        '1' => '¹',
        '2' => '²',
        '3' => '³',
        d => char::from_u32(0x2070 + d.to_digit(10).unwrap_or(0)).unwrap_or(d),
    };
    format!(
        "10{}",
        format!("{}", v.round() as i64)
            .chars()
            .map(sup)
            .collect::<String>()
    )
}

/// The trajectory figure's data ranges on a plotting area `w` x `h`
/// units: the world's bounds, widened along one axis so that a metre is
/// as long across as up (discs stay round).
fn equal_aspect(data: &RunData, (w, h): (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let ((x0, x1), (y0, y1)) = data.bounds();
    let s = (w / (x1 - x0)).min(h / (y1 - y0));
    let (hw, hh) = (w / s / 2.0, h / s / 2.0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    ((cx - hw, cx + hw), (cy - hh, cy + hh))
}

/// What the trajectory figure's marks are, in the order a reader meets them.
fn trajectory_legend(data: &RunData, slot_lines: bool) -> Vec<Entry> {
    let any_lost = (data.frames.iter()).any(|f| f.robots.iter().any(|x| x.role == Role::Lost));
    let mut e = vec![
        Entry::new("target", Mark::Line(TARGET.to_rgba(), 1.5)),
        Entry::new("leader", Mark::Line(LEADER.to_rgba(), 1.5)),
        Entry::new("followers", Mark::Line(FOLLOWER.to_rgba(), 0.8)),
        Entry::new(
            "robot every 1/14 of the run (tick: heading)",
            Mark::Disc(FOLLOWER.mix(0.75)),
        ),
        Entry::new("slot", Mark::Ring(FOLLOWER.mix(0.8))),
        Entry::new("leader to slot", Mark::Line(BLACK.mix(0.25), 0.5)),
    ];
    if slot_lines {
        e.push(Entry::new(
            "follower to its slot",
            Mark::Line(BLACK.to_rgba(), 0.5),
        ));
    }
    if any_lost {
        e.push(Entry::new(
            "robot lost (an obstacle)",
            Mark::Disc(LOST.mix(0.75)),
        ));
    }
    e
}

fn trajectories_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
    legend: &[Entry],
    slot_lines: bool,
) -> Result<(), VizError> {
    let (w, h) = root.dim_in_pixel();
    let (top, bottom) = root.split_vertically(h - figure::legend_height(legend, w));
    figure::legend(&bottom, legend)?;
    let title = format!(
        "{}: trajectories",
        data.world["scenario"].as_str().unwrap_or("run")
    );
    let area = top.titled(&title, (FONT_NAME, LABEL)).map_err(draw_err)?;
    let (aw, ah) = area.dim_in_pixel();
    let plot = (
        (aw - 2 * MARGIN - Y_AREA) as f64,
        (ah - 2 * MARGIN - X_AREA) as f64,
    );
    let (xs, ys) = equal_aspect(data, plot);
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_AREA)
        .y_label_area_size(Y_AREA)
        .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)
        .map_err(draw_err)?;
    style_mesh(&mut chart, ("x (m)", "y (m)"), false, (10, 8))?;
    let lw = pt(0.5);
    draw_obstacles(&mut chart, data, lw)?;
    let r = data.robot_radius();
    // The followers' residual movement to their slots: thin black traces
    // (off by default: they swamp where the formation forms).
    let n = data.frames.len();
    let every = (n / 60).max(1);
    for f in data.frames.iter().step_by(every).filter(|_| slot_lines) {
        for row in f.robots.iter().filter(|x| x.role == Role::Follower) {
            if let Some(g) = row.goal {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(row.x, row.y), g],
                        BLACK.stroke_width(lw),
                    )))
                    .map_err(draw_err)?;
            }
        }
    }
    // Every squad's target, its path and where it was at each instant
    // drawn (one pass over the rows, which come in time order).
    let mut targets: Vec<Vec<TargetRow>> = Vec::new();
    for t in &data.targets {
        let k = t.squad as usize;
        if targets.len() <= k {
            targets.resize(k + 1, Vec::new());
        }
        targets[k].push(*t);
    }
    for path in &targets {
        chart
            .draw_series(LineSeries::new(
                path.iter().map(|t| (t.x, t.y)),
                TARGET.stroke_width(pt(1.5)),
            ))
            .map_err(draw_err)?;
    }
    for id in data.ids() {
        let s = data.series(id);
        let leader = s.first().is_some_and(|r| r.role == Role::Leader);
        let color = if leader { LEADER } else { FOLLOWER };
        chart
            .draw_series(LineSeries::new(
                s.iter().map(|r| (r.x, r.y)),
                color.stroke_width(pt(if leader { 1.5 } else { 0.8 })),
            ))
            .map_err(draw_err)?;
    }
    // Oriented discs at regular intervals, and the formation at a few instants.
    let discs = (n / 14).max(1);
    for (k, f) in data.frames.iter().enumerate().step_by(discs) {
        if k % (discs * 3) == 0 {
            draw_formation(&mut chart, f, r, lw)?;
        }
        for row in &f.robots {
            let color = role_color(row.role);
            draw_robot(&mut chart, (row.x, row.y, row.theta), r, color, 0.75, lw)?;
        }
        for path in &targets {
            let k = path
                .partition_point(|t| t.t < f.t)
                .min(path.len().saturating_sub(1));
            if let Some(t) = path.get(k) {
                draw_robot(&mut chart, (t.x, t.y, t.theta), r, TARGET, 0.75, lw)?;
            }
        }
    }
    let last = data.frames.last().expect("frames");
    draw_formation(&mut chart, last, r, lw)?;
    for row in &last.robots {
        let color = role_color(row.role);
        draw_robot(&mut chart, (row.x, row.y, row.theta), r, color, 1.0, lw)?;
    }
    Ok(())
}

/// `trajectories.png` and `trajectories.svg`: the paper's Fig. 7, as wide
/// as a two-column page, as tall as the world's aspect asks.
pub fn trajectories(data: &RunData, dir: &Path, slot_lines: bool) -> Result<(), VizError> {
    let size = trajectory_size(data, slot_lines);
    let legend = trajectory_legend(data, slot_lines);
    figure::write(dir, "trajectories", size, true, |root| {
        trajectories_on(root, data, &legend, slot_lines)
    })
}

/// The trajectory figure's printed size: two columns wide; the plotting
/// area as tall as the world at that scale, between 1.6 and 7 inches.
pub fn trajectory_size(data: &RunData, slot_lines: bool) -> Size {
    let w = DOUBLE_COLUMN_IN;
    let ((x0, x1), (y0, y1)) = data.bounds();
    let plot_w = w * figure::UNITS_PER_IN - (2 * MARGIN + Y_AREA) as f64;
    let plot_h = (plot_w * (y1 - y0) / (x1 - x0))
        .clamp(1.6 * figure::UNITS_PER_IN, 7.0 * figure::UNITS_PER_IN);
    let legend = trajectory_legend(data, slot_lines);
    let wu = (w * figure::UNITS_PER_IN) as u32;
    let rest = (2 * MARGIN + X_AREA + TITLE + figure::legend_height(&legend, wu)) as f64;
    Size {
        width_in: w,
        height_in: ((plot_h + rest) / figure::UNITS_PER_IN * 100.0).round() / 100.0,
    }
}

/// Draws one time-series panel: `lines` are (label, colour, points); the
/// crossings `shade`d, the `marks` (the catch) dashed; on a log axis
/// values under 10⁻⁶ are drawn at 10⁻⁶ (the title says so when any is).
pub(crate) fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    ylabel: &str,
    lines: &[Line],
    shade: &[(f64, f64)],
    marks: &[f64],
    log: bool,
) -> Result<(), VizError> {
    const FLOOR: f64 = 1e-6;
    let t1 = lines
        .iter()
        .flat_map(|l| l.2.iter().map(|p| p.0))
        .chain(marks.iter().copied())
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
    let clipped = log && lo < FLOOR;
    if log {
        lo = lo.max(FLOOR).log10().floor();
        hi = hi.max(FLOOR * 10.0).log10().ceil();
    }
    if hi - lo < 1e-9 {
        hi = lo + 1.0;
    }
    let pad = if log { 0.0 } else { 0.05 * (hi - lo) };
    let (y0, y1) = (lo - pad, hi + pad);
    let title = if clipped {
        format!("{title} (under 10⁻⁶ drawn at 10⁻⁶)")
    } else {
        title.to_string()
    };
    let area = area.titled(&title, (FONT_NAME, LABEL)).map_err(draw_err)?;
    // Room on the right, so that a mark at the last instant shows.
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_AREA)
        .y_label_area_size(Y_AREA)
        .build_cartesian_2d(0.0..t1 * 1.02, y0..y1)
        .map_err(draw_err)?;
    let yn = if log { (hi - lo) as usize + 1 } else { 5 };
    style_mesh(&mut chart, ("t (s)", ylabel), log, (10, yn))?;
    for &(a, b) in shade {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, y0), (b, y1)],
                SHADE.filled(),
            )))
            .map_err(draw_err)?;
    }
    for &m in marks {
        chart
            .draw_series(std::iter::once(plotters::element::DashedPathElement::new(
                vec![(m, y0), (m, y1)],
                pt(3.0),
                pt(2.0),
                BLACK.stroke_width(pt(0.8)),
            )))
            .map_err(draw_err)?;
    }
    for (_, color, pts) in lines {
        let pts: Vec<(f64, f64)> = if log {
            pts.iter()
                .map(|&(t, y)| (t, y.max(FLOOR).log10()))
                .collect()
        } else {
            pts.clone()
        };
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(pt(1.0))))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// The crossings' shading.
const SHADE: RGBAColor = RGBAColor(255, 200, 80, 0.3);

/// The most curves a legend names one by one.
const MOST_NAMED: usize = 10;

/// Legend entries for `lines` (those labelled, each label once; at most
/// [`MOST_NAMED`], then a count), then the shading and the catch mark
/// where the figure has them.
pub(crate) fn panel_legend(lines: &[Line], shade: bool, catch: Option<f64>) -> Vec<Entry> {
    let mut e: Vec<Entry> = Vec::new();
    let labelled: Vec<&Line> = lines.iter().filter(|l| !l.0.is_empty()).collect();
    for l in labelled.iter().take(MOST_NAMED) {
        e.push(Entry::new(l.0.clone(), Mark::Line(l.1.to_rgba(), 1.5)));
    }
    if labelled.len() > MOST_NAMED {
        let more = labelled.len() - MOST_NAMED;
        e.push(Entry::new(
            format!("{more} more (colours repeat)"),
            Mark::Line(BLACK.mix(0.3), 1.5),
        ));
    }
    if shade {
        e.push(Entry::new("crossing a gap", Mark::Box(SHADE)));
    }
    if let Some(t) = catch {
        e.push(Entry::new(
            format!("target caught (t = {t:.2} s)"),
            Mark::Dashed(BLACK.to_rgba(), 0.8),
        ));
    }
    e
}

/// A figure of `rows` panels over a legend: its size, `width` inches
/// across, `panel_in` inches a panel.
fn stacked(width: f64, rows: usize, panel_in: f64, legend: &[Entry]) -> Size {
    let wu = (width * figure::UNITS_PER_IN) as u32;
    let lh = figure::legend_height(legend, wu) as f64 / figure::UNITS_PER_IN;
    Size {
        width_in: width,
        height_in: ((rows as f64 * panel_in + lh) * 100.0).round() / 100.0,
    }
}

/// The panels' areas, one a row, above the legend (drawn).
fn panels_over_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: usize,
    legend: &[Entry],
) -> Result<Vec<DrawingArea<DB, Shift>>, VizError> {
    let (w, h) = root.dim_in_pixel();
    let (top, bottom) = root.split_vertically(h - figure::legend_height(legend, w));
    figure::legend(&bottom, legend)?;
    Ok(top.split_evenly((rows, 1)))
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
    let shade = data.crossings();
    let catch = data.catch_time();
    let marks: Vec<f64> = catch.into_iter().collect();
    let legend = panel_legend(
        &[
            ("range".into(), BLACK, vec![]),
            ("target".into(), TARGET, vec![]),
            ("leader".into(), LEADER, vec![]),
        ],
        !shade.is_empty(),
        catch,
    );
    let size = stacked(DOUBLE_COLUMN_IN, 3, 1.6, &legend);
    figure::write(dir, "curves", size, true, |root| {
        let areas = panels_over_legend(root, 3, &legend)?;
        let p = |i: usize, title: &str, y: &str, line: Line| {
            panel(&areas[i], title, y, &[line], &shade, &marks, false)
        };
        p(
            0,
            "range between target and leader",
            "range (m)",
            ("range".into(), BLACK, range),
        )?;
        p(
            1,
            "target orientation",
            "θ (rad)",
            ("target".into(), TARGET, target),
        )?;
        p(
            2,
            "leader orientation",
            "θ (rad)",
            ("leader".into(), LEADER, leader),
        )
    })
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

/// `posture_error.png` (xₑ, yₑ, θₑ per robot, eq 4) and `lyapunov.png`
/// (V per robot, eq 6, log scale).
pub fn posture(data: &RunData, dir: &Path) -> Result<(), VizError> {
    let shade = data.crossings();
    let rows = [
        (
            "posture error xₑ (eq 4)",
            "xₑ (m)",
            per_robot(data, |r| r.xe),
        ),
        ("posture error yₑ", "yₑ (m)", per_robot(data, |r| r.ye)),
        (
            "posture error θₑ",
            "θₑ (rad)",
            per_robot(data, |r| r.thetae),
        ),
    ];
    let legend = panel_legend(&rows[0].2, !shade.is_empty(), None);
    let size = stacked(DOUBLE_COLUMN_IN, 3, 1.6, &legend);
    figure::write(dir, "posture_error", size, true, |root| {
        let areas = panels_over_legend(root, 3, &legend)?;
        for (area, (title, y, lines)) in areas.iter().zip(&rows) {
            panel(area, title, y, lines, &shade, &[], false)?;
        }
        Ok(())
    })?;
    let lines = per_robot(data, |r| r.lyapunov);
    let legend = panel_legend(&lines, !shade.is_empty(), None);
    let size = stacked(SINGLE_COLUMN_IN, 1, 2.2, &legend);
    figure::write(dir, "lyapunov", size, true, |root| {
        let areas = panels_over_legend(root, 1, &legend)?;
        panel(
            &areas[0],
            "Lyapunov function V (eq 6)",
            "V (m²)",
            &lines,
            &shade,
            &[],
            true,
        )
    })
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
    let shade = data.crossings();
    let legend = panel_legend(&lines, !shade.is_empty(), None);
    let size = stacked(SINGLE_COLUMN_IN, 1, 2.2, &legend);
    figure::write(dir, "formation_error", size, true, |root| {
        let areas = panels_over_legend(root, 1, &legend)?;
        let title = "formation error (followers to slots)";
        panel(
            &areas[0],
            title,
            "RMS error (m)",
            &lines,
            &shade,
            &[],
            false,
        )
    })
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
