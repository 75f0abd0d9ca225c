//! Baselines the paper's method is compared with ("an alternate algorithm
//! based on more commonly used methods of navigation"), on the same
//! robots, sensors, limits and safety layer, behind the same
//! [`crate::controller::Method`] trait.
//!
//! - [`potential_field`]: artificial potential fields (Khatib 1986), in the
//!   attractive/repulsive form of Choset et al., *Principles of Robot
//!   Motion* (2005), §4.1.
//! - [`behaviour`]: motor schemas for formation keeping (Balch & Arkin,
//!   "Behavior-based formation control for multirobot teams", IEEE TRA
//!   14(6), 1998).
//!
//! Both keep the cruise formation throughout: neither has the paper's
//! switch to a line, which is what a comparison should show. With a map
//! (`[navigation] map`), both steer along the same route as the paper's
//! leader ([`crate::controller::LeaderView::aim`]), so that the local
//! rules are compared on equal footing.

pub mod behaviour;
pub mod potential_field;

use crate::formation::gradient;
use crate::geometry::{wrap_angle, Vec2};
use crate::robot::{Command, Pose};
use crate::tracking::{lyapunov, posture_error, Gains, PostureError};

/// Turns a desired velocity vector (m/s, world frame) into a unicycle
/// command: head along it, at its length, slower the further off the
/// heading it points (the usual mapping of a holonomic field to a
/// differential drive).
pub fn follow_vector(pose: Pose, want: Vec2, v_cap: f64, heading_gain: f64) -> Command {
    let speed = want.length().min(v_cap);
    if speed < 1e-9 {
        return Command::STOP;
    }
    let err = wrap_angle(want.angle() - pose.theta);
    Command::new(speed * err.cos().max(0.0), heading_gain * err)
}

/// The commanded slot point of a follower (η*, θ* of its slot, at the
/// broadcast scale and rotation, in the leader's frame: eq 15 without the
/// gradient step).
pub fn slot_point(
    msg: &crate::controller::LeaderMsg,
    formations: &[crate::formation::Formation],
    slot: usize,
) -> Vec2 {
    let base = formations[msg.formation].slots[slot];
    gradient::desired_point(
        msg.leader,
        gradient::commanded(base, msg.scale, msg.rotation),
    )
}

/// Posture error and V against a desired point held at the leader's
/// heading, for the trace.
pub fn error_to(pose: Pose, point: Vec2, heading: f64) -> (PostureError, f64) {
    let e = posture_error(
        pose,
        Pose {
            pos: point,
            theta: heading,
        },
    );
    (e, lyapunov(e, Gains::default()))
}

/// A baseline leader's decision: `cmd`, toward the target, in the cruise
/// formation (baselines never switch).
pub fn lead_decision(
    cmd: Command,
    view: &crate::controller::LeaderView,
) -> crate::controller::LeaderDecision {
    let t = view.target;
    let (error, v) = error_to(view.readings.pose, t.pose.pos, t.pose.theta);
    crate::controller::LeaderDecision {
        cmd,
        reference: crate::tracking::Reference {
            pose: t.pose,
            v: t.v,
            omega: t.omega,
        },
        error,
        lyapunov: v,
        formation: view.plan.travel(),
        gap: None,
        claim: None,
        trail: crate::formation::trail::TrailMode::Off,
        reassign: false,
        events: Vec::new(),
    }
}

/// A baseline follower's decision: `cmd`, toward its slot point held at
/// the leader's heading; standing still without a message.
pub fn follow_decision(
    cmd: Command,
    pose: Pose,
    goal: Option<(Vec2, f64)>,
) -> crate::controller::FollowerDecision {
    let Some((goal, heading)) = goal else {
        return crate::controller::FollowerDecision {
            cmd: Command::STOP,
            desired: None,
            goal: None,
            error: PostureError::default(),
            lyapunov: 0.0,
        };
    };
    let (error, v) = error_to(pose, goal, heading);
    crate::controller::FollowerDecision {
        cmd,
        desired: Some(Pose {
            pos: goal,
            theta: heading,
        }),
        goal: Some(goal),
        error,
        lyapunov: v,
    }
}
