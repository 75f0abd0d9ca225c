//! A route to the target on the clearance map: A* over the map's cells
//! (8-connected), a cell passable when one robot fits with its margins,
//! the cost of a stretch its length grown where the clearance is short
//! of what the travel formation wants, so that the route keeps to open
//! ground and enters a narrow place only to get through it. The route
//! knows its clearance at every point: where it is short of the travel
//! formation's, it is a passage ([`Route::passages`]).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::map::ClearanceMap;
use crate::geometry::Vec2;

/// What a route is planned for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RouteParams {
    /// The least clearance a robot's centre needs: its radius and margin, m.
    pub min_clearance_m: f64,
    /// The clearance the travel formation wants (its half-width, a robot
    /// radius and margin), m: narrower ground costs more.
    pub want_clearance_m: f64,
    /// How much more a metre costs where the clearance is nil (beside
    /// the least a robot needs) than in the open.
    pub narrow_weight: f64,
    /// The weight of the search's heuristic (weighted A*, 1 or more): a
    /// route costs at most this many times the cheapest, for a search
    /// that looks at far fewer cells. 1 gives the cheapest.
    pub greed: f64,
}

impl RouteParams {
    /// The defaults for robots of clearance need `min` and a travel
    /// formation that wants `want` (m): narrow ground costs up to three
    /// times the open, and a route at most 1.5 times the cheapest.
    pub fn new(min: f64, want: f64) -> RouteParams {
        RouteParams {
            min_clearance_m: min,
            want_clearance_m: want.max(min),
            narrow_weight: 2.0,
            greed: 1.5,
        }
    }
}

/// A place the route must not pass: a passage found too narrow on the
/// spot (a gap the crossing rule refused), the disc of `radius` m round
/// `center`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blocked {
    pub center: Vec2,
    pub radius: f64,
}

impl Blocked {
    fn holds(&self, p: Vec2) -> bool {
        p.distance(self.center) < self.radius
    }

    fn cuts(&self, a: Vec2, b: Vec2) -> bool {
        self.holds(crate::geometry::nearest_on_segment(self.center, a, b))
    }
}

/// Whether the segment from `a` to `b` passes through none of `blocked`.
pub fn clear_of(blocked: &[Blocked], a: Vec2, b: Vec2) -> bool {
    !blocked.iter().any(|k| k.cuts(a, b))
}

/// A planned route: its points from the start to the goal, and the least
/// clearance of the stretch that ends at each (the first point's own).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Route {
    pub points: Vec<Vec2>,
    pub clearance: Vec<f64>,
    /// What the search's cells cost, m (lengths grown on narrow ground).
    pub cost: f64,
}

impl Route {
    /// Its length, m.
    pub fn length(&self) -> f64 {
        self.points.windows(2).map(|w| w[0].distance(w[1])).sum()
    }

    /// The stretches narrower than `need` m of clearance, as ranges of
    /// point indices (a stretch ends at point k when its clearance is
    /// the k-th's): consecutive narrow stretches make one passage.
    pub fn passages(&self, need: f64) -> Vec<std::ops::Range<usize>> {
        let mut out: Vec<std::ops::Range<usize>> = Vec::new();
        for (k, &c) in self.clearance.iter().enumerate().skip(1) {
            if c >= need {
                continue;
            }
            match out.last_mut() {
                Some(r) if r.end == k - 1 || r.end == k => r.end = k,
                _ => out.push(k - 1..k),
            }
        }
        out
    }
}

/// The search's buffers, kept from plan to plan: a plan allocates nothing
/// once warm (a stamp per cell tells this search's cells from older ones).
/// They hold the search's window, not the whole map.
#[derive(Default)]
pub struct Planner {
    stamp: Vec<u32>,
    /// This search's stamp where a cell has been expanded.
    closed: Vec<u32>,
    now: u32,
    cost: Vec<f32>,
    /// The cell each was reached from (window indices).
    parent: Vec<u32>,
    /// (f, the cell's index on the whole map): ties are broken by the
    /// map's index, whatever the window.
    open: BinaryHeap<Reverse<(u32, u32)>>,
    /// The last search's window.
    last: Window,
    /// The last search's cells, and their centres.
    cells: Vec<(usize, usize)>,
    points: Vec<Vec2>,
}

/// The most cells a side of a search's window spans: a search looks at
/// no more than this squared (1024 x 1024: 16 MB of buffers), and a
/// target farther than half of it is planned for as far as the window's
/// edge ([`Planner::plan_around`]).
pub const WINDOW_SIDE: usize = 1024;

/// How far round the box of the start and the goal a search may go, m.
pub const WINDOW_MARGIN_M: f64 = 25.0;

/// The part of the map a search looks at: cells `i0..i1` by `j0..j1`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Window {
    i0: usize,
    j0: usize,
    i1: usize,
    j1: usize,
}

impl Window {
    fn around(map: &ClearanceMap, lo: Vec2, hi: Vec2) -> Window {
        let q = |p: Vec2| (p - map.origin) * (1.0 / map.cell);
        let (a, b) = (q(lo), q(hi));
        let clip = |x: f64, n: usize| (x.floor().max(0.0) as usize).min(n);
        Window {
            i0: clip(a.x, map.nx),
            j0: clip(a.y, map.ny),
            i1: clip(b.x + 1.0, map.nx),
            j1: clip(b.y + 1.0, map.ny),
        }
    }

    fn whole(map: &ClearanceMap) -> Window {
        Window {
            i0: 0,
            j0: 0,
            i1: map.nx,
            j1: map.ny,
        }
    }

    fn wx(&self) -> usize {
        self.i1 - self.i0
    }

    fn cells(&self) -> usize {
        self.wx() * (self.j1 - self.j0)
    }

    fn fits(&self) -> bool {
        self.wx() <= WINDOW_SIDE && self.j1 - self.j0 <= WINDOW_SIDE
    }

    fn holds(&self, (i, j): (usize, usize)) -> bool {
        (self.i0..self.i1).contains(&i) && (self.j0..self.j1).contains(&j)
    }

    fn on_edge(&self, (i, j): (usize, usize)) -> bool {
        i == self.i0 || j == self.j0 || i + 1 == self.i1 || j + 1 == self.j1
    }

    fn local(&self, (i, j): (usize, usize)) -> usize {
        (j - self.j0) * self.wx() + (i - self.i0)
    }

    fn cell(&self, local: u32) -> (usize, usize) {
        let l = local as usize;
        (self.i0 + l % self.wx(), self.j0 + l / self.wx())
    }
}

/// Where a search ends.
#[derive(Clone, Copy)]
enum Goal {
    /// At this cell.
    Cell((usize, usize)),
    /// At the first cell on the window's edge it reaches, heading for
    /// this point (in cells) beyond the window.
    Beyond(Vec2),
}

/// An f32 of 0 or more as a key that sorts as the number does.
fn key(x: f32) -> u32 {
    x.to_bits()
}

const STEPS: [(i32, i32, f32); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, std::f32::consts::SQRT_2),
    (1, -1, std::f32::consts::SQRT_2),
    (-1, 1, std::f32::consts::SQRT_2),
    (-1, -1, std::f32::consts::SQRT_2),
];

impl Planner {
    /// The route on `map` from `from` to `to` for `p`, if one exists: the
    /// start may lie in a narrow place (a robot is where it is); the goal
    /// must have room for a robot.
    pub fn plan(
        &mut self,
        map: &ClearanceMap,
        from: Vec2,
        to: Vec2,
        p: &RouteParams,
    ) -> Option<Route> {
        self.plan_around(map, from, to, p, &[])
    }

    /// How far a search reaches from its start on `map`, m: a goal
    /// farther than this may be planned for only as far as it reaches.
    pub fn reach_m(map: &ClearanceMap) -> f64 {
        0.5 * WINDOW_SIDE as f64 * map.cell
    }

    /// [`Planner::plan`], the route kept out of every place `blocked`.
    ///
    /// The search looks at the box of `from` and `to` grown by
    /// [`WINDOW_MARGIN_M`], then at the whole map if no route lies in it
    /// and the map fits a window. Where the box is wider than a window
    /// ([`WINDOW_SIDE`] cells), the route is planned in the window round
    /// `from` as far as its edge, the way the target lies (the rest of
    /// the way is planned as the leader gets there); `None` then says
    /// that nothing leads out of the window.
    pub fn plan_around(
        &mut self,
        map: &ClearanceMap,
        from: Vec2,
        to: Vec2,
        p: &RouteParams,
        blocked: &[Blocked],
    ) -> Option<Route> {
        let mut route = Route::default();
        self.plan_into(map, from, to, p, blocked, &mut route)
            .then_some(route)
    }

    /// [`Planner::plan_around`] into `route`, its buffers reused (a warm
    /// plan allocates nothing): whether a route was found (`route` is
    /// left as it was if not).
    pub fn plan_into(
        &mut self,
        map: &ClearanceMap,
        from: Vec2,
        to: Vec2,
        p: &RouteParams,
        blocked: &[Blocked],
        route: &mut Route,
    ) -> bool {
        let Some(start) = map.cell_of(from) else {
            return false;
        };
        // A target (or slot) within a robot's clearance of a surface is
        // planned for at the nearest place with room within
        // `GOAL_REACH_M` (less than a catch radius): a robot gets near
        // enough to catch it there. Further in, it is out of reach.
        let room = |c: (usize, usize)| {
            let at = map.center(c.0, c.1);
            map.at(c.0, c.1) >= p.min_clearance_m && !blocked.iter().any(|b| b.holds(at))
        };
        let to = match map.cell_of(to) {
            Some(c) if !room(c) => match nearest_room(map, to, GOAL_REACH_M, p, blocked) {
                Some((i, j)) => map.center(i, j),
                None => return false,
            },
            _ => to,
        };
        let mut found = self.search_from(map, start, from, to, p, blocked);
        if !found && map.at(start.0, start.1) < p.min_clearance_m {
            // Where the robot is (or believes it is: an estimate may lie
            // a little inside a wall) no robot fits: plan from the
            // nearest place that has room, within half a metre.
            if let Some(near) = nearest_room(map, from, 0.5, p, blocked) {
                found = self.search_from(map, near, from, to, p, blocked);
            }
        }
        if !found {
            return false;
        }
        let end = *self.cells.last().expect("a route has its end");
        route.cost = f64::from(self.cost[self.last.local(end)]) * map.cell;
        let mut points = std::mem::take(&mut self.points);
        points.clear();
        points.extend(self.cells.iter().map(|&(i, j)| map.center(i, j)));
        points[0] = from;
        if map.cell_of(to) == Some(end) {
            *points.last_mut().expect("a route has its goal") = to;
        }
        pull_strings(map, &points, blocked, route);
        self.points = points;
        true
    }

    /// The search of [`Planner::plan_into`] from cell `start` (`from`
    /// its point) to `to`: whether a route was found into `self.cells`.
    fn search_from(
        &mut self,
        map: &ClearanceMap,
        start: (usize, usize),
        from: Vec2,
        to: Vec2,
        p: &RouteParams,
        blocked: &[Blocked],
    ) -> bool {
        let lo = Vec2::new(from.x.min(to.x), from.y.min(to.y));
        let hi = Vec2::new(from.x.max(to.x), from.y.max(to.y));
        let margin = Vec2::new(WINDOW_MARGIN_M, WINDOW_MARGIN_M);
        let near = Window::around(map, lo - margin, hi + margin);
        if near.fits() {
            let Some(goal) = map.cell_of(to) else {
                return false;
            };
            if map.at(goal.0, goal.1) < p.min_clearance_m || blocked.iter().any(|b| b.holds(to)) {
                return false;
            }
            let whole = Window::whole(map);
            self.search(map, near, start, Goal::Cell(goal), p, blocked)
                || near != whole
                    && whole.fits()
                    && self.search(map, whole, start, Goal::Cell(goal), p, blocked)
        } else {
            let half = Vec2::new(0.5, 0.5) * (WINDOW_SIDE as f64 - 1.0) * map.cell;
            let w = Window::around(map, from - half, from + half);
            let beyond = (to - map.origin) * (1.0 / map.cell) - Vec2::new(0.5, 0.5);
            self.search(map, w, start, Goal::Beyond(beyond), p, blocked)
        }
    }

    fn reset(&mut self, n: usize) {
        if self.stamp.len() < n {
            self.stamp = vec![0; n];
            self.closed = vec![0; n];
            self.cost = vec![0.0; n];
            self.parent = vec![0; n];
            self.now = 0;
        }
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.stamp.fill(0);
            self.closed.fill(0);
            self.now = 1;
        }
        self.open.clear();
    }

    /// A* in window `w` from cell `start` to `goal`: whether a route was
    /// found, its cells (the cheapest, weighted) left in `self.cells`.
    fn search(
        &mut self,
        map: &ClearanceMap,
        w: Window,
        start: (usize, usize),
        goal: Goal,
        p: &RouteParams,
        blocked: &[Blocked],
    ) -> bool {
        if !w.holds(start) {
            return false;
        }
        self.reset(w.cells());
        self.last = w;
        let nx = map.nx;
        let global = |(i, j): (usize, usize)| (j * nx + i) as u32;
        let greed = p.greed.max(1.0) as f32;
        let h = |i: usize, j: usize| {
            let (dx, dy) = match goal {
                Goal::Cell(g) => (i.abs_diff(g.0) as f32, j.abs_diff(g.1) as f32),
                Goal::Beyond(g) => ((i as f64 - g.x).abs() as f32, (j as f64 - g.y).abs() as f32),
            };
            greed * (dx.max(dy) + (std::f32::consts::SQRT_2 - 1.0) * dx.min(dy))
        };
        let s = w.local(start) as u32;
        self.visit(s, 0.0, s);
        self.open
            .push(Reverse((key(h(start.0, start.1)), global(start))));
        while let Some(Reverse((f, at_g))) = self.open.pop() {
            let (i, j) = (at_g as usize % nx, at_g as usize / nx);
            let at = w.local((i, j));
            let done = match goal {
                Goal::Cell(g) => (i, j) == g,
                Goal::Beyond(_) => w.on_edge((i, j)),
            };
            if done {
                self.cells_to(w, at as u32);
                return true;
            }
            let here = self.cost[at];
            if self.closed[at] == self.now || f != key(here + h(i, j)) {
                // Expanded already, or a stale entry (reached more
                // cheaply since): weighted A* reopens nothing.
                continue;
            }
            self.closed[at] = self.now;
            for &(di, dj, len) in &STEPS {
                let (Some(ni), Some(nj)) = (
                    i.checked_add_signed(di as isize),
                    j.checked_add_signed(dj as isize),
                ) else {
                    continue;
                };
                if !w.holds((ni, nj)) {
                    continue;
                }
                let c = map.at(ni, nj);
                if c < p.min_clearance_m || blocked.iter().any(|b| b.holds(map.center(ni, nj))) {
                    continue;
                }
                let next = w.local((ni, nj));
                if self.closed[next] == self.now {
                    continue;
                }
                let step = len * narrow_factor(c, p);
                let cost = here + step;
                if self.stamp[next] != self.now || cost < self.cost[next] {
                    self.visit(next as u32, cost, at as u32);
                    self.open
                        .push(Reverse((key(cost + h(ni, nj)), global((ni, nj)))));
                }
            }
        }
        false
    }

    fn visit(&mut self, cell: u32, cost: f32, parent: u32) {
        let k = cell as usize;
        self.stamp[k] = self.now;
        self.cost[k] = cost;
        self.parent[k] = parent;
    }

    /// The cells from the start to `end` into `self.cells`.
    fn cells_to(&mut self, w: Window, end: u32) {
        self.cells.clear();
        self.cells.push(w.cell(end));
        let mut at = end;
        while self.parent[at as usize] != at {
            at = self.parent[at as usize];
            self.cells.push(w.cell(at));
        }
        self.cells.reverse();
    }
}

/// The cell nearest `p`, within `reach` m, where a robot fits and that
/// no blocked place holds (the first of the nearest, row by row).
/// How far from a goal without room for a robot its route may end, m:
/// within the default catch radius (0.3 m) of it.
const GOAL_REACH_M: f64 = 0.25;

fn nearest_room(
    map: &ClearanceMap,
    p: Vec2,
    reach: f64,
    params: &RouteParams,
    blocked: &[Blocked],
) -> Option<(usize, usize)> {
    let r = (reach / map.cell).ceil() as isize;
    let (ci, cj) = map.cell_of(p)?;
    let mut best: Option<(f64, (usize, usize))> = None;
    for dj in -r..=r {
        for di in -r..=r {
            let (Some(i), Some(j)) = (ci.checked_add_signed(di), cj.checked_add_signed(dj)) else {
                continue;
            };
            if i >= map.nx || j >= map.ny {
                continue;
            }
            let c = map.center(i, j);
            let d = c.distance(p);
            let room =
                map.at(i, j) >= params.min_clearance_m && !blocked.iter().any(|b| b.holds(c));
            if d <= reach && room && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, (i, j)));
            }
        }
    }
    best.map(|(_, c)| c)
}

/// How much a step costs per cell where the clearance is `c`: 1 in the
/// open, up to 1 + `narrow_weight` at the least a robot needs.
#[inline]
fn narrow_factor(c: f64, p: &RouteParams) -> f32 {
    let span = (p.want_clearance_m - p.min_clearance_m).max(1e-9);
    let short = ((p.want_clearance_m - c) / span).clamp(0.0, 1.0);
    (1.0 + p.narrow_weight * short) as f32
}

/// The route through `points` with its corners cut where a straight
/// stretch is as clear as the cells it replaces (it never makes a
/// passage narrower), each point with its stretch's clearance.
fn pull_strings(map: &ClearanceMap, points: &[Vec2], blocked: &[Blocked], route: &mut Route) {
    let (out, clearance) = (&mut route.points, &mut route.clearance);
    out.clear();
    clearance.clear();
    out.push(points[0]);
    clearance.push(map.clearance(points[0]));
    let mut from = 0;
    while from + 1 < points.len() {
        // The farthest point reachable straight without losing clearance.
        let mut best = from + 1;
        let mut least_kept = f64::INFINITY;
        for to in from + 1..points.len() {
            least_kept = least_kept.min(map.clearance(points[to]));
            let straight = map.least_along(points[from], points[to]);
            let open = clear_of(blocked, points[from], points[to]);
            if open && straight + 1e-9 >= least_kept.min(map.cap) {
                best = to;
            } else if to > best + 8 {
                break;
            }
        }
        out.push(points[best]);
        clearance.push(map.least_along(points[from], points[best]));
        from = best;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Aabb;
    use crate::world::{Obstacle, World};

    fn params() -> RouteParams {
        RouteParams::new(0.25, 1.2)
    }

    fn map_of(obstacles: Vec<Obstacle>, w: f64, h: f64) -> ClearanceMap {
        let region = Aabb::around([Vec2::new(0.0, -h / 2.0), Vec2::new(w, h / 2.0)]);
        ClearanceMap::build(&World::new(obstacles), region, 0.1, 2.0)
    }

    fn wall(x0: f64, y0: f64, x1: f64, y1: f64) -> Obstacle {
        Obstacle::Polygon {
            points: vec![
                Vec2::new(x0, y0),
                Vec2::new(x1, y0),
                Vec2::new(x1, y1),
                Vec2::new(x0, y1),
            ],
        }
    }

    #[test]
    fn in_the_open_the_route_is_the_straight_line() {
        let map = map_of(Vec::new(), 20.0, 10.0);
        let r = Planner::default()
            .plan(&map, Vec2::new(1.0, 0.0), Vec2::new(19.0, 3.0), &params())
            .unwrap();
        assert_eq!(r.points.len(), 2, "{:?}", r.points);
        assert!((r.length() - Vec2::new(18.0, 3.0).length()).abs() < 1e-9);
        assert!(r.passages(1.2).is_empty());
    }

    #[test]
    fn a_wall_with_one_slot_is_crossed_through_the_slot_and_that_is_a_passage() {
        // A wall across x = 10 with a 0.8 m slot at y = 3.
        let obstacles = vec![wall(9.8, -5.0, 10.2, 2.6), wall(9.8, 3.4, 10.2, 5.0)];
        let map = map_of(obstacles, 20.0, 10.0);
        let r = Planner::default()
            .plan(&map, Vec2::new(2.0, 0.0), Vec2::new(18.0, 0.0), &params())
            .unwrap();
        let through = r.points.windows(2).any(|w| {
            let (a, b) = (w[0], w[1]);
            a.x <= 10.0 && b.x >= 10.0 && {
                let y = a.y + (b.y - a.y) * (10.0 - a.x) / (b.x - a.x);
                (2.6..=3.4).contains(&y)
            }
        });
        assert!(through, "{:?}", r.points);
        let passages = r.passages(1.2);
        assert_eq!(passages.len(), 1, "{passages:?} {:?}", r.clearance);
        let least = r.clearance.iter().copied().fold(f64::INFINITY, f64::min);
        assert!((0.25..=0.45).contains(&least), "least clearance {least}");
    }

    #[test]
    fn no_route_when_every_passage_is_too_narrow_or_the_goal_is_inside() {
        // The slot is 0.4 m: narrower than a robot and its margins (0.5).
        let obstacles = vec![wall(9.8, -5.0, 10.2, 2.8), wall(9.8, 3.2, 10.2, 5.0)];
        let map = map_of(obstacles.clone(), 20.0, 10.0);
        let mut planner = Planner::default();
        assert!(planner
            .plan(&map, Vec2::new(2.0, 0.0), Vec2::new(18.0, 0.0), &params())
            .is_none());
        assert!(planner
            .plan(&map, Vec2::new(2.0, 0.0), Vec2::new(10.0, -2.0), &params())
            .is_none());
        // The same planner, warm, still finds what there is.
        assert!(planner
            .plan(&map, Vec2::new(2.0, 0.0), Vec2::new(8.0, 4.0), &params())
            .is_some());
        // A goal 0.1 m from the wall, where no robot fits (it needs 0.25
        // m), is planned for at the nearest place with room, within a
        // catch radius of it.
        let by_wall = Vec2::new(9.7, -2.0);
        let r = planner
            .plan(&map, Vec2::new(2.0, 0.0), by_wall, &params())
            .expect("a goal beside a wall is reachable");
        let end = *r.points.last().unwrap();
        assert!(end.distance(by_wall) < 0.3, "{end:?}");
    }

    #[test]
    fn the_route_prefers_open_ground_to_a_shorter_squeeze() {
        // A 0.7 m slot straight ahead, open ground 2 m round the wall's end.
        let obstacles = vec![wall(9.8, -3.0, 10.2, -0.35), wall(9.8, 0.35, 10.2, 2.0)];
        let map = map_of(obstacles, 20.0, 10.0);
        let (from, to) = (Vec2::new(2.0, 0.0), Vec2::new(18.0, 0.0));
        let cheapest = RouteParams {
            greed: 1.0,
            ..params()
        };
        let best = Planner::default().plan(&map, from, to, &cheapest).unwrap();
        assert!(
            best.passages(0.5).is_empty(),
            "it went through the slot: {:?}",
            best.points
        );
        assert!(best.length() < 16.0 + 8.0);
        // The greedier search is within its bound of the cheapest.
        let quick = Planner::default().plan(&map, from, to, &params()).unwrap();
        assert!(
            quick.cost <= params().greed * best.cost + 1e-9,
            "{} vs {}",
            quick.cost,
            best.cost
        );
        assert!(best.cost <= quick.cost + 1e-9);
    }

    #[test]
    fn a_blocked_slot_is_gone_round_and_a_blocked_goal_is_unreachable() {
        // The slot of the test above, wide enough, but found too narrow on
        // the spot: blocked, the route goes round the wall's ends instead.
        let obstacles = vec![wall(9.8, -3.0, 10.2, 2.6), wall(9.8, 3.4, 10.2, 5.0)];
        let map = map_of(obstacles, 20.0, 10.0);
        let (from, to) = (Vec2::new(2.0, 2.0), Vec2::new(18.0, 2.0));
        let mut planner = Planner::default();
        let through = planner.plan(&map, from, to, &params()).unwrap();
        let slot = Blocked {
            center: Vec2::new(10.0, 3.0),
            radius: 0.5,
        };
        assert!(
            (through.points.windows(2)).any(|w| !clear_of(&[slot], w[0], w[1])),
            "through the slot: {:?}",
            through.points
        );
        let round = planner
            .plan_around(&map, from, to, &params(), &[slot])
            .unwrap();
        assert!(
            round
                .points
                .windows(2)
                .all(|w| clear_of(&[slot], w[0], w[1])),
            "{:?}",
            round.points
        );
        assert!(round.length() > through.length() + 1.0);
        let on_goal = Blocked {
            center: to,
            radius: 0.3,
        };
        assert!(planner
            .plan_around(&map, from, to, &params(), &[on_goal])
            .is_none());
    }

    #[test]
    fn a_route_that_leaves_the_near_window_is_found_on_the_whole_map() {
        // A wall from y = -40 to 40 at x = 10 with its one opening at
        // y = 35: the way lies beyond the box of start and goal grown by
        // the window's margin.
        let obstacles = vec![wall(9.8, -40.0, 10.2, 34.0), wall(9.8, 36.0, 10.2, 40.0)];
        let region = Aabb::around([Vec2::new(0.0, -42.0), Vec2::new(20.0, 42.0)]);
        let map = ClearanceMap::build(&World::new(obstacles), region, 0.2, 2.0);
        let (from, to) = (Vec2::new(5.0, 0.0), Vec2::new(15.0, 0.0));
        let r = Planner::default().plan(&map, from, to, &params()).unwrap();
        let top = r.points.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        assert!((34.0..=36.5).contains(&top), "{:?}", r.points);
        assert_eq!((r.points[0], *r.points.last().unwrap()), (from, to));
    }

    #[test]
    fn a_target_beyond_the_window_is_planned_for_as_far_as_its_edge() {
        // 400 m of ground at 0.2 m cells (2,000 cells: wider than a
        // window), a wall across the way 20 m ahead with a slot off-axis.
        let obstacles = vec![wall(19.8, -30.0, 20.2, 4.0), wall(19.8, 6.0, 20.2, 30.0)];
        let region = Aabb::around([Vec2::new(0.0, -40.0), Vec2::new(400.0, 40.0)]);
        let world = std::sync::Arc::new(World::new(obstacles));
        let map = ClearanceMap::lazy(world, region, 2.0);
        assert!(map.nx > WINDOW_SIDE);
        let (from, to) = (Vec2::new(5.0, 0.0), Vec2::new(395.0, 0.0));
        let r = Planner::default().plan(&map, from, to, &params()).unwrap();
        let end = *r.points.last().unwrap();
        let reach = Planner::reach_m(&map);
        assert!(
            end.x > from.x + reach - 1.0 && end.x < from.x + reach + 1.0,
            "{end:?}"
        );
        let through = r.points.windows(2).any(|w| {
            w[0].x <= 20.0 && w[1].x >= 20.0 && {
                let y = w[0].y + (w[1].y - w[0].y) * (20.0 - w[0].x) / (w[1].x - w[0].x);
                (4.0..=6.0).contains(&y)
            }
        });
        assert!(through, "{:?}", r.points);
        // Walled in on every side within the window: nothing leads out.
        let boxed = vec![
            wall(-2.0, -2.0, 12.0, -1.0),
            wall(-2.0, 1.0, 12.0, 2.0),
            wall(-2.0, -2.0, -1.0, 2.0),
            wall(11.0, -2.0, 12.0, 2.0),
        ];
        let region = Aabb::around([Vec2::new(-10.0, -40.0), Vec2::new(400.0, 40.0)]);
        let map = ClearanceMap::lazy(std::sync::Arc::new(World::new(boxed)), region, 2.0);
        let r = Planner::default().plan(&map, from, to, &params());
        assert!(r.is_none(), "{:?}", r.map(|r| r.points));
    }

    #[test]
    fn a_start_a_little_inside_a_wall_is_planned_from_the_nearest_room() {
        // A corridor 1 m wide along y = 0; the start 0.1 m off its wall,
        // where no robot fits with its margins.
        let obstacles = vec![wall(0.0, 0.5, 20.0, 2.0), wall(0.0, -2.0, 20.0, -0.5)];
        let map = map_of(obstacles, 20.0, 6.0);
        let from = Vec2::new(3.0, 0.38);
        assert!(map.clearance(from) < params().min_clearance_m);
        let r = Planner::default()
            .plan(&map, from, Vec2::new(17.0, 0.0), &params())
            .expect("a route from the nearest room");
        assert_eq!(r.points[0], from);
        assert!(
            r.points.iter().skip(1).all(|q| q.y.abs() < 0.3),
            "{:?}",
            r.points
        );
        // Half a metre deep in the wall: no room within reach, no route.
        let deep = Vec2::new(3.0, 1.2);
        assert!(Planner::default()
            .plan(&map, deep, Vec2::new(17.0, 0.0), &params())
            .is_none());
    }
}
