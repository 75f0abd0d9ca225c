//! Recovery (issue #15), as a mobile-robot stack's recovery behaviours: a
//! leader with a route that makes no headway for [`STUCK_S`] (it has
//! stayed within [`STUCK_MOVE_M`] of where it was, short of its target,
//! not giving way to another squad) follows its route alone for
//! [`FOLLOW_S`]: the local rule's goal (a detour, a gap's axis) is set
//! aside and the leader steers for the point ahead on the route, which
//! the map planned clear of everything it knows. The safety layer still
//! filters every command. Its way found, the local rule takes over again.
//!
//! What it undoes: a local rule torn between two goals (a detour one step,
//! the route the next) that turns the leader to and fro on the spot for
//! good; found in a cul-de-sac on a sensed map (`dead_end` 70, seed 2).

use crate::geometry::Vec2;

/// A leader that stays within [`STUCK_MOVE_M`] of one place for this long,
/// s, is stuck.
pub const STUCK_S: f64 = 10.0;
/// m: the least a leader crawling behind its followers moves in
/// [`STUCK_S`] is more (a tenth of cruise speed, 0.05 m/s or more).
pub const STUCK_MOVE_M: f64 = 0.3;
/// How long a stuck leader follows its route alone, s.
pub const FOLLOW_S: f64 = 5.0;
/// Within this distance of its target, m, a leader is not stuck: it is
/// there, or waits for its squad to form round it.
pub const ARRIVED_M: f64 = 2.0;
/// How long a leader may wait for its followers without headway, s,
/// before it counts as stuck all the same: a wait that never ends is a
/// stall. Found on a fresh world (`rooms-17`, seed 4): a leader pressed
/// against a wall its target had passed through, waiting for followers
/// whose slots lay beyond the wall, for a minute and more, the
/// followers on routes round to slots they never reached.
pub const WAIT_S: f64 = 30.0;

/// A leader's headway, watched.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recovery {
    /// Where it was when the watch began, and when, s.
    anchor: Vec2,
    since: f64,
    /// It follows its route alone until then, s.
    until: f64,
}

impl Default for Recovery {
    fn default() -> Self {
        Recovery {
            anchor: Vec2::new(f64::NAN, f64::NAN),
            since: 0.0,
            until: f64::NEG_INFINITY,
        }
    }
}

/// What the watch concluded this step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Headway {
    /// The local rule decides.
    Local,
    /// Stuck just now: the route alone, from this step.
    Stuck,
    /// Following the route alone.
    Following,
}

impl Recovery {
    /// The watch at time `t`, the leader at `pos`, `to_target` m from its
    /// target; `held` while it may stand still (it gives way, or has no
    /// route to follow): the watch starts afresh; `waiting` while it
    /// waits for its followers: stuck only after [`WAIT_S`].
    pub fn watch(
        &mut self,
        t: f64,
        pos: Vec2,
        to_target: f64,
        (held, waiting): (bool, bool),
    ) -> Headway {
        if t < self.until {
            return Headway::Following;
        }
        // A fresh watch (no anchor yet: NaN) counts as moved.
        let moved = pos.distance(self.anchor) >= STUCK_MOVE_M || self.anchor.x.is_nan();
        if moved || held || to_target <= ARRIVED_M {
            self.anchor = pos;
            self.since = t;
            return Headway::Local;
        }
        if t - self.since < if waiting { WAIT_S } else { STUCK_S } {
            return Headway::Local;
        }
        self.until = t + FOLLOW_S;
        self.anchor = pos;
        self.since = self.until;
        Headway::Stuck
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_leader_still_for_the_stuck_time_follows_its_route_for_a_while() {
        let mut r = Recovery::default();
        let at = Vec2::new(1.0, 2.0);
        let dt = 0.05;
        let mut t = 0.0;
        let mut first = None;
        while t < 30.0 {
            // Creeping: less than the stuck distance in the stuck time.
            let pos = at + Vec2::new(0.02 * t, 0.0);
            match r.watch(t, pos, 10.0, (false, false)) {
                Headway::Stuck => {
                    first.get_or_insert(t);
                }
                Headway::Following => {
                    let since = first.expect("stuck before following");
                    assert!(t - since < FOLLOW_S + 1e-9);
                }
                Headway::Local => {}
            }
            t += dt;
        }
        let first = first.expect("found stuck");
        assert!((first - STUCK_S).abs() < 2.0 * dt, "{first}");
    }

    #[test]
    fn a_leader_that_moves_is_held_or_has_arrived_is_not_stuck() {
        for (speed, to_target, held) in [(0.05, 10.0, false), (0.0, 1.0, false), (0.0, 10.0, true)]
        {
            let mut r = Recovery::default();
            let mut t = 0.0;
            while t < 40.0 {
                let pos = Vec2::new(speed * t, 0.0);
                assert_eq!(
                    r.watch(t, pos, to_target, (held, false)),
                    Headway::Local,
                    "{speed} {to_target} {held} at {t}"
                );
                t += 0.05;
            }
        }
    }

    #[test]
    fn a_wait_for_followers_without_headway_ends_as_stuck() {
        let mut r = Recovery::default();
        let (mut t, mut first) = (0.0, None);
        while t < 40.0 {
            if r.watch(t, Vec2::new(3.0, 1.0), 10.0, (false, true)) == Headway::Stuck {
                first.get_or_insert(t);
            }
            t += 0.05;
        }
        let first = first.expect("stuck at last");
        assert!((first - WAIT_S).abs() < 0.1, "{first}");
    }
}
