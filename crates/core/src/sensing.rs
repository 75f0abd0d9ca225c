//! Sensors: what a robot's controller gets instead of the world.
//!
//! - [`RangeSensor`]: rays fanned over a field of view, each returning the
//!   distance to the first surface it meets (and which obstacle), as the
//!   leader's range finder of section 4.2.1.
//! - Proximity: the nearest surface points of obstacles within a radius
//!   (a short-range all-round sensor, used by the safety layer).
//! - Neighbours: positions and velocities of robots within a radius,
//!   found through a uniform grid ([`RobotGrid`]).

use crate::geometry::Vec2;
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
        if self.rays == 0 {
            return;
        }
        // The rays' directions by rotation from the first: two sin_cos a
        // scan instead of one a ray.
        let theta0 = pose.theta + self.bearing(0);
        let step = if self.rays > 1 {
            self.bearing(1) - self.bearing(0)
        } else {
            0.0
        };
        let turn = Vec2::from_angle(step);
        SCRATCH.with_borrow_mut(|(dirs, hits)| {
            dirs.clear();
            let mut dir = Vec2::from_angle(theta0);
            for _ in 0..self.rays {
                dirs.push(dir);
                dir = Vec2::new(
                    dir.x * turn.x - dir.y * turn.y,
                    dir.x * turn.y + dir.y * turn.x,
                );
            }
            world.cast_fan(pose.pos, dirs, theta0, step, self.max_range, hits);
            out.extend(hits.iter().enumerate().map(|(k, h)| {
                let bearing = self.bearing(k);
                match h {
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
                }
            }));
        });
    }
}

thread_local! {
    /// A scan's ray directions and hits, reused from scan to scan.
    static SCRATCH: std::cell::RefCell<(Vec<Vec2>, Vec<Option<crate::world::RayHit>>)> =
        const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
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
    /// The positions in `order`: a cell's robots side by side in memory.
    sorted: Vec<Vec2>,
}

/// Puts `e` into `best` (sorted by distance, then index, at most `k`
/// long) if it is among the `k` nearest so far.
#[inline(always)]
fn offer(best: &mut Vec<(f64, u32)>, k: usize, e: (f64, u32)) {
    let before = |a: (f64, u32), b: (f64, u32)| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
    let full = best.len() == k;
    if full && !before(e, best[k - 1]) {
        return;
    }
    if !full {
        best.push(e);
    }
    let mut at = best.len() - 1;
    while at > 0 && before(e, best[at - 1]) {
        best[at] = best[at - 1];
        at -= 1;
    }
    best[at] = e;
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
        let cx = ((p.x - self.origin.x) / self.cell).max(0.0) as usize;
        let cy = ((p.y - self.origin.y) / self.cell).max(0.0) as usize;
        (cx.min(self.nx - 1), cy.min(self.ny - 1))
    }

    fn cell_index(&self, p: Vec2) -> usize {
        let (x, y) = self.coords(p);
        y * self.nx + x
    }

    /// Calls `f` with the index of every robot within `radius` m of `p`
    /// (the caller filters out itself), in a fixed order.
    pub fn for_each_near(&self, p: Vec2, radius: f64, mut f: impl FnMut(usize)) {
        if self.nx == 0 {
            return;
        }
        let r2 = radius * radius;
        let (x0, y0) = self.coords(p - Vec2::new(radius, radius));
        let (x1, y1) = self.coords(p + Vec2::new(radius, radius));
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let c = cy * self.nx + cx;
                let cell = self.starts[c] as usize..self.starts[c + 1] as usize;
                for (&k, &q) in self.order[cell.clone()].iter().zip(&self.sorted[cell]) {
                    if (q - p).length_squared() <= r2 {
                        f(k as usize);
                    }
                }
            }
        }
    }

    /// The `k` robots nearest `p` within `radius` m, other than `skip`,
    /// into `best` as (squared distance, index), nearest first; ties go to
    /// the lower index. Cells are searched in rings outward from `p`'s,
    /// and the search stops once the ring searched covers the k-th
    /// nearest: in a dense crowd a few cells, whatever `radius` is. No
    /// square root, no sort, no allocation beyond `best`'s capacity.
    pub fn nearest(&self, p: Vec2, radius: f64, k: usize, skip: usize, best: &mut Vec<(f64, u32)>) {
        best.clear();
        if k == 0 || self.nx == 0 || !p.is_finite() {
            return;
        }
        let r2 = radius * radius;
        let (cx, cy) = self.coords(p);
        let (cx, cy) = (cx as i64, cy as i64);
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let mut ring: i64 = 0;
        loop {
            let (y0, y1) = ((cy - ring).max(0), (cy + ring).min(ny - 1));
            let mut visit = |x: i64, y: i64| {
                let c = (y * nx + x) as usize;
                let cell = self.starts[c] as usize..self.starts[c + 1] as usize;
                for (&j, &q) in self.order[cell.clone()].iter().zip(&self.sorted[cell]) {
                    let d2 = (q - p).length_squared();
                    if d2 <= r2 && j as usize != skip {
                        offer(best, k, (d2, j));
                    }
                }
            };
            for y in y0..=y1 {
                if y == cy - ring || y == cy + ring {
                    for x in (cx - ring).max(0)..=(cx + ring).min(nx - 1) {
                        visit(x, y);
                    }
                } else {
                    // Inside rows: only the ring's two side cells.
                    if cx - ring >= 0 {
                        visit(cx - ring, y);
                    }
                    if cx + ring < nx {
                        visit(cx + ring, y);
                    }
                }
            }
            // Everything within `cover` of p has been seen.
            let lo = self.origin + Vec2::new((cx - ring) as f64, (cy - ring) as f64) * self.cell;
            let hi = lo + Vec2::new((2 * ring + 1) as f64, (2 * ring + 1) as f64) * self.cell;
            let cover = (p.x - lo.x).min(hi.x - p.x).min(p.y - lo.y).min(hi.y - p.y);
            let whole =
                cx - ring <= 0 && cy - ring <= 0 && cx + ring >= nx - 1 && cy + ring >= ny - 1;
            let settled = best.len() == k && best[k - 1].0 <= cover * cover;
            if whole || settled || cover >= radius {
                return;
            }
            ring += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn nearest_k_is_the_sorted_prefix_of_all_within_range() {
        let mut g = Rng::new(11);
        let pts: Vec<Vec2> = (0..2000)
            .map(|_| Vec2::new(g.uniform(-50.0, 50.0), g.uniform(-50.0, 50.0)))
            .collect();
        let mut grid = RobotGrid::default();
        let mut best = Vec::new();
        // Cells smaller, equal to and larger than the radius: the ring
        // search must stop neither early nor late.
        for (cell, i) in [1.5, 6.0, 20.0]
            .into_iter()
            .flat_map(|c| (0..pts.len()).step_by(37).map(move |i| (c, i)))
        {
            grid.rebuild(&pts, cell);
            for k in [0, 1, 3, 10, 500] {
                grid.nearest(pts[i], 6.0, k, i, &mut best);
                let mut all: Vec<(f64, u32)> = (0..pts.len())
                    .filter(|&j| j != i && pts[j].distance(pts[i]) <= 6.0)
                    .map(|j| ((pts[j] - pts[i]).length_squared(), j as u32))
                    .collect();
                all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                all.truncate(k);
                assert_eq!(best, all, "robot {i}, k {k}");
            }
        }
    }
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
            g.for_each_near(*q, 4.0, |k| got.push(k));
            got.sort();
            let want: Vec<usize> = (0..pos.len())
                .filter(|&k| pos[k].distance(*q) <= 4.0)
                .collect();
            assert_eq!(got, want);
        }
    }
}
