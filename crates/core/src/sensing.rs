//! Sensors: what a robot's controller gets instead of the world.
//!
//! - [`RangeSensor`]: rays fanned over a field of view, each returning the
//!   distance to the first surface it meets (and which obstacle), as the
//!   leader's range finder of section 4.2.1.
//! - Proximity: the nearest surface points of obstacles within a radius
//!   (a short-range all-round sensor, used by the safety layer).
//! - Neighbours: positions and velocities of robots within a radius,
//!   found through a uniform grid ([`RobotGrid`]).

use crate::geometry::{Ray, Vec2};
use crate::robot::{Pose, RobotId};
use crate::world::{ObstacleId, World};

/// A fan of `rays` rays over `fov` rad centred on the heading, reaching
/// `max_range` m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeSensor {
    pub rays: usize,
    pub fov: f64,
    pub max_range: f64,
}

impl Default for RangeSensor {
    fn default() -> Self {
        RangeSensor {
            rays: 91,
            fov: std::f64::consts::PI,
            max_range: 5.0,
        }
    }
}

/// One ray's reading: bearing from the heading (rad, left positive), the
/// distance to what it hit (m), and the obstacle, or `None` and
/// `max_range` when it hit nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beam {
    pub bearing: f64,
    pub distance: f64,
    pub obstacle: Option<ObstacleId>,
}

impl RangeSensor {
    /// Bearing of ray `k`, counter-clockwise from the right edge of the
    /// field of view.
    pub fn bearing(&self, k: usize) -> f64 {
        if self.rays <= 1 {
            0.0
        } else {
            -self.fov / 2.0 + self.fov * k as f64 / (self.rays - 1) as f64
        }
    }

    /// Scans `world` from `pose` into `out` (cleared first).
    pub fn scan(&self, world: &World, pose: Pose, out: &mut Vec<Beam>) {
        out.clear();
        for k in 0..self.rays {
            let bearing = self.bearing(k);
            let ray = Ray {
                origin: pose.pos,
                dir: Vec2::from_angle(pose.theta + bearing),
            };
            out.push(match world.cast_ray(&ray, self.max_range) {
                Some(h) => Beam {
                    bearing,
                    distance: h.distance,
                    obstacle: Some(h.obstacle),
                },
                None => Beam {
                    bearing,
                    distance: self.max_range,
                    obstacle: None,
                },
            });
        }
    }
}

/// Another robot as a robot perceives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    pub id: RobotId,
    pub pos: Vec2,
    /// Whether it keeps clear on its own (a lost robot does not).
    pub active: bool,
    /// Its velocity as the sensor estimates it, m/s.
    pub vel: Vec2,
}

/// A uniform grid over robot positions for fixed-radius neighbour queries,
/// rebuilt every step without allocating once warm.
#[derive(Clone, Debug, Default)]
pub struct RobotGrid {
    origin: Vec2,
    cell: f64,
    nx: usize,
    ny: usize,
    starts: Vec<u32>,
    order: Vec<u32>,
    cell_of: Vec<u32>,
    fill: Vec<u32>,
}

impl RobotGrid {
    /// Indexes `positions` in cells of `cell` m (about the query radius).
    pub fn rebuild(&mut self, positions: &[Vec2], cell: f64) {
        let n = positions.len();
        self.cell = cell;
        let (mut lo, mut hi) = (Vec2::new(f64::MAX, f64::MAX), Vec2::new(f64::MIN, f64::MIN));
        for p in positions.iter().filter(|p| p.is_finite()) {
            lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        if lo.x > hi.x {
            lo = Vec2::ZERO;
            hi = Vec2::ZERO;
        }
        self.origin = lo;
        // Cap the cell count near the robot count: memory stays linear.
        let span = (hi - lo) * (1.0 / cell);
        let max_cells = (4 * n).max(16) as f64;
        let scale = ((span.x + 1.0) * (span.y + 1.0) / max_cells)
            .sqrt()
            .max(1.0);
        self.cell = cell * scale;
        self.nx = ((hi.x - lo.x) / self.cell) as usize + 1;
        self.ny = ((hi.y - lo.y) / self.cell) as usize + 1;
        self.starts.clear();
        self.starts.resize(self.nx * self.ny + 1, 0);
        self.cell_of.clear();
        for p in positions {
            let c = self.cell_index(*p);
            self.cell_of.push(c as u32);
            self.starts[c + 1] += 1;
        }
        for c in 0..self.nx * self.ny {
            self.starts[c + 1] += self.starts[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        self.fill.clear();
        self.fill
            .extend_from_slice(&self.starts[..self.nx * self.ny]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.order[self.fill[c as usize] as usize] = i as u32;
            self.fill[c as usize] += 1;
        }
    }

    fn coords(&self, p: Vec2) -> (usize, usize) {
        if !p.is_finite() {
            return (0, 0);
        }
        let cx = ((p.x - self.origin.x) / self.cell).floor().max(0.0) as usize;
        let cy = ((p.y - self.origin.y) / self.cell).floor().max(0.0) as usize;
        (cx.min(self.nx - 1), cy.min(self.ny - 1))
    }

    fn cell_index(&self, p: Vec2) -> usize {
        let (x, y) = self.coords(p);
        y * self.nx + x
    }

    /// Calls `f` with the index of every robot within `radius` m of `p`
    /// (the caller filters out itself), in a fixed order.
    pub fn for_each_near(
        &self,
        positions: &[Vec2],
        p: Vec2,
        radius: f64,
        mut f: impl FnMut(usize),
    ) {
        if self.nx == 0 {
            return;
        }
        let r2 = radius * radius;
        let (x0, y0) = self.coords(p - Vec2::new(radius, radius));
        let (x1, y1) = self.coords(p + Vec2::new(radius, radius));
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let c = cy * self.nx + cx;
                for &k in &self.order[self.starts[c] as usize..self.starts[c + 1] as usize] {
                    if (positions[k as usize] - p).length_squared() <= r2 {
                        f(k as usize);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use crate::world::Obstacle;

    #[test]
    fn scan_sees_a_wall_ahead_at_the_right_distances() {
        let w = World::new(vec![Obstacle::Segment {
            a: Vec2::new(2.0, -10.0),
            b: Vec2::new(2.0, 10.0),
        }]);
        let s = RangeSensor {
            rays: 5,
            fov: std::f64::consts::FRAC_PI_2,
            max_range: 5.0,
        };
        let mut out = Vec::new();
        s.scan(&w, Pose::new(0.0, 0.0, 0.0), &mut out);
        assert_eq!(out.len(), 5);
        for b in &out {
            assert!((b.distance - 2.0 / b.bearing.cos()).abs() < 1e-12);
            assert_eq!(b.obstacle, Some(ObstacleId(0)));
        }
        s.scan(&w, Pose::new(0.0, 0.0, std::f64::consts::PI), &mut out);
        assert!(out
            .iter()
            .all(|b| b.obstacle.is_none() && b.distance == 5.0));
    }

    #[test]
    fn grid_finds_exactly_the_robots_in_range() {
        let mut rng = Rng::new(5);
        let pos: Vec<Vec2> = (0..500)
            .map(|_| Vec2::new(rng.uniform(-50.0, 50.0), rng.uniform(-20.0, 20.0)))
            .collect();
        let mut g = RobotGrid::default();
        g.rebuild(&pos, 3.0);
        for q in pos.iter().take(50) {
            let mut got = Vec::new();
            g.for_each_near(&pos, *q, 4.0, |k| got.push(k));
            got.sort();
            let want: Vec<usize> = (0..pos.len())
                .filter(|&k| pos[k].distance(*q) <= 4.0)
                .collect();
            assert_eq!(got, want);
        }
    }
}
