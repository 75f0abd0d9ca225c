//! Artificial potential fields (Khatib 1986), in the form of Choset et al.,
//! *Principles of Robot Motion*, §4.1:
//!
//! ```text
//! F_att = −ζ (q − q_goal)                     if d ≤ d*          (quadratic well)
//!       = −d* ζ (q − q_goal) / d              otherwise          (conic)
//! F_rep = η (1/D − 1/Q*) (1/D²) ∇D            if D ≤ Q*, else 0
//! ```
//!
//! with d the distance to the goal and D the distance to an obstacle's
//! surface (for a robot, to its disc). The leader's goal is the target,
//! a follower's its slot point; obstacles come from the proximity sensor
//! (nearest surface points) and, for the leader, the range sensor's hits;
//! neighbours repel like obstacles. The force is followed as a velocity by
//! [`super::follow_vector`]. Gains: the unit values the textbook form
//! implies (ζ = 1 /s, d* = 1 m, η = 1 m³/s) and an influence distance Q*
//! of 1 m, about the proximity range; none tuned against formica's
//! scenarios.

use super::{follow_decision, follow_vector, lead_decision, slot_point};
use crate::controller::{
    FollowerDecision, FollowerMemory, FollowerView, LeaderDecision, LeaderMemory, LeaderView,
    Method,
};
use crate::geometry::Vec2;

/// Gains of the potential field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldParams {
    /// ζ, attractive gain, 1/s.
    pub attract: f64,
    /// d*, where the quadratic well becomes a cone, m.
    pub well_m: f64,
    /// η, repulsive gain, m³/s.
    pub repulse: f64,
    /// Q*, influence distance of obstacles, m.
    pub influence_m: f64,
    /// Influence distance of other robots, m.
    pub robot_influence_m: f64,
    /// Turn-rate gain of the vector-to-unicycle mapping, 1/s.
    pub heading_gain: f64,
    /// The leader's top speed, m/s (the paper's cruise speed, for fairness).
    pub cruise_speed: f64,
}

impl Default for FieldParams {
    fn default() -> Self {
        FieldParams {
            attract: 1.0,
            well_m: 1.0,
            repulse: 1.0,
            influence_m: 1.0,
            robot_influence_m: 0.5,
            heading_gain: 3.0,
            cruise_speed: crate::controller::DEFAULT_CRUISE_SPEED_MPS,
        }
    }
}

/// The artificial potential field method.
#[derive(Clone, Debug, Default)]
pub struct PotentialField {
    pub params: FieldParams,
}

/// Attraction toward `goal` from `p`.
pub fn attraction(p: Vec2, goal: Vec2, zeta: f64, well: f64) -> Vec2 {
    let d = p.distance(goal);
    if d <= well {
        (goal - p) * zeta
    } else if d > 0.0 {
        (goal - p) * (well * zeta / d)
    } else {
        Vec2::ZERO
    }
}

/// Repulsion of a surface point `q` at clearance `gap` (m) from the robot.
pub fn repulsion(p: Vec2, q: Vec2, gap: f64, eta: f64, influence: f64) -> Vec2 {
    if gap > influence {
        return Vec2::ZERO;
    }
    let gap = gap.max(1e-3);
    let away = (p - q).normalized_or_zero();
    away * (eta * (1.0 / gap - 1.0 / influence) / (gap * gap))
}

impl PotentialField {
    fn repulsions(&self, view_pose: Vec2, radius: f64, r: &crate::controller::Readings) -> Vec2 {
        let k = &self.params;
        let mut f = Vec2::ZERO;
        for s in r.near {
            f += repulsion(
                view_pose,
                s.point,
                view_pose.distance(s.point) - radius,
                k.repulse,
                k.influence_m,
            );
        }
        for n in r.neighbours {
            f += repulsion(
                view_pose,
                n.pos,
                view_pose.distance(n.pos) - 2.0 * radius,
                k.repulse,
                k.robot_influence_m,
            );
        }
        f
    }
}

impl Method for PotentialField {
    fn name(&self) -> &str {
        "potential_field"
    }

    fn lead(&self, _mem: &mut LeaderMemory, view: &LeaderView) -> LeaderDecision {
        let k = &self.params;
        let pose = view.readings.pose;
        let mut f = attraction(pose.pos, view.target.pose.pos, k.attract, k.well_m);
        if let Some(aim) = view.aim() {
            // Along a route: the target's pull, toward the point ahead.
            f = (aim - pose.pos).normalized_or_zero() * f.length();
        }
        f += self.repulsions(pose.pos, view.body.radius, &view.readings);
        // The range sensor's hits: the nearest of each obstacle repels.
        let mut seen: Vec<(crate::world::ObstacleId, Vec2, f64)> = Vec::new();
        for b in view.readings.scan {
            if let Some(id) = b.obstacle {
                let q = pose.pos + Vec2::from_angle(pose.theta + b.bearing) * b.distance;
                match seen.iter_mut().find(|s| s.0 == id) {
                    Some(s) if b.distance < s.2 => *s = (id, q, b.distance),
                    Some(_) => {}
                    None => seen.push((id, q, b.distance)),
                }
            }
        }
        for (_, q, d) in seen {
            f += repulsion(pose.pos, q, d - view.body.radius, k.repulse, k.influence_m);
        }
        let cmd = follow_vector(pose, f, k.cruise_speed, k.heading_gain);
        lead_decision(cmd, view)
    }

    fn follow(&self, _mem: &mut FollowerMemory, view: &FollowerView) -> FollowerDecision {
        let k = &self.params;
        let pose = view.readings.pose;
        let Some(msg) = view.msg else {
            return follow_decision(crate::robot::Command::STOP, pose, None);
        };
        let goal = slot_point(msg, view.formations, view.slot_index);
        let mut f = attraction(pose.pos, goal, k.attract, k.well_m);
        // Feed-forward the leader's velocity, as a follower of a moving slot must.
        f += Vec2::from_angle(msg.leader.theta) * msg.leader_cmd.v;
        f += self.repulsions(pose.pos, view.body.radius, &view.readings);
        let cmd = follow_vector(pose, f, view.body.limits.v_max, k.heading_gain);
        follow_decision(cmd, pose, Some((goal, msg.leader.theta)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attraction_is_a_well_then_a_cone() {
        let f = attraction(Vec2::ZERO, Vec2::new(0.5, 0.0), 1.0, 1.0);
        assert!((f.x - 0.5).abs() < 1e-12);
        let f = attraction(Vec2::ZERO, Vec2::new(10.0, 0.0), 1.0, 1.0);
        assert!(
            (f.length() - 1.0).abs() < 1e-12,
            "conic beyond d*: constant magnitude"
        );
    }

    #[test]
    fn repulsion_vanishes_beyond_influence_and_grows_near() {
        assert_eq!(
            repulsion(Vec2::ZERO, Vec2::new(2.0, 0.0), 1.5, 1.0, 1.0),
            Vec2::ZERO
        );
        let near = repulsion(Vec2::ZERO, Vec2::new(0.2, 0.0), 0.1, 1.0, 1.0);
        let far = repulsion(Vec2::ZERO, Vec2::new(0.9, 0.0), 0.8, 1.0, 1.0);
        assert!(near.x < 0.0 && near.length() > 10.0 * far.length());
    }
}
