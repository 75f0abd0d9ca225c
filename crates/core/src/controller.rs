//! Controllers: what turns a robot's readings and messages into a command.
//!
//! A [`Method`] is the whole of a squad's behaviour: [`Method::lead`] is the
//! leader's decision (where to go, which formation to command),
//! [`Method::follow`] a follower's. Both see only [`Readings`] (their own
//! sensors) and messages (the target's state for the leader, the leader's
//! broadcast for followers), never the world. [`Limited`] and [`Safe`] wrap
//! any method and are methods themselves, so they compose: the simulation
//! runs `Safe<Limited<M>>`.
//!
//! [`Paper`] is the method of the paper: the gradient-descent slot update
//! (eqs 11-15), posture-error tracking (eqs 4-6) and the leader's gap rule
//! (eqs 16-21) with the formation switch of section 4.2.2.

use crate::avoidance::crossing::{
    Claim, Crossing, CrossingEvent, CrossingParams, Gap, Goal, PilotInput, Plan,
};
use crate::avoidance::meeting::{self, Meeting};
use crate::avoidance::roundabout::{self, Intent};
use crate::avoidance::safety::{self, AmongRobots, SafetyParams};
use crate::drive::{drive, DriveMode, DriveParams, Surroundings};
use crate::formation::fit::RestFit;
use crate::formation::gradient;
use crate::formation::passage::{Commanded, PassageFit};
use crate::formation::trail::{Trail, TrailMode};
use crate::formation::{Formation, Slot};
use crate::geometry::{wrap_angle, Vec2};
use crate::navigation::recovery::{Headway, Recovery};
use crate::robot::{Command, Limits, Pose, RobotId, SquadId};
use crate::sensing::{Beam, Neighbour};
use crate::target::TargetState;
use crate::tracking::{lyapunov, Gains, PostureError, Reference};
use crate::world::SurfacePoint;

/// What a robot's own sensors give it this step.
#[derive(Clone, Copy, Debug)]
pub struct Readings<'a> {
    /// Its pose, as its localisation reports it.
    pub pose: Pose,
    /// How unsure of its position it is: the standard deviation along its
    /// estimate's worst axis, m (0 unless the robots estimate their poses,
    /// `[localization]`).
    pub pose_sd_m: f64,
    /// The command it carried out last step.
    pub prev_cmd: Command,
    /// Range-sensor rays (empty for a robot without one).
    pub scan: &'a [Beam],
    /// Nearest obstacle surface points within the proximity range.
    pub near: &'a [SurfacePoint],
    /// Robots within the neighbour range.
    pub neighbours: &'a [Neighbour],
}

/// The robot's own body, as its controller knows it.
#[derive(Clone, Copy, Debug)]
pub struct Body {
    /// Which robot it is (its right of way among robots, see
    /// [`crate::avoidance::reciprocal`]).
    pub id: RobotId,
    /// Its squad.
    pub squad: SquadId,
    /// m
    pub radius: f64,
    pub limits: Limits,
    /// s
    pub dt: f64,
}

pub use crate::navigation::ahead::{RouteAhead, CORNER_RAD};

/// The leader's broadcast to its followers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeaderMsg {
    /// Who sent it.
    pub from: RobotId,
    /// Where the leader believes itself.
    pub leader: Pose,
    /// That belief's position covariance, m² (zero unless the robots
    /// estimate their poses, `[localization]`): what a follower fusing a
    /// measurement of its leader needs to know of it.
    pub leader_cov: [[f64; 2]; 2],
    /// The leader's last command, its velocity.
    pub leader_cmd: Command,
    /// Index of the formation to hold in the squad's table.
    pub formation: usize,
    /// Scale of the slots' ranges.
    pub scale: f64,
    /// Rotation of the slots' bearings, rad.
    pub rotation: f64,
    /// Time the message was sent, s.
    pub t: f64,
    /// What to do with the leader's trail (a passage that bends).
    pub trail: TrailMode,
}

/// A follower's report to its leader.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    pub pos: Vec2,
    /// Distance to its commanded slot point, m.
    pub slot_error: f64,
    /// Dropped out of formation, on its own route back to its slot
    /// (`simulation/rejoin.rs`): the leader does not wait for it.
    pub rejoining: bool,
}

/// The squad's formations and what the scenario commands of them now.
#[derive(Clone, Copy, Debug)]
pub struct FormationPlan<'a> {
    pub table: &'a [Formation],
    /// Formation held away from obstacles (index into `table`).
    pub cruise: usize,
    /// Formation for crossing gaps where nothing wider fits.
    pub crossing: usize,
    /// The formations a passage may be crossed in, the widest that fits
    /// chosen ([`PassageFit::choose`]).
    pub passage: &'a [usize],
    pub scale: f64,
    pub rotation: f64,
}

impl FormationPlan<'_> {
    /// The travel formation as the schedule has it now.
    pub fn travel(&self) -> Commanded {
        Commanded {
            formation: self.cruise,
            scale: self.scale,
            rotation: self.rotation,
        }
    }
}

/// What the leader knows when it decides.
#[derive(Clone, Copy, Debug)]
pub struct LeaderView<'a> {
    pub t: f64,
    pub body: Body,
    pub readings: Readings<'a>,
    pub target: TargetState,
    /// The route to the target on the leader's map (`[navigation]`), if
    /// it has one.
    pub route: Option<RouteAhead<'a>>,
    /// The leader's map (`[navigation]`: the world's, or the one it draws
    /// from its scans), if it has one.
    pub map: Option<&'a crate::navigation::map::ClearanceMap>,
    pub reports: &'a [Report],
    /// The squads its own meets, as the leaders hear each other (with
    /// `[safety] robots = "reciprocal"`).
    pub meeting: Option<Meeting<'a>>,
    /// The gaps the other squads' leaders are crossing, as it hears them
    /// ([`crate::avoidance::crossing::Claim`]).
    pub claims: &'a [Claim],
    /// Where the squads near its own are bound
    /// ([`crate::avoidance::roundabout`]).
    pub intents: &'a [Intent],
    pub plan: FormationPlan<'a>,
}

impl LeaderView<'_> {
    /// The point ahead on the leader's route that it steers for
    /// ([`RouteAhead::carrot`]); `None` without a route, or when the
    /// target is within the route's lookahead (then it heads for the
    /// target itself). Every method, baselines too, steers by it.
    pub fn aim(&self) -> Option<Vec2> {
        self.route.and_then(|r| r.carrot(self.readings.pose.pos))
    }
}

/// What a follower knows when it decides.
#[derive(Clone, Copy, Debug)]
pub struct FollowerView<'a> {
    pub t: f64,
    pub body: Body,
    pub readings: Readings<'a>,
    /// The last broadcast it received, if any.
    pub msg: Option<&'a LeaderMsg>,
    pub formations: &'a [Formation],
    /// Its slot in every formation of the squad.
    pub slot_index: usize,
    /// Its own route to its slot point, while it has dropped out of
    /// formation to get round what blocks it (`simulation/rejoin.rs`).
    pub route: Option<RouteAhead<'a>>,
}

/// The leader's decision.
#[derive(Clone, Debug)]
pub struct LeaderDecision {
    pub cmd: Command,
    /// What it tracks (for the posture error and V).
    pub reference: Reference,
    pub error: PostureError,
    pub lyapunov: f64,
    /// The formation it commands, at what scale and rotation.
    pub formation: Commanded,
    pub gap: Option<Gap>,
    /// What it tells the other leaders: the gap it is crossing, if any.
    pub claim: Option<Claim>,
    /// What the followers do with its trail.
    pub trail: TrailMode,
    /// Whether its followers should take the slots afresh (step C).
    pub reassign: bool,
    pub events: Vec<CrossingEvent>,
}

/// A follower's decision.
#[derive(Clone, Copy, Debug)]
pub struct FollowerDecision {
    pub cmd: Command,
    /// Its desired pose of eq 15, if it knows its leader.
    pub desired: Option<Pose>,
    /// The commanded slot point (η*, θ*), if it knows its leader.
    pub goal: Option<Vec2>,
    pub error: PostureError,
    pub lyapunov: f64,
}

/// A leader's memory between steps.
#[derive(Clone, Debug, Default)]
pub struct LeaderMemory {
    pub crossing: Crossing,
    pub drive: DriveMode,
    /// What it saw near the target, and the heading it waits at there.
    pub fit: RestFit,
    /// The followers' reported positions, a buffer kept from step to step.
    followers: Vec<Vec2>,
    /// Its headway, watched ([`crate::navigation::recovery`]).
    pub recovery: Recovery,
}

/// A follower's memory between steps.
#[derive(Clone, Debug, Default)]
pub struct FollowerMemory {
    /// Its current (η, θ), moved by eqs 11-14.
    pub slot: Option<Slot>,
    /// Its desired pose last step, for the reference velocities.
    pub prev_desired: Option<Pose>,
    pub drive: DriveMode,
    /// The leader's path as its broadcasts told it, while in a passage.
    pub trail: Trail,
}

/// A formation-control method: the paper's, or a baseline.
pub trait Method: Send + Sync {
    fn name(&self) -> &str;
    fn lead(&self, mem: &mut LeaderMemory, view: &LeaderView) -> LeaderDecision;
    fn follow(&self, mem: &mut FollowerMemory, view: &FollowerView) -> FollowerDecision;
}

/// The speed a leader travels at unless told otherwise, m/s: the one
/// default every method shares.
pub const DEFAULT_CRUISE_SPEED_MPS: f64 = 0.6;

/// The share of its top speed a leader goes up to, unless told, after a
/// target that would otherwise get away.
pub const CATCH_UP_SHARE: f64 = 0.9;

/// A follower that has dropped out of formation goes round what blocks
/// it at this share of its top speed.
const REJOIN_SHARE: f64 = 0.6;

/// How much faster than the target a leader that catches up goes, m/s.
pub const CATCH_UP_MARGIN_MPS: f64 = 0.1;

/// Below this speed (m/s) a target counts as still: the squad waits at it.
pub const STILL_TARGET_MPS: f64 = 1e-3;

/// Within this distance of a still target (m) the leader waits at it.
const REST_RANGE_M: f64 = 0.5;

/// Within this angle of the heading it waits at (rad), the leader has
/// turned to it.
const REST_TURNED_RAD: f64 = 0.05;

/// Settings of the paper's method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperParams {
    /// Learning rate α of eqs 12 and 14, per step.
    pub alpha: f64,
    pub drive: DriveParams,
    pub crossing: CrossingParams,
    /// The leader's speed when the formation is held, m/s.
    pub cruise_speed: f64,
    /// The fastest a leader goes after a target faster than its cruise
    /// speed, m/s; `None`: [`CATCH_UP_SHARE`] of the robot's top speed
    /// (a margin the followers need to close on their slots).
    pub catch_up_speed: Option<f64>,
    /// Slot error (m) up to which the leader keeps its cruise speed.
    pub wait_error_m: f64,
    /// Slot error (m) at which the leader slows to `min_speed_factor`.
    pub stop_error_m: f64,
    pub min_speed_factor: f64,
}

impl Default for PaperParams {
    fn default() -> Self {
        PaperParams {
            alpha: 0.05,
            drive: DriveParams::default(),
            crossing: CrossingParams::default(),
            cruise_speed: crate::controller::DEFAULT_CRUISE_SPEED_MPS,
            catch_up_speed: None,
            wait_error_m: 0.3,
            stop_error_m: 1.2,
            min_speed_factor: 0.1,
        }
    }
}

/// The paper's method.
#[derive(Clone, Debug, Default)]
pub struct Paper {
    pub params: PaperParams,
}

impl Paper {
    /// The leader waits for a formation that has fallen apart: the factor
    /// (`min_speed_factor` to 1) by which it slows down. Not for a
    /// follower that has dropped out and comes back on its own route: a
    /// convoy of 20 crawled at a tenth of its speed for 200 s while two
    /// followers, behind a wall, looked for its end on their own routes.
    pub fn governor(&self, reports: &[Report]) -> f64 {
        let p = &self.params;
        let worst = (reports.iter())
            .filter(|r| !r.rejoining)
            .map(|r| r.slot_error)
            .fold(0.0, f64::max);
        let f = 1.0 - (worst - p.wait_error_m) / (p.stop_error_m - p.wait_error_m);
        f.clamp(p.min_speed_factor, 1.0)
    }

    /// The leader's speed before the governor: its cruise speed, or, after
    /// a target that cruise speed would never catch (`chasing`), a little
    /// faster than the target, up to the catch-up speed.
    fn travel_speed(&self, view: &LeaderView, chasing: bool) -> f64 {
        let cruise = self.params.cruise_speed;
        if !chasing || view.target.v <= cruise {
            return cruise;
        }
        let top = (self.params.catch_up_speed)
            .unwrap_or(CATCH_UP_SHARE * view.body.limits.v_max)
            .max(cruise);
        (view.target.v + CATCH_UP_MARGIN_MPS).min(top)
    }

    /// At a still target it has reached (`resting`: tracking it, in the
    /// travel formation), the heading at which the travel formation's
    /// slots are clear of what the leader saw there ([`RestFit`]), if not
    /// the target's own; chosen once, held while the target stays still.
    fn rest_heading(&self, fit: &mut RestFit, view: &LeaderView, resting: bool) -> Option<f64> {
        let pose = view.readings.pose;
        let target = view.target.pose;
        let f = &view.plan.table[view.plan.cruise];
        let reach = f.reach() * view.plan.scale + view.body.radius;
        fit.note(pose, view.readings.scan, target.pos, reach);
        if view.target.v >= STILL_TARGET_MPS {
            fit.release();
            return None;
        }
        if let Some(map) = view.map {
            fit.note_map(map, target.pos, reach, view.t);
        }
        let d = pose.pos.distance(target.pos);
        fit.arrived |= resting && d <= crate::formation::fit::ARRIVED_M;
        if !resting || d > REST_RANGE_M {
            return fit.heading;
        }
        let clear = view.body.radius + self.params.crossing.margin_m;
        let plan = (view.plan.scale, view.plan.rotation);
        let chosen = fit.choose(f, plan, target, clear, self.params.crossing.shrink_to);
        (chosen != target.theta || fit.offset.is_some()).then_some(chosen)
    }

    /// What the leader's passages may be crossed in.
    fn passage_fit<'a>(&self, view: &LeaderView<'a>) -> PassageFit<'a> {
        PassageFit {
            table: view.plan.table,
            travel: view.plan.travel(),
            list: view.plan.passage,
            crossing: view.plan.crossing,
            radius: view.body.radius,
            margin: self.params.crossing.margin_m,
            shrink_to: self.params.crossing.shrink_to,
        }
    }
}

/// Whether the ground from the leader to `other` is open, `room` m either
/// side of the way: on its map if it has one, else as far as its scan
/// reaches toward `other` (every ray within 45 degrees of it free to
/// `other`'s distance or the sensor's reach).
fn open_between(view: &LeaderView, other: Vec2, room: f64) -> bool {
    let pose = view.readings.pose;
    if let Some(map) = view.map {
        return map.least_along(pose.pos, other) >= room.min(map.cap);
    }
    let to = other - pose.pos;
    let bearing = wrap_angle(to.angle() - pose.theta);
    let d = to.length();
    (view.readings.scan.iter())
        .filter(|b| wrap_angle(b.bearing - bearing).abs() <= std::f64::consts::FRAC_PI_4)
        .all(|b| b.obstacle.is_none() || b.distance >= d)
}

impl Paper {
    /// The point round the ring of the squads whose ways cross its own,
    /// if they make one and its way cuts it; else the point that passes a
    /// squad coming head on.
    fn round(&self, view: &LeaderView) -> Option<Vec2> {
        let pos = view.readings.pose.pos;
        let travel = view.plan.travel();
        let f = &view.plan.table[travel.formation];
        let reach = f.reach();
        let own = Intent {
            squad: view.body.squad,
            from: pos,
            to: view.target.pose.pos,
            radius: reach * travel.scale + view.body.radius,
        };
        let to = view.aim().unwrap_or(own.to);
        let ahead = 2.0 * self.params.crossing.lookahead_m;
        match roundabout::ring(&own, view.intents) {
            Some(ring) => roundabout::steer(&ring, pos, to, ahead),
            None => roundabout::pass_right(&own, to, view.intents, ahead, |at, room| {
                open_between(view, at, room)
            }),
        }
    }

    /// Stuck, with a route (`routed`): the route alone for a while, in
    /// place of `plan`'s goal. Not while it gives way to another squad;
    /// waiting for its followers (the governor, `slow`, at its least),
    /// only after a longer wait.
    fn recover(
        &self,
        mem: &mut LeaderMemory,
        view: &LeaderView,
        routed: bool,
        slow: f64,
        plan: &mut Plan,
    ) {
        let pos = view.readings.pose.pos;
        let to_target = pos.distance(view.target.pose.pos);
        let held = !routed || mem.crossing.giving_way();
        let waiting = slow <= self.params.min_speed_factor;
        match mem.recovery.watch(view.t, pos, to_target, (held, waiting)) {
            Headway::Local => {}
            Headway::Stuck => {
                plan.events.push(CrossingEvent::Recovering);
                plan.goal = Goal::Target;
            }
            Headway::Following => plan.goal = Goal::Target,
        }
    }
}

impl Method for Paper {
    fn name(&self) -> &str {
        "paper"
    }

    fn lead(&self, mem: &mut LeaderMemory, view: &LeaderView) -> LeaderDecision {
        let pose = view.readings.pose;
        let mut followers = std::mem::take(&mut mem.followers);
        followers.clear();
        followers.extend(view.reports.iter().map(|r| r.pos));
        // Along its route, the leader steers for a point ahead on it; round
        // the ring where squads meet from many sides; to its right of a squad
        // coming head on.
        let aim = self.round(view).or(view.aim());
        let fit = self.passage_fit(view);
        let input = PilotInput {
            t: view.t,
            pose,
            radius: view.body.radius,
            scan: view.readings.scan,
            target: aim.unwrap_or(view.target.pose.pos),
            target_still: view.target.v < STILL_TARGET_MPS,
            corridor_half: fit.corridor_half(),
            fit,
            followers: &followers,
            neighbours: view.readings.neighbours,
            route: view.route.map(|r| r.points),
            map: view.map,
            squad: view.body.squad,
            claims: view.claims,
        };
        let mut plan = mem.crossing.plan(&input, &self.params.crossing);
        mem.followers = followers;
        let slow = self.governor(view.reports);
        self.recover(mem, view, aim.is_some(), slow, &mut plan);
        let speed = self.travel_speed(view, matches!(plan.goal, Goal::Target)) * slow;
        let mut reference = leader_reference(plan.goal, aim, view, speed);
        let resting = matches!((plan.goal, aim), (Goal::Target, None)) && plan.formation.is_none();
        let rest = self.rest_heading(&mut mem.fit, view, resting);
        if let Some(theta) = rest {
            reference.pose.theta = theta;
            // Where it fits only aside of the target, aside.
            if resting {
                reference.pose.pos += mem.fit.offset.unwrap_or(Vec2::ZERO);
            }
        }
        // Turned to it, the followers take the slots afresh: a slot may
        // now lie on the far side of the leader from its follower.
        let reassign = rest.is_some() && mem.fit.just_turned(pose.theta, REST_TURNED_RAD);
        let env = Surroundings {
            radius: view.body.radius,
            near: view.readings.near,
            neighbours: view.readings.neighbours,
        };
        let (cmd, error) = drive(
            &mut mem.drive,
            pose,
            &reference,
            speed,
            &env,
            &self.params.drive,
        );
        // Slowing the turn with the speed keeps the leader's path and slows
        // its time: the slots, which swing with the leader's heading, stay
        // reachable while the followers catch up.
        let cmd = Command::new(cmd.v, cmd.omega * slow);
        LeaderDecision {
            cmd,
            reference,
            error,
            lyapunov: lyapunov(error, self.params.drive.gains),
            // At a still target where it fits only shrunk, shrunk.
            formation: plan.formation.unwrap_or(Commanded {
                scale: (mem.fit.scale).unwrap_or(view.plan.scale),
                ..view.plan.travel()
            }),
            gap: plan.gap,
            claim: mem.crossing.claim(view.body.squad),
            trail: plan.trail,
            reassign,
            events: plan.events,
        }
    }

    fn follow(&self, mem: &mut FollowerMemory, view: &FollowerView) -> FollowerDecision {
        let pose = view.readings.pose;
        let Some(msg) = view.msg else {
            return idle(self.params.drive.gains);
        };
        let base = view.formations[msg.formation].slots[view.slot_index];
        let goal_slot = gradient::commanded(base, msg.scale, msg.rotation);
        let current = mem
            .slot
            .unwrap_or_else(|| gradient::slot_of(msg.leader, pose.pos));
        let slot = gradient::step(current, goal_slot, self.params.alpha);
        mem.slot = Some(slot);
        match msg.trail {
            TrailMode::Off => mem.trail.clear(),
            _ => mem.trail.push(msg.leader.pos),
        }
        // Eq 15's point, or in a passage that bends its point along the
        // leader's trail.
        let on_trail = (msg.trail == TrailMode::Follow)
            .then(|| mem.trail.slot_point(msg.leader.pos, slot))
            .flatten();
        let desired = on_trail.unwrap_or(Pose {
            pos: gradient::desired_point(msg.leader, slot),
            theta: msg.leader.theta,
        });
        let goal = (on_trail.is_some())
            .then(|| mem.trail.slot_point(msg.leader.pos, goal_slot))
            .flatten()
            .map_or_else(|| gradient::desired_point(msg.leader, goal_slot), |p| p.pos);
        let reference = reference_of(desired, mem.prev_desired, msg.leader_cmd, &view.body);
        let desired = reference.pose;
        mem.prev_desired = Some(desired);
        // Dropped out of formation, it steers along its own route back
        // to its slot until the slot is within reach.
        let corner = self.params.drive.track_radius_m;
        let reference = match view
            .route
            .and_then(|r| r.carrot_round_corners(pose.pos, corner))
        {
            Some(c) => Reference {
                pose: Pose {
                    pos: c,
                    theta: (c - pose.pos).angle(),
                },
                v: REJOIN_SHARE * view.body.limits.v_max,
                omega: 0.0,
            },
            None => reference,
        };
        let env = Surroundings {
            radius: view.body.radius,
            near: view.readings.near,
            neighbours: view.readings.neighbours,
        };
        let (cmd, error) = drive(
            &mut mem.drive,
            pose,
            &reference,
            view.body.limits.v_max,
            &env,
            &self.params.drive,
        );
        FollowerDecision {
            cmd,
            desired: Some(desired),
            goal: Some(goal),
            error,
            lyapunov: lyapunov(error, self.params.drive.gains),
        }
    }
}

/// What the leader tracks: the target itself, the carrot on its route,
/// or the pilot's waypoint, at `speed`.
fn leader_reference(goal: Goal, aim: Option<Vec2>, view: &LeaderView, speed: f64) -> Reference {
    let pose = view.readings.pose;
    match (goal, aim) {
        (Goal::Target, None) => Reference {
            pose: view.target.pose,
            v: view.target.v.min(speed),
            omega: view.target.omega,
        },
        (Goal::Target, Some(p)) => Reference {
            pose: Pose::new(p.x, p.y, (p - pose.pos).angle()),
            v: speed,
            omega: 0.0,
        },
        (Goal::Waypoint(p), _) => Reference {
            pose: p,
            v: speed,
            omega: 0.0,
        },
    }
}

/// A follower that has not heard from a leader stands still.
fn idle(gains: Gains) -> FollowerDecision {
    let error = PostureError::default();
    FollowerDecision {
        cmd: Command::STOP,
        desired: None,
        goal: None,
        error,
        lyapunov: lyapunov(error, gains),
    }
}

/// Below this speed (m/s) a desired point counts as still.
const STILL_SLOT_SPEED: f64 = 0.05;

/// The reference a follower tracks: its desired point of eq 15, moving at
/// the finite-difference velocity of that point, heading along it. A slot
/// behind a turning leader moves on a circle of its own, not along the
/// leader's heading; heading along the point's own velocity makes the
/// reference a path a unicycle can follow exactly. A still point (or the
/// first step) keeps the leader's heading.
fn reference_of(desired: Pose, prev: Option<Pose>, leader_cmd: Command, body: &Body) -> Reference {
    let Some(p) = prev else {
        return Reference {
            pose: desired,
            v: leader_cmd.v,
            omega: leader_cmd.omega,
        };
    };
    let vel = (desired.pos - p.pos) * (1.0 / body.dt);
    let speed = vel.length();
    let theta = if speed > STILL_SLOT_SPEED {
        vel.angle()
    } else {
        desired.theta
    };
    let w = body.limits.omega_max;
    Reference {
        pose: Pose {
            pos: desired.pos,
            theta,
        },
        v: if speed > STILL_SLOT_SPEED { speed } else { 0.0 },
        omega: (wrap_angle(theta - p.theta) / body.dt).clamp(-w, w),
    }
}

/// Clamps a method's commands to the robot's speed and turn limits.
pub struct Limited<M>(pub M);

impl<M: Method> Method for Limited<M> {
    fn name(&self) -> &str {
        self.0.name()
    }

    fn lead(&self, mem: &mut LeaderMemory, view: &LeaderView) -> LeaderDecision {
        let mut d = self.0.lead(mem, view);
        d.cmd = view
            .body
            .limits
            .clamp(d.cmd, view.readings.prev_cmd, view.body.dt);
        d
    }

    fn follow(&self, mem: &mut FollowerMemory, view: &FollowerView) -> FollowerDecision {
        let mut d = self.0.follow(mem, view);
        d.cmd = view
            .body
            .limits
            .clamp(d.cmd, view.readings.prev_cmd, view.body.dt);
        d
    }
}

/// Passes a method's commands through the safety layer.
pub struct Safe<M> {
    pub inner: M,
    pub params: SafetyParams,
}

impl<M> Safe<M> {
    fn filter(&self, cmd: Command, body: &Body, r: &Readings) -> Command {
        let params = &self.params.believed(r.pose_sd_m);
        let at = safety::Situation {
            pose: r.pose,
            radius: body.radius,
            prev: r.prev_cmd,
            limits: &body.limits,
            dt: body.dt,
            near: r.near,
            neighbours: r.neighbours,
        };
        let cmd = match &params.robots {
            _ if !params.enabled => cmd,
            AmongRobots::Filter => cmd,
            AmongRobots::Orca(o) => safety::orca_command(params, o, &at, cmd),
            AmongRobots::Reciprocal(r) => {
                safety::reciprocal_command(params, r, (body.id, body.squad), &at, cmd)
            }
        };
        safety::filter(params, &at, cmd).cmd
    }
}

impl<M: Method> Method for Safe<M> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn lead(&self, mem: &mut LeaderMemory, view: &LeaderView) -> LeaderDecision {
        let mut d = self.inner.lead(mem, view);
        if let (AmongRobots::Reciprocal(r), Some(m), true, None) = (
            &self.params.robots,
            &view.meeting,
            self.params.enabled,
            d.gap,
        ) {
            // The squad would go where the leader steers, at its speed
            // (even while the leader turns on the spot), slowing for the
            // last metre.
            let (at, b) = (&view.readings, &view.body);
            let to = view.aim().unwrap_or(view.target.pose.pos) - at.pose.pos;
            let speed = d.cmd.v.abs().max(0.5 * b.limits.v_max).min(to.length());
            let preferred = to.normalized_or_zero() * speed;
            d.cmd = meeting::give_way(
                r,
                m,
                at.pose,
                at.prev_cmd,
                preferred,
                d.cmd,
                &b.limits,
                b.dt,
            );
        }
        d.cmd = self.filter(d.cmd, &view.body, &view.readings);
        d
    }

    fn follow(&self, mem: &mut FollowerMemory, view: &FollowerView) -> FollowerDecision {
        let mut d = self.inner.follow(mem, view);
        d.cmd = self.filter(d.cmd, &view.body, &view.readings);
        d
    }
}
