//! A formation that fits where the squad waits. A target that stops near
//! an obstacle leaves the leader on it with the heading it came in with,
//! and the slots behind it (eq 15) may lie in the obstacle: the followers
//! press against it and the formation is never restored. At a still
//! target the leader turns, on the spot, to the heading nearest its own
//! whose slots are all clear of what it has seen, and holds it.
//!
//! What it has seen: the hits of its range scans near the target, kept as
//! cells of a small local map (its scan looks ahead; what lies behind it
//! now it saw on the way in).

use std::collections::HashSet;

use crate::geometry::{wrap_angle, Vec2};
use crate::robot::Pose;
use crate::sensing::Beam;

use super::{gradient, Formation};

/// Side of a cell of the local map, m.
const CELL_M: f64 = 0.1;

/// Headings looked at, a full turn: every 10 degrees.
const HEADINGS: usize = 36;

/// The leader's memory of what it saw near the target, and the heading
/// it chose to wait at.
#[derive(Clone, Debug, Default)]
pub struct RestFit {
    cells: HashSet<(i32, i32)>,
    /// The heading chosen, while the target stays still.
    pub heading: Option<f64>,
    /// Whether the slots were taken afresh at it.
    reassigned: bool,
}

fn cell_of(p: Vec2) -> (i32, i32) {
    ((p.x / CELL_M).floor() as i32, (p.y / CELL_M).floor() as i32)
}

impl RestFit {
    /// Notes this scan's hits within `within` m of `centre`.
    pub fn note(&mut self, pose: Pose, scan: &[Beam], centre: Vec2, within: f64) {
        // A hit within `within` of the centre is that near its range too:
        // the others are passed over before any trigonometry.
        let d = pose.pos.distance(centre);
        let near = |b: &&Beam| b.obstacle.is_some() && (b.distance - d).abs() <= within;
        for b in scan.iter().filter(near) {
            let h = pose.pos + Vec2::from_polar(pose.theta + b.bearing, b.distance);
            if h.distance(centre) <= within {
                self.cells.insert(cell_of(h));
            }
        }
    }

    /// The target moves again: no heading is held (what was seen stays).
    pub fn release(&mut self) {
        self.heading = None;
        self.reassigned = false;
    }

    /// Whether the leader, at heading `theta`, has just turned to the
    /// heading held (within `tolerance` rad): true once, when its
    /// followers should take the slots afresh.
    pub fn just_turned(&mut self, theta: f64, tolerance: f64) -> bool {
        let turned = !self.reassigned
            && self
                .heading
                .is_some_and(|h| wrap_angle(h - theta).abs() < tolerance);
        self.reassigned |= turned;
        turned
    }

    /// Whether a surface seen lies within `clear` m of `p`.
    pub fn blocked(&self, p: Vec2, clear: f64) -> bool {
        let r = (clear / CELL_M).ceil() as i32 + 1;
        let (cx, cy) = cell_of(p);
        (-r..=r).any(|dx| {
            (-r..=r).any(|dy| {
                let c = (cx + dx, cy + dy);
                let centre = Vec2::new((c.0 as f64 + 0.5) * CELL_M, (c.1 as f64 + 0.5) * CELL_M);
                // The cell's nearest point to p, within half a cell.
                self.cells.contains(&c) && centre.distance(p) <= clear + 0.5 * CELL_M
            })
        })
    }

    /// How many slots of `formation` (at `scale`, `rotation`) would be
    /// blocked for a leader at `at` with heading `theta`.
    fn blocked_slots(
        &self,
        formation: &Formation,
        (scale, rotation): (f64, f64),
        at: Pose,
        clear: f64,
    ) -> usize {
        formation
            .slots
            .iter()
            .map(|&s| gradient::desired_point(at, gradient::commanded(s, scale, rotation)))
            .filter(|&p| self.blocked(p, clear))
            .count()
    }

    /// The heading to wait at for a leader at `at`: its own if every slot
    /// is clear by `clear` m, else the nearest to it with the fewest slots
    /// blocked (none, where one exists).
    pub fn heading_for(
        &self,
        formation: &Formation,
        scale_rotation: (f64, f64),
        at: Pose,
        clear: f64,
    ) -> f64 {
        let count =
            |theta: f64| self.blocked_slots(formation, scale_rotation, Pose { theta, ..at }, clear);
        let mut best = (count(at.theta), 0.0, at.theta);
        if best.0 == 0 {
            return at.theta;
        }
        for k in 1..HEADINGS {
            // Outward from its own heading: +10, -10, +20, ...
            let step = k.div_ceil(2) as f64 * std::f64::consts::TAU / HEADINGS as f64;
            let off = if k % 2 == 1 { step } else { -step };
            let theta = wrap_angle(at.theta + off);
            let n = count(theta);
            if n < best.0 {
                best = (n, off.abs(), theta);
                if n == 0 {
                    break;
                }
            }
        }
        best.2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::Shape;
    use crate::sensing::RangeSensor;
    use crate::world::{Obstacle, World};

    #[test]
    fn a_disc_behind_the_leader_turns_it_to_a_heading_that_fits() {
        // A leader at the origin heading east; a disc where its triangle's
        // left rear slots would be.
        let world = World::new(vec![Obstacle::Circle {
            center: Vec2::new(-1.2, 0.8),
            radius: 0.5,
        }]);
        let f = Formation::build("triangle", &Shape::Triangle, 5, 1.0);
        let mut fit = RestFit::default();
        let sensor = RangeSensor {
            rays: 181,
            fov: std::f64::consts::PI,
            max_range: 6.0,
        };
        // It saw the disc on the way in, facing west of it, then east.
        let mut scan = Vec::new();
        for theta in [std::f64::consts::PI, 0.0] {
            let pose = Pose::new(0.0, 0.0, theta);
            sensor.scan(&world, pose, &mut scan);
            fit.note(pose, &scan, Vec2::ZERO, 4.0);
        }
        let at = Pose::new(0.0, 0.0, 0.0);
        let clear = 0.25;
        assert!(fit.blocked_slots(&f, (1.0, 0.0), at, clear) > 0);
        let h = fit.heading_for(&f, (1.0, 0.0), at, clear);
        assert!(h.abs() > 0.1, "it turns: {h}");
        assert_eq!(
            fit.blocked_slots(&f, (1.0, 0.0), Pose { theta: h, ..at }, clear),
            0
        );
        // Nothing seen: it keeps its heading.
        let empty = RestFit::default();
        assert_eq!(empty.heading_for(&f, (1.0, 0.0), at, clear), 0.0);
    }

    #[test]
    fn blocked_is_within_the_clearance_of_a_seen_surface() {
        let mut fit = RestFit::default();
        fit.cells.insert(cell_of(Vec2::new(1.0, 1.0)));
        assert!(fit.blocked(Vec2::new(1.2, 1.0), 0.25));
        assert!(!fit.blocked(Vec2::new(1.6, 1.0), 0.25));
    }
}
