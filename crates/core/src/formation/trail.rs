//! A formation along the leader's path: where a passage bends, a line
//! held in the leader's frame (eq 15) cuts the corner into the inside
//! wall; its robots follow the leader's own trail instead, each at its
//! slot's distance behind the leader measured along the path (a slot at
//! (x, y) in the leader's frame: -x along the trail, y across it). On a
//! straight trail this is eq 15's point exactly.
//!
//! The leader measures a bent passage along the same trail: how far along
//! its path a follower has come ([`Trail::arc_of`]).

use crate::geometry::{nearest_on_segment, Vec2};
use crate::robot::Pose;

use super::Slot;

/// Spacing of the trail's points, m: finer than a robot's radius.
pub const TRAIL_SPACING_M: f64 = 0.1;

/// What the leader tells its followers of its trail.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TrailMode {
    /// No passage: the trail is forgotten.
    #[default]
    Off,
    /// In a passage: remember the leader's path, hold eq 15's slots.
    Record,
    /// In a passage that bends: follow the leader's path.
    Follow,
}

/// A path as points at least [`TRAIL_SPACING_M`] apart, with the arc
/// length at each.
#[derive(Clone, Debug, Default)]
pub struct Trail {
    points: Vec<Vec2>,
    arcs: Vec<f64>,
}

impl Trail {
    pub fn clear(&mut self) {
        self.points.clear();
        self.arcs.clear();
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The path's length, m.
    pub fn length(&self) -> f64 {
        self.arcs.last().copied().unwrap_or(0.0)
    }

    /// Adds `p` once it is a spacing on from the last point.
    pub fn push(&mut self, p: Vec2) {
        match self.points.last() {
            None => {
                self.points.push(p);
                self.arcs.push(0.0);
            }
            Some(&last) => {
                let d = last.distance(p);
                if d >= TRAIL_SPACING_M {
                    self.points.push(p);
                    self.arcs.push(self.length() + d);
                }
            }
        }
    }

    /// The arc length of the trail's point nearest `p` (0 with no trail).
    pub fn arc_of(&self, p: Vec2) -> f64 {
        let pts = &self.points;
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..pts.len().saturating_sub(1) {
            let q = nearest_on_segment(p, pts[k], pts[k + 1]);
            let d = q.distance(p);
            if d < best.0 {
                best = (d, self.arcs[k] + q.distance(pts[k]));
            }
        }
        best.1
    }

    /// The point `back` metres behind `head` (where the leader is now)
    /// along the trail, heading along it; before the trail's start, on
    /// along its first stretch's line. `None` with fewer than two points.
    pub fn behind(&self, head: Vec2, back: f64) -> Option<Pose> {
        let pts = &self.points;
        let n = pts.len();
        if n < 2 {
            return None;
        }
        // The leader's last stretch, from the last point to where it is.
        let tail = head.distance(pts[n - 1]);
        if back <= tail && tail > 0.0 {
            let dir = (head - pts[n - 1]) * (1.0 / tail);
            return Some(Pose {
                pos: head - dir * back,
                theta: dir.angle(),
            });
        }
        let want = self.length() + tail - back;
        // The stretch holding arc `want` (binary search on the arcs).
        let k = self.arcs.partition_point(|&a| a <= want).clamp(1, n - 1);
        let (a, b) = (pts[k - 1], pts[k]);
        let seg = b - a;
        let len = self.arcs[k] - self.arcs[k - 1];
        let along = want - self.arcs[k - 1];
        Some(Pose {
            pos: a + seg * (along / len),
            theta: seg.angle(),
        })
    }

    /// The desired point of `slot` (already scaled and rotated) on the
    /// trail behind a leader at `head`: -x along, y across.
    pub fn slot_point(&self, head: Vec2, slot: Slot) -> Option<Pose> {
        let off = slot.offset();
        let at = self.behind(head, -off.x)?;
        let across = Vec2::from_angle(at.theta + std::f64::consts::FRAC_PI_2);
        Some(Pose {
            pos: at.pos + across * off.y,
            theta: at.theta,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn l_shape() -> Trail {
        // 3 m east, then 3 m north.
        let mut t = Trail::default();
        for k in 0..=12 {
            t.push(Vec2::new(k as f64 * 0.25, 0.0));
        }
        for k in 1..=12 {
            t.push(Vec2::new(3.0, k as f64 * 0.25));
        }
        t
    }

    #[test]
    fn on_a_straight_trail_the_point_is_eq_15s() {
        let mut t = Trail::default();
        for k in 0..=20 {
            t.push(Vec2::new(k as f64 * 0.25, 1.0));
        }
        let head = Vec2::new(5.05, 1.0);
        let slot = Slot::new(2.0, 170f64.to_radians());
        let leader = Pose::new(head.x, head.y, 0.0);
        let eq15 = super::super::gradient::desired_point(leader, slot);
        let p = t.slot_point(head, slot).unwrap();
        assert!(p.pos.distance(eq15) < 1e-9, "{p:?} vs {eq15:?}");
        assert!(p.theta.abs() < 1e-12);
    }

    #[test]
    fn behind_a_bend_the_point_stays_on_the_path() {
        let t = l_shape();
        let head = Vec2::new(3.0, 3.0);
        // 4 m back: 3 m down the second leg, 1 m back along the first.
        let p = t.behind(head, 4.0).unwrap();
        assert!(p.pos.distance(Vec2::new(2.0, 0.0)) < 1e-9, "{p:?}");
        assert!(p.theta.abs() < 1e-9);
        let q = t.behind(head, 1.0).unwrap();
        assert!(q.pos.distance(Vec2::new(3.0, 2.0)) < 1e-9, "{q:?}");
        assert!((q.theta - PI / 2.0).abs() < 1e-9);
        // Eq 15 would put it at (3, 2) too, but at 4 m at (3, -1): in
        // the wall outside the first leg.
    }

    #[test]
    fn before_the_start_it_goes_on_along_the_first_stretch() {
        let t = l_shape();
        let p = t.behind(Vec2::new(3.0, 3.0), 8.0).unwrap();
        assert!(p.pos.distance(Vec2::new(-2.0, 0.0)) < 1e-9, "{p:?}");
    }

    #[test]
    fn arc_of_measures_along_the_path() {
        let t = l_shape();
        assert!((t.arc_of(Vec2::new(1.5, -0.2)) - 1.5).abs() < 1e-9);
        assert!((t.arc_of(Vec2::new(3.3, 2.0)) - 5.0).abs() < 1e-9);
        assert!((t.length() - 6.0).abs() < 1e-9);
    }

    #[test]
    fn points_closer_than_the_spacing_are_not_kept() {
        let mut t = Trail::default();
        t.push(Vec2::new(0.0, 0.0));
        t.push(Vec2::new(0.05, 0.0));
        assert_eq!(t.length(), 0.0);
        t.push(Vec2::new(0.1, 0.0));
        assert!((t.length() - 0.1).abs() < 1e-12);
        t.clear();
        assert!(t.is_empty());
        assert!(t.behind(Vec2::ZERO, 1.0).is_none());
    }
}
