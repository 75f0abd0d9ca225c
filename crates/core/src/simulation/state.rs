//! What the simulation holds of each robot and squad between steps.

use std::collections::VecDeque;
use std::sync::Arc;

use crate::avoidance::crossing::{Claim, Gap};
use crate::config::{Keyframe, SquadSpec};
use crate::controller::{FollowerMemory, LeaderMemory, LeaderMsg, Report};
use crate::formation::passage::Commanded;
use crate::formation::Formation;
use crate::geometry::Vec2;
use crate::robot::{Command, RobotId, SquadId, State};
use crate::target::{Target, TargetState};

use super::record::RobotSample;

/// What a robot is in its squad.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Leader,
    Follower,
    /// Out of action: a static obstacle to the others.
    Lost,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::Leader => "leader",
            Role::Follower => "follower",
            Role::Lost => "lost",
        }
    }
}

/// What every phase reads of a robot, by id (kept small, 48 bytes: a
/// pass over 10⁵ robots is a pass over memory).
#[derive(Clone)]
pub(super) struct Robot {
    pub(super) squad: SquadId,
    pub(super) role: Role,
    pub(super) state: State,
}

const _: () = assert!(std::mem::size_of::<Robot>() == 48);

impl Robot {
    /// Whether its pose and command are finite (else it is quarantined).
    pub(super) fn is_sane(&self) -> bool {
        self.state.pose.is_finite()
            && self.state.cmd.v.is_finite()
            && self.state.cmd.omega.is_finite()
    }
}

/// What only its control reads and writes, beside [`Robot`]: its slot,
/// its controller's memory and the last broadcast it heard.
#[derive(Clone, Default)]
pub(super) struct Mind {
    pub(super) slot_index: usize,
    pub(super) memory: FollowerMemory,
    pub(super) inbox: Option<LeaderMsg>,
    /// Its recovery: its own way back to its slot when stuck.
    pub(super) rejoin: super::rejoin::Rejoin,
}

/// A squad's state.
#[derive(Clone)]
pub struct Squad {
    pub id: SquadId,
    pub name: String,
    pub members: Vec<RobotId>,
    pub leader: Option<RobotId>,
    pub target: Target,
    /// `target.state()` now, computed once a step.
    pub(super) target_now: TargetState,
    /// Its formations, shared with the squads that have the same table
    /// (a swarm's thousands of squads read one table, kept in cache).
    pub formations: Arc<[Formation]>,
    pub cruise: usize,
    pub crossing: usize,
    /// The formations a passage may be crossed in.
    pub passage: Vec<usize>,
    /// The formation commanded now, at its scale and rotation.
    pub active: Commanded,
    /// The travel formation's scale and rotation as the schedule has them.
    pub scale: f64,
    pub rotation: f64,
    pub caught_at: Option<f64>,
    /// Since when the leader has stayed near its target (within
    /// [`crate::navigation::recovery::ARRIVED_M`]) since its catch: the
    /// run's `after_catch` counts from it, so a target that gets away
    /// after an early catch keeps the run going.
    pub held_since: Option<f64>,
    /// The gap the leader is crossing, if any, and its claim on it as the
    /// other leaders hear it.
    pub gap: Option<Gap>,
    pub claim: Option<Claim>,
    /// The largest distance of a follower from its commanded slot, m.
    pub max_slot_error: f64,
    /// When the squad was found stalled, s.
    pub stalled_at: Option<f64>,
    /// When its leader was lost, while no new one is elected, s.
    pub leader_lost_at: Option<f64>,
    /// The leader's position and range to the target, sampled every
    /// quarter second over the stall window.
    pub(super) history: VecDeque<(f64, Vec2, f64)>,
    pub(super) schedule: Vec<Keyframe>,
    pub(super) next_keyframe: usize,
    pub(super) memory: LeaderMemory,
    pub(super) broadcast: Option<LeaderMsg>,
    /// Broadcasts on their way (the communication delay).
    pub(super) outbox: VecDeque<Option<LeaderMsg>>,
    pub(super) reports: Vec<Report>,
    pub(super) last_change_t: f64,
    /// Since when the leader has told its followers what it tells them
    /// now of its trail (off, recorded, followed).
    pub(super) trail_since: f64,
    /// Its leader's command and trace row this step, from the decide
    /// phase to the control phase.
    pub(super) lead: Option<(Command, RobotSample)>,
    /// Its leader's neighbours' ids this step, likewise.
    pub(super) lead_ids: Vec<u32>,
    /// Its route on the map, if the leaders navigate.
    pub(super) route: super::navigate::RouteState,
}

impl Squad {
    /// Its travel formation as the schedule has it now.
    pub fn travel(&self) -> Commanded {
        Commanded {
            formation: self.cruise,
            scale: self.scale,
            rotation: self.rotation,
        }
    }

    /// Squad `id` as `spec` starts it, its robots `members`, reading the
    /// formation table `formations`; no leader yet.
    pub(super) fn new(
        id: SquadId,
        spec: &SquadSpec,
        members: Vec<RobotId>,
        formations: Arc<[Formation]>,
    ) -> Squad {
        let mut schedule = spec.schedule.clone();
        schedule.sort_by(|a, b| a.t.total_cmp(&b.t));
        Squad {
            id,
            name: spec.name.clone(),
            members,
            leader: None,
            target: spec.target.clone(),
            target_now: spec.target.state(),
            formations,
            cruise: spec.cruise,
            crossing: spec.crossing,
            passage: spec.passage.clone(),
            active: Commanded {
                formation: spec.cruise,
                scale: 1.0,
                rotation: 0.0,
            },
            scale: 1.0,
            rotation: 0.0,
            caught_at: None,
            held_since: None,
            gap: None,
            claim: None,
            max_slot_error: 0.0,
            stalled_at: None,
            leader_lost_at: None,
            history: VecDeque::new(),
            schedule,
            next_keyframe: 0,
            memory: LeaderMemory::default(),
            broadcast: None,
            outbox: VecDeque::new(),
            reports: Vec::new(),
            last_change_t: 0.0,
            trail_since: 0.0,
            lead: None,
            lead_ids: Vec::new(),
            route: Default::default(),
        }
    }
}
