//! `animation.gif`: the run as an animation: robots with headings, their
//! slots, trails, the leader's sensor rays and the gap point it chose, and
//! the time.

use formica_core::simulation::Role;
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
            seconds: 10.0,
            width: 800,
            trail_s: 6.0,
        }
    }
}

/// The run's obstacles as a core [`World`] (to redraw the leader's rays).
pub fn world_of(data: &RunData) -> World {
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

/// The leaders' range sensor as `world.json` describes it.
pub fn sensor_of(data: &RunData) -> RangeSensor {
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

/// A fixed 256-colour palette (a 6x6x6 colour cube and 40 greys) and a
/// lookup from 15-bit colour to its nearest entry. The pictures use few
/// colours, so a fixed palette looks right and is far faster than
/// quantising every frame.
struct Palette {
    rgb: Vec<u8>,
    lut: Vec<u8>,
}

impl Palette {
    fn new() -> Palette {
        let mut rgb = Vec::with_capacity(768);
        for r in 0..6u8 {
            for g in 0..6u8 {
                for b in 0..6u8 {
                    rgb.extend([r * 51, g * 51, b * 51]);
                }
            }
        }
        for k in 0..40u32 {
            let v = (k * 255 / 39) as u8;
            rgb.extend([v, v, v]);
        }
        let entries: Vec<[i32; 3]> = rgb
            .chunks(3)
            .map(|c| [c[0] as i32, c[1] as i32, c[2] as i32])
            .collect();
        let lut = (0..32768u32)
            .map(|c| {
                let q = [
                    ((c >> 10) & 31) as i32 * 255 / 31,
                    ((c >> 5) & 31) as i32 * 255 / 31,
                    (c & 31) as i32 * 255 / 31,
                ];
                let d = |e: &[i32; 3]| (0..3).map(|i| (e[i] - q[i]).pow(2)).sum::<i32>();
                (0..entries.len())
                    .min_by_key(|&i| d(&entries[i]))
                    .unwrap_or(0) as u8
            })
            .collect();
        Palette { rgb, lut }
    }

    fn index(&self, rgb: &[u8]) -> Vec<u8> {
        rgb.chunks_exact(3)
            .map(|p| {
                self.lut[((p[0] as usize >> 3) << 10)
                    | ((p[1] as usize >> 3) << 5)
                    | (p[2] as usize >> 3)]
            })
            .collect()
    }
}

/// What every frame shares.
struct Scene<'a> {
    data: &'a RunData,
    world: World,
    sensor: RangeSensor,
    xs: (f64, f64),
    ys: (f64, f64),
    trail_s: f64,
}

fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    sc: &Scene,
    fi: usize,
    beams: &mut Vec<Beam>,
) -> Result<(), VizError> {
    let data = sc.data;
    let f = &data.frames[fi];
    let r = data.robot_radius();
    root.fill(&WHITE).map_err(draw_err)?;
    let mut chart = ChartBuilder::on(root)
        .caption(format!("t = {:6.2} s", f.t), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(sc.xs.0..sc.xs.1, sc.ys.0..sc.ys.1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .draw()
        .map_err(draw_err)?;
    draw_obstacles(&mut chart, data, 1)?;
    for (_, track) in data.target_tracks() {
        let path = track.iter().map(|t| (t.x, t.y));
        chart
            .draw_series(LineSeries::new(path, TARGET.mix(0.3)))
            .map_err(draw_err)?;
    }
    for row in &f.robots {
        let color = if row.role == Role::Leader {
            LEADER
        } else {
            FOLLOWER
        };
        let trail = data.frames[..=fi]
            .iter()
            .rev()
            .take_while(|g| f.t - g.t <= sc.trail_s)
            .filter_map(|g| g.robots.iter().find(|q| q.id == row.id).map(|q| (q.x, q.y)));
        chart
            .draw_series(LineSeries::new(trail, color.mix(0.5)))
            .map_err(draw_err)?;
        if row.role == Role::Leader {
            let at = (row.id, f.t, Pose::new(row.x, row.y, row.theta));
            data.rays(at, &sc.world, &sc.sensor, beams);
            let rays = beams.iter().step_by(3).map(|b| {
                let a = row.theta + b.bearing;
                let end = (row.x + b.distance * a.cos(), row.y + b.distance * a.sin());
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
    for (_, t) in data.targets_at(f.t) {
        draw_robot(&mut chart, (t.x, t.y, t.theta), r, TARGET, 1.0, 1)?;
    }
    for row in &f.robots {
        let color = if row.role == Role::Leader {
            LEADER
        } else {
            FOLLOWER
        };
        draw_robot(&mut chart, (row.x, row.y, row.theta), r, color, 1.0, 1)?;
    }
    root.present().map_err(draw_err)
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
    let werr =
        |e: &dyn std::fmt::Display| VizError::Write(path.display().to_string(), e.to_string());
    let file = std::io::BufWriter::new(std::fs::File::create(&path).map_err(|e| werr(&e))?);
    let palette = Palette::new();
    let mut enc =
        gif::Encoder::new(file, w as u16, h as u16, &palette.rgb).map_err(|e| werr(&e))?;
    enc.set_repeat(gif::Repeat::Infinite)
        .map_err(|e| werr(&e))?;
    let scene = Scene {
        data,
        world: world_of(data),
        sensor: sensor_of(data),
        xs,
        ys,
        trail_s: opts.trail_s,
    };
    let frames = pick_frames(data, opts);
    let delay = (100 / opts.fps.max(1)).max(2) as u16;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    let mut beams: Vec<Beam> = Vec::new();
    for (k, &fi) in frames.iter().enumerate() {
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            draw_frame(&root, &scene, fi, &mut beams)?;
        }
        let frame = gif::Frame {
            width: w as u16,
            height: h as u16,
            delay,
            buffer: std::borrow::Cow::Owned(palette.index(&rgb)),
            ..gif::Frame::default()
        };
        enc.write_frame(&frame).map_err(|e| werr(&e))?;
        progress(k + 1, frames.len());
    }
    drop(enc);
    finish(dir, "animation.gif")
}
