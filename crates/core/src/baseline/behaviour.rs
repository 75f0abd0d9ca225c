//! Motor-schema formation keeping (Balch & Arkin 1998): each robot sums
//! weighted vectors from independent schemas and follows the sum.
//!
//! - move-to-goal: a unit vector to the goal (the leader's: the target;
//!   a follower's: the team's heading, the leader's);
//! - maintain-formation (followers): toward the slot point, zero within a
//!   dead zone, growing linearly across a controlled zone, unit beyond it
//!   (the ballistic zone);
//! - avoid-static-obstacle and avoid-robot: away from each sensed surface
//!   within a sphere of influence, growing linearly from its edge to a
//!   safety margin, very large inside the margin.
//!
//! The gains and zones are those the paper's simulations use in spirit:
//! unit gains for formation and avoidance, a lesser gain on move-to-goal,
//! spheres of influence of the order of the sensing range. The noise
//! schema, which helps a schema-based robot out of local minima, is left
//! out so that runs stay deterministic; the report says so.

use super::{follow_decision, follow_vector, lead_decision, slot_point};
use crate::controller::{
    FollowerDecision, FollowerMemory, FollowerView, LeaderDecision, LeaderMemory, LeaderView,
    Method, Readings,
};
use crate::geometry::Vec2;

/// Gains and zones of the schemas.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SchemaParams {
    pub goal_gain: f64,
    pub formation_gain: f64,
    /// Dead zone and controlled zone of maintain-formation, m.
    pub dead_zone_m: f64,
    pub controlled_zone_m: f64,
    pub obstacle_gain: f64,
    /// Sphere of influence of obstacles, m.
    pub obstacle_sphere_m: f64,
    pub robot_gain: f64,
    pub robot_sphere_m: f64,
    /// Safety margin inside which avoidance dominates everything, m.
    pub safety_margin_m: f64,
    pub heading_gain: f64,
    pub cruise_speed: f64,
}

impl Default for SchemaParams {
    fn default() -> Self {
        SchemaParams {
            goal_gain: 0.8,
            formation_gain: 1.0,
            dead_zone_m: 0.05,
            controlled_zone_m: 1.0,
            obstacle_gain: 1.0,
            obstacle_sphere_m: 1.0,
            robot_gain: 1.0,
            robot_sphere_m: 0.5,
            safety_margin_m: 0.05,
            heading_gain: 3.0,
            cruise_speed: crate::controller::DEFAULT_CRUISE_SPEED_MPS,
        }
    }
}

/// The behaviour-based (motor schema) method.
#[derive(Clone, Debug, Default)]
pub struct Behaviour {
    pub params: SchemaParams,
}

/// avoid-*: magnitude 0 beyond `sphere`, 1 at `margin`, linear between,
/// and large inside the margin.
pub fn avoid(p: Vec2, q: Vec2, gap: f64, sphere: f64, margin: f64) -> Vec2 {
    if gap >= sphere {
        return Vec2::ZERO;
    }
    let m = if gap <= margin {
        1e3
    } else {
        (sphere - gap) / (sphere - margin)
    };
    (p - q).normalized_or_zero() * m
}

/// maintain-formation: toward `slot`, by zone.
pub fn keep_formation(p: Vec2, slot: Vec2, dead: f64, controlled: f64) -> Vec2 {
    let d = p.distance(slot);
    if d <= dead {
        return Vec2::ZERO;
    }
    let m = ((d - dead) / (controlled - dead)).min(1.0);
    (slot - p).normalized_or_zero() * m
}

impl Behaviour {
    fn avoidance(&self, p: Vec2, radius: f64, r: &Readings) -> Vec2 {
        let k = &self.params;
        let mut f = Vec2::ZERO;
        for s in r.near {
            f += avoid(
                p,
                s.point,
                p.distance(s.point) - radius,
                k.obstacle_sphere_m,
                k.safety_margin_m,
            ) * k.obstacle_gain;
        }
        for n in r.neighbours {
            f += avoid(
                p,
                n.pos,
                p.distance(n.pos) - 2.0 * radius,
                k.robot_sphere_m,
                k.safety_margin_m,
            ) * k.robot_gain;
        }
        f
    }
}

impl Method for Behaviour {
    fn name(&self) -> &str {
        "behavioural"
    }

    fn lead(&self, _mem: &mut LeaderMemory, view: &LeaderView) -> LeaderDecision {
        let k = &self.params;
        let pose = view.readings.pose;
        // Along a route, the goal schema points to the point ahead on it.
        let goal = view.aim().unwrap_or(view.target.pose.pos);
        let to_goal = (goal - pose.pos).normalized_or_zero() * k.goal_gain;
        let f =
            (to_goal + self.avoidance(pose.pos, view.body.radius, &view.readings)) * k.cruise_speed;
        let near_goal = pose.pos.distance(view.target.pose.pos).min(1.0);
        let cmd = follow_vector(pose, f * near_goal.max(0.2), k.cruise_speed, k.heading_gain);
        lead_decision(cmd, view)
    }

    fn follow(&self, _mem: &mut FollowerMemory, view: &FollowerView) -> FollowerDecision {
        let k = &self.params;
        let pose = view.readings.pose;
        let Some(msg) = view.msg else {
            return follow_decision(crate::robot::Command::STOP, pose, None);
        };
        let slot = slot_point(msg, view.formations, view.slot_index);
        let team = Vec2::from_angle(msg.leader.theta)
            * (k.goal_gain * (msg.leader_cmd.v / k.cruise_speed).clamp(0.0, 1.0));
        let f = team
            + keep_formation(pose.pos, slot, k.dead_zone_m, k.controlled_zone_m) * k.formation_gain
            + self.avoidance(pose.pos, view.body.radius, &view.readings);
        let cmd = follow_vector(
            pose,
            f * view.body.limits.v_max,
            view.body.limits.v_max,
            k.heading_gain,
        );
        follow_decision(cmd, pose, Some((slot, msg.leader.theta)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zones_of_maintain_formation() {
        assert_eq!(
            keep_formation(Vec2::ZERO, Vec2::new(0.01, 0.0), 0.05, 1.0),
            Vec2::ZERO
        );
        let mid = keep_formation(Vec2::ZERO, Vec2::new(0.525, 0.0), 0.05, 1.0);
        assert!((mid.x - 0.5).abs() < 1e-12);
        assert!(
            (keep_formation(Vec2::ZERO, Vec2::new(5.0, 0.0), 0.05, 1.0).length() - 1.0).abs()
                < 1e-12
        );
    }

    #[test]
    fn avoidance_by_zone() {
        assert_eq!(
            avoid(Vec2::ZERO, Vec2::new(2.0, 0.0), 1.5, 1.0, 0.05),
            Vec2::ZERO
        );
        assert!(avoid(Vec2::ZERO, Vec2::new(0.1, 0.0), 0.02, 1.0, 0.05).x < -100.0);
    }
}
