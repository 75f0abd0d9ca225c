//! Passages beyond one gap: gaps in a chain crossed as one passage (the
//! line held), and a passable gap seen beyond trigger range approached
//! rather than gone round.

use super::{Crossing, CrossingEvent, CrossingParams, Gap, Goal, PilotInput, Stage};
use crate::avoidance::gap::{gaps_into, ray_spacing};
use crate::sensing::Beam;
use crate::world::ObstacleId;

/// Whether gaps `a` and `b` have an obstacle in common.
fn shares_an_obstacle(a: &Gap, b: &Gap) -> bool {
    let (x, y) = a.obstacles;
    [b.obstacles.0, b.obstacles.1]
        .iter()
        .any(|&o| o == x || o == y)
}

impl Crossing {
    /// The next gap of a chain, once the crossing of `done` is over: one
    /// further along the way than `done` between two other obstacles (a
    /// gap between one of `done`'s and a disc beyond is no passage of
    /// the way), that needs the line and fits
    /// it, and that the leader or a follower has not yet cleared (its
    /// normal turned the way `done`'s points). Gaps closer together than
    /// the line is long are crossed as one passage: the line is held.
    pub(super) fn next_in_chain(
        &mut self,
        input: &PilotInput,
        params: &CrossingParams,
        done: Gap,
    ) -> Option<Gap> {
        let passable = 2.0 * (input.radius + params.margin_m);
        gaps_into(input.pose, input.scan, &mut self.gaps);
        let crossed = &self.crossed;
        (self.gaps.iter())
            .filter(|g| {
                !shares_an_obstacle(g, &done) && !crossed.iter().any(|m| m.distance(g.mid) < 1.0)
            })
            .filter(|g| g.width >= passable && !input.fit.travel_fits(g.width))
            .filter(|g| done.normal.dot(g.mid - done.mid) > 0.0 && input.on_route(g))
            .filter(|g| g.mid.distance(input.pose.pos) <= params.trigger_range_m)
            .map(|&g| {
                let normal = if g.normal.dot(done.normal) < 0.0 {
                    -g.normal
                } else {
                    g.normal
                };
                Gap { normal, ..g }
            })
            .filter(|g| Self::uncleared(input, params, g))
            .min_by(|a, b| {
                a.mid
                    .distance(done.mid)
                    .total_cmp(&b.mid.distance(done.mid))
            })
    }

    /// Whether the leader or a follower has not yet cleared gap `g`.
    pub(super) fn uncleared(input: &PilotInput, params: &CrossingParams, g: &Gap) -> bool {
        let clear = params.exit_clearance_m + input.radius;
        let mut members = std::iter::once(input.pose.pos).chain(input.followers.iter().copied());
        members.any(|p| g.normal.dot(p - g.mid) < clear)
    }

    /// The crossing goes on through `next`, in what fits it and the gaps
    /// before (the line held where it was).
    pub(super) fn chain_to(
        &mut self,
        next: Gap,
        input: &PilotInput,
        params: &CrossingParams,
        events: &mut Vec<CrossingEvent>,
    ) -> Goal {
        let s = next.normal.dot(input.pose.pos - next.mid);
        self.stage = if s > -input.radius {
            Stage::Through
        } else {
            Stage::Approach
        };
        self.gap = Some(next);
        self.lane = None;
        self.depth = 0.0;
        self.ahead = None;
        // What fits every gap of the chain so far.
        self.map_width = self.map_width.min(input.width_on_map(&next));
        let certain = next.least_width(input.pose.pos, ray_spacing(input.scan));
        self.least_width = self.least_width.min(certain.min(self.map_width));
        self.chained = true;
        self.want = Some(input.fit.choose(self.least_width));
        self.apply_want(input.t, params);
        events.push(CrossingEvent::Started {
            width: next.width,
            mid: next.mid,
            formation: self.want,
            lane: false,
        });
        self.crossing_goal(input, params, events)
    }

    /// Whether a passable pair is seen in the way beyond trigger range,
    /// or within it passable only as read (to be read again, closer); if
    /// so, `self.masked` holds the scan with its hits left out and
    /// `self.masked_ids` the obstacles left out.
    pub(super) fn mask_far_pairs(&mut self, input: &PilotInput, params: &CrossingParams) -> bool {
        let passable = 2.0 * (input.radius + params.margin_m);
        let (seen, refused) = (&self.seen, &self.refused);
        let far = |id: ObstacleId| {
            seen.iter().any(|s| {
                let (a, b) = s.gap.obstacles;
                (a == id || b == id)
                    && (s.ahead_far || (s.in_way && !s.sure))
                    && s.gap.width >= passable
                    && !refused.contains(&s.gap.obstacles)
            })
        };
        if !input.scan.iter().any(|b| b.obstacle.is_some_and(far)) {
            return false;
        }
        let max = input.scan.iter().map(|b| b.distance).fold(0.0, f64::max);
        self.masked.clear();
        self.masked_ids.clear();
        for b in input.scan {
            match b.obstacle {
                Some(id) if far(id) => {
                    if !self.masked_ids.contains(&id) {
                        self.masked_ids.push(id);
                    }
                    self.masked.push(Beam {
                        obstacle: None,
                        distance: max,
                        ..*b
                    });
                }
                _ => self.masked.push(*b),
            }
        }
        true
    }
}
