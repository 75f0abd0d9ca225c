//! Rejoin, a recovery behaviour (issue #15): a follower that makes no
//! headway toward its slot for [`STUCK_S`], and has stayed within
//! [`STUCK_MOVE_M`] of where it was all that time (a lost robot plugs the
//! passage it was crossing, a disc stands between it and its slot, it
//! is wedged) drops out of formation. It plans its own route to its slot
//! point on its squad's map (the world's, or the one its leader draws),
//! the lost robots on it as discs to keep off, follows the route, and
//! takes its slot again once within [`REJOINED_M`] of it. Only with a map
//! (`[navigation] map`): the paper's reactive followers have none.

use crate::controller::STILL_TARGET_MPS;
use crate::events::EventKind;
use crate::geometry::Vec2;
use crate::navigation::{Blocked, Route};
use crate::robot::RobotId;

use super::state::Role;
use super::Simulation;

/// A follower this far or more from its slot point, m, that has come no
/// nearer by [`PROGRESS_M`] for [`STUCK_S`] s, is stuck.
pub(super) const STUCK_ERROR_M: f64 = 1.0;
pub(super) const PROGRESS_M: f64 = 0.2;
pub(super) const STUCK_S: f64 = 5.0;
/// A follower that moves this far, m, is not stuck, however its slot
/// error goes (a slot that moves away as fast as it drives).
pub(super) const STUCK_MOVE_M: f64 = 0.5;

/// A follower this far from its slot point or more, m, at a still target
/// its squad has caught, draws what its proximity sensor reads on its
/// squad's sensed map ([`Simulation::draw_near`]); as does one that drops
/// out, before it plans its way back. (Every follower off its slot drawing
/// as it goes drew a corridor's walls as the squad crossed it, and the
/// ways back planned on them ran 20 m round: fresh worlds, corridors-6 of
/// seed 7.)
const DRAWN_ERROR_M: f64 = 0.3;

/// A follower nearer its slot point than [`STUCK_ERROR_M`] but this far
/// or more, m, with a surface in the straight way there, at a still target
/// its squad has caught, is stuck too (after [`STUCK_S`] with no headway):
/// a follower pressed against a room's wall, its slot 0.9 m away on the
/// far side, was never counted stuck, and the triangle was never restored
/// (fresh worlds, rooms-0 of seed 8). (Counted so everywhere, it broke two
/// crossings of columns among clutter: followers pressed on the corners of
/// a passage dropped out of the trail.)
pub(super) const WALLED_ERROR_M: f64 = 0.3;

/// Within this distance of its slot point, m, a rejoining follower takes
/// its slot again (with no surface in the straight way there).
pub(super) const REJOINED_M: f64 = 0.8;

/// A rejoining follower's route is planned again this often, s (its slot
/// point moves with the leader).
const REPLAN_S: f64 = 2.0;

/// The followers are watched every this many steps (headway is judged
/// over seconds: a pass over every robot each step would cost a swarm
/// of 10^4 some 5 % of its step).
const WATCH_EVERY: u64 = 5;

/// What a follower's recovery keeps.
#[derive(Clone, Debug, Default)]
pub(super) struct Rejoin {
    /// The least slot error since `since`, m, when that watch began, and
    /// where the follower was then.
    best: f64,
    since: f64,
    anchor: Vec2,
    /// Its own route to its slot point, while it has dropped out (boxed:
    /// every robot has a `Rejoin`, few a route).
    pub(super) route: Option<Box<Route>>,
    planned_t: f64,
    /// Where its slot point was last step, as its decision gave it.
    pub(super) goal: Option<Vec2>,
}

impl Rejoin {
    /// The watch starts afresh at time `t`, slot error `e`, at `pos`.
    fn watch_from(&mut self, t: f64, e: f64, pos: Vec2) {
        self.best = e;
        self.since = t;
        self.anchor = pos;
    }
}

impl Simulation {
    /// The rejoin step, after control: each follower's headway watched,
    /// and the routes of those that have dropped out kept.
    pub(super) fn keep_rejoins(&mut self) {
        if self.navigator.is_none() || !self.steps.is_multiple_of(WATCH_EVERY) {
            return;
        }
        let t = self.t;
        let mut lost: Option<Vec<Blocked>> = None;
        for i in 0..self.robots.len() {
            if self.robots[i].role != Role::Follower {
                if self.minds[i].rejoin.route.is_some() {
                    self.minds[i].rejoin = Rejoin::default();
                }
                continue;
            }
            let Some(goal) = self.minds[i].rejoin.goal else {
                continue;
            };
            let pos = self.perception.believed(i, self.robots[i].state.pose).pos;
            let e = goal.distance(pos);
            let sq = &self.squads[self.robots[i].squad.index()];
            let waiting = sq.caught_at.is_some() && sq.target_now.v < STILL_TARGET_MPS;
            if waiting && e >= DRAWN_ERROR_M {
                self.draw_near(i, pos);
            }
            // Near its slot at a still target, a surface in the straight
            // way there.
            let walled = waiting
                && (WALLED_ERROR_M..STUCK_ERROR_M).contains(&e)
                && self.walled(i, pos, goal);
            let rj = &mut self.minds[i].rejoin;
            let moved = pos.distance(rj.anchor) > STUCK_MOVE_M;
            let near = e < STUCK_ERROR_M && !walled;
            if rj.route.is_none() && (e < rj.best - PROGRESS_M || near || moved) {
                rj.watch_from(t, e, pos);
            }
            let due = match rj.route {
                Some(_) if e < REJOINED_M && !walled => {
                    rj.route = None;
                    rj.watch_from(t, e, pos);
                    false
                }
                Some(_) => t - rj.planned_t >= REPLAN_S - 1e-9,
                None => (e >= STUCK_ERROR_M || walled) && t - rj.since >= STUCK_S - 1e-9,
            };
            if due {
                let blocked = lost.get_or_insert_with(|| self.lost_discs());
                self.plan_rejoin(i, pos, goal, blocked);
            }
        }
    }

    /// Whether the straight way from follower `i` at `pos` to its slot
    /// point `goal` crosses a surface on its squad's map (no room for a
    /// robot's centre).
    fn walled(&self, i: usize, pos: Vec2, goal: Vec2) -> bool {
        let Some(nav) = self.navigator.as_ref() else {
            return false;
        };
        let sq = &self.squads[self.robots[i].squad.index()];
        (nav.map_of(&sq.route)).is_some_and(|m| m.least_along(pos, goal) < self.cfg.robot.radius)
    }

    /// What follower `i`, at `pos`, reads with its proximity sensor now,
    /// drawn on its squad's map if the leader draws one: that map holds
    /// what the leader's scans showed, and a follower left behind a disc
    /// the leader never faced had its own way back planned through it; a
    /// ring's slot inside a disc seen only from its far side was kept for
    /// the rest of the run.
    fn draw_near(&mut self, i: usize, pos: Vec2) {
        let s = self.robots[i].squad.index();
        if !self.squads[s].route.draws() {
            return;
        }
        super::sense::with_senses(|senses| {
            let range = self.cfg.robot.proximity_range_m;
            (self.perception).sense_round(&self.world, &self.cfg.robot, i, senses);
            self.squads[s].route.note_near(pos, range, &senses.near);
        });
    }

    /// The lost robots, as discs a route keeps a robot's centre out of.
    fn lost_discs(&self) -> Vec<Blocked> {
        let r = self.cfg.robot.radius;
        let margin = self
            .navigator
            .as_ref()
            .map_or(0.0, |n| n.min_clearance_m - r);
        (self.robots.iter())
            .filter(|x| x.role == Role::Lost)
            .map(|x| Blocked {
                center: x.state.pose.pos,
                radius: 2.0 * r + margin,
            })
            .collect()
    }

    /// Follower `i` at `pos`, its slot point at `goal`, plans its route
    /// there round `blocked`; dropping out is said once, when it starts.
    fn plan_rejoin(&mut self, i: usize, pos: Vec2, goal: Vec2, blocked: &[Blocked]) {
        let s = self.robots[i].squad.index();
        self.draw_near(i, pos);
        let Some(nav) = self.navigator.as_ref() else {
            return;
        };
        let rj = &mut self.minds[i].rejoin;
        let starting = rj.route.is_none();
        let mut route = rj.route.take().unwrap_or_default();
        let found = nav.route_between(&self.squads[s], blocked, pos, goal, &mut route);
        rj.planned_t = self.t;
        if !found {
            // No way: it keeps to its slot, watched afresh.
            rj.watch_from(self.t, goal.distance(pos), pos);
            return;
        }
        let length = route.length();
        rj.route = Some(route);
        if starting {
            let detail = format!(
                "{:.2} m from its slot, no nearer for {STUCK_S} s: its own route there, {length:.1} m",
                goal.distance(pos)
            );
            let id = self.squads[s].id;
            self.event(id, Some(RobotId(i as u32)), EventKind::Rejoining, detail);
        }
    }
}
