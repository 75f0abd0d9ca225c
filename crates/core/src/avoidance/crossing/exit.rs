//! How a crossing ends: when the leader and every follower are through
//! (then on to the next gap of a chain, or free), when the target has
//! stayed behind a gap crossed in the travel formation, or without the
//! followers that do not come through.
//!
//! Followers that do not come through (issue #15): the leader drives on
//! along a gap's axis no further than the formation needs for every slot
//! to be past the passage, its reach and [`SLACK_M`]. There (or at its
//! target, if that is nearer the mouth) it waits for
//! them (round a bend, measured along its trail, it goes on at its exit
//! heading meanwhile); one still not through after [`WAIT_S`] is stuck
//! (a concave obstacle's notch, a lost robot in its way), and the
//! crossing ends without it: it drops out of formation and rejoins on its
//! own route (`simulation/rejoin.rs`). Before, the leader drove on along
//! the axis for as long as one follower was not past, away from its
//! target for minutes (drawn worlds: a star-shaped polygon beside a gap).

use super::{Crossing, CrossingEvent, CrossingParams, Gap, Goal, PilotInput, Stage};

/// How much farther than its formation's reach past a passage the
/// leader goes while followers come through, m: they lag their slots.
pub(super) const SLACK_M: f64 = 2.0;

/// How long the leader waits at that bound for followers not yet through
/// before the crossing ends without them, s: longer than a follower takes
/// to drop out when stuck (rejoin's 5 s) and to come the slack.
pub const WAIT_S: f64 = 15.0;

/// A formation reaching farther than this behind its leader, m, leaves a
/// passage as a convoy ([`Crossing::leave_as_convoy`]).
pub const CONVOY_M: f64 = 10.0;

impl Crossing {
    /// Crossed in the travel formation (nothing to switch back), a gap the
    /// target has stayed `behind` for the hold time, further than the
    /// clearance, is left: driving on along its axis until the whole
    /// formation is past takes the squad away from the target.
    pub(super) fn leave_if_target_behind(
        &mut self,
        gap: &Gap,
        behind: bool,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) -> Option<Goal> {
        self.target_behind = (self.stage == Stage::Through && self.passage.is_none() && behind)
            .then(|| self.target_behind.unwrap_or(input.t));
        if !self
            .target_behind
            .is_some_and(|since| input.t - since >= params.hold_s)
        {
            return None;
        }
        self.target_behind = None;
        self.crossed.push(gap.mid);
        self.stage = Stage::Free;
        events.push(CrossingEvent::Ended { left_behind: 0 });
        Some(self.free_goal(input, params, events))
    }

    /// Whether the commanded formation reaches farther than [`CONVOY_M`]
    /// behind its leader: it would drive that far on along the gap's axis
    /// past the passage ([`Self::axis_bound`]), whatever the way to its
    /// target.
    pub(super) fn long(&self, input: &PilotInput) -> bool {
        self.commanded_reach(input) > CONVOY_M
    }

    /// How far behind its leader the commanded formation reaches, m: the
    /// passage's formation, or the travel formation, at its scale.
    fn commanded_reach(&self, input: &PilotInput) -> f64 {
        let c = self.passage.unwrap_or(input.fit.travel);
        let reach = input.fit.table.get(c.formation).map_or(0.0, |f| f.reach());
        reach * c.scale
    }

    /// The leader is out of a straight passage with followers still in
    /// it, and its formation is long: rather than drive its whole reach on
    /// along the gap's axis (tens of metres away from the target for a
    /// line of 30), it heads for its target (or its route's carrot) and
    /// the followers come through on its trail, as round a bend; the
    /// crossing ends when every one is out along the trail ([`super::bend`]).
    pub(super) fn leave_as_convoy(&mut self) {
        (self.bent, self.convoy) = (true, true);
        self.exit_arc = self.trail.length();
    }

    /// How far past the gap's midline, m, the leader drives along its
    /// axis: `clear` (past the passage itself), the commanded
    /// formation's reach at its scale and [`SLACK_M`].
    pub(super) fn axis_bound(&self, clear: f64, input: &PilotInput) -> f64 {
        clear + self.commanded_reach(input) + SLACK_M
    }

    /// The leader, `s` m past the gap's midline, at the axis bound or
    /// `at_target` (there it goes no further: a target near the mouth):
    /// whether it has waited so [`WAIT_S`] for the followers still `left`
    /// behind (the time kept from the first step of the wait).
    pub(super) fn waited_for_stragglers(
        &mut self,
        s: f64,
        bound: f64,
        left: usize,
        at_target: bool,
        t: f64,
    ) -> bool {
        if left == 0 || (s < bound - 1.0 && !at_target) {
            self.stragglers_since = None;
            return false;
        }
        let since = *self.stragglers_since.get_or_insert(t);
        t - since >= WAIT_S
    }

    /// The leader and its followers (but `left` of them) are through
    /// `gap`: the crossing ends, on to the next gap of a chain or free.
    pub(super) fn end_through(
        &mut self,
        gap: Gap,
        left: usize,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) -> Goal {
        self.crossed.push(gap.mid);
        self.stragglers_since = None;
        events.push(CrossingEvent::Ended { left_behind: left });
        if let Some(next) = self
            .ahead
            .take()
            .filter(|g| Self::uncleared(input, params, g))
        {
            return self.chain_to(next, input, params, events);
        }
        self.stage = Stage::Free;
        if self.passage.is_some() {
            self.last_switch_t = input.t;
        }
        self.free_goal(input, params, events)
    }
}

/// Within this distance of its target, m, a leader goes no further.
const AT_TARGET_M: f64 = 1.0;

impl PilotInput<'_> {
    /// Whether the leader is held at its target: at a still one. A target
    /// that moves leads the squad on, the followers with it (a target
    /// walking down a corridor was caught in it, and the crossing ended
    /// 15 s later with 19 followers in the corridor, told to take the
    /// triangle's slots).
    pub(super) fn at_target(&self) -> bool {
        self.target_still && self.target.distance(self.pose.pos) < AT_TARGET_M
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::input;
    use super::*;
    use crate::geometry::Vec2;
    use crate::robot::Pose;

    #[test]
    fn a_leader_is_held_only_at_a_still_target() {
        let pose = Pose::new(0.0, 0.0, 0.0);
        let near = Vec2::new(0.5, 0.0);
        let at = |target, target_still| PilotInput {
            target,
            target_still,
            ..input(pose, &[], 0.0, &[])
        };
        assert!(at(near, true).at_target());
        assert!(!at(near, false).at_target(), "a moving target leads on");
        assert!(!at(Vec2::new(3.0, 0.0), true).at_target(), "too far");
    }

    /// The leader driven down the axis of a 0.8 m gap between two discs
    /// (at x = 5) to x = 9, a follower left at the mouth, the target off
    /// the axis at (12, 4), with the tests' squad (`long`: the line of
    /// twelve at 1.5 m, 18 m long; else two robots): the last plan.
    fn out_of_the_gap(long: bool) -> crate::avoidance::crossing::Plan {
        use super::super::tests::{fit, scan, two_circles};
        use crate::formation::{trail::TrailMode, Formation, Shape};
        let w = two_circles(0.8);
        let params = CrossingParams::default();
        let mut fit = fit(1.3);
        if long {
            let line = Formation::build("line", &Shape::Line, 12, 1.5);
            let table = [fit.table[0].clone(), line];
            fit.table = Box::leak(Box::new(table));
        }
        let mut c = Crossing::default();
        let stuck = [Vec2::new(2.0, 0.0)];
        let mut last = None;
        for k in 0..=160 {
            let pose = Pose::new(1.0 + 0.05 * k as f64, 0.0, 0.0);
            let s = scan(&w, pose);
            let input = PilotInput {
                target: Vec2::new(12.0, 4.0),
                fit,
                ..input(pose, &s, 0.05 * k as f64, &stuck)
            };
            let plan = c.plan(&input, &params);
            if k == 0 {
                assert_eq!(plan.trail, TrailMode::Off);
            }
            last = Some(plan);
        }
        assert_ne!(c.stage, Stage::Free, "the follower is not through");
        last.unwrap()
    }

    #[test]
    fn a_long_formation_leaves_a_passage_as_a_convoy() {
        use crate::formation::trail::TrailMode;
        let heading = |plan: &crate::avoidance::crossing::Plan| match plan.goal {
            Goal::Waypoint(p) => p.theta,
            Goal::Target => (Vec2::new(12.0, 4.0) - Vec2::new(9.0, 0.0)).angle(),
        };
        // Two robots: on along the gap's axis, the follower placed by
        // eq 15 (the trail only recorded).
        let short = out_of_the_gap(false);
        assert_eq!(short.trail, TrailMode::Record, "{short:?}");
        assert!(heading(&short).abs() < 1e-9, "{short:?}");
        // The line of 18 m would drive that far on along the axis: it
        // heads for the target, its followers on its trail.
        let long = out_of_the_gap(true);
        assert_eq!(long.trail, TrailMode::Follow, "{long:?}");
        assert!(heading(&long) > 0.5, "toward (12, 4): {long:?}");
        assert!(long.formation.is_some(), "still in the line");
    }

    #[test]
    fn the_wait_counts_only_at_the_bound_and_with_followers_left() {
        let mut c = Crossing::default();
        assert!(
            !c.waited_for_stragglers(5.0, 10.0, 2, false, 0.0),
            "short of it"
        );
        assert!(c.stragglers_since.is_none());
        assert!(
            !c.waited_for_stragglers(9.5, 10.0, 2, false, 1.0),
            "there: starts"
        );
        assert!(!c.waited_for_stragglers(10.0, 10.0, 2, false, 1.0 + WAIT_S - 0.1));
        assert!(c.waited_for_stragglers(10.0, 10.0, 2, false, 1.0 + WAIT_S));
        assert!(
            !c.waited_for_stragglers(10.0, 10.0, 0, false, 100.0),
            "none left"
        );
        assert!(c.stragglers_since.is_none(), "reset");
        // Short of the bound but at its target: it waits there too.
        assert!(!c.waited_for_stragglers(3.0, 10.0, 1, true, 200.0));
        assert!(c.waited_for_stragglers(3.0, 10.0, 1, true, 200.0 + WAIT_S));
    }
}
