//! A passage that bends: past a gap's bottleneck the way on along its
//! axis is blocked (the outer wall of an L-shaped corridor, a disc after
//! the gap) and the leader turns off it. From then on the gap's axis says
//! nothing of where the passage goes, so the crossing is measured along
//! the leader's own trail instead:
//!
//! - the line is commanded (a triangle turning in a corridor sweeps both
//!   walls), and the followers follow the leader's trail
//!   ([`TrailMode::Follow`]) rather than eq 15's points, which cut the
//!   corner into the inside wall;
//! - the leader heads for the target (or its route's carrot) by the free
//!   direction nearest to it, a corridor one robot wide;
//! - the passage goes on while surfaces on both sides are within the
//!   travel formation's half-width of the leader; the crossing ends when the
//!   leader and every follower are `exit_clearance_m` further along the
//!   trail than where that last was so, and the hold time is over.

use super::{hit_points, Crossing, CrossingEvent, CrossingParams, Gap, Goal, PilotInput, Stage};
use crate::avoidance::detour::detour_bearing;
use crate::geometry::{nearest_on_segment, wrap_angle, Vec2};
use crate::robot::Pose;

impl Crossing {
    /// Whether, past the bottleneck of `gap`, the way on along its axis is
    /// blocked by an obstacle other than the pair's (whose own walls run
    /// alongside): as far ahead as the carrot the leader would steer for.
    pub(super) fn blocked_ahead(input: &PilotInput, params: &CrossingParams, gap: &Gap) -> bool {
        let pose = input.pose;
        let half = input.radius + params.margin_m;
        let ahead = pose.pos + gap.normal * params.lookahead_m;
        let (a, b) = gap.obstacles;
        hit_points(pose, input.scan)
            .filter(|&(_, id)| id != a && id != b)
            .any(|(p, _)| p.distance(nearest_on_segment(p, pose.pos, ahead)) < half)
    }

    /// Whether the leader is still in a passage: surfaces on both sides,
    /// nearer together than the travel formation's width (one disc beside
    /// it is no passage). The nearest on each side, summed: a leader off
    /// the middle of a corridor narrower than its formation is still in it.
    fn walled_in(input: &PilotInput) -> bool {
        let pose = input.pose;
        let heading = Vec2::from_angle(pose.theta);
        let (mut left, mut right) = (f64::INFINITY, f64::INFINITY);
        for (h, _) in hit_points(pose, input.scan) {
            let rel = h - pose.pos;
            let (d, across) = (rel.length(), heading.cross(rel));
            if across >= 0.0 {
                left = left.min(d);
            }
            if across <= 0.0 {
                right = right.min(d);
            }
        }
        left + right < 2.0 * input.corridor_half
    }

    /// The passage turns off the gap's axis here: the crossing goes on
    /// along the trail, in the line.
    pub(super) fn bend(&mut self, input: &PilotInput, params: &CrossingParams) {
        self.bent = true;
        self.exit_arc = self.trail.length();
        // Round a bend, the narrowest: the line.
        self.want = Some(input.fit.choose(0.0));
        self.apply_want(input.t, params);
    }

    /// One step of a bent crossing.
    pub(super) fn bent_goal(
        &mut self,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) -> Goal {
        let pose = input.pose;
        if Self::walled_in(input) {
            self.exit_arc = self.trail.length();
        }
        let clear = self.exit_arc + params.exit_clearance_m + input.radius;
        let trail = &self.trail;
        let leader_out = trail.length() > clear;
        // Followers still in it once the leader is the formation's reach
        // out, and waited for there: stuck; they rejoin ([`super::exit`]).
        // A leader held at its target inside the passage (walled in by
        // clutter round the target) waits so too, then ends it.
        let left = input
            .followers
            .iter()
            .filter(|&&f| trail.arc_of(f) <= clear)
            .count();
        let (arc, bound) = (trail.length(), self.axis_bound(clear, input));
        let held = !leader_out && input.at_target();
        let waited = (held || leader_out && left > 0)
            && self.waited_for_stragglers(arc, bound, left.max(1), input.at_target(), input.t);
        let out = (leader_out && left == 0) || waited;
        if out && (self.passage.is_none() || input.t - self.last_switch_t >= params.hold_s) {
            if let Some(gap) = self.gap {
                self.crossed.push(gap.mid);
            }
            events.push(CrossingEvent::Ended { left_behind: left });
            self.stragglers_since = None;
            self.stage = Stage::Free;
            (self.bent, self.convoy) = (false, false);
            self.exit_heading = None;
            if self.passage.is_some() {
                self.last_switch_t = input.t;
            }
            return self.free_goal(input, params, events);
        }
        // Out of the passage with followers still in it: on the way it
        // came out, as a straight crossing goes on along its gap's axis,
        // rather than stopping at a target near the mouth with the line's
        // tail inside. A convoy heads for its target, and goes on so only
        // once it is held there.
        let on = !self.convoy || self.exit_heading.is_some() || input.at_target();
        self.exit_heading = if leader_out && on {
            self.exit_heading.or(Some(pose.theta))
        } else {
            None
        };
        let toward = match self.exit_heading {
            Some(h) => pose.pos + Vec2::from_angle(h) * input.target.distance(pose.pos).max(1.0),
            None => input.target,
        };
        let half = input.radius + params.margin_m;
        // A corner close ahead leaves no straight stretch of the full
        // reach free: then a shorter one.
        let reaches = [2.0, 1.0, 0.5].map(|k| k * params.lookahead_m);
        let Some(b) = reaches
            .iter()
            .find_map(|&reach| detour_bearing(pose, input.scan, &[], toward, half, reach, None))
        else {
            return self.turn_on_the_spot(input);
        };
        self.spin = 0.0;
        let heading = pose.theta + b;
        let reach = 2.0 * params.lookahead_m;
        Goal::Waypoint(Pose {
            pos: pose.pos + Vec2::from_angle(heading) * reach,
            theta: wrap_angle(heading),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{fit, scan};
    use super::super::{Crossing, CrossingParams, PilotInput};
    use crate::avoidance::crossing::CrossingEvent;
    use crate::formation::trail::TrailMode;
    use crate::geometry::Vec2;
    use crate::robot::Pose;
    use crate::world::{Obstacle, World};

    /// An L-shaped corridor 1.2 m wide: east along y = 0 from x = 4 to
    /// the turn at x = 8.6, then north up to y = 5.6.
    fn l_corridor() -> World {
        let rect = |x0: f64, y0: f64, x1: f64, y1: f64| Obstacle::Polygon {
            points: vec![
                Vec2::new(x0, y0),
                Vec2::new(x1, y0),
                Vec2::new(x1, y1),
                Vec2::new(x0, y1),
            ],
        };
        World::new(vec![
            rect(4.0, 0.6, 8.0, 5.6),
            rect(4.0, -1.1, 9.7, -0.6),
            rect(9.2, -0.6, 9.7, 5.6),
        ])
    }

    /// The corridor's centre line, a point every 5 cm, with the heading.
    fn centre_line() -> Vec<Pose> {
        let mut out: Vec<Pose> = (0..=152)
            .map(|k| Pose::new(1.0 + k as f64 * 0.05, 0.0, 0.0))
            .collect();
        out.extend((1..=240).map(|k| Pose::new(8.6, k as f64 * 0.05, std::f64::consts::FRAC_PI_2)));
        out
    }

    #[test]
    fn a_bent_passage_is_followed_on_the_trail_and_ends_when_all_are_out() {
        let w = l_corridor();
        let p = CrossingParams::default();
        let mut c = Crossing::default();
        let target = Vec2::new(8.6, 14.0);
        let path = centre_line();
        // A follower that stays at the first leg's mouth.
        let stuck = [Vec2::new(4.5, 0.0)];
        let (mut followed, mut ended) = (None, false);
        for (k, &pose) in path.iter().enumerate() {
            let s = scan(&w, pose);
            let input = PilotInput {
                t: k as f64 * 0.1,
                pose,
                radius: 0.15,
                scan: &s,
                target,
                corridor_half: 1.3,
                fit: fit(1.3),
                followers: &stuck,
                neighbours: &[],
                route: None,
                map: None,
                squad: crate::robot::SquadId(0),
                claims: &[],
                target_still: true,
            };
            let plan = c.plan(&input, &p);
            ended |= plan
                .events
                .contains(&CrossingEvent::Ended { left_behind: 0 });
            if plan.trail == TrailMode::Follow && followed.is_none() {
                assert!(plan.formation.is_some(), "the line is held round the bend");
                followed = Some(pose);
            }
        }
        let at = followed.expect("the passage bends: the followers follow the trail");
        assert!(
            at.pos.x > 7.0 && at.pos.y < 0.5,
            "the bend is seen at the turn: {at:?}"
        );
        assert!(
            !ended,
            "a follower still in the first leg: the crossing goes on"
        );
        // The follower comes out too, along the trail.
        let last = *path.last().unwrap();
        let s = scan(&w, last);
        let out = [Vec2::new(8.6, last.pos.y - 1.0)];
        let input = PilotInput {
            t: 100.0,
            pose: last,
            radius: 0.15,
            scan: &s,
            target,
            corridor_half: 1.3,
            fit: fit(1.3),
            followers: &out,
            neighbours: &[],
            route: None,
            map: None,
            squad: crate::robot::SquadId(0),
            claims: &[],
            target_still: true,
        };
        let plan = c.plan(&input, &p);
        assert!(
            plan.events
                .contains(&CrossingEvent::Ended { left_behind: 0 }),
            "{plan:?}"
        );
        assert_eq!(plan.trail, TrailMode::Off);
    }

    #[test]
    fn a_leader_off_the_middle_of_a_narrow_corridor_is_still_in_it() {
        // bend-71, seed 4: a corridor 1.37 m wide, the formation 1.5 m;
        // the leader 0.07 m left of the middle had the right wall 0.754 m
        // off, over the half-width, and the crossing ended with its
        // followers still inside.
        let w = World::new(vec![
            Obstacle::Polygon {
                points: vec![
                    Vec2::new(0.0, -3.0),
                    Vec2::new(7.2066, -3.0),
                    Vec2::new(7.2066, 3.0),
                    Vec2::new(0.0, 3.0),
                ],
            },
            Obstacle::Polygon {
                points: vec![
                    Vec2::new(8.5742, -3.0),
                    Vec2::new(12.0, -3.0),
                    Vec2::new(12.0, 3.0),
                    Vec2::new(8.5742, 3.0),
                ],
            },
        ]);
        let pose = Pose::new(7.82, 0.0, std::f64::consts::FRAC_PI_2);
        let s = scan(&w, pose);
        let input = |corridor_half| PilotInput {
            t: 0.0,
            pose,
            radius: 0.15,
            scan: &s,
            target: Vec2::new(7.9, 10.0),
            corridor_half,
            fit: fit(corridor_half),
            followers: &[],
            neighbours: &[],
            route: None,
            map: None,
            squad: crate::robot::SquadId(0),
            claims: &[],
            target_still: true,
        };
        assert!(Crossing::walled_in(&input(0.75)));
        // A corridor wider than the formation is no passage.
        assert!(!Crossing::walled_in(&input(0.6)));
    }
}
