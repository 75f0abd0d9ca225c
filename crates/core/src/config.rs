//! The validated description of a run: what the scenario crate builds from
//! a file, with every default filled in. Nothing here can be malformed by
//! the time a [`crate::simulation::Simulation`] sees it: the scenario crate
//! checks it first.

use crate::avoidance::safety::SafetyParams;
use crate::controller::PaperParams;
use crate::formation::assignment::Assignment;
use crate::formation::Formation;
use crate::robot::{Limits, Pose};
use crate::sensing::RangeSensor;
use crate::target::Target;
use crate::world::Obstacle;

/// The robots' bodies and sensors (all robots alike).
#[derive(Clone, Debug, PartialEq)]
pub struct RobotSpec {
    /// m
    pub radius: f64,
    pub limits: Limits,
    /// The range sensor the leaders carry.
    pub sensor: RangeSensor,
    /// Range of the all-round proximity sensor, m.
    pub proximity_range_m: f64,
    /// Range at which robots perceive one another, m.
    pub neighbour_range_m: f64,
}

impl Default for RobotSpec {
    fn default() -> Self {
        RobotSpec {
            radius: 0.15,
            limits: Limits::default(),
            sensor: RangeSensor::default(),
            proximity_range_m: 1.0,
            neighbour_range_m: 1.5,
        }
    }
}

/// A change the scenario commands at time `t`: any of scale, rotation
/// (rad) and cruise formation (index in the squad's table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keyframe {
    pub t: f64,
    pub scale: Option<f64>,
    pub rotation: Option<f64>,
    pub formation: Option<usize>,
}

/// One squad: its robots' starting poses, its target and its formations.
#[derive(Clone, Debug)]
pub struct SquadSpec {
    pub name: String,
    pub start: Vec<Pose>,
    pub target: Target,
    /// Every formation the squad may hold, each with a slot per follower.
    pub formations: Vec<Formation>,
    /// The formation held away from obstacles at the start.
    pub cruise: usize,
    /// The formation for crossing gaps where nothing wider fits.
    pub crossing: usize,
    /// The formations a passage may be crossed in, the widest that fits
    /// chosen (the crossing formation among them).
    pub passage: Vec<usize>,
    pub schedule: Vec<Keyframe>,
    pub assignment: Assignment,
}

/// Sensor and communication realism; everything off by default.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Noise {
    /// Standard deviation of range readings, m.
    pub range_sigma_m: f64,
    /// Probability that a ray returns nothing.
    pub ray_dropout: f64,
    /// Standard deviation of each robot's own position estimate, m.
    pub pose_sigma_m: f64,
    /// ... and of its heading estimate, rad.
    pub heading_sigma_rad: f64,
    /// Followers farther than this from their leader hear nothing, m.
    pub comm_range_m: Option<f64>,
    /// Probability that a follower misses a broadcast.
    pub packet_loss: f64,
    /// Steps a broadcast takes to arrive.
    pub comm_delay_steps: u32,
}

/// What happens to a robot that fails.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultKind {
    /// It stops where it is and no longer answers.
    Stop,
    /// It dies: a static obstacle from then on.
    Die,
    /// It drives on uncontrolled at `v` m/s, turning at `omega` rad/s.
    Drift { v: f64, omega: f64 },
}

/// Which robot a fault strikes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultWho {
    Robot(crate::robot::RobotId),
    /// Whoever leads the squad at the time.
    Leader(crate::robot::SquadId),
}

/// A fault at a given time, or at random with a rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    At {
        t: f64,
        who: FaultWho,
        kind: FaultKind,
    },
    /// Every living robot fails with probability `per_s`·dt each step
    /// (from `start` on), drawn from its own seeded stream.
    Rate {
        per_s: f64,
        start: f64,
        kind: FaultKind,
    },
}

/// How a squad takes the loss of a follower.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossPolicy {
    /// The formation shrinks to the robots left: they take its first
    /// slots, reassigned by the squad's rule.
    Shrink,
    /// The formation keeps its shape with a gap where the robot was.
    Gap,
}

/// Which method every squad runs.
#[derive(Clone, Debug, PartialEq)]
pub enum MethodSpec {
    Paper(PaperParams),
    /// Artificial potential field (Khatib), the usual baseline.
    PotentialField(crate::baseline::potential_field::FieldParams),
    /// Motor schemas (Balch & Arkin).
    Behaviour(crate::baseline::behaviour::SchemaParams),
}

impl SimConfig {
    /// The safety layer's parameters as the robots use them: a robot
    /// unsure of its own position by σ (`[noise] pose_sigma`) keeps 3σ
    /// more margin; one that estimates its pose grows it by its own
    /// spread ([`SafetyParams::believed`]) no further than its proximity
    /// sensor and neighbour range reach.
    pub fn safety_params(&self) -> crate::avoidance::safety::SafetyParams {
        let mut safety = self.safety;
        safety.margin_m += 3.0 * self.noise.pose_sigma_m;
        let r = &self.robot;
        let step = r.limits.v_max * self.dt;
        let sees = (r.proximity_range_m - r.radius - step)
            .min(r.neighbour_range_m - 2.0 * (r.radius + step));
        safety.belief_cap_m = (sees - safety.margin_m).max(0.0);
        safety
    }
}

/// Everything a run needs.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Control and integration step, s.
    pub dt: f64,
    /// Longest simulated time, s.
    pub duration: f64,
    pub seed: u64,
    pub robot: RobotSpec,
    pub obstacles: Vec<Obstacle>,
    pub squads: Vec<SquadSpec>,
    pub method: MethodSpec,
    pub safety: SafetyParams,
    /// The leader has caught its target within this distance, m.
    pub catch_radius: f64,
    /// End the run once every squad has caught its target and its
    /// formation has settled (or `after_catch_s` has passed).
    pub stop_on_catch: bool,
    /// A formation has settled when the cruise formation is in force and
    /// every follower is within this distance of its slot, m.
    pub settle_tolerance_m: f64,
    /// Longest time the run goes on after each leader has stayed near its
    /// target since its catch, s.
    pub after_catch_s: f64,
    /// A squad that has not come `stall_progress_m` nearer its target
    /// for `stall_window_s` is reported as stalled (a deadlock or a local
    /// minimum, not just slowness).
    pub stall_window_s: f64,
    pub stall_progress_m: f64,
    /// End the run once every squad has caught its target or stalled.
    pub stop_on_stall: bool,
    /// Faults to inject.
    pub faults: Vec<Fault>,
    pub noise: Noise,
    /// Where each robot's pose comes from (`[localization]`).
    pub localization: crate::localization::LocalizationParams,
    pub on_loss: LossPolicy,
    /// How long followers wait for a silent leader before electing a new
    /// one, s.
    pub leader_timeout_s: f64,
    /// Time after the start and after each formation change that the
    /// "settled" formation error leaves out, s.
    pub settle_s: f64,
    /// The leaders' map and route (`[navigation]`).
    pub navigation: Navigation,
}

/// What map a leader plans its route on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MapKind {
    /// No map: the paper's purely reactive leader.
    None,
    /// The world's obstacles, known from the start (the default).
    #[default]
    Known,
    /// Drawn by each leader from its own range scans as it goes, unknown
    /// space taken as open (`navigation::sensed`).
    Sensed,
}

/// The leaders' navigation: a map and a route to the target on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Navigation {
    pub map: MapKind,
    /// How often a leader plans its route again, s (sooner if the target
    /// has moved from the route's end by `replan_distance_m`).
    pub replan_s: f64,
    pub replan_distance_m: f64,
    /// How far ahead along its route a leader steers, m.
    pub lookahead_m: f64,
}

impl Default for Navigation {
    fn default() -> Self {
        Navigation {
            map: MapKind::Known,
            replan_s: 1.0,
            replan_distance_m: 0.5,
            lookahead_m: 1.5,
        }
    }
}
