//! The event log: what happened, when, to whom.

use crate::robot::{RobotId, SquadId};

/// Kinds of event, written as their snake-case names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EventKind {
    LeaderElected,
    SlotAssigned,
    CrossingStarted,
    CrossingEnded,
    GapRefused,
    Detour,
    FormationSwitched,
    ScheduleApplied,
    Caught,
    Stalled,
    RobotLost,
    LeaderLost,
    SlotsReassigned,
    Quarantined,
    Collision,
    /// No route reaches the squad's target (a leader with a map).
    Unreachable,
    /// A stuck follower drops out of formation for its own way back to
    /// its slot (with a map).
    Rejoining,
    /// A leader waits short of a gap of one lane that another squad is
    /// crossing the other way.
    GaveWay,
    /// A stuck leader follows its route alone for a while (with a map).
    Recovering,
}

impl EventKind {
    pub fn name(self) -> &'static str {
        match self {
            EventKind::LeaderElected => "leader_elected",
            EventKind::SlotAssigned => "slot_assigned",
            EventKind::CrossingStarted => "crossing_started",
            EventKind::CrossingEnded => "crossing_ended",
            EventKind::GapRefused => "gap_refused",
            EventKind::Detour => "detour",
            EventKind::FormationSwitched => "formation_switched",
            EventKind::ScheduleApplied => "schedule_applied",
            EventKind::Caught => "caught",
            EventKind::Stalled => "stalled",
            EventKind::RobotLost => "robot_lost",
            EventKind::LeaderLost => "leader_lost",
            EventKind::SlotsReassigned => "slots_reassigned",
            EventKind::Quarantined => "quarantined",
            EventKind::Collision => "collision",
            EventKind::Unreachable => "unreachable",
            EventKind::Rejoining => "rejoining",
            EventKind::GaveWay => "gave_way",
            EventKind::Recovering => "recovering",
        }
    }

    /// Every kind, in the order above.
    pub const ALL: [EventKind; 19] = [
        EventKind::LeaderElected,
        EventKind::SlotAssigned,
        EventKind::CrossingStarted,
        EventKind::CrossingEnded,
        EventKind::GapRefused,
        EventKind::Detour,
        EventKind::FormationSwitched,
        EventKind::ScheduleApplied,
        EventKind::Caught,
        EventKind::Stalled,
        EventKind::RobotLost,
        EventKind::LeaderLost,
        EventKind::SlotsReassigned,
        EventKind::Quarantined,
        EventKind::Collision,
        EventKind::Unreachable,
        EventKind::Rejoining,
        EventKind::GaveWay,
        EventKind::Recovering,
    ];
}

/// One entry of the log.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// s
    pub t: f64,
    pub squad: SquadId,
    pub robot: Option<RobotId>,
    pub kind: EventKind,
    pub detail: String,
}
