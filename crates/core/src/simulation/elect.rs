//! Elect and assign, the paper's steps B and C: the leader is the living
//! robot nearest the target, and the followers take slots of a formation
//! by the squad's assignment rule (greedy, or optimal). One routine serves
//! the start, a leader lost (after the followers' timeout) and a follower
//! lost (the formation shrinks).

use crate::config::LossPolicy;
use crate::controller::FollowerMemory;
use crate::events::EventKind;
use crate::formation::assignment::assign;
use crate::formation::passage::Commanded;
use crate::formation::{gradient, Slot};
use crate::robot::{Pose, RobotId};

use super::state::Role;
use super::Simulation;

impl Simulation {
    /// The elect phase: a squad that lost its leader elects a new one once
    /// its followers have heard nothing for `leader_timeout_s`.
    pub(super) fn elect(&mut self) {
        for s in 0..self.squads.len() {
            if let Some(at) = self.squads[s].leader_lost_at {
                if self.t - at >= self.cfg.leader_timeout_s - 1e-9 {
                    self.squads[s].leader_lost_at = None;
                    self.bare_rows();
                    self.elect_and_assign(s);
                }
            }
        }
    }

    /// Step B: the leader of squad `s` is its living robot nearest the
    /// target (the lowest id among equals). Step C: the others take the
    /// slots of the cruise formation, afresh.
    pub(super) fn elect_and_assign(&mut self, s: usize) {
        let target = self.squads[s].target.state().pose.pos;
        let alive: Vec<RobotId> = self.squads[s]
            .members
            .iter()
            .copied()
            .filter(|r| self.robots[r.index()].role != Role::Lost)
            .collect();
        let distance = |r: RobotId| self.robots[r.index()].state.pose.pos.distance(target);
        let Some(leader) = alive
            .iter()
            .copied()
            .min_by(|&a, &b| distance(a).total_cmp(&distance(b)).then(a.cmp(&b)))
        else {
            return;
        };
        let detail = format!("distance to target {:.3} m", distance(leader));
        self.lead_with(s, leader, alive, detail);
    }

    /// `leader` of squad `s` leads its `alive` robots (said with
    /// `detail`); the others take the slots of the travel formation,
    /// afresh.
    fn lead_with(&mut self, s: usize, leader: RobotId, alive: Vec<RobotId>, detail: String) {
        self.robots[leader.index()].role = Role::Leader;
        self.squads[s].leader = Some(leader);
        let sid = self.squads[s].id;
        self.event(sid, Some(leader), EventKind::LeaderElected, detail);
        let followers: Vec<RobotId> = alive.into_iter().filter(|&r| r != leader).collect();
        let take = match self.cfg.on_loss {
            LossPolicy::Shrink => followers.len(),
            LossPolicy::Gap => usize::MAX,
        };
        let (chosen, slots) = self.assign_slots(s, &followers, self.squads[s].travel(), take);
        for (f, k) in followers.iter().zip(chosen) {
            self.robots[f.index()].role = Role::Follower;
            let mind = &mut self.minds[f.index()];
            mind.slot_index = k;
            mind.memory = FollowerMemory::default();
            let sl = slots[k];
            let detail = format!(
                "slot {k} (range {:.3} m, bearing {:.1} deg)",
                sl.range,
                sl.bearing.to_degrees()
            );
            self.event(sid, Some(*f), EventKind::SlotAssigned, detail);
        }
    }

    /// Step C again after a follower is lost: the living followers of
    /// squad `s` take the first slots of the formation held, by the
    /// squad's rule (the formation shrinks).
    pub(super) fn reassign(&mut self, s: usize, why: &str) {
        if self.squads[s].leader.is_none() {
            return;
        }
        let followers: Vec<RobotId> = self.squads[s]
            .members
            .iter()
            .copied()
            .filter(|r| self.robots[r.index()].role == Role::Follower)
            .collect();
        let n = followers.len();
        let (chosen, _) = self.assign_slots(s, &followers, self.squads[s].active, n);
        for (f, k) in followers.iter().zip(chosen) {
            self.minds[f.index()].slot_index = k;
        }
        let detail = format!("{n} followers on the first {n} slots{why}");
        self.event(self.squads[s].id, None, EventKind::SlotsReassigned, detail);
    }

    /// Step C: `followers` of squad `s` take the first `take` slots of its
    /// formation `formation` (at the squad's scale and rotation, about its
    /// leader), by the squad's assignment rule. The slot each takes, by
    /// index into the slots, and the slots.
    fn assign_slots(
        &self,
        s: usize,
        followers: &[RobotId],
        formation: Commanded,
        take: usize,
    ) -> (Vec<usize>, Vec<Slot>) {
        let sq = &self.squads[s];
        let Some(leader) = sq.leader else {
            return (Vec::new(), Vec::new());
        };
        let lp = self.robots[leader.index()].state.pose;
        let slots: Vec<Slot> = sq.formations[formation.formation]
            .slots
            .iter()
            .take(take)
            .copied()
            .collect();
        let cost = self.slot_costs(followers, lp, &slots, formation.scale, formation.rotation);
        (assign(self.cfg.squads[s].assignment, &cost), slots)
    }

    /// Distance of each follower to each slot's point (slots at `scale`
    /// and `rotation`, leader at `lp`): the cost matrix of step C.
    fn slot_costs(
        &self,
        followers: &[RobotId],
        lp: Pose,
        slots: &[Slot],
        scale: f64,
        rotation: f64,
    ) -> Vec<Vec<f64>> {
        let cost = |f: &RobotId, sl: &Slot| {
            let p = self.robots[f.index()].state.pose.pos;
            p.distance(gradient::desired_point(
                lp,
                gradient::commanded(*sl, scale, rotation),
            ))
        };
        followers
            .iter()
            .map(|f| slots.iter().map(|sl| cost(f, sl)).collect())
            .collect()
    }
}
