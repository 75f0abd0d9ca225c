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
}
