//! The world: static obstacles (circles, polygons, wall segments) and the
//! queries only the simulation may ask of them. Controllers never see this
//! type; they get sensor readings made from it (`sensing`).
//!
//! Polygons (either vertex order, convex or not) are kept as their edges,
//! so every query reduces to circles and segments. A uniform grid over the
//! primitives keeps ray casts and proximity queries independent of how many
//! obstacles lie out of range.

mod grid;

use grid::Grid;

use crate::geometry::{
    nearest_on_segment, point_in_polygon, ray_circle, ray_segment, Aabb, Ray, Vec2,
};

/// Index of an obstacle in the scenario's list.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObstacleId(pub u32);

/// One obstacle as the scenario gives it.
#[derive(Clone, Debug, PartialEq)]
pub enum Obstacle {
    Circle {
        center: Vec2,
        radius: f64,
    },
    /// A closed polygon, filled.
    Polygon {
        points: Vec<Vec2>,
    },
    /// A thin wall from `a` to `b`.
    Segment {
        a: Vec2,
        b: Vec2,
    },
}

impl Obstacle {
    pub fn aabb(&self) -> Aabb {
        match self {
            Obstacle::Circle { center, radius } => Aabb::around([*center]).grown(*radius),
            Obstacle::Polygon { points } => Aabb::around(points.iter().copied()),
            Obstacle::Segment { a, b } => Aabb::around([*a, *b]),
        }
    }

    /// Whether `p` is inside the obstacle's filled area.
    pub fn contains(&self, p: Vec2) -> bool {
        match self {
            Obstacle::Circle { center, radius } => p.distance(*center) < *radius,
            Obstacle::Polygon { points } => point_in_polygon(p, points),
            Obstacle::Segment { .. } => false,
        }
    }

    /// Distance from `p` to the obstacle's surface, negative inside.
    pub fn signed_distance(&self, p: Vec2) -> f64 {
        match self {
            Obstacle::Circle { center, radius } => p.distance(*center) - radius,
            Obstacle::Polygon { points } => {
                let d = edges(points)
                    .map(|(a, b)| p.distance(nearest_on_segment(p, a, b)))
                    .fold(f64::INFINITY, f64::min);
                if point_in_polygon(p, points) {
                    -d
                } else {
                    d
                }
            }
            Obstacle::Segment { a, b } => p.distance(nearest_on_segment(p, *a, *b)),
        }
    }
}

fn edges(points: &[Vec2]) -> impl Iterator<Item = (Vec2, Vec2)> + '_ {
    let n = points.len();
    (0..n).map(move |i| (points[i], points[(i + 1) % n]))
}

/// A convex piece of an obstacle's surface: what queries work on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive {
    Circle { center: Vec2, radius: f64 },
    Segment { a: Vec2, b: Vec2 },
}

impl Primitive {
    fn aabb(&self) -> Aabb {
        match *self {
            Primitive::Circle { center, radius } => Aabb::around([center]).grown(radius),
            Primitive::Segment { a, b } => Aabb::around([a, b]),
        }
    }

    /// The point of this piece's surface nearest to `p`.
    pub fn nearest(&self, p: Vec2) -> Vec2 {
        match *self {
            Primitive::Circle { center, radius } => {
                let d = p - center;
                let l = d.length();
                if l == 0.0 {
                    center + Vec2::new(radius, 0.0)
                } else {
                    center + d * (radius / l)
                }
            }
            Primitive::Segment { a, b } => nearest_on_segment(p, a, b),
        }
    }

    /// The interval of t over which `p + t·u` lies within `inflate` m of
    /// this piece (empty: `None`). The piece grown by a radius is convex, so
    /// the set is one interval.
    pub fn line_interval(&self, p: Vec2, u: Vec2, inflate: f64) -> Option<(f64, f64)> {
        match *self {
            Primitive::Circle { center, radius } => disc_interval(p - center, u, radius + inflate),
            Primitive::Segment { a, b } => {
                let parts = [
                    disc_interval(p - a, u, inflate),
                    disc_interval(p - b, u, inflate),
                    slab_interval(p, u, a, b, inflate),
                ];
                parts
                    .into_iter()
                    .flatten()
                    .reduce(|x, y| (x.0.min(y.0), x.1.max(y.1)))
            }
        }
    }

    fn ray(&self, ray: &Ray) -> Option<f64> {
        match *self {
            Primitive::Circle { center, radius } => ray_circle(ray, center, radius),
            Primitive::Segment { a, b } => ray_segment(ray, a, b),
        }
    }
}

/// Where the line `m + t·u` (m relative to the centre) is inside a disc.
fn disc_interval(m: Vec2, u: Vec2, r: f64) -> Option<(f64, f64)> {
    let a = u.length_squared();
    if a == 0.0 {
        return (m.length() <= r).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let b = m.dot(u);
    let c = m.length_squared() - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-b - s) / a, (-b + s) / a))
}

/// Where `p + t·u` is inside the rectangle swept by segment a-b grown
/// sideways by `w` (ends not rounded).
fn slab_interval(p: Vec2, u: Vec2, a: Vec2, b: Vec2, w: f64) -> Option<(f64, f64)> {
    let e = b - a;
    let len = e.length();
    if len == 0.0 {
        return None;
    }
    let ax = e * (1.0 / len);
    let ay = Vec2::new(-ax.y, ax.x);
    let rel = p - a;
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    for (x0, dx, min, max) in [
        (rel.dot(ax), u.dot(ax), 0.0, len),
        (rel.dot(ay), u.dot(ay), -w, w),
    ] {
        if dx == 0.0 {
            if x0 < min || x0 > max {
                return None;
            }
        } else {
            let (t1, t2) = ((min - x0) / dx, (max - x0) / dx);
            lo = lo.max(t1.min(t2));
            hi = hi.min(t1.max(t2));
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The first surface a ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    pub distance: f64,
    pub obstacle: ObstacleId,
}

/// A piece of obstacle surface near a query point, as a short-range
/// sensor maps it: the convex piece, its point nearest to the query, and
/// the obstacle it belongs to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub point: Vec2,
    pub obstacle: ObstacleId,
    pub piece: Primitive,
}

/// The obstacles of a scenario, indexed for queries.
#[derive(Clone, Debug, Default)]
pub struct World {
    obstacles: Vec<Obstacle>,
    prims: Vec<(Primitive, ObstacleId)>,
    grid: Grid,
}

thread_local! {
    /// The pieces near a scan's origin, reused from scan to scan.
    static NEAR: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Default grid cell, m: about a sensor range.
const GRID_CELL_M: f64 = 2.0;

impl World {
    pub fn new(obstacles: Vec<Obstacle>) -> World {
        let mut prims = Vec::new();
        for (i, o) in obstacles.iter().enumerate() {
            let id = ObstacleId(i as u32);
            match o {
                Obstacle::Circle { center, radius } => prims.push((
                    Primitive::Circle {
                        center: *center,
                        radius: *radius,
                    },
                    id,
                )),
                Obstacle::Polygon { points } => {
                    prims.extend(edges(points).map(|(a, b)| (Primitive::Segment { a, b }, id)))
                }
                Obstacle::Segment { a, b } => prims.push((Primitive::Segment { a: *a, b: *b }, id)),
            }
        }
        let grid = Grid::build(&prims, GRID_CELL_M);
        World {
            obstacles,
            prims,
            grid,
        }
    }

    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The first obstacle surface along `ray` within `max_range` m.
    pub fn cast_ray(&self, ray: &Ray, max_range: f64) -> Option<RayHit> {
        let mut best: Option<RayHit> = None;
        self.grid.walk(ray, max_range, |k| {
            let (p, id) = self.prims[k as usize];
            if let Some(t) = p.ray(ray) {
                if t <= max_range && best.is_none_or(|b| t < b.distance) {
                    best = Some(RayHit {
                        distance: t,
                        obstacle: id,
                    });
                }
            }
            best.map_or(f64::INFINITY, |b| b.distance)
        });
        best
    }

    /// Whether `to` is in sight from `from`: no obstacle surface crosses
    /// the segment between them short of `to` (a landmark on a wall is
    /// seen from the wall's side it faces).
    pub fn in_sight(&self, from: Vec2, to: Vec2) -> bool {
        let d = to.distance(from);
        if d <= 0.0 {
            return true;
        }
        let ray = Ray {
            origin: from,
            dir: (to - from) * (1.0 / d),
        };
        self.cast_ray(&ray, d)
            .is_none_or(|h| h.distance >= d - 1e-6)
    }

    /// A fan of rays from `origin`: ray k along `dirs[k]`, whose angle is
    /// `theta0 + k·step` (step > 0; `dirs` may differ from those angles by
    /// rounding). `hits[k]` gets what [`World::cast_ray`] would return for
    /// ray k: each piece near `origin` is tested only against the rays
    /// within the angle it subtends (widened by a ray each side), so a ray
    /// that meets nothing costs nothing.
    pub fn cast_fan(
        &self,
        origin: Vec2,
        dirs: &[Vec2],
        theta0: f64,
        step: f64,
        max_range: f64,
        hits: &mut Vec<Option<RayHit>>,
    ) {
        hits.clear();
        hits.resize(dirs.len(), None);
        let n = dirs.len();
        let bad = |x: f64, least: f64| x.is_nan() || x < least;
        if n == 0 || bad(step, f64::MIN_POSITIVE) || bad(max_range, 0.0) || !origin.is_finite() {
            for (k, &dir) in dirs.iter().enumerate() {
                hits[k] = self.cast_ray(&Ray { origin, dir }, max_range);
            }
            return;
        }
        let span = step * (n - 1) as f64;
        NEAR.with_borrow_mut(|near| {
            near.clear();
            self.grid
                .for_each_in(Aabb::around([origin]).grown(max_range), |k| near.push(k));
            near.sort_unstable();
            near.dedup();
            for &k in near.iter() {
                let (prim, id) = self.prims[k as usize];
                let (c, r) = match prim {
                    Primitive::Circle { center, radius } => (center, radius),
                    Primitive::Segment { a, b } => ((a + b) * 0.5, a.distance(b) * 0.5),
                };
                let rel = c - origin;
                let d = rel.length();
                if d - r > max_range {
                    continue;
                }
                // The rays [k0, k1] (and the same shifted by a turn) that
                // may meet the piece's bounding circle.
                let (mut lo, mut hi) = (0.0, span);
                if d > r {
                    let half = (r / d).asin();
                    let mid = (rel.angle() - theta0).rem_euclid(std::f64::consts::TAU);
                    (lo, hi) = (mid - half, mid + half);
                }
                for shift in [-std::f64::consts::TAU, 0.0, std::f64::consts::TAU] {
                    let (a, b) = (lo + shift, hi + shift);
                    if b < -step || a > span + step {
                        continue;
                    }
                    let k0 = ((a / step).max(0.0) as usize).saturating_sub(1);
                    let k1 = (((b / step).max(0.0) as usize) + 2).min(n - 1);
                    for j in k0..=k1 {
                        let ray = Ray {
                            origin,
                            dir: dirs[j],
                        };
                        if let Some(t) = prim.ray(&ray) {
                            if t <= max_range && hits[j].is_none_or(|h| t < h.distance) {
                                hits[j] = Some(RayHit {
                                    distance: t,
                                    obstacle: id,
                                });
                            }
                        }
                    }
                }
            }
        });
    }

    /// Nearest surface points of every convex piece within `radius` m of
    /// `p`, appended to `out` (cleared first). Each convex piece lies in the
    /// half-plane behind its nearest point, which is what the safety layer
    /// relies on.
    pub fn surface_near(&self, p: Vec2, radius: f64, out: &mut Vec<SurfacePoint>) {
        out.clear();
        self.append_surface_near(p, radius, out);
    }

    /// [`World::surface_near`], appended to `out` after what it holds.
    pub fn append_surface_near(&self, p: Vec2, radius: f64, out: &mut Vec<SurfacePoint>) {
        if self.grid.clear_at(p) > radius {
            return;
        }
        let start = out.len();
        let bb = Aabb::around([p]).grown(radius);
        self.grid.for_each_in(bb, |k| {
            let (prim, id) = self.prims[k as usize];
            let q = prim.nearest(p);
            if q.distance(p) <= radius && !out[start..].iter().any(|s| s.point == q) {
                out.push(SurfacePoint {
                    point: q,
                    obstacle: id,
                    piece: prim,
                });
            }
        });
    }

    /// Signed distance from `p` to the nearest obstacle (negative inside).
    pub fn clearance(&self, p: Vec2) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.signed_distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Like [`World::clearance`], looking only within `radius` m: beyond
    /// it the answer is `radius` or more. Circles are exact; near a
    /// polygon's edges the whole polygon is consulted, so a point inside
    /// one reads negative.
    pub fn clearance_within(&self, p: Vec2, radius: f64) -> f64 {
        let clear = self.grid.clear_at(p);
        if clear > radius {
            return clear;
        }
        let mut best = f64::INFINITY;
        let mut polygon: Option<ObstacleId> = None;
        let bb = Aabb::around([p]).grown(radius);
        self.grid.for_each_in(bb, |k| {
            let (prim, id) = self.prims[k as usize];
            let d = match prim {
                Primitive::Circle { center, radius } => p.distance(center) - radius,
                Primitive::Segment { .. } => {
                    if matches!(self.obstacles[id.0 as usize], Obstacle::Polygon { .. }) {
                        polygon = Some(id);
                    }
                    p.distance(prim.nearest(p))
                }
            };
            best = best.min(d);
        });
        match polygon {
            // Inside a polygon only if near one of its edges or deeper:
            // settle it exactly.
            Some(_) if best < radius => self.clearance(p).min(best),
            _ => best,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_sight_is_blocked_by_a_disc_between_and_not_by_one_beside() {
        let w = World::new(vec![Obstacle::Circle {
            center: Vec2::new(5.0, 0.0),
            radius: 1.0,
        }]);
        assert!(
            !w.in_sight(Vec2::ZERO, Vec2::new(10.0, 0.0)),
            "through the disc"
        );
        assert!(w.in_sight(Vec2::ZERO, Vec2::new(10.0, 3.0)), "past it");
        assert!(!w.in_sight(Vec2::ZERO, Vec2::new(5.0, 0.0)), "its centre");
        assert!(
            w.in_sight(Vec2::ZERO, Vec2::new(4.0, 0.0)),
            "on its near surface"
        );
        assert!(
            !w.in_sight(Vec2::ZERO, Vec2::new(6.0, 0.0)),
            "on its far surface"
        );
        assert!(
            w.in_sight(Vec2::new(1.0, 1.0), Vec2::new(1.0, 1.0)),
            "itself"
        );
    }

    /// `n` circles, squares and walls in turn, centred within `side` m of
    /// the origin: radii and half-sides drawn from `size`, walls' lengths
    /// from `wall`.
    fn mixed(
        rng: &mut crate::rng::Rng,
        n: usize,
        side: f64,
        size: (f64, f64),
        wall: (f64, f64),
    ) -> World {
        World::new(
            (0..n)
                .map(|k| {
                    let c = Vec2::new(rng.uniform(-side, side), rng.uniform(-side, side));
                    match k % 3 {
                        0 => Obstacle::Circle {
                            center: c,
                            radius: rng.uniform(size.0, size.1),
                        },
                        1 => square(c, rng.uniform(size.0, size.1)),
                        _ => Obstacle::Segment {
                            a: c,
                            b: c + Vec2::from_angle(rng.uniform(-3.2, 3.2))
                                * rng.uniform(wall.0, wall.1),
                        },
                    }
                })
                .collect(),
        )
    }

    #[test]
    fn a_cells_clearance_bound_is_never_above_the_nearest_piece() {
        let mut rng = crate::rng::Rng::new(31);
        let mut skipped = 0;
        for (n, side) in [(3, 40.0), (40, 60.0), (400, 100.0), (2000, 300.0)] {
            let w = mixed(&mut rng, n, side, (0.2, 3.5), (0.5, 9.0));
            for _ in 0..4000 {
                // Inside the grid and well beyond it.
                let p = Vec2::new(
                    rng.uniform(-1.6 * side, 1.6 * side),
                    rng.uniform(-1.6 * side, 1.6 * side),
                );
                let nearest = w
                    .prims
                    .iter()
                    .map(|(q, _)| q.nearest(p).distance(p))
                    .fold(f64::INFINITY, f64::min);
                let bound = w.grid.clear_at(p);
                assert!(
                    bound <= nearest,
                    "bound {bound} above the nearest piece {nearest} at {p:?}"
                );
                // The queries that stop at the bound answer as before.
                let mut near = Vec::new();
                w.surface_near(p, 1.0, &mut near);
                assert_eq!(near.is_empty(), nearest > 1.0, "at {p:?}");
                skipped += usize::from(bound > 1.5);
                let c = w.clearance_within(p, 1.5);
                if nearest <= 1.5 {
                    assert!(c <= nearest + 1e-12, "{c} at {p:?}, nearest {nearest}");
                } else {
                    assert!(!(0.0..1.5).contains(&c), "{c} at {p:?}");
                }
            }
        }
        assert!(skipped > 4000, "the bound cut only {skipped} queries short");
    }

    fn square(c: Vec2, h: f64) -> Obstacle {
        Obstacle::Polygon {
            points: vec![
                c + Vec2::new(-h, -h),
                c + Vec2::new(h, -h),
                c + Vec2::new(h, h),
                c + Vec2::new(-h, h),
            ],
        }
    }

    #[test]
    fn ray_hits_nearest_of_several_obstacles() {
        let w = World::new(vec![
            Obstacle::Circle {
                center: Vec2::new(10.0, 0.0),
                radius: 1.0,
            },
            square(Vec2::new(5.0, 0.0), 0.5),
            Obstacle::Segment {
                a: Vec2::new(20.0, -1.0),
                b: Vec2::new(20.0, 1.0),
            },
        ]);
        let ray = Ray {
            origin: Vec2::ZERO,
            dir: Vec2::new(1.0, 0.0),
        };
        let hit = w.cast_ray(&ray, 30.0).unwrap();
        assert_eq!(hit.obstacle, ObstacleId(1));
        assert!((hit.distance - 4.5).abs() < 1e-12);
        assert!(w.cast_ray(&ray, 4.0).is_none());
    }

    #[test]
    fn grid_agrees_with_brute_force_on_random_rays() {
        let mut rng = crate::rng::Rng::new(7);
        let obstacles: Vec<Obstacle> = (0..60)
            .map(|i| {
                let c = Vec2::new(rng.uniform(-30.0, 30.0), rng.uniform(-30.0, 30.0));
                if i % 2 == 0 {
                    Obstacle::Circle {
                        center: c,
                        radius: rng.uniform(0.2, 3.0),
                    }
                } else {
                    square(c, rng.uniform(0.2, 3.0))
                }
            })
            .collect();
        let w = World::new(obstacles);
        for i in 0..6000 {
            // Some rays along the axes (a zero direction component), some
            // from outside the obstacles' box, some long.
            let dir = match i % 6 {
                0 => Vec2::new([1.0, -1.0][i / 6 % 2], 0.0),
                1 => Vec2::new(0.0, [1.0, -1.0][i / 6 % 2]),
                _ => Vec2::from_angle(rng.uniform(-3.2, 3.2)),
            };
            let span = if i % 5 == 0 { 60.0 } else { 35.0 };
            let ray = Ray {
                origin: Vec2::new(rng.uniform(-span, span), rng.uniform(-span, span)),
                dir,
            };
            let range = [12.0, 0.5, 100.0][i % 3];
            let brute = w
                .prims
                .iter()
                .filter_map(|(p, _)| p.ray(&ray))
                .filter(|&t| t <= range)
                .fold(f64::INFINITY, f64::min);
            let got = w
                .cast_ray(&ray, range)
                .map_or(f64::INFINITY, |h| h.distance);
            assert_eq!(got, brute, "ray {i}: {ray:?} range {range}");
            let p = ray.origin;
            let c = w.clearance(p);
            if c < 5.0 {
                assert!((w.clearance_within(p, 5.0) - c).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn a_fan_sees_what_each_of_its_rays_sees() {
        let mut rng = crate::rng::Rng::new(3);
        let w = mixed(&mut rng, 80, 20.0, (0.1, 2.5), (0.1, 6.0));
        let mut hits = Vec::new();
        for i in 0..400 {
            let origin = Vec2::new(rng.uniform(-22.0, 22.0), rng.uniform(-22.0, 22.0));
            // Half fans, whole turns (first and last ray nearly meet) and
            // a few rays; short and long ranges.
            let (n, fov) = [
                (91, std::f64::consts::PI),
                (360, 6.27),
                (3, 0.4),
                (181, std::f64::consts::TAU + 1e-4),
            ][i % 4];
            let range = [5.0, 15.0, 60.0][i % 3];
            let theta0 = rng.uniform(-3.2, 3.2);
            let step = fov / (n - 1) as f64;
            let dirs: Vec<Vec2> = (0..n)
                .map(|k| Vec2::from_angle(theta0 + k as f64 * step))
                .collect();
            w.cast_fan(origin, &dirs, theta0, step, range, &mut hits);
            for (k, &dir) in dirs.iter().enumerate() {
                let one = w.cast_ray(&Ray { origin, dir }, range);
                assert_eq!(
                    hits[k].map(|h| h.distance),
                    one.map(|h| h.distance),
                    "scan {i}, ray {k}"
                );
            }
        }
    }

    #[test]
    fn signed_distance_is_negative_inside() {
        let s = square(Vec2::ZERO, 1.0);
        assert!((s.signed_distance(Vec2::new(0.5, 0.0)) + 0.5).abs() < 1e-12);
        assert!((s.signed_distance(Vec2::new(3.0, 0.0)) - 2.0).abs() < 1e-12);
    }
}
