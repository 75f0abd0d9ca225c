//! The map a leader plans on: the clearance (distance to the nearest
//! obstacle surface) on a grid of square cells over the region that
//! matters, from the world's obstacles (`map = "known"`).
//!
//! A cell holds the clearance at its centre, capped at `cap` m (the most
//! any formation needs): beyond the cap the place is simply open. Inside
//! an obstacle the clearance is 0. The map covers the obstacles with room
//! round them; beyond its edge the ground is open.
//!
//! The world's map is drawn lazily, in tiles of [`TILE`] x [`TILE`]
//! cells, each the first time a search or a look-up reaches it, and a
//! tile farther than the cap from every obstacle is not stored at all:
//! a map of a square kilometre costs what its obstacles' surroundings
//! cost, where the routes go. A tile's cells are the world's clearance,
//! whoever draws them first, so the map is the same whatever the order.

use std::sync::{Arc, OnceLock};

use crate::geometry::{Aabb, Vec2};
use crate::world::World;

/// Side of a lazily drawn tile, cells.
pub const TILE: usize = 32;

/// How the cells are held.
#[derive(Clone)]
enum Cells {
    /// Every cell, row by row.
    Dense(Vec<f32>),
    /// Tiles drawn from `world` when first looked at, row of tiles by
    /// row, `tx` tiles a row; `None` where a tile is open throughout.
    Lazy {
        world: Arc<World>,
        tx: usize,
        tiles: Vec<OnceLock<Option<Box<[f32]>>>>,
    },
}

/// Clearance on a grid of cells.
#[derive(Clone)]
pub struct ClearanceMap {
    /// The lower-left corner of cell (0, 0), m.
    pub origin: Vec2,
    /// Side of a cell, m.
    pub cell: f64,
    pub nx: usize,
    pub ny: usize,
    /// The largest clearance kept, m.
    pub cap: f64,
    /// Clearance at each cell's centre (m, 0 inside).
    clear: Cells,
    /// How many times [`ClearanceMap::lower_round`] has lowered a cell:
    /// whoever took the map in knows when to take it again.
    pub version: u64,
}

impl std::fmt::Debug for ClearanceMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClearanceMap")
            .field("origin", &self.origin)
            .field("cell", &self.cell)
            .field("nx", &self.nx)
            .field("ny", &self.ny)
            .field("cap", &self.cap)
            .finish_non_exhaustive()
    }
}

/// The most cells a map drawn at once holds (2048 × 2048, 16 MB of f32):
/// a larger region is mapped coarser.
pub const MAX_CELLS: usize = 1 << 22;

/// The most cells a lazily drawn map spans (2^31: a cell's index fits in
/// 32 bits); a larger region is mapped coarser.
pub const MAX_LAZY_CELLS: usize = 1 << 31;

/// The finest cell a map is drawn in, m.
pub const FINEST_CELL_M: f64 = 0.1;
/// The coarsest cell the world's map ([`ClearanceMap::lazy`]) is drawn
/// in, m, however large the world: a passage a robot just fits keeps
/// its place on the map.
pub const COARSEST_KNOWN_CELL_M: f64 = 0.2;
/// About how many cells [`ClearanceMap::of`] draws a region in: coarser
/// cells for a larger region, so that a route is planned within a few
/// milliseconds (0.2 m cells for 100 m x 100 m).
pub const TARGET_CELLS: f64 = 250_000.0;

impl ClearanceMap {
    /// The map of `world` over `region`, in the finest cells that keep it
    /// to about [`TARGET_CELLS`] (never finer than [`FINEST_CELL_M`]),
    /// drawn at once.
    pub fn of(world: &World, region: Aabb, cap: f64) -> ClearanceMap {
        ClearanceMap::build(world, region, cell_for(region), cap)
    }

    /// The map of `world` over `region` in the cells [`ClearanceMap::of`]
    /// would draw it in, but never coarser than
    /// [`COARSEST_KNOWN_CELL_M`], drawn tile by tile as it is looked at.
    pub fn lazy(world: Arc<World>, region: Aabb, cap: f64) -> ClearanceMap {
        let cell = cell_for(region).min(COARSEST_KNOWN_CELL_M);
        let (origin, cell, nx, ny) = grid(region, cell, MAX_LAZY_CELLS);
        let tx = nx.div_ceil(TILE);
        let tiles = (0..tx * ny.div_ceil(TILE))
            .map(|_| OnceLock::new())
            .collect();
        ClearanceMap {
            origin,
            cell,
            nx,
            ny,
            cap,
            clear: Cells::Lazy { world, tx, tiles },
            version: 0,
        }
    }

    /// A map over `region` with nothing on it (open everywhere), in the
    /// cells [`ClearanceMap::of`] would draw it in: for a leader to draw
    /// what it sees ([`super::SensedMap`]).
    pub fn open(region: Aabb, cap: f64) -> ClearanceMap {
        let (origin, cell, nx, ny) = grid(region, cell_for(region), MAX_CELLS);
        ClearanceMap {
            origin,
            cell,
            nx,
            ny,
            cap,
            clear: Cells::Dense(vec![cap as f32; nx * ny]),
            version: 0,
        }
    }

    /// A surface point at `p` taken into the clearance of every cell
    /// within the cap of it: the least clearance it set in a cell it
    /// lowered, if it lowered any (m). Only a map held whole (drawn at
    /// once or [`ClearanceMap::open`]) is drawn on; the world's lazy map
    /// is left as the world makes it.
    pub fn lower_round(&mut self, p: Vec2) -> Option<f64> {
        let r = self.cap;
        let lo = (p - self.origin - Vec2::new(r, r)) * (1.0 / self.cell);
        let hi = (p - self.origin + Vec2::new(r, r)) * (1.0 / self.cell);
        let clamp = |x: f64, n: usize| (x.floor().max(0.0) as usize).min(n);
        let (i0, i1) = (clamp(lo.x, self.nx), clamp(hi.x + 1.0, self.nx));
        let (j0, j1) = (clamp(lo.y, self.ny), clamp(hi.y + 1.0, self.ny));
        let (origin, cell, nx) = (self.origin, self.cell, self.nx);
        let Cells::Dense(clear) = &mut self.clear else {
            return None;
        };
        let mut least: Option<f64> = None;
        for j in j0..j1 {
            for i in i0..i1 {
                let d = center(origin, cell, i, j).distance(p).min(r) as f32;
                let c = &mut clear[j * nx + i];
                if d < *c {
                    *c = d;
                    least = Some(least.map_or(f64::from(d), |l| l.min(f64::from(d))));
                }
            }
        }
        self.version += u64::from(least.is_some());
        least
    }

    /// The map of `world` over `region`, in cells of `cell` m (coarser if
    /// the region would need more than [`MAX_CELLS`]), clearance capped
    /// at `cap` m, drawn at once.
    pub fn build(world: &World, region: Aabb, cell: f64, cap: f64) -> ClearanceMap {
        let (origin, cell, nx, ny) = grid(region, cell, MAX_CELLS);
        let mut clear = vec![0.0; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let c = world.clearance_within(center(origin, cell, i, j), cap);
                clear[j * nx + i] = c.clamp(0.0, cap) as f32;
            }
        }
        ClearanceMap {
            origin,
            cell,
            nx,
            ny,
            cap,
            clear: Cells::Dense(clear),
            version: 0,
        }
    }

    /// The centre of cell (i, j).
    pub fn center(&self, i: usize, j: usize) -> Vec2 {
        center(self.origin, self.cell, i, j)
    }

    /// The cell holding `p`, if it lies on the map.
    pub fn cell_of(&self, p: Vec2) -> Option<(usize, usize)> {
        let q = (p - self.origin) * (1.0 / self.cell);
        let ok = q.x >= 0.0 && q.y >= 0.0 && q.x < self.nx as f64 && q.y < self.ny as f64;
        ok.then_some((q.x as usize, q.y as usize))
    }

    /// The clearance of cell (i, j), m.
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> f64 {
        match &self.clear {
            Cells::Dense(clear) => f64::from(clear[j * self.nx + i]),
            Cells::Lazy { world, tx, tiles } => {
                let (ti, tj) = (i / TILE, j / TILE);
                let tile = tiles[tj * tx + ti].get_or_init(|| self.draw_tile(world, ti, tj));
                tile.as_ref()
                    .map_or(self.cap, |t| f64::from(t[(j % TILE) * TILE + i % TILE]))
            }
        }
    }

    /// Tile (ti, tj) of the world's map: `None` if every cell of it is
    /// farther than the cap from every obstacle.
    #[cold]
    fn draw_tile(&self, world: &World, ti: usize, tj: usize) -> Option<Box<[f32]>> {
        let side = TILE as f64 * self.cell;
        let mid = self.origin + Vec2::new((ti as f64 + 0.5) * side, (tj as f64 + 0.5) * side);
        let reach = self.cap + side * std::f64::consts::FRAC_1_SQRT_2;
        if world.clearance_within(mid, reach) > reach {
            return None;
        }
        let mut t = vec![self.cap as f32; TILE * TILE];
        for dj in 0..TILE.min(self.ny - tj * TILE) {
            for di in 0..TILE.min(self.nx - ti * TILE) {
                let p = self.center(ti * TILE + di, tj * TILE + dj);
                let c = world.clearance_within(p, self.cap);
                t[dj * TILE + di] = c.clamp(0.0, self.cap) as f32;
            }
        }
        Some(t.into_boxed_slice())
    }

    /// The clearance at `p` (its cell's); off the map, which covers
    /// every obstacle, the cap: open ground.
    pub fn clearance(&self, p: Vec2) -> f64 {
        self.cell_of(p).map_or(self.cap, |(i, j)| self.at(i, j))
    }

    /// The clearance at `p` itself, m, and how much it may overstate the
    /// truth: exact on a map drawn from the world as it is looked at; a
    /// cell's (the clearance at its centre, within half its diagonal) on
    /// one held whole.
    pub fn clearance_at(&self, p: Vec2) -> (f64, f64) {
        match &self.clear {
            Cells::Lazy { world, .. } => (
                world.clearance_within(p, self.cap).clamp(0.0, self.cap),
                0.0,
            ),
            Cells::Dense(_) => (
                self.clearance(p),
                self.cell * std::f64::consts::FRAC_1_SQRT_2,
            ),
        }
    }

    /// The width of the way at `p` across travel along `dir` (a unit
    /// vector), m: twice the most clearance (less what it may overstate)
    /// along the cut through `p` square to `dir`, walked out a cell at a
    /// time to within a cell of a surface on either side (so never
    /// across one: clearance falls by no more than the distance walked).
    /// Never wider than the way is there: a point of clearance c has both
    /// walls at least c from it along the cut. Unbounded where either
    /// side opens to the cap.
    pub fn width_across(&self, p: Vec2, dir: Vec2) -> f64 {
        let across = Vec2::new(-dir.y, dir.x);
        let (mut most, slack) = self.clearance_at(p);
        for side in [1.0, -1.0] {
            let mut s = self.cell;
            loop {
                let (c, _) = self.clearance_at(p + across * (side * s));
                if c >= self.cap {
                    return f64::INFINITY;
                }
                most = most.max(c);
                if c <= slack + self.cell {
                    break;
                }
                s += self.cell;
            }
        }
        2.0 * (most - slack).max(0.0)
    }

    /// The least clearance along the segment from `a` to `b`, sampled
    /// every half cell, m.
    pub fn least_along(&self, a: Vec2, b: Vec2) -> f64 {
        let n = (a.distance(b) / (0.5 * self.cell)).ceil().max(1.0) as usize;
        (0..=n)
            .map(|k| self.clearance(a + (b - a) * (k as f64 / n as f64)))
            .fold(f64::INFINITY, f64::min)
    }
}

/// The centre of cell (i, j) of a grid from `origin` in cells of `cell` m.
fn center(origin: Vec2, cell: f64, i: usize, j: usize) -> Vec2 {
    origin + Vec2::new((i as f64 + 0.5) * cell, (j as f64 + 0.5) * cell)
}

/// The cell, m, that draws `region` in about [`TARGET_CELLS`] cells,
/// never finer than [`FINEST_CELL_M`].
fn cell_for(region: Aabb) -> f64 {
    let size = region.max - region.min;
    (size.x * size.y / TARGET_CELLS).sqrt().max(FINEST_CELL_M)
}

/// The grid over `region` in cells of `cell` m, coarser if it would need
/// more than `most` cells: its origin, cell and size in cells.
fn grid(region: Aabb, cell: f64, most: usize) -> (Vec2, f64, usize, usize) {
    let size = region.max - region.min;
    let need = (size.x / cell).ceil().max(1.0) * (size.y / cell).ceil().max(1.0);
    let cell = if need > most as f64 {
        cell * (need / most as f64).sqrt() * 1.001
    } else {
        cell
    };
    let nx = ((size.x / cell).ceil() as usize).max(1);
    let ny = ((size.y / cell).ceil() as usize).max(1);
    (region.min, cell, nx, ny)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Obstacle;

    #[test]
    fn the_width_across_a_gap_is_never_more_than_it_is_and_near_it_on_its_axis() {
        // Two discs 1.025 m apart along a line 35 degrees off the x axis
        // (the oblique gap of `scenarios/oblique-gap.toml`).
        let (a, b) = (Vec2::new(4.7675, 0.8768), Vec2::new(7.2325, -0.8768));
        let disc = |center| Obstacle::Circle {
            center,
            radius: 1.0,
        };
        let world = Arc::new(World::new(vec![disc(a), disc(b)]));
        let true_width = a.distance(b) - 2.0;
        let region = Aabb::around([Vec2::new(-2.0, -6.0), Vec2::new(14.0, 6.0)]);
        let known = ClearanceMap::lazy(world.clone(), region, 3.0);
        let drawn = ClearanceMap::build(&world, region, 0.1, 3.0);
        let mid = (a + b) * 0.5;
        let axis = (b - a)
            .normalized_or_zero()
            .rotated(std::f64::consts::FRAC_PI_2);
        for map in [&known, &drawn] {
            // On the gap's axis, at its narrowest: within two cells.
            let w = map.width_across(mid, axis);
            assert!(w <= true_width && w > true_width - 2.0 * map.cell, "{w}");
            // Across any way through the gap, anywhere near it: never more
            // than from wall to wall along the cut.
            for k in 0..24 {
                let dir = axis.rotated((k as f64 - 12.0) * 5f64.to_radians());
                for s in [-1.0, -0.5, 0.0, 0.5, 1.0] {
                    let p = mid + axis * s;
                    let w = map.width_across(p, dir);
                    let across = Vec2::new(-dir.y, dir.x);
                    let wall = |d: Vec2| {
                        let ray = crate::geometry::Ray { origin: p, dir: d };
                        [a, b]
                            .iter()
                            .filter_map(|&c| crate::geometry::ray_circle(&ray, c, 1.0))
                            .fold(f64::INFINITY, f64::min)
                    };
                    let walls = wall(across) + wall(-across);
                    assert!(w <= walls + 1e-9, "{k} {s}: {w} > {walls}");
                }
            }
        }
        // The map drawn from the world is exact; the one held whole is
        // read at its cells' centres.
        assert_eq!(known.clearance_at(mid).1, 0.0);
        assert!(drawn.clearance_at(mid).1 > 0.0);
        // A cut that opens to the cap on one side is unbounded.
        assert_eq!(
            known.width_across(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)),
            f64::INFINITY
        );
    }

    #[test]
    fn a_cells_clearance_is_the_distance_to_the_nearest_surface() {
        let world = World::new(vec![Obstacle::Circle {
            center: Vec2::new(5.0, 5.0),
            radius: 1.0,
        }]);
        let region = Aabb::around([Vec2::ZERO, Vec2::new(10.0, 10.0)]);
        let map = ClearanceMap::build(&world, region, 0.25, 3.0);
        assert_eq!((map.nx, map.ny), (40, 40));
        for (p, want) in [
            (Vec2::new(5.125, 7.125), 1.125),
            (Vec2::new(5.125, 5.125), 0.0),
        ] {
            let (i, j) = map.cell_of(p).unwrap();
            let exact = (map.center(i, j).distance(Vec2::new(5.0, 5.0)) - 1.0).clamp(0.0, 3.0);
            assert!((map.at(i, j) - exact).abs() < 1e-6, "{p:?}");
            assert!(
                (map.clearance(p) - want).abs() < 0.02,
                "{p:?}: {}",
                map.clearance(p)
            );
        }
        // Far from the disc, the cap.
        assert_eq!(map.clearance(Vec2::new(0.1, 0.1)), 3.0);
        assert_eq!(
            map.clearance(Vec2::new(-1.0, 0.0)),
            3.0,
            "off the map: open"
        );
        assert!(map.least_along(Vec2::new(1.0, 5.0), Vec2::new(9.0, 5.0)) == 0.0);
    }

    #[test]
    fn a_region_too_big_for_the_cell_is_mapped_coarser() {
        let world = World::new(Vec::new());
        let region = Aabb::around([Vec2::ZERO, Vec2::new(1e3, 1e3)]);
        let map = ClearanceMap::build(&world, region, 0.1, 1.0);
        assert!(map.nx * map.ny <= MAX_CELLS);
        assert!(map.cell * map.nx as f64 >= 1e3 && map.cell * map.ny as f64 >= 1e3);
        let big = Aabb::around([Vec2::ZERO, Vec2::new(100.0, 100.0)]);
        assert!((ClearanceMap::of(&world, big, 1.0).cell - 0.2).abs() < 1e-12);
        let small = Aabb::around([Vec2::ZERO, Vec2::new(30.0, 15.0)]);
        assert_eq!(ClearanceMap::of(&world, small, 1.0).cell, FINEST_CELL_M);
    }

    #[test]
    fn the_lazy_map_holds_what_the_map_drawn_at_once_holds() {
        let world = Arc::new(World::new(vec![
            Obstacle::Circle {
                center: Vec2::new(5.0, 5.0),
                radius: 1.0,
            },
            Obstacle::Polygon {
                points: vec![
                    Vec2::new(20.0, 2.0),
                    Vec2::new(24.0, 2.0),
                    Vec2::new(22.0, 9.0),
                ],
            },
        ]));
        // 60 m x 12 m: tiles far from both obstacles stay open.
        let region = Aabb::around([Vec2::new(-1.0, -1.0), Vec2::new(59.0, 11.0)]);
        let lazy = ClearanceMap::lazy(world.clone(), region, 2.5);
        let dense = ClearanceMap::build(&world, region, lazy.cell, 2.5);
        assert_eq!(
            (lazy.nx, lazy.ny, lazy.cell),
            (dense.nx, dense.ny, dense.cell)
        );
        for j in 0..dense.ny {
            for i in 0..dense.nx {
                assert_eq!(lazy.at(i, j), dense.at(i, j), "cell ({i}, {j})");
            }
        }
        let Cells::Lazy { tiles, .. } = &lazy.clear else {
            panic!("lazy")
        };
        let stored = tiles
            .iter()
            .filter(|t| matches!(t.get(), Some(Some(_))))
            .count();
        assert!(
            stored > 0 && stored < tiles.len() / 2,
            "{stored} of {}",
            tiles.len()
        );
        // A kilometre square: the cell stays fine, nothing drawn yet.
        let big = Aabb::around([Vec2::ZERO, Vec2::new(1e3, 1e3)]);
        let km = ClearanceMap::lazy(world, big, 2.5);
        assert_eq!(km.cell, COARSEST_KNOWN_CELL_M);
        let near = km.center(25, 35);
        let exact = near.distance(Vec2::new(5.0, 5.0)) - 1.0;
        assert!((km.clearance(near) - exact).abs() < 1e-6);
        assert_eq!(km.clearance(Vec2::new(900.0, 900.0)), 2.5);
    }
}
