//! `animation.gif`: the run as an animation: robots with headings, their
//! slots, trails, the leader's sensor rays and the gap point it chose, and
//! the time.

use std::path::Path;

use formica_core::geometry::Vec2;
use formica_core::robot::Pose;
use formica_core::sensing::{Beam, RangeSensor};
use formica_core::world::{Obstacle, World};
use plotters::prelude::*;

use crate::data::{RunData, Shape};
use crate::plots::{draw_obstacles, draw_robot, world_frame, FOLLOWER, LEADER, TARGET};
use crate::{draw_err, finish, tmp_path, VizError};

/// How the animation is made.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimOptions {
    /// Frames per second of the GIF.
    pub fps: u32,
    /// Length of the GIF, s (the run is sped up to fit).
    pub seconds: f64,
    /// Width in pixels.
    pub width: u32,
    /// Length of the trails, s of simulated time.
    pub trail_s: f64,
}

impl Default for AnimOptions {
    fn default() -> Self {
        AnimOptions {
            fps: 10,
            seconds: 15.0,
            width: 900,
            trail_s: 6.0,
        }
    }
}

fn world_of(data: &RunData) -> World {
    let v = |p: (f64, f64)| Vec2::new(p.0, p.1);
    World::new(
        data.obstacles
            .iter()
            .map(|o| match o {
                Shape::Circle { center, radius } => Obstacle::Circle {
                    center: v(*center),
                    radius: *radius,
                },
                Shape::Polygon(p) => Obstacle::Polygon {
                    points: p.iter().map(|&q| v(q)).collect(),
                },
                Shape::Segment(a, b) => Obstacle::Segment { a: v(*a), b: v(*b) },
            })
            .collect(),
    )
}

fn sensor_of(data: &RunData) -> RangeSensor {
    let s = &data.world["sensor"];
    RangeSensor {
        rays: s["rays"].as_u64().unwrap_or(91) as usize,
        fov: s["fov"].as_f64().unwrap_or(std::f64::consts::PI),
        max_range: s["range"].as_f64().unwrap_or(5.0),
    }
}

/// The indices of the frames to show.
pub fn pick_frames(data: &RunData, opts: &AnimOptions) -> Vec<usize> {
    let n = data.frames.len();
    let want = ((opts.seconds * opts.fps as f64) as usize)
        .clamp(2, 2000)
        .min(n);
    (0..want).map(|k| k * (n - 1) / (want - 1).max(1)).collect()
}

/// Writes `animation.gif`; `progress(k, n)` after each frame.
pub fn animation(
    data: &RunData,
    dir: &Path,
    opts: &AnimOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<(), VizError> {
    let (w, h, xs, ys) = world_frame(data, opts.width);
    let path = tmp_path(dir, "animation.gif");
    let delay = 1000 / opts.fps.max(1);
    let root = BitMapBackend::gif(&path, (w, h), delay)
        .map_err(draw_err)?
        .into_drawing_area();
    let world = world_of(data);
    let sensor = sensor_of(data);
    let r = data.robot_radius();
    let frames = pick_frames(data, opts);
    let tpath: Vec<(f64, f64)> = data
        .targets
        .iter()
        .filter(|t| t.squad == 0)
        .map(|t| (t.x, t.y))
        .collect();
    let mut beams: Vec<Beam> = Vec::new();
    for (k, &fi) in frames.iter().enumerate() {
        let f = &data.frames[fi];
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("t = {:6.2} s", f.t), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .draw()
            .map_err(draw_err)?;
        draw_obstacles(&mut chart, data)?;
        chart
            .draw_series(LineSeries::new(tpath.iter().copied(), TARGET.mix(0.3)))
            .map_err(draw_err)?;
        for row in &f.robots {
            let color = if row.role == "leader" {
                LEADER
            } else {
                FOLLOWER
            };
            let trail = data.frames[..=fi]
                .iter()
                .rev()
                .take_while(|g| f.t - g.t <= opts.trail_s)
                .filter_map(|g| g.robots.iter().find(|q| q.id == row.id).map(|q| (q.x, q.y)));
            chart
                .draw_series(LineSeries::new(trail, color.mix(0.5)))
                .map_err(draw_err)?;
            if row.role == "leader" {
                sensor.scan(&world, Pose::new(row.x, row.y, row.theta), &mut beams);
                let rays = beams.iter().step_by(3).map(|b| {
                    let end = (
                        row.x + b.distance * (row.theta + b.bearing).cos(),
                        row.y + b.distance * (row.theta + b.bearing).sin(),
                    );
                    let c = if b.obstacle.is_some() {
                        RGBColor(255, 140, 0).mix(0.5)
                    } else {
                        RGBColor(255, 140, 0).mix(0.12)
                    };
                    PathElement::new(vec![(row.x, row.y), end], c)
                });
                chart.draw_series(rays).map_err(draw_err)?;
                if let Some(g) = row.gap {
                    chart
                        .draw_series(std::iter::once(Cross::new(
                            g,
                            8,
                            RGBColor(200, 0, 200).stroke_width(3),
                        )))
                        .map_err(draw_err)?;
                }
            }
            if let Some(g) = row.goal {
                chart
                    .draw_series(std::iter::once(Circle::new(g, 4, FOLLOWER.stroke_width(1))))
                    .map_err(draw_err)?;
            }
        }
        if let Some(t) = data.target_at(0, f.t) {
            draw_robot(&mut chart, t.x, t.y, t.theta, r, TARGET, 1.0)?;
        }
        for row in &f.robots {
            let color = if row.role == "leader" {
                LEADER
            } else {
                FOLLOWER
            };
            draw_robot(&mut chart, row.x, row.y, row.theta, r, color, 1.0)?;
        }
        root.present().map_err(draw_err)?;
        progress(k + 1, frames.len());
    }
    drop(root);
    finish(dir, "animation.gif")
}
