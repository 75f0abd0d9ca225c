//! The `[swarm]` generator: many squads at once ("1,000 squads of 10,
//! random targets, in a 1 km field of 2,000 obstacles").
//!
//! The field is cut into one cell per squad; each squad starts on a
//! jittered lattice in the middle of its cell (no two robots closer than
//! the lattice allows, so placing 10⁵ robots costs O(n)), and its target
//! drives off from the cell's centre in a random direction. Obstacles are
//! random discs kept off every squad's starting patch. Everything is drawn
//! from the scenario's seed.

use std::f64::consts::PI;

use formica_core::config::{RobotSpec, SquadSpec};
use formica_core::formation::assignment::Assignment;
use formica_core::formation::{Formation, Shape};
use formica_core::geometry::Vec2;
use formica_core::rng::Rng;
use formica_core::robot::Pose;
use formica_core::target::{Path, Target};
use formica_core::world::Obstacle;

use crate::invalid::{ensure, invalid, non_negative, positive, Check};
use crate::schema::Swarm;

const NAMES: [&str; 6] = ["triangle", "line", "wedge", "columns", "ring", "grid"];

fn table(followers: usize, d: f64) -> Vec<Formation> {
    let shapes = [
        Shape::Triangle,
        Shape::Line,
        Shape::Wedge {
            half_angle: 30f64.to_radians(),
        },
        Shape::Columns,
        Shape::Ring,
        Shape::Grid {
            columns: (followers as f64).sqrt().ceil().max(1.0) as usize,
        },
    ];
    NAMES
        .iter()
        .zip(shapes)
        .map(|(n, s)| Formation::build(n, &s, followers, d))
        .collect()
}

/// The squads and obstacles of a swarm.
pub fn generate(
    sw: &Swarm,
    robot: &RobotSpec,
    seed: u64,
) -> Check<(Vec<SquadSpec>, Vec<Obstacle>)> {
    let n_sq = sw.squads as usize;
    let per = sw.robots as usize;
    ensure(n_sq >= 1, "swarm.squads", n_sq, "at least 1 squad")?;
    ensure(per >= 1, "swarm.robots", per, "at least 1 robot per squad")?;
    let all = u64::from(sw.squads) * u64::from(sw.robots);
    ensure(
        all <= crate::limits::ROBOTS,
        "swarm.robots",
        format!("{} squads of {}", sw.squads, sw.robots),
        &format!("at most {} robots in all", crate::limits::ROBOTS),
    )?;
    ensure(
        u64::from(sw.obstacles) <= crate::limits::OBSTACLES,
        "swarm.obstacles",
        sw.obstacles,
        &format!("at most {} obstacles", crate::limits::OBSTACLES),
    )?;
    let (w, h) = (
        positive("swarm.field[0]", sw.field[0])?,
        positive("swarm.field[1]", sw.field[1])?,
    );
    let spacing = positive("swarm.spacing", sw.spacing)?;
    let speed = non_negative("swarm.target_speed", sw.target_speed)?;
    let dist = positive("swarm.target_distance", sw.target_distance)?;
    let (rlo, rhi) = (
        positive("swarm.obstacle_radius[0]", sw.obstacle_radius[0])?,
        positive("swarm.obstacle_radius[1]", sw.obstacle_radius[1])?,
    );
    ensure(
        rhi >= rlo,
        "swarm.obstacle_radius",
        format!("{:?}", sw.obstacle_radius),
        "[least, largest] radius",
    )?;
    let Some(cruise) = NAMES.iter().position(|n| *n == sw.formation) else {
        return invalid(
            "swarm.formation",
            format!("{:?}", sw.formation),
            format!("a built-in formation: {}", NAMES.join(", ")),
        );
    };
    let cols = ((n_sq as f64 * w / h).sqrt().ceil() as usize).max(1);
    let rows = n_sq.div_ceil(cols);
    let (cw, ch) = (w / cols as f64, h / rows as f64);
    // Each squad's lattice: pitch 2r + gap, a square of side `side`.
    let pitch = (2.0 * robot.radius + 0.3).max(0.8);
    let k = (per as f64).sqrt().ceil() as usize;
    let side = k as f64 * pitch;
    ensure(
        side + 2.0 <= cw.min(ch),
        "swarm.field",
        format!("{:?}", sw.field),
        &format!("room for {n_sq} squads of {per} robots: each needs a cell of at least {:.1} m, they get {:.1} m x {:.1} m", side + 2.0, cw, ch),
    )?;
    let mut rng = Rng::stream(seed, 0x5741_524d);
    let mut squads = Vec::with_capacity(n_sq);
    let mut patches = Vec::with_capacity(n_sq);
    for s in 0..n_sq {
        let centre = Vec2::new(
            -w / 2.0 + cw * ((s % cols) as f64 + 0.5),
            -h / 2.0 + ch * ((s / cols) as f64 + 0.5),
        );
        let start: Vec<Pose> = (0..per)
            .map(|i| {
                let jitter = Vec2::new(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)) * pitch;
                let p = centre
                    + Vec2::new(
                        ((i % k) as f64 + 0.5) * pitch - side / 2.0,
                        ((i / k) as f64 + 0.5) * pitch - side / 2.0,
                    )
                    + jitter;
                Pose::new(p.x, p.y, rng.uniform(-PI, PI))
            })
            .collect();
        let dir = rng.uniform(-PI, PI);
        let from = centre + Vec2::from_angle(dir) * (side / 2.0 + 2.0);
        let mut to = from + Vec2::from_angle(dir) * dist;
        to = Vec2::new(to.x.clamp(-w / 2.0, w / 2.0), to.y.clamp(-h / 2.0, h / 2.0));
        let path = if to.distance(from) > 1e-6 {
            Path::Line { from, to }
        } else {
            Path::Fixed {
                point: from,
                heading: dir,
            }
        };
        patches.push((centre, side / 2.0 + 1.5));
        squads.push(SquadSpec {
            name: format!("swarm{s}"),
            start,
            target: Target::new(path, speed, 0.0),
            formations: table(per.saturating_sub(1), spacing),
            cruise,
            crossing: 1,
            passage: vec![1],
            schedule: Vec::new(),
            assignment: Assignment::Greedy,
        });
    }
    let mut obstacles = Vec::with_capacity(sw.obstacles as usize);
    let mut tries = 0usize;
    while obstacles.len() < sw.obstacles as usize && tries < 100 * sw.obstacles as usize + 100 {
        tries += 1;
        let r = rng.uniform(rlo, rhi);
        let c = Vec2::new(
            rng.uniform(-w / 2.0, w / 2.0),
            rng.uniform(-h / 2.0, h / 2.0),
        );
        // The cell a point lies in is the only patch it can touch.
        let col = (((c.x + w / 2.0) / cw) as usize).min(cols - 1);
        let row = (((c.y + h / 2.0) / ch) as usize).min(rows - 1);
        let clear = patches.get(row * cols + col).is_none_or(|&(pc, half)| {
            (c.x - pc.x).abs() > half + r || (c.y - pc.y).abs() > half + r
        });
        if clear {
            obstacles.push(Obstacle::Circle {
                center: c,
                radius: r,
            });
        }
    }
    Ok((squads, obstacles))
}
