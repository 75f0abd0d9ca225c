//! The map a leader builds from its own range scans (`map = "sensed"`):
//! an occupancy grid whose clearance is the distance to the nearest
//! surface point the leader has seen. Unknown space is optimistic: a
//! cell no scan has shown near a surface reads open, so the route goes
//! where nothing has been seen in the way, and is planned again when a
//! scan shows something there.
//!
//! The world's obstacles are static, so a cell's clearance only ever
//! falls: each surface point seen lowers the clearance of the cells
//! within the map's cap of it, once per cell it lands in (a cell already
//! holding a hit is not drawn again; its point stands for it, within a
//! cell's diagonal).

use super::map::ClearanceMap;
use crate::geometry::{Aabb, Vec2};
use crate::robot::Pose;
use crate::sensing::Beam;
use crate::world::{Primitive, SurfacePoint};

/// A clearance map drawn from scan hits.
#[derive(Clone, Debug)]
pub struct SensedMap {
    map: ClearanceMap,
    /// Whether a hit has landed in each cell.
    hit: Vec<bool>,
    /// How many surface points have been drawn.
    drawn: usize,
}

impl SensedMap {
    /// An empty map over `region` (open everywhere), in the cells
    /// [`ClearanceMap::open`] draws it in, clearance capped at `cap` m.
    pub fn new(region: Aabb, cap: f64) -> SensedMap {
        let map = ClearanceMap::open(region, cap);
        let hit = vec![false; map.nx * map.ny];
        SensedMap { map, hit, drawn: 0 }
    }

    /// The map as a route is planned on it.
    pub fn map(&self) -> &ClearanceMap {
        &self.map
    }

    /// How many surface points it has drawn.
    pub fn drawn(&self) -> usize {
        self.drawn
    }

    /// A scan taken from `pose` drawn on the map: every ray that hit an
    /// obstacle marks its surface point. The least clearance it set in a
    /// cell it lowered, if it lowered any (m).
    pub fn note_scan(&mut self, pose: Pose, scan: &[Beam]) -> Option<f64> {
        let mut least: Option<f64> = None;
        for b in scan.iter().filter(|b| b.obstacle.is_some()) {
            let p = pose.pos + Vec2::from_angle(pose.theta + b.bearing) * b.distance;
            if let Some(c) = self.note(p) {
                least = Some(least.map_or(c, |l| l.min(c)));
            }
        }
        least
    }

    /// What a proximity sensor at `at` reads within `range` m (`near`:
    /// each surface's nearest point and the piece it lies on) drawn on
    /// the map: every piece's part within the range (only that part: a
    /// piece may be kilometres long), a point a cell apart. The leader's
    /// scans look ahead of it; a follower left behind a disc the leader
    /// never faced had its own way back planned through it, and pressed
    /// against it for the rest of the run. Returns how many points it
    /// looked at.
    pub fn note_near(&mut self, at: Vec2, range: f64, near: &[SurfacePoint]) -> usize {
        let step = self.map.cell;
        let mut looked = 0;
        for s in near {
            looked += match s.piece {
                Primitive::Segment { a, b } => {
                    // The stretch [t0, t1] of it (m from `a`) within range.
                    let length = a.distance(b);
                    let u = (b - a) * (1.0 / length.max(1e-12));
                    let t = (at - a).dot(u);
                    let half = (range * range - ((at - a).length_squared() - t * t)).max(0.0);
                    let (t0, t1) = ((t - half.sqrt()).max(0.0), (t + half.sqrt()).min(length));
                    self.note_along(at, range, t1 - t0, step, |q| a + u * (t0 + q))
                }
                Primitive::Circle { center, radius } => {
                    // The arc within range, round the bearing of `at` from
                    // the centre, half an angle `half` either side.
                    let d = at.distance(center).max(1e-12);
                    let c = (d * d + radius * radius - range * range) / (2.0 * d * radius);
                    let half = c.clamp(-1.0, 1.0).acos();
                    let first = (at - center).angle() - half;
                    self.note_along(at, range, 2.0 * half * radius, step, |q| {
                        center + Vec2::from_angle(first + q / radius) * radius
                    })
                }
            };
        }
        looked
    }

    /// The points `point(q)` for q from 0 to `along` m, `step` apart (never
    /// more than 4,096), drawn where within `range` of `at`: how many it
    /// looked at.
    fn note_along(
        &mut self,
        at: Vec2,
        range: f64,
        along: f64,
        step: f64,
        point: impl Fn(f64) -> Vec2,
    ) -> usize {
        if !(along.is_finite() && along >= 0.0) {
            return 0;
        }
        let n = (along / step).ceil().clamp(1.0, 4096.0) as usize;
        for k in 0..=n {
            let p = point(along * k as f64 / n as f64);
            if p.distance(at) <= range + 1e-9 {
                self.note(p);
            }
        }
        n + 1
    }

    /// A surface point at `p` drawn on the map, unless its cell holds one
    /// already or it lies off the map: the least clearance it set in a
    /// cell it lowered, if any.
    pub fn note(&mut self, p: Vec2) -> Option<f64> {
        let (i, j) = self.map.cell_of(p)?;
        let k = j * self.map.nx + i;
        if self.hit[k] {
            return None;
        }
        self.hit[k] = true;
        self.drawn += 1;
        self.map.lower_round(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensing::RangeSensor;
    use crate::world::{Obstacle, World};

    fn region() -> Aabb {
        Aabb::around([Vec2::new(-5.0, -10.0), Vec2::new(25.0, 10.0)])
    }

    #[test]
    fn an_empty_map_is_open_and_a_seen_surface_closes_only_what_is_near_it() {
        let mut m = SensedMap::new(region(), 3.0);
        assert_eq!(m.map().clearance(Vec2::new(10.0, 0.0)), 3.0);
        let lowered = m.note(Vec2::new(10.0, 0.0)).expect("it lowers cells");
        assert!(lowered < m.map().cell, "the hit's own cell: {lowered}");
        // Cells near the point read their distance to it, within a cell.
        for (p, want) in [
            (Vec2::new(11.0, 0.0), 1.0),
            (Vec2::new(10.0, -2.0), 2.0),
            (Vec2::new(14.0, 0.0), 3.0),
        ] {
            let c = m.map().clearance(p);
            assert!((c - want).abs() <= m.map().cell, "{p:?}: {c} vs {want}");
        }
        // The same cell again draws nothing; off the map, nothing.
        assert_eq!(m.note(Vec2::new(10.0, 0.0)), None);
        assert_eq!(m.note(Vec2::new(100.0, 0.0)), None);
        assert_eq!(m.drawn(), 1);
    }

    #[test]
    fn a_scan_draws_the_side_of_a_disc_it_sees_and_not_the_far_side() {
        let disc = Obstacle::Circle {
            center: Vec2::new(4.5, 0.0),
            radius: 1.5,
        };
        let world = World::new(vec![disc]);
        let sensor = RangeSensor::default();
        let pose = Pose::new(0.0, 0.0, 0.0);
        let mut scan = Vec::new();
        sensor.scan(&world, pose, &mut scan);
        let mut m = SensedMap::new(region(), 3.0);
        assert!(m.note_scan(pose, &scan).is_some());
        let map = m.map();
        // The near surface reads as the known map's clearance.
        let near = Vec2::new(2.0, 0.0);
        assert!(
            (map.clearance(near) - 1.0).abs() <= map.cell,
            "{}",
            map.clearance(near)
        );
        // Behind the disc, unseen, it is more open than it is: optimistic.
        let far = Vec2::new(6.5, 0.0);
        assert!(map.clearance(far) > 0.9, "{}", map.clearance(far));
        // A second scan from the same place draws nothing new.
        assert_eq!(m.note_scan(pose, &scan), None);
    }

    #[test]
    fn a_proximity_reading_draws_what_lies_within_its_range() {
        // A follower at the origin beside a wall from (-5, 0.6) to (5, 0.6)
        // and a disc behind it: its proximity sensor (1 m) reads both; the
        // wall is drawn where it lies within 1 m, not beyond; the disc's
        // near side, not its far side.
        let world = World::new(vec![
            Obstacle::Segment {
                a: Vec2::new(-5.0, 0.6),
                b: Vec2::new(5.0, 0.6),
            },
            Obstacle::Circle {
                center: Vec2::new(0.0, -1.3),
                radius: 0.5,
            },
        ]);
        let mut near = Vec::new();
        world.append_surface_near(Vec2::ZERO, 1.0, &mut near);
        assert_eq!(near.len(), 2);
        let mut m = SensedMap::new(region(), 3.0);
        m.note_near(Vec2::ZERO, 1.0, &near);
        let map = m.map();
        let cell = map.cell;
        // On the wall, 0.7 m aside: drawn; 2 m aside: out of range, open.
        assert!(map.clearance(Vec2::new(0.7, 0.6)) <= cell);
        assert!(map.clearance(Vec2::new(3.0, 1.6)) > 1.0 - cell);
        // The disc's near side (0, -0.8) drawn, its far side (0, -1.8) not:
        // a point 0.5 m beyond the far side reads more open than it is.
        assert!(map.clearance(Vec2::new(0.0, -0.8)) <= cell);
        assert!(map.clearance(Vec2::new(0.0, -2.3)) > 1.0);
        assert!(m.drawn() > 10, "{}", m.drawn());
    }

    #[test]
    fn a_reading_of_a_long_wall_draws_only_what_lies_within_range() {
        // A wall 1,800 km long, 0.6 m off: only its metre or so within the
        // sensor's range is sampled and drawn (the whole wall was sampled
        // a cell apart, and a fuzzed world crawled).
        let world = World::new(vec![Obstacle::Segment {
            a: Vec2::new(-9.0e5, 0.6),
            b: Vec2::new(9.0e5, 0.6),
        }]);
        let mut near = Vec::new();
        world.append_surface_near(Vec2::ZERO, 1.0, &mut near);
        let mut m = SensedMap::new(region(), 3.0);
        let looked = m.note_near(Vec2::ZERO, 1.0, &near);
        let cell = m.map().cell;
        assert!(m.drawn() >= 2, "{}", m.drawn());
        // The 1.6 m of it within 1 m, a cell apart.
        assert!(
            looked as f64 <= 1.6 / cell + 2.0,
            "{looked} points looked at"
        );
        assert!(m.map().clearance(Vec2::new(0.7, 0.6)) <= cell);
    }
}
