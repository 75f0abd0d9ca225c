//! The robot: a differential-drive (unicycle) body, eqs 1-3 and 7-9.
//!
//! `ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω`. A step is integrated exactly (a
//! circular arc for constant v, ω), so the nonholonomic constraint (7),
//! `ẋ sin θ − ẏ cos θ = 0`, holds at every sample and no robot ever slips
//! sideways.

use crate::geometry::{wrap_angle, Vec2};

/// Index of a robot in the simulation, stable for the whole run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RobotId(pub u32);

impl RobotId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Index of a squad (a leader and its followers).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SquadId(pub u32);

impl SquadId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Position (m) and heading (rad, from the x axis, in (−π, π]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub pos: Vec2,
    pub theta: f64,
}

impl Pose {
    pub fn new(x: f64, y: f64, theta: f64) -> Pose {
        Pose {
            pos: Vec2::new(x, y),
            theta: wrap_angle(theta),
        }
    }

    pub fn heading(&self) -> Vec2 {
        Vec2::from_angle(self.theta)
    }

    pub fn is_finite(&self) -> bool {
        self.pos.is_finite() && self.theta.is_finite()
    }
}

/// A velocity command: forward speed (m/s) and turn rate (rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    pub v: f64,
    pub omega: f64,
}

impl Command {
    pub const STOP: Command = Command { v: 0.0, omega: 0.0 };

    pub fn new(v: f64, omega: f64) -> Command {
        Command { v, omega }
    }

    /// The unicycle command of a differential drive with wheel angular
    /// speeds `right`, `left` (rad/s), wheel radius `r` and track width `l`
    /// (m): `v = r(ω_R + ω_L)/2`, `ω = r(ω_R − ω_L)/L`.
    pub fn from_wheels(right: f64, left: f64, r: f64, l: f64) -> Command {
        Command::new(r * (right + left) / 2.0, r * (right - left) / l)
    }

    /// The wheel speeds (right, left) in rad/s that give this command.
    pub fn to_wheels(self, r: f64, l: f64) -> (f64, f64) {
        let right = (self.v + self.omega * l / 2.0) / r;
        let left = (self.v - self.omega * l / 2.0) / r;
        (right, left)
    }

    /// This command with its speed within ±`v_max` (m/s) and its turn rate
    /// within ±`omega_max` (rad/s): the one saturation of a command.
    #[inline]
    pub fn saturated(self, v_max: f64, omega_max: f64) -> Command {
        Command::new(
            self.v.clamp(-v_max, v_max),
            self.omega.clamp(-omega_max, omega_max),
        )
    }
}

/// Physical limits of a robot. Accelerations are optional (`None`: the
/// robot can change speed at once).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest forward speed, m/s; reverse is limited to the same.
    pub v_max: f64,
    /// Largest turn rate, rad/s.
    pub omega_max: f64,
    /// Largest change of speed, m/s².
    pub accel_max: Option<f64>,
    /// Largest change of turn rate, rad/s².
    pub turn_accel_max: Option<f64>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            v_max: 1.0,
            omega_max: 2.0,
            accel_max: None,
            turn_accel_max: None,
        }
    }
}

impl Limits {
    /// The interval of forward speeds reachable in one step of `dt` s from
    /// speed `v_prev`, within the speed limit.
    pub fn v_interval(&self, v_prev: f64, dt: f64) -> (f64, f64) {
        match self.accel_max {
            Some(a) => (
                (v_prev - a * dt).max(-self.v_max),
                (v_prev + a * dt).min(self.v_max),
            ),
            None => (-self.v_max, self.v_max),
        }
    }

    fn omega_interval(&self, omega_prev: f64, dt: f64) -> (f64, f64) {
        match self.turn_accel_max {
            Some(a) => (
                (omega_prev - a * dt).max(-self.omega_max),
                (omega_prev + a * dt).min(self.omega_max),
            ),
            None => (-self.omega_max, self.omega_max),
        }
    }

    /// `cmd` within the speed and turn limits, whatever was asked: what
    /// the wheels carry out (acceleration limits are the controller's
    /// part, [`Limits::clamp`]).
    pub fn saturate(&self, cmd: Command) -> Command {
        cmd.saturated(self.v_max, self.omega_max)
    }

    /// The command nearest to `cmd` that the robot can carry out, given the
    /// command `prev` it carried out in the step before.
    pub fn clamp(&self, cmd: Command, prev: Command, dt: f64) -> Command {
        let (vlo, vhi) = self.v_interval(prev.v, dt);
        let (wlo, whi) = self.omega_interval(prev.omega, dt);
        let v = if cmd.v.is_finite() { cmd.v } else { 0.0 };
        let w = if cmd.omega.is_finite() {
            cmd.omega
        } else {
            0.0
        };
        Command::new(v.clamp(vlo, vhi), w.clamp(wlo, whi))
    }
}

/// The displacement over one step of `dt` s at constant `cmd`, starting at
/// heading `theta`: the chord of the exact arc.
pub fn arc_displacement(theta: f64, cmd: Command, dt: f64) -> Vec2 {
    arc_displacement_in(crate::geometry::sin_cos(theta), cmd, dt)
}

/// The chord of the arc from the heading whose `(sin, cos)` is given: its
/// direction is the heading turned by half the arc's angle φ, its length
/// v·dt·sin(φ/2)/(φ/2); one `sin_cos`, of φ/2.
#[inline]
pub fn arc_displacement_in(heading: (f64, f64), cmd: Command, dt: f64) -> Vec2 {
    let phi = cmd.omega * dt;
    let h = phi / 2.0;
    let (sh, ch) = crate::geometry::sin_cos(h);
    let (s, c) = heading;
    Vec2::new(c, s).rotated_by((sh, ch)) * (cmd.v * dt * crate::geometry::sinc(h))
}

/// The pose after one step of `dt` s at constant `cmd`: exact unicycle
/// integration (eqs 1-3) along a circular arc.
pub fn integrate(pose: Pose, cmd: Command, dt: f64) -> Pose {
    integrate_in(pose, crate::geometry::sin_cos(pose.theta), cmd, dt)
}

/// [`integrate`] with the heading also given as its `(sin, cos)`.
#[inline]
pub fn integrate_in(pose: Pose, heading: (f64, f64), cmd: Command, dt: f64) -> Pose {
    Pose {
        pos: pose.pos + arc_displacement_in(heading, cmd, dt),
        theta: wrap_angle(pose.theta + cmd.omega * dt),
    }
}

/// The state of one robot that the simulation integrates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    pub pose: Pose,
    /// The command carried out in the last step.
    pub cmd: Command,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_matches_fine_euler_integration() {
        let p0 = Pose::new(1.0, -2.0, 0.3);
        let cmd = Command::new(0.8, 1.7);
        let dt = 0.5;
        let exact = integrate(p0, cmd, dt);
        let mut p = p0;
        let n = 200_000;
        for _ in 0..n {
            p.pos += p.heading() * (cmd.v * dt / n as f64);
            p.theta += cmd.omega * dt / n as f64;
        }
        assert!(exact.pos.distance(p.pos) < 1e-5, "{exact:?} vs {p:?}");
        assert!((exact.theta - wrap_angle(p.theta)).abs() < 1e-9);
    }

    #[test]
    fn straight_line_when_not_turning() {
        let p = integrate(Pose::new(0.0, 0.0, 0.0), Command::new(2.0, 0.0), 0.25);
        assert_eq!(p.pos, Vec2::new(0.5, 0.0));
        assert_eq!(p.theta, 0.0);
    }

    #[test]
    fn no_sideways_motion_over_an_arc() {
        // The chord of an arc makes angle φ/2 with the start heading, and the
        // arc is tangent to the heading at both ends: no slip.
        let p0 = Pose::new(0.0, 0.0, 0.4);
        let cmd = Command::new(1.0, 2.0);
        let dt = 0.1;
        let p1 = integrate(p0, cmd, dt);
        let chord = p1.pos - p0.pos;
        let mid_heading = (p0.theta + p1.theta) / 2.0;
        assert!(chord.cross(Vec2::from_angle(mid_heading)).abs() < 1e-14);
    }

    #[test]
    fn wheels_round_trip() {
        let c = Command::new(0.7, -1.3);
        let (r, l) = c.to_wheels(0.05, 0.3);
        let back = Command::from_wheels(r, l, 0.05, 0.3);
        assert!((back.v - c.v).abs() < 1e-12 && (back.omega - c.omega).abs() < 1e-12);
    }

    #[test]
    fn wheel_speeds_give_the_unicycle_command_of_eqs_8_9() {
        // v = r(ω_R + ω_L)/2, ω = r(ω_R − ω_L)/L: r = 0.5 m, L = 0.4 m.
        let c = Command::from_wheels(2.0, 1.0, 0.5, 0.4);
        assert_eq!(c, Command::new(0.75, 1.25));
        // Turning left, the right wheel runs faster.
        let (right, left) = Command::new(0.0, 1.0).to_wheels(0.5, 0.4);
        assert!(right > 0.0 && left < 0.0 && (right + left).abs() < 1e-15);
    }

    #[test]
    fn saturation_bounds_each_input_and_keeps_what_is_within() {
        let c = Command::new(3.0, -7.0).saturated(1.0, 2.0);
        assert_eq!(c, Command::new(1.0, -2.0));
        let inside = Command::new(-0.4, 1.5);
        assert_eq!(inside.saturated(1.0, 2.0), inside);
        let lim = Limits::default();
        assert_eq!(
            lim.saturate(Command::new(-9.0, 9.0)),
            Command::new(-lim.v_max, lim.omega_max)
        );
    }

    #[test]
    fn clamp_respects_speed_and_acceleration() {
        let lim = Limits {
            v_max: 1.0,
            omega_max: 2.0,
            accel_max: Some(0.5),
            turn_accel_max: None,
        };
        let c = lim.clamp(Command::new(5.0, -9.0), Command::new(0.0, 0.0), 0.1);
        assert_eq!(c, Command::new(0.05, -2.0));
        let c = lim.clamp(Command::new(f64::NAN, 1.0), Command::STOP, 0.1);
        assert_eq!(c, Command::new(0.0, 1.0));
    }
}
