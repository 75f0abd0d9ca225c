//! The uniform grid over the obstacles' convex pieces: each cell lists the
//! pieces its box meets, a DDA walk visits the cells a ray crosses, and a
//! per-cell lower bound on the clearance ends a query in open space at
//! once.

use super::{ObstacleId, Primitive};
use crate::geometry::{Aabb, Ray, Vec2};

/// Uniform grid over primitive bounding boxes.
#[derive(Clone, Debug, Default)]
pub(super) struct Grid {
    pub(super) origin: Vec2,
    pub(super) cell: f64,
    /// 1 / cell: pieces are filed, and boxes looked up, by
    /// [`Grid::cell_at`], one multiplication an axis.
    pub(super) inv: f64,
    pub(super) nx: usize,
    pub(super) ny: usize,
    /// Start of each cell's run in `items` (`nx·ny + 1` entries).
    pub(super) starts: Vec<u32>,
    pub(super) items: Vec<u32>,
    /// A lower bound, per cell, on the distance from any point of the
    /// cell (or beyond the grid, of its nearest cell) to any piece, m:
    /// where it exceeds a query's radius the query is over at once.
    pub(super) clear: Vec<f64>,
}

impl Grid {
    pub(super) fn build(prims: &[(Primitive, ObstacleId)], cell: f64) -> Grid {
        if prims.is_empty() {
            return Grid::default();
        }
        let bb = Aabb::around(prims.iter().flat_map(|(p, _)| {
            let b = p.aabb();
            [b.min, b.max]
        }));
        // At most a few cells per primitive: memory stays linear in the
        // obstacles however large the field they span.
        let (w, h) = (
            (bb.max.x - bb.min.x).max(0.0),
            (bb.max.y - bb.min.y).max(0.0),
        );
        let most = (16 * prims.len()).clamp(64, 1 << 20) as f64;
        let cell = cell.max((w * h / most).sqrt());
        let nx = ((w / cell).floor() as usize + 1).min(4096);
        let ny = ((h / cell).floor() as usize + 1).min(4096);
        let cell = cell
            .max((bb.max.x - bb.min.x) / nx as f64)
            .max((bb.max.y - bb.min.y) / ny as f64)
            * (1.0 + 1e-9);
        let mut g = Grid {
            origin: bb.min,
            cell,
            inv: 1.0 / cell,
            nx,
            ny,
            starts: vec![0; nx * ny + 1],
            items: Vec::new(),
            clear: Vec::new(),
        };
        let mut cells: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
        for (k, (p, _)) in prims.iter().enumerate() {
            let b = p.aabb();
            let (x0, y0) = g.cell_at(b.min);
            let (x1, y1) = g.cell_at(b.max);
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    cells[cy * nx + cx].push(k as u32);
                }
            }
        }
        for (c, list) in cells.iter().enumerate() {
            g.starts[c] = g.items.len() as u32;
            g.items.extend_from_slice(list);
        }
        g.starts[nx * ny] = g.items.len() as u32;
        g.clear = g.clearances(prims);
        g
    }

    /// [`Grid::clear`]: for each cell, the least distance from its square
    /// to the box of a piece filed within two cells of it; two cells
    /// (what lies farther off) if none. Pieces are filed in every cell
    /// their box meets, so one filed farther off lies beyond the two
    /// rings of cells round it. Shrunk a little for rounding.
    pub(super) fn clearances(&self, prims: &[(Primitive, ObstacleId)]) -> Vec<f64> {
        const RINGS: usize = 2;
        let boxes: Vec<Aabb> = prims.iter().map(|(p, _)| p.aabb()).collect();
        let mut clear = vec![0.0; self.nx * self.ny];
        for cy in 0..self.ny {
            for cx in 0..self.nx {
                let lo = self.origin + Vec2::new(cx as f64, cy as f64) * self.cell;
                let square = Aabb {
                    min: lo,
                    max: lo + Vec2::new(self.cell, self.cell),
                };
                let mut least = RINGS as f64 * self.cell;
                for y in cy.saturating_sub(RINGS)..=(cy + RINGS).min(self.ny - 1) {
                    for x in cx.saturating_sub(RINGS)..=(cx + RINGS).min(self.nx - 1) {
                        let c = y * self.nx + x;
                        for &k in &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
                        {
                            least = least.min(box_gap(&square, &boxes[k as usize]));
                        }
                    }
                }
                clear[cy * self.nx + cx] = (least * (1.0 - 1e-9) - 1e-9 * self.cell).max(0.0);
            }
        }
        clear
    }

    /// The lower bound of [`Grid::clear`] at `p`: no piece lies nearer.
    #[inline(always)]
    pub(super) fn clear_at(&self, p: Vec2) -> f64 {
        if self.nx == 0 {
            return f64::INFINITY;
        }
        if !p.is_finite() {
            return 0.0;
        }
        let (x, y) = self.cell_at(p);
        self.clear[y * self.nx + x]
    }

    /// The cell a piece's box corner or a query box's corner falls in,
    /// by multiplication: it may differ from [`Grid::cell_of`] right at a
    /// cell's edge, but filing and looking up use it alike, and it grows
    /// with `p`, so a box that meets a piece's box shares a cell with it.
    #[inline(always)]
    pub(super) fn cell_at(&self, p: Vec2) -> (usize, usize) {
        let cx = ((p.x - self.origin.x) * self.inv).max(0.0);
        let cy = ((p.y - self.origin.y) * self.inv).max(0.0);
        (
            (cx as usize).min(self.nx - 1),
            (cy as usize).min(self.ny - 1),
        )
    }

    pub(super) fn cell_of(&self, p: Vec2) -> (usize, usize) {
        // Truncation is floor for the non-negative (and `floor` is a
        // library call on the baseline x86-64 target).
        let cx = ((p.x - self.origin.x) / self.cell).max(0.0);
        let cy = ((p.y - self.origin.y) / self.cell).max(0.0);
        (
            (cx as usize).min(self.nx - 1),
            (cy as usize).min(self.ny - 1),
        )
    }

    /// Walks the cells ray `ray` crosses from its origin to `max_t`, in
    /// order (a DDA, Amanatides & Woo), calling `f` with each primitive in
    /// them; `f` returns the nearest hit so far, and the walk stops at the
    /// first cell whose far side lies beyond it: nothing in a later cell
    /// can be nearer. A primitive spanning several cells may be given more
    /// than once.
    pub(super) fn walk(&self, ray: &Ray, max_t: f64, mut f: impl FnMut(u32) -> f64) {
        if self.nx == 0 || max_t.is_nan() || max_t < 0.0 {
            return;
        }
        let (o, d) = (ray.origin, ray.dir);
        let hi = self.origin + Vec2::new(self.nx as f64, self.ny as f64) * self.cell;
        // Clip the ray to the grid's box.
        let (mut t0, mut t1) = (0.0f64, max_t);
        for (oa, da, lo, hi) in [
            (o.x, d.x, self.origin.x, hi.x),
            (o.y, d.y, self.origin.y, hi.y),
        ] {
            if da == 0.0 {
                if oa < lo || oa > hi {
                    return;
                }
            } else {
                let (a, b) = ((lo - oa) / da, (hi - oa) / da);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        if t0.is_nan() || t1.is_nan() || t0 > t1 {
            return;
        }
        let (mut cx, mut cy) = self.cell_of(o + d * t0);
        // Per axis: the step, the t of the next cell boundary, the t per cell.
        let axis = |c: usize, oa: f64, da: f64, lo: f64| -> (isize, f64, f64) {
            if da > 0.0 {
                (
                    1,
                    (lo + (c + 1) as f64 * self.cell - oa) / da,
                    self.cell / da,
                )
            } else if da < 0.0 {
                (-1, (lo + c as f64 * self.cell - oa) / da, -self.cell / da)
            } else {
                (0, f64::INFINITY, f64::INFINITY)
            }
        };
        let (sx, mut tx, dtx) = axis(cx, o.x, d.x, self.origin.x);
        let (sy, mut ty, dty) = axis(cy, o.y, d.y, self.origin.y);
        let mut nearest = f64::INFINITY;
        loop {
            let c = cy * self.nx + cx;
            for &k in &self.items[self.starts[c] as usize..self.starts[c + 1] as usize] {
                nearest = f(k);
            }
            let exit = tx.min(ty);
            if nearest <= exit || exit >= t1 {
                return;
            }
            if tx <= ty {
                let Some(n) = cx.checked_add_signed(sx).filter(|&n| n < self.nx) else {
                    return;
                };
                cx = n;
                tx += dtx;
            } else {
                let Some(n) = cy.checked_add_signed(sy).filter(|&n| n < self.ny) else {
                    return;
                };
                cy = n;
                ty += dty;
            }
        }
    }

    /// Calls `f` with every primitive whose box may meet `bb` (a primitive
    /// spanning several cells may be given more than once).
    pub(super) fn for_each_in(&self, bb: Aabb, mut f: impl FnMut(u32)) {
        if self.nx == 0 {
            return;
        }
        let gmax = self.origin + Vec2::new(self.nx as f64, self.ny as f64) * self.cell;
        if bb.max.x < self.origin.x
            || bb.max.y < self.origin.y
            || bb.min.x > gmax.x
            || bb.min.y > gmax.y
        {
            return;
        }
        let (x0, y0) = self.cell_at(bb.min);
        let (x1, y1) = self.cell_at(bb.max);
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let c = cy * self.nx + cx;
                for &k in &self.items[self.starts[c] as usize..self.starts[c + 1] as usize] {
                    f(k);
                }
            }
        }
    }
}

/// The distance between two boxes (0 if they meet).
fn box_gap(a: &Aabb, b: &Aabb) -> f64 {
    let dx = (a.min.x - b.max.x).max(b.min.x - a.max.x).max(0.0);
    let dy = (a.min.y - b.max.y).max(b.min.y - a.max.y).max(0.0);
    (dx * dx + dy * dy).sqrt()
}
