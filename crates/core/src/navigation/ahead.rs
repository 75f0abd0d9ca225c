//! Following a route: the point ahead on it a robot steers for (pure
//! pursuit), as a leader follows its route and a rejoining follower its
//! own.

use crate::geometry::{nearest_on_segment, Vec2};

/// A route, as a robot follows it (a leader its own, a rejoining follower its way back to its slot).
#[derive(Clone, Copy, Debug)]
pub struct RouteAhead<'a> {
    /// From where the leader was when it was planned to the target.
    pub points: &'a [Vec2],
    /// How far ahead along it the leader steers, m.
    pub lookahead_m: f64,
}

impl RouteAhead<'_> {
    /// The point `lookahead_m` on along the route from its point nearest
    /// `at`; `None` when the route's end (the target) is within reach.
    pub fn carrot(&self, at: Vec2) -> Option<Vec2> {
        self.walk(at, None)
    }

    /// As [`Self::carrot`], round corners: the carrot goes no further
    /// than the first vertex where the route has turned more than
    /// [`CORNER_RAD`] from the way it goes where the robot is, so that the
    /// chord to the carrot does not cut across what the route turns round
    /// (the sharp tip of a polygon a follower's route hugs: the chord
    /// pressed the follower into the tip, turning on the spot for
    /// minutes). Vertices within `passed_m` of `at` count as passed.
    pub fn carrot_round_corners(&self, at: Vec2, passed_m: f64) -> Option<Vec2> {
        self.walk(at, Some(passed_m))
    }

    /// The walk along the route both carrots take; `corners`: stop at
    /// corners, those within this distance of `at` passed.
    fn walk(&self, at: Vec2, corners: Option<f64>) -> Option<Vec2> {
        let pts = self.points;
        let (mut k, mut from) = (0..pts.len().saturating_sub(1))
            .map(|k| (k, nearest_on_segment(at, pts[k], pts[k + 1])))
            .min_by(|a, b| a.1.distance(at).total_cmp(&b.1.distance(at)))?;
        let passed = corners.unwrap_or(0.0);
        while k + 2 < pts.len() && at.distance(pts[k + 1]) < passed {
            k += 1;
            from = pts[k];
        }
        let way = (pts[k + 1] - pts[k]).normalized_or_zero();
        let mut left = self.lookahead_m;
        while k + 1 < pts.len() {
            let step = from.distance(pts[k + 1]);
            if step >= left {
                return Some(from + (pts[k + 1] - from) * (left / step));
            }
            left -= step;
            let turn =
                |&p: &Vec2| (p - pts[k + 1]).normalized_or_zero().dot(way) < CORNER_RAD.cos();
            if corners.is_some() && pts.get(k + 2).is_some_and(turn) {
                return Some(pts[k + 1]);
            }
            from = pts[k + 1];
            k += 1;
        }
        None
    }
}

/// How far a route may turn before [`RouteAhead::carrot_round_corners`]
/// stops at the corner, rad (20°).
pub const CORNER_RAD: f64 = 0.35;
