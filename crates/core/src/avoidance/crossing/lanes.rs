//! Passages shared by squads (issue #16). A leader crossing a gap claims
//! it: every leader hears the others' claims (the gap, the way it is
//! crossed, since when, and whether in a lane). Two squads that cross one
//! gap in opposite ways pass as traffic does:
//!
//! - where the gap holds two lanes (each passable by the line, with
//!   [`LANE_SEP_M`] between them), each squad takes the half on its
//!   right, and its formation is chosen for that half
//!   ([`PassageFit::choose`](crate::formation::passage::PassageFit::choose));
//! - where it holds one, the squad that claimed it first holds it (the
//!   lower squad id when both claimed it at once) and the other waits
//!   short of the mouth, stood aside to its right, so that the squad
//!   coming through has its way out; it goes on when the claim ends, or
//!   after [`WAIT_MAX_S`] whatever happens.
//!
//! A lane is taken only before the leader enters the gap; one inside
//! already in the middle is waited for.

use super::{Crossing, CrossingEvent, CrossingParams, Goal, PilotInput, Stage};
use crate::avoidance::gap::{ray_spacing, Gap};
use crate::geometry::Vec2;
use crate::robot::{Pose, SquadId};

/// Room kept between two lanes of one gap, m.
pub const LANE_SEP_M: f64 = 0.1;

/// Two claims on gaps whose midpoints are this near are on one gap, m.
const SAME_GAP_M: f64 = 1.0;

/// A waiting squad goes on after this long, s, even if the claim it
/// waits for has not ended.
pub const WAIT_MAX_S: f64 = 60.0;

/// A waiting leader stands at least this far short of the gap's
/// midpoint, m.
const WAIT_BACK_M: f64 = 2.5;

/// A gap a squad's leader is crossing, as the other leaders hear it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Claim {
    pub squad: SquadId,
    /// The gap, its normal the way the squad crosses it.
    pub gap: Gap,
    /// When the crossing started, s.
    pub since: f64,
    /// In the lane on its right, or in the middle of the gap.
    pub lane: bool,
    /// The leader has entered the gap.
    pub inside: bool,
}

/// The right-hand lane of `gap`, crossed along its normal: its offset
/// from the gap's midpoint to the lane's middle along the right of the
/// crossing, m, and its width, m, out of `width` (the gap's width as
/// known).
pub fn right_lane(width: f64) -> (f64, f64) {
    let lane = 0.5 * (width - LANE_SEP_M);
    (0.5 * LANE_SEP_M + 0.5 * lane, lane)
}

/// The right of travel along `normal`.
fn right_of(normal: Vec2) -> Vec2 {
    Vec2::new(normal.y, -normal.x)
}

impl Crossing {
    /// The leader's claim on the gap it crosses, if it crosses one.
    pub fn claim(&self, squad: SquadId) -> Option<Claim> {
        let gap = self.gap.filter(|_| self.stage != Stage::Free)?;
        Some(Claim {
            squad,
            gap,
            since: self.started_t,
            lane: self.lane.is_some(),
            inside: self.stage == Stage::Through,
        })
    }

    /// The width of `gap` for certain from the leader (at its scan's
    /// resolution, and no wider than on its map), m, in its lane if it
    /// has taken one.
    pub(super) fn usable_width(&self, gap: &Gap, input: &PilotInput) -> f64 {
        let scanned = gap.least_width(input.pose.pos, ray_spacing(input.scan));
        let certain = scanned.min(self.map_width);
        match self.lane {
            Some(_) => right_lane(certain).1,
            None => certain,
        }
    }

    /// The point the leader steers through in `gap`: its midpoint, or its
    /// lane's.
    pub(super) fn through_point(&self, gap: &Gap) -> Vec2 {
        gap.mid + right_of(gap.normal) * self.lane.unwrap_or(0.0)
    }

    /// The point the leader steers for in gap `gap`, `s` m past its
    /// midpoint: on the way through (the gap's axis, or its lane's),
    /// `lookahead` ahead. Off to the side of the way through by more than
    /// the gap leaves room for (`passable`: the width a robot needs), the
    /// leader lines up on the axis first, no nearer the mouth than it is
    /// off it: it comes in at 45 degrees or less.
    pub(super) fn carrot(
        &self,
        gap: &Gap,
        s: f64,
        passable: f64,
        input: &PilotInput,
        params: &CrossingParams,
        bound: f64,
    ) -> Goal {
        let through = self.through_point(gap);
        let across = Vec2::new(-gap.normal.y, gap.normal.x);
        let off = across.dot(input.pose.pos - through).abs();
        let slack = 0.5 * (self.usable_width(gap, input) - passable);
        let along = match self.stage {
            Stage::Approach if off > slack => (s + params.lookahead_m).min(slack - off),
            // No farther than the axis bound ([`super::exit`]); a
            // bound that moves behind the leader (the passage read deeper)
            // holds it where it is, without turning back.
            _ => (s + params.lookahead_m).min(bound.max(s - 1.0)),
        };
        Goal::Waypoint(Pose {
            pos: through + gap.normal * along,
            theta: gap.normal.angle(),
        })
    }

    /// Another squad's claim on `gap`, crossed the other way.
    pub(super) fn opposing<'a>(gap: &Gap, input: &PilotInput<'a>) -> Option<&'a Claim> {
        (input.claims.iter()).find(|c| {
            c.squad != input.squad
                && c.gap.mid.distance(gap.mid) < SAME_GAP_M
                && c.gap.normal.dot(gap.normal) < 0.0
        })
    }

    /// The lane on the right of `gap`, taken if it is passable and
    /// `other`, crossing the other way, is not inside in the middle:
    /// whether it was.
    pub(super) fn take_lane(
        &mut self,
        gap: &Gap,
        other: &Claim,
        passable: f64,
        input: &PilotInput,
    ) -> bool {
        let scanned = gap.least_width(input.pose.pos, ray_spacing(input.scan));
        let (offset, lane) = right_lane(scanned.min(self.map_width));
        if lane < passable || other.inside && !other.lane {
            return false;
        }
        self.lane = Some(offset);
        self.least_width = self.least_width.min(lane);
        true
    }

    /// The gap being crossed is shared with a squad crossing it the other
    /// way: before the leader is in it, the lane on the right is taken
    /// (its formation chosen for it) if the gap holds two; else, if the
    /// other squad holds the gap, the crossing is given up for now
    /// ([`Self::give_way`]): whether it was.
    pub(super) fn share(
        &mut self,
        gap: &Gap,
        passable: f64,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) -> bool {
        if self.stage != Stage::Approach || self.lane.is_some() {
            return false;
        }
        let Some(other) = Self::opposing(gap, input) else {
            return false;
        };
        if self.take_lane(gap, other, passable, input) {
            let choice = input.fit.choose(self.usable_width(gap, input));
            self.want = (choice != input.fit.travel).then_some(choice);
            return false;
        }
        let holds = other.inside
            || other.since < self.started_t
            || other.since == self.started_t && other.squad < input.squad;
        let holds = holds && !self.waited_out(input.t);
        if holds {
            self.give_way(*gap, other.squad, input.t, params, events);
        }
        holds
    }

    /// Whether the leader is giving way to another squad.
    pub fn giving_way(&self) -> bool {
        self.yielding.is_some()
    }

    /// Whether the leader has given way for [`WAIT_MAX_S`] already: it
    /// goes on.
    pub(super) fn waited_out(&self, t: f64) -> bool {
        self.waiting_since.is_some_and(|w| t - w >= WAIT_MAX_S)
    }

    /// The leader gives way at `gap` to squad `to` from time `t` (said
    /// once): back to tracking, the
    /// passage's formation held until the hold is over (as for a gap
    /// refused on approach), waiting short of the mouth while the other
    /// squad's claim lasts ([`Self::waiting_goal`]).
    pub(super) fn give_way(
        &mut self,
        gap: Gap,
        to: SquadId,
        t: f64,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) {
        self.stage = Stage::Free;
        if self.yielding.is_none() {
            events.push(CrossingEvent::GaveWay { mid: gap.mid, to });
        }
        self.yielding = Some(gap);
        self.waiting_since.get_or_insert(t);
        self.drop_passage(t, params);
    }

    /// While the leader gives way, where it waits: short of the mouth by
    /// [`WAIT_BACK_M`] at least, and aside to its right by the width of a
    /// squad's corridor each side, so that the other squad comes out
    /// clear of its own. `None` once the other squad's claim has ended (or
    /// after [`WAIT_MAX_S`]): the gap is looked for again.
    pub(super) fn waiting_goal(&mut self, input: &PilotInput) -> Option<Goal> {
        let gap = self.yielding?;
        let since = self.waiting_since.unwrap_or(input.t);
        if input.t - since >= WAIT_MAX_S {
            self.yielding = None;
            return None;
        }
        if Self::opposing(&gap, input).is_none() {
            self.yielding = None;
            self.waiting_since = None;
            return None;
        }
        let s = gap.normal.dot(input.pose.pos - gap.mid);
        let back = s.min(-WAIT_BACK_M - input.corridor_half);
        let side = 2.0 * input.corridor_half;
        Some(Goal::Waypoint(Pose {
            pos: gap.mid + gap.normal * back + right_of(gap.normal) * side,
            theta: gap.normal.angle(),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{fit, input, scan, two_circles};
    use super::super::{gaps_in_scan, CrossingEvent};
    use super::*;
    use crate::formation::passage::PassageFit;

    #[test]
    fn two_lanes_split_the_gap_with_room_between() {
        let (offset, lane) = right_lane(2.1);
        assert!((lane - 1.0).abs() < 1e-12);
        // The lane's middle, less half the lane, leaves half the room
        // between lanes on the gap's midpoint side.
        assert!((offset - 0.5 * lane - 0.5 * LANE_SEP_M).abs() < 1e-12);
        // And its far edge is the gap's edge.
        assert!((offset + 0.5 * lane - 1.05).abs() < 1e-12);
        assert_eq!(right_of(Vec2::new(1.0, 0.0)), Vec2::new(0.0, -1.0));
    }

    /// The claim of squad `squad` on the gap the leader at `pose` sees in
    /// `world`, crossed the other way, since `since`.
    fn other_way(world: &crate::world::World, pose: Pose, squad: u32, since: f64) -> Claim {
        let g = gaps_in_scan(pose, &scan(world, pose))[0];
        Claim {
            squad: SquadId(squad),
            gap: Gap {
                normal: -g.normal,
                ..g
            },
            since,
            lane: false,
            inside: false,
        }
    }

    /// The leader at `pose` plans `steps` times from `t0`, 0.05 s apart,
    /// as squad `squad`, hearing `claims`: the last plan and every event.
    fn plans(
        c: &mut Crossing,
        world: &crate::world::World,
        pose: Pose,
        (t0, steps): (f64, usize),
        (squad, claims): (u32, &[Claim]),
    ) -> (super::super::Plan, Vec<CrossingEvent>) {
        let s = scan(world, pose);
        let p = super::super::CrossingParams::default();
        let mut events = Vec::new();
        let mut last = None;
        for k in 0..steps {
            let plan = c.plan(
                &PilotInput {
                    squad: SquadId(squad),
                    claims,
                    fit: PassageFit {
                        shrink_to: 0.6,
                        ..fit(1.3)
                    },
                    ..input(pose, &s, t0 + 0.05 * k as f64, &[])
                },
                &p,
            );
            events.extend(plan.events.iter().cloned());
            last = Some(plan);
        }
        (last.unwrap(), events)
    }

    #[test]
    fn a_gap_crossed_the_other_way_is_crossed_in_the_lane_on_the_right() {
        // 2.5 m: the travel formation (a 2.6 m corridor) fits the whole
        // gap shrunk, only the line its right half.
        let w = two_circles(2.5);
        let pose = Pose::new(2.0, 0.0, 0.0);
        let (alone, _) = plans(&mut Crossing::default(), &w, pose, (0.0, 5), (0, &[]));
        let Goal::Waypoint(through) = alone.goal else {
            panic!("{alone:?}")
        };
        assert!(through.pos.y.abs() < 0.05, "{through:?}");
        let shrunk = alone.formation.expect("the travel formation shrunk");
        assert_eq!(shrunk.formation, 0);
        assert!(shrunk.scale < 1.0, "{shrunk:?}");
        let claims = [other_way(&w, pose, 1, 0.0)];
        let (shared, events) = plans(&mut Crossing::default(), &w, pose, (0.0, 5), (0, &claims));
        let started = |e: &CrossingEvent| matches!(e, CrossingEvent::Started { .. });
        assert!(events.iter().any(started), "{events:?}");
        let Goal::Waypoint(lane) = shared.goal else {
            panic!("{shared:?}")
        };
        // The right of a leader heading +x is -y: the lane's middle is a
        // quarter of the gap off the midpoint.
        let (offset, _) = right_lane(2.5);
        assert!((lane.pos.y + offset).abs() < 0.1, "{lane:?}");
        let line = shared.formation.expect("the line in the lane");
        assert_eq!(line.formation, 1);
    }

    #[test]
    fn a_gap_of_one_lane_held_by_another_squad_is_waited_for_aside() {
        // 0.9 m: room for one line, none for two.
        let w = two_circles(0.9);
        let pose = Pose::new(2.0, 0.0, 0.0);
        let claims = [other_way(&w, pose, 1, -1.0)];
        let mut c = Crossing::default();
        let started = |e: &CrossingEvent| matches!(e, CrossingEvent::Started { .. });
        let (waiting, events) = plans(&mut c, &w, pose, (0.0, 10), (0, &claims));
        assert!(!events.iter().any(started), "{events:?}");
        assert_eq!(waiting.gap, None);
        let Goal::Waypoint(wait) = waiting.goal else {
            panic!("{waiting:?}")
        };
        // Short of the mouth (the gap's middle at x = 5), and on the right.
        assert!(wait.pos.x <= 5.0 - WAIT_BACK_M, "{wait:?}");
        assert!(wait.pos.y < -1.0, "{wait:?}");
        // The other squad through, the gap is taken.
        let (_, events) = plans(&mut c, &w, pose, (0.5, 5), (0, &[]));
        assert!(events.iter().any(started), "{events:?}");
    }

    #[test]
    fn of_two_claims_at_once_on_one_lane_the_lower_squad_holds_it() {
        let w = two_circles(0.9);
        let pose = Pose::new(2.0, 0.0, 0.0);
        for (own, other, holds) in [(1, 0, false), (0, 1, true)] {
            let mut c = Crossing::default();
            let (_, events) = plans(&mut c, &w, pose, (0.0, 3), (own, &[]));
            let started = |e: &CrossingEvent| matches!(e, CrossingEvent::Started { .. });
            assert!(events.iter().any(started), "{events:?}");
            // Both started at 0.1 s.
            let claims = [other_way(&w, pose, other, c.started_t)];
            let (plan, _) = plans(&mut c, &w, pose, (0.15, 1), (own, &claims));
            assert_eq!(plan.gap.is_some(), holds, "squad {own}: {plan:?}");
            assert_eq!(c.claim(SquadId(own)).is_some(), holds);
        }
    }

    #[test]
    fn a_squad_gives_way_no_longer_than_the_longest_wait() {
        let w = two_circles(0.9);
        let pose = Pose::new(2.0, 0.0, 0.0);
        let claims = [other_way(&w, pose, 1, -1.0)];
        let mut c = Crossing::default();
        let started = |e: &CrossingEvent| matches!(e, CrossingEvent::Started { .. });
        let (_, events) = plans(&mut c, &w, pose, (0.0, 5), (0, &claims));
        assert!(!events.iter().any(started), "{events:?}");
        let (_, events) = plans(&mut c, &w, pose, (WAIT_MAX_S + 0.5, 5), (0, &claims));
        assert!(events.iter().any(started), "{events:?}");
    }
}
