//! Eqs 11-15: the gradient-descent slot update and the desired point.
//!
//! Each follower keeps its own current slot (η, θ), initialised from where
//! it actually is relative to the leader, and at every control step moves it
//! toward the commanded slot (η*, θ*):
//!
//! ```text
//! RangEr = η* − η              (11)      η ← η + α·RangEr           (12)
//! ThetEr = wrap(θ* − θ)        (13)      θ ← θ + α·ThetEr           (14)
//! p* = p_L + R(θ_L)·pol2cart(θ, η)                                  (15)
//! ```
//!
//! Correction to the paper: eq 13 subtracts raw angles, which takes the
//! long way round when θ* and θ straddle ±180°; here the difference is
//! wrapped to (−π, π]. The formation's scale and rotation are folded into
//! the commanded slot (η* = s·η₀, θ* = θ₀ + ψ), so that a change of scale
//! or rotation is followed smoothly by the same descent instead of making
//! the desired point jump.

use super::shapes::Slot;
use crate::geometry::{wrap_angle, Vec2};
use crate::robot::Pose;

/// Eqs 12 and 14: one gradient step of `current` toward `goal` at rate
/// `alpha` (0 < α ≤ 1). The range error and the wrapped bearing error both
/// shrink by exactly (1 − α).
#[inline]
pub fn step(current: Slot, goal: Slot, alpha: f64) -> Slot {
    let range_err = goal.range - current.range;
    let bearing_err = wrap_angle(goal.bearing - current.bearing);
    Slot {
        range: current.range + alpha * range_err,
        bearing: wrap_angle(current.bearing + alpha * bearing_err),
    }
}

/// The commanded slot for a base slot under scale `s` and rotation `psi`
/// (rad).
pub fn commanded(base: Slot, scale: f64, psi: f64) -> Slot {
    Slot::new(base.range * scale, base.bearing + psi)
}

/// Eq 15: the desired point of a slot for a leader at `leader`.
pub fn desired_point(leader: Pose, slot: Slot) -> Vec2 {
    desired_point_in(leader.pos, crate::geometry::sin_cos(leader.theta), slot)
}

/// Eq 15 with the leader's heading given as its `(sin, cos)`: the same
/// for every follower of a squad, computed once.
#[inline]
pub fn desired_point_in(leader: Vec2, heading: (f64, f64), slot: Slot) -> Vec2 {
    leader + slot.offset().rotated_by(heading)
}

/// The slot a robot at `p` occupies now relative to `leader`: where its
/// current (η, θ) starts.
pub fn slot_of(leader: Pose, p: Vec2) -> Slot {
    let rel = (p - leader.pos).rotated(-leader.theta);
    Slot::new(rel.length(), rel.angle())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn error_shrinks_by_exactly_one_minus_alpha() {
        let goal = Slot::new(2.0, 150f64.to_radians());
        let alpha = 0.25;
        let mut s = Slot::new(0.5, 0.3);
        for _ in 0..20 {
            let e_r = goal.range - s.range;
            let e_b = wrap_angle(goal.bearing - s.bearing);
            s = step(s, goal, alpha);
            let e_r2 = goal.range - s.range;
            let e_b2 = wrap_angle(goal.bearing - s.bearing);
            // Computed the way the update is, the shrink is exact up to the
            // rounding of one multiply-add.
            assert!((e_r2 - (1.0 - alpha) * e_r).abs() <= 4.0 * f64::EPSILON * goal.range);
            assert!((e_b2 - (1.0 - alpha) * e_b).abs() <= 8.0 * f64::EPSILON * PI);
        }
    }

    #[test]
    fn alpha_one_lands_on_the_goal() {
        let goal = Slot::new(1.7, -2.0);
        let s = step(Slot::new(9.0, 1.0), goal, 1.0);
        assert!((s.range - goal.range).abs() <= 2.0 * f64::EPSILON * 9.0);
        assert!((s.bearing - goal.bearing).abs() < 1e-15);
    }

    #[test]
    fn bearing_takes_the_short_way_across_pi() {
        // From 170° to −170° is +20°, not −340°.
        let s = step(
            Slot::new(1.0, 170f64.to_radians()),
            Slot::new(1.0, -170f64.to_radians()),
            0.5,
        );
        assert!((s.bearing - PI).abs() < 1e-12, "{}", s.bearing.to_degrees());
    }

    #[test]
    fn desired_point_turns_with_the_leader() {
        let leader = Pose::new(1.0, 2.0, PI / 2.0);
        let p = desired_point(leader, Slot::new(1.0, PI));
        assert!(p.distance(Vec2::new(1.0, 1.0)) < 1e-12);
        let back = slot_of(leader, p);
        assert!((back.range - 1.0).abs() < 1e-12 && (back.bearing.abs() - PI).abs() < 1e-12);
    }
}
