//! Sensors: what a robot's controller gets instead of the world.
//!
//! - [`RangeSensor`]: rays fanned over a field of view, each returning the
//!   distance to the first surface it meets (and which obstacle), as the
//!   leader's range finder of section 4.2.1.
//! - Proximity: the nearest surface points of obstacles within a radius
//!   (a short-range all-round sensor, used by the safety layer).
//! - Neighbours: positions and velocities of robots within a radius,
//!   found through a uniform grid ([`RobotGrid`]).

#[cfg(feature = "bench")]
mod nearest;

use crate::geometry::Vec2;
use crate::robot::{Pose, RobotId, SquadId};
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
        self.append_scan(world, pose, out);
    }

    /// [`RangeSensor::scan`], appended to `out` after what it holds.
    pub fn append_scan(&self, world: &World, pose: Pose, out: &mut Vec<Beam>) {
        if self.rays == 0 {
            return;
        }
        let theta0 = pose.theta + self.bearing(0);
        let step = if self.rays > 1 {
            self.bearing(1) - self.bearing(0)
        } else {
            0.0
        };
        SCRATCH.with_borrow_mut(|fan| {
            fan.fit(self);
            // Ray k's direction: the first's turned by ray k's bearing
            // from it, each from the sensor's table (one sin_cos a scan).
            let first = Vec2::from_angle(theta0);
            fan.dirs.clear();
            fan.dirs.extend(
                fan.turns.iter().map(|t| {
                    Vec2::new(first.x * t.x - first.y * t.y, first.x * t.y + first.y * t.x)
                }),
            );
            world.cast_fan(
                pose.pos,
                &fan.dirs,
                theta0,
                step,
                self.max_range,
                &mut fan.hits,
            );
            out.extend(
                fan.hits
                    .iter()
                    .zip(&fan.bearings)
                    .map(|(h, &bearing)| match h {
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
                    }),
            );
        });
    }
}

/// What a scan reuses from scan to scan (one a thread): the sensor's
/// bearings and turns from its first ray, worked out once for the sensor
/// last seen, and the rays' directions and hits.
struct Fan {
    /// The sensor the tables are for: rays and field of view (bits).
    key: (usize, u64),
    bearings: Vec<f64>,
    turns: Vec<Vec2>,
    dirs: Vec<Vec2>,
    hits: Vec<Option<crate::world::RayHit>>,
}

impl Fan {
    fn fit(&mut self, sensor: &RangeSensor) {
        let key = (sensor.rays, sensor.fov.to_bits());
        if key == self.key && self.bearings.len() == sensor.rays {
            return;
        }
        self.key = key;
        self.bearings.clear();
        self.bearings
            .extend((0..sensor.rays).map(|k| sensor.bearing(k)));
        let b0 = sensor.bearing(0);
        self.turns.clear();
        self.turns
            .extend(self.bearings.iter().map(|&b| Vec2::from_angle(b - b0)));
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Fan> = const {
        std::cell::RefCell::new(Fan {
            key: (0, 0),
            bearings: Vec::new(),
            turns: Vec::new(),
            dirs: Vec::new(),
            hits: Vec::new(),
        })
    };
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
    /// The squad it flies with (robots tell squad-mates from others).
    pub squad: SquadId,
}

/// A uniform grid over robot positions for fixed-radius neighbour queries,
/// rebuilt every step without allocating once warm.
#[derive(Clone, Debug, Default)]
pub struct RobotGrid {
    origin: Vec2,
    cell: f64,
    /// 1 / cell, for the queries' cell arithmetic (see [`RobotGrid::col`]).
    inv: f64,
    nx: usize,
    ny: usize,
    starts: Vec<u32>,
    order: Vec<u32>,
    cell_of: Vec<u32>,
    /// The positions in `order`: a cell's robots side by side in memory.
    sorted: Vec<Vec2>,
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
        self.inv = 1.0 / self.cell;
        self.nx = ((hi.x - lo.x) / self.cell) as usize + 1;
        self.ny = ((hi.y - lo.y) / self.cell) as usize + 1;
        // A counting sort by cell: counts land two places on, so that
        // after the prefix sum `starts[c + 1]` is where cell c's robots
        // begin, and placing them moves it to where they end, which is
        // where cell c + 1's begin.
        let cells = self.nx * self.ny;
        self.starts.clear();
        self.starts.resize(cells + 2, 0);
        self.cell_of.clear();
        for p in positions {
            let c = self.cell_index(*p);
            self.cell_of.push(c as u32);
            self.starts[c + 2] += 1;
        }
        // The running sum in a register, not read back from memory.
        let mut sum = 0;
        for s in &mut self.starts[2..] {
            sum += *s;
            *s = sum;
        }
        self.order.clear();
        self.order.resize(n, 0);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let at = &mut self.starts[c as usize + 1];
            self.order[*at as usize] = i as u32;
            *at += 1;
        }
        self.starts.truncate(cells + 1);
        self.sorted.clear();
        self.sorted
            .extend(self.order.iter().map(|&i| positions[i as usize]));
    }

    fn coords(&self, p: Vec2) -> (usize, usize) {
        if !p.is_finite() {
            return (0, 0);
        }
        // Truncation is floor for the non-negative (and `floor` is a
        // library call on the baseline x86-64 target).
        (self.col(p.x), self.row_of(p.y))
    }

    /// The column and row of `x` and `y` by multiplication (robots are
    /// placed by it too); a query pads its extents by [`RobotGrid::PAD`]
    /// cells, so that rounding at a cell's edge never misses a robot.
    #[inline(always)]
    fn col(&self, x: f64) -> usize {
        (((x - self.origin.x) * self.inv).max(0.0) as usize).min(self.nx - 1)
    }

    #[inline(always)]
    fn row_of(&self, y: f64) -> usize {
        (((y - self.origin.y) * self.inv).max(0.0) as usize).min(self.ny - 1)
    }

    const PAD: f64 = 1e-9;

    /// Where the robots of cells `xa..=xb` of row `y` lie in `order` and
    /// `sorted`: one run, as a row's cells are side by side.
    #[inline(always)]
    fn run(&self, y: usize, xa: usize, xb: usize) -> std::ops::Range<usize> {
        self.starts[y * self.nx + xa] as usize..self.starts[y * self.nx + xb + 1] as usize
    }

    fn cell_index(&self, p: Vec2) -> usize {
        let (x, y) = self.coords(p);
        y * self.nx + x
    }

    /// Calls `f` with the index and position of every robot within
    /// `radius` m of `p` (the caller filters out itself), in a fixed order.
    pub fn for_each_near(&self, p: Vec2, radius: f64, mut f: impl FnMut(usize, Vec2)) {
        let r2 = radius * radius;
        for run in self.runs_near(p, radius) {
            for (&k, &q) in self.order[run.clone()].iter().zip(&self.sorted[run]) {
                if (q - p).length_squared() <= r2 {
                    f(k as usize, q);
                }
            }
        }
    }

    /// [`RobotGrid::for_each_near`] appended to `out`, skipping robot
    /// `skip`: `make(k, position)` for each robot within `radius` m of
    /// `p`, in the same order. Each candidate is written and kept or not by its
    /// distance without a branch (a neighbour list is a coin toss per
    /// candidate, which a branch predictor loses).
    pub fn gather_near<T: Copy>(
        &self,
        p: Vec2,
        radius: f64,
        skip: usize,
        out: &mut Vec<T>,
        blank: T,
        make: impl Fn(usize, Vec2) -> T,
    ) {
        let r2 = radius * radius;
        for run in self.runs_near(p, radius) {
            let mut n = out.len();
            out.resize(n + run.len(), blank);
            for (&k, &q) in self.order[run.clone()].iter().zip(&self.sorted[run]) {
                out[n] = make(k as usize, q);
                n += usize::from(((q - p).length_squared() <= r2) & (k as usize != skip));
            }
            out.truncate(n);
        }
    }

    /// The robots of the cells the square of half-side `radius` round `p`
    /// meets (padded against rounding): one run of `order` and `sorted` a
    /// row of cells, bottom row first, in the order cell by cell would
    /// give. None for a point that is not finite, or an empty grid.
    #[inline(always)]
    fn runs_near(&self, p: Vec2, radius: f64) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        let r = radius + Self::PAD * self.cell;
        let (rows, x0, x1) = if self.nx == 0 || !p.is_finite() {
            (0..0, 0, 0)
        } else {
            let rows = self.row_of(p.y - r)..self.row_of(p.y + r) + 1;
            (rows, self.col(p.x - r), self.col(p.x + r))
        };
        rows.map(move |cy| self.run(cy, x0, x1))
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
            g.for_each_near(*q, 4.0, |k, at| {
                assert_eq!(at, pos[k]);
                got.push(k)
            });
            // The branchless gather gives the same robots in the same
            // order, less the one skipped.
            let mut gathered = Vec::new();
            let skip = got[got.len() / 2];
            g.gather_near(*q, 4.0, skip, &mut gathered, usize::MAX, |k, at| {
                assert_eq!(at, pos[k]);
                k
            });
            let kept: Vec<usize> = got.iter().copied().filter(|&k| k != skip).collect();
            assert_eq!(gathered, kept);
            got.sort();
            let want: Vec<usize> = (0..pos.len())
                .filter(|&k| pos[k].distance(*q) <= 4.0)
                .collect();
            assert_eq!(got, want);
        }
    }
}
