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

/// The most candidates [`RobotGrid::nearest`] gathers before it ranks.
const GATHER: usize = 32;

/// The k nearest so far, as the ring search keeps them: `best`, sorted,
/// at most `k` long.
struct Top<'a> {
    best: &'a mut Vec<(f64, u32)>,
    k: usize,
}

impl Top<'_> {
    #[inline(always)]
    fn full(&self) -> bool {
        self.best.len() == self.k
    }

    /// The squared distance beyond which no robot can enter now.
    #[inline(always)]
    fn limit(&self, r2: f64) -> f64 {
        if self.full() {
            self.best[self.k - 1].0
        } else {
            r2
        }
    }

    #[inline(always)]
    fn offer(&mut self, d2: f64, j: u32) {
        offer(self.best, self.k, (d2, j));
    }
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

    /// The columns `xa..=xb` of row `y` that the disk of `reach` m round
    /// `p` touches (padded against rounding), or `None` if it misses the
    /// row.
    #[inline(always)]
    fn row_span(&self, p: Vec2, y: usize, reach: f64) -> Option<(usize, usize)> {
        let c = self.cell;
        let band = self.origin.y + y as f64 * c;
        let dy = (band - p.y).max(p.y - (band + c)).max(0.0);
        if dy > reach {
            return None;
        }
        let half = (reach * reach - dy * dy).max(0.0).sqrt() + Self::PAD * c;
        Some((self.col(p.x - half), self.col(p.x + half)))
    }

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

    /// The `k` robots nearest `p` within `radius` m, other than `skip`,
    /// into `best` as (squared distance, index), nearest first; ties go to
    /// the lower index. First the 3 × 3 block of cells round `p`'s; if the
    /// k-th nearest found lies farther than the block's nearest unseen
    /// edge, then every other cell the disk of that distance touches, row
    /// by row (a row of cells is one run of memory). In a dense crowd a
    /// few dozen candidates, whatever `radius` is. A radius of two cells
    /// or less (a caller that bounds the search by what it knew, as the
    /// crowd does by last step's ten) is walked row by row at once, its
    /// robots gathered and ranked without a branch a candidate. No square
    /// root per candidate, no sort, no allocation beyond `best`'s capacity.
    pub fn nearest(&self, p: Vec2, radius: f64, k: usize, skip: usize, best: &mut Vec<(f64, u32)>) {
        best.clear();
        if k == 0 || self.nx == 0 || !p.is_finite() {
            return;
        }
        if k <= 16 && radius <= 2.0 * self.cell && self.gather_and_rank(p, radius, k, skip, best) {
            return;
        }
        self.search(p, radius, skip, &mut Top { best, k });
    }

    /// [`RobotGrid::nearest`] for a robot that knows `known`: any `k`
    /// distinct robots other than `skip` (last step's k nearest, say),
    /// at `positions`, the positions the grid was built from. They are k
    /// robots, so the k nearest lie no farther than the farthest of them
    /// is now, and the search looks no farther: the same answer, from a
    /// small disk. With fewer than `k` known, a plain search.
    #[allow(clippy::too_many_arguments)]
    pub fn nearest_knowing(
        &self,
        p: Vec2,
        radius: f64,
        k: usize,
        skip: usize,
        known: &[u32],
        positions: &[Vec2],
        best: &mut Vec<(f64, u32)>,
    ) {
        let bound = if known.len() >= k && k > 0 {
            let far = known
                .iter()
                .map(|&j| (positions[j as usize] - p).length_squared())
                .fold(0.0, f64::max);
            // Padded: the square root rounds.
            (far.sqrt() * (1.0 + 1e-12)).min(radius)
        } else {
            radius
        };
        self.nearest(p, bound, k, skip, best);
    }

    /// A small disk (a caller that bounds the search by what it knew last
    /// step, so that few robots lie inside) without a branch a candidate:
    /// every robot within `radius` is gathered into a buffer, then each
    /// takes the place its rank gives it. False, with nothing written, if
    /// more than [`GATHER`] lie in the cells the disk touches.
    fn gather_and_rank(
        &self,
        p: Vec2,
        radius: f64,
        k: usize,
        skip: usize,
        best: &mut Vec<(f64, u32)>,
    ) -> bool {
        let (mut d2s, mut ids) = ([0.0f64; GATHER], [0u32; GATHER]);
        let mut m = 0;
        let r2 = radius * radius;
        let c = self.cell;
        // Padded against rounding in the cell arithmetic.
        let reach = radius * (1.0 + Self::PAD) + Self::PAD * c;
        let (ya, yb) = (self.row_of(p.y - reach), self.row_of(p.y + reach));
        for y in ya..=yb {
            let Some((xa, xb)) = self.row_span(p, y, reach) else {
                continue;
            };
            let run = self.run(y, xa, xb);
            if m + run.len() > GATHER {
                return false;
            }
            for (&j, &q) in self.order[run.clone()].iter().zip(&self.sorted[run]) {
                let d2 = (q - p).length_squared();
                d2s[m] = d2;
                ids[m] = j;
                m += usize::from((d2 <= r2) & (j as usize != skip));
            }
        }
        // A candidate's place is the number before it (distance, then
        // index: a total order, so the places are distinct).
        let (d2s, ids) = (&d2s[..m], &ids[..m]);
        best.clear();
        best.resize(m.min(k), (0.0, 0));
        for a in 0..m {
            let (da, ja) = (d2s[a], ids[a]);
            let mut rank = 0;
            for b in 0..m {
                rank += usize::from((d2s[b] < da) | ((d2s[b] == da) & (ids[b] < ja)));
            }
            if rank < k {
                best[rank] = (da, ja);
            }
        }
        true
    }

    #[inline(always)]
    fn search(&self, p: Vec2, radius: f64, skip: usize, best: &mut Top) {
        let r2 = radius * radius;
        let limit = |best: &Top| best.limit(r2);
        let (cx, cy) = (self.col(p.x), self.row_of(p.y));
        let (nx, ny) = (self.nx, self.ny);
        let c = self.cell;
        if radius <= 2.0 * c {
            // A disk of five rows of cells at most (a caller that bounds the
            // search by what it knew last step): walk it row by row.
            self.rows_outward(p, r2, skip, best, None);
            return;
        }
        // The block of cells x0..=x1, y0..=y1 round p's, grown ring by ring
        // until it holds k robots (a row of the block is one run).
        let mut w = 1;
        let (mut x0, mut x1) = (cx.saturating_sub(1), (cx + 1).min(nx - 1));
        let (mut y0, mut y1) = (cy.saturating_sub(1), (cy + 1).min(ny - 1));
        for y in y0..=y1 {
            self.offer_run(y, x0, x1, p, r2, skip, best);
        }
        let cover = |x0: usize, x1: usize, y0: usize, y1: usize| {
            // How far from p the unseen cells begin (none beyond the
            // grid's edge: every robot lies inside it).
            let lo = self.origin + Vec2::new(x0 as f64, y0 as f64) * c;
            let hi = self.origin + Vec2::new((x1 + 1) as f64, (y1 + 1) as f64) * c;
            // (Less a pad: the robots were placed by division.)
            let side = |edge: bool, d: f64| {
                if edge {
                    f64::INFINITY
                } else {
                    d - Self::PAD * c
                }
            };
            side(x0 == 0, p.x - lo.x)
                .min(side(x1 == nx - 1, hi.x - p.x))
                .min(side(y0 == 0, p.y - lo.y))
                .min(side(y1 == ny - 1, hi.y - p.y))
        };
        while !best.full() {
            // (Strict: a robot exactly on the edge may still tie.)
            let seen = cover(x0, x1, y0, y1);
            if seen > radius {
                return;
            }
            w += 1;
            let (a0, a1) = (cx.saturating_sub(w), (cx + w).min(nx - 1));
            let (b0, b1) = (cy.saturating_sub(w), (cy + w).min(ny - 1));
            for y in b0..=b1 {
                if y < y0 || y > y1 {
                    self.offer_run(y, a0, a1, p, r2, skip, best);
                } else {
                    if a0 < x0 {
                        self.offer_run(y, a0, x0 - 1, p, r2, skip, best);
                    }
                    if a1 > x1 {
                        self.offer_run(y, x1 + 1, a1, p, r2, skip, best);
                    }
                }
            }
            (x0, x1, y0, y1) = (a0, a1, b0, b1);
        }
        let seen = cover(x0, x1, y0, y1);
        if limit(best) < seen * seen {
            return;
        }
        self.rows_outward(p, r2, skip, best, Some((x0, x1, y0, y1)));
    }

    /// The cells (outside `block`, if any) that the disk of the k-th
    /// distance so far touches, rows outward from p's so that the disk
    /// shrinks as nearer robots turn up; padded against rounding in the
    /// cell arithmetic.
    #[inline(always)]
    fn rows_outward(
        &self,
        p: Vec2,
        r2: f64,
        skip: usize,
        best: &mut Top,
        block: Option<(usize, usize, usize, usize)>,
    ) {
        let c = self.cell;
        let cy = self.row_of(p.y);
        let reach = |t: f64| t.sqrt() * (1.0 + Self::PAD) + Self::PAD * c;
        let row = |y: usize, best: &mut Top| -> bool {
            let Some((xa, xb)) = self.row_span(p, y, reach(best.limit(r2))) else {
                return false;
            };
            match block {
                Some((x0, x1, y0, y1)) if (y0..=y1).contains(&y) => {
                    if xa < x0 {
                        self.offer_run(y, xa, (x0 - 1).min(xb), p, r2, skip, best);
                    }
                    if xb > x1 {
                        self.offer_run(y, (x1 + 1).max(xa), xb, p, r2, skip, best);
                    }
                }
                _ => self.offer_run(y, xa, xb, p, r2, skip, best),
            }
            true
        };
        for y in cy..self.ny {
            if !row(y, best) {
                break;
            }
        }
        for y in (0..cy).rev() {
            if !row(y, best) {
                break;
            }
        }
    }

    /// Offers every robot of cells `xa..=xb` in row `y` to `best`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn offer_run(
        &self,
        y: usize,
        xa: usize,
        xb: usize,
        p: Vec2,
        r2: f64,
        skip: usize,
        best: &mut Top,
    ) {
        let run = self.run(y, xa, xb);
        let mut t = best.limit(r2);
        for (&j, &q) in self.order[run.clone()].iter().zip(&self.sorted[run]) {
            let d2 = (q - p).length_squared();
            if d2 <= t && j as usize != skip {
                best.offer(d2, j);
                t = best.limit(r2);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// The k nearest by looking at every robot and sorting.
    fn brute_nearest(pts: &[Vec2], p: Vec2, radius: f64, k: usize, skip: usize) -> Vec<(f64, u32)> {
        let mut all: Vec<(f64, u32)> = (0..pts.len())
            .filter(|&j| j != skip)
            .map(|j| ((pts[j] - p).length_squared(), j as u32))
            .filter(|&(d2, _)| d2 <= radius * radius)
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(k);
        all
    }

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
                assert_eq!(
                    best,
                    brute_nearest(&pts, pts[i], 6.0, k, i),
                    "robot {i}, k {k}"
                );
            }
        }
    }
    #[test]
    fn nearest_k_on_a_lattice_breaks_ties_by_index_and_sees_from_outside() {
        // A square lattice (many equal distances) and query points off the
        // lattice, inside and outside the grid, skipping nobody.
        let pts: Vec<Vec2> = (0..900)
            .map(|i| Vec2::new(4.0 * (i % 30) as f64, 3.0 * (i / 30) as f64))
            .collect();
        let mut grid = RobotGrid::default();
        let mut best = Vec::new();
        let mut g = Rng::new(4);
        for cell in [1.0, 3.75, 15.0] {
            grid.rebuild(&pts, cell);
            for q in 0..300 {
                let p = if q % 3 == 0 {
                    pts[q]
                } else {
                    Vec2::new(g.uniform(-30.0, 150.0), g.uniform(-30.0, 120.0))
                };
                for (k, radius) in [(10, 15.0), (1, 40.0), (25, 9.0)] {
                    grid.nearest(p, radius, k, usize::MAX, &mut best);
                    let want = brute_nearest(&pts, p, radius, k, usize::MAX);
                    assert_eq!(best, want, "cell {cell}, query {p:?}, k {k}");
                }
            }
        }
    }

    #[test]
    fn knowing_last_steps_nearest_gives_the_same_answer() {
        // A crowd that moves a little each step: the search bounded by
        // last step's ten finds what the unbounded one finds.
        let mut g = Rng::new(21);
        let mut pts: Vec<Vec2> = (0..1500)
            .map(|i| Vec2::new(3.2 * (i % 50) as f64, 3.2 * (i / 50) as f64))
            .collect();
        let mut known: Vec<Vec<u32>> = vec![Vec::new(); pts.len()];
        let mut grid = RobotGrid::default();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for _ in 0..20 {
            for p in pts.iter_mut() {
                *p += Vec2::new(g.uniform(-0.5, 0.5), g.uniform(-0.5, 0.5));
            }
            grid.rebuild(&pts, 3.75);
            for i in 0..pts.len() {
                grid.nearest(pts[i], 15.0, 10, i, &mut a);
                grid.nearest_knowing(pts[i], 15.0, 10, i, &known[i], &pts, &mut b);
                assert_eq!(a, b, "robot {i}");
                known[i] = b.iter().map(|&(_, j)| j).collect();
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
