//! The k nearest robots, as the crowd benchmark's planners (RVO2's ten
//! nearest) ask for them: a search of the neighbour grid outward from a
//! point, without a sort or a square root per candidate. The simulation's
//! robots sense by a fixed radius instead; this is a benchmark's tool
//! (feature `bench`).

use super::RobotGrid;
use crate::geometry::Vec2;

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
}
