//! Trajectory tracking: the posture error (eq 4), its dynamics (eq 5), the
//! control law that drives it to zero (eq 6), and the Lyapunov function the
//! paper uses to test stability.
//!
//! The paper cites [19] and does not print its law. This is the standard
//! law for exactly this error system (Kanayama et al., 1990):
//! `v = v_r cos θ_e + k_x x_e`, `ω = ω_r + v_r (k_y y_e + k_θ sin θ_e)`,
//! with `V = ½(x_e² + y_e²) + (1 − cos θ_e)/k_y` and
//! `V̇ = −k_x x_e² − (v_r k_θ / k_y) sin² θ_e ≤ 0`.

use crate::geometry::wrap_angle;
use crate::robot::{Command, Pose};

/// The posture error of eq 4: the desired pose seen from the robot's frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PostureError {
    /// Ahead of the robot, m.
    pub x: f64,
    /// To the robot's left, m.
    pub y: f64,
    /// Heading error, rad, in (−π, π].
    pub theta: f64,
}

/// Eq 4: posture error of a robot at `c` relative to the desired pose `d`.
pub fn posture_error(c: Pose, d: Pose) -> PostureError {
    posture_error_in(c, crate::geometry::sin_cos(c.theta), d)
}

/// Eq 4 with the robot's heading also given as its `(sin, cos)`, for a
/// caller that needs them again (the integration that follows).
#[inline]
pub fn posture_error_in(c: Pose, (s, co): (f64, f64), d: Pose) -> PostureError {
    let dx = d.pos.x - c.pos.x;
    let dy = d.pos.y - c.pos.y;
    PostureError {
        x: co * dx + s * dy,
        y: -s * dx + co * dy,
        theta: wrap_angle(d.theta - c.theta),
    }
}

/// Eq 5: the time derivative of the posture error under command `cmd`
/// while the reference moves at (`v_r`, `omega_r`).
pub fn error_rate(e: PostureError, cmd: Command, v_r: f64, omega_r: f64) -> PostureError {
    PostureError {
        x: e.y * cmd.omega - cmd.v + v_r * e.theta.cos(),
        y: -e.x * cmd.omega + v_r * e.theta.sin(),
        theta: omega_r - cmd.omega,
    }
}

/// Gains of the tracking law (all > 0): k_x in 1/s, k_y in 1/m², k_θ in 1/m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    pub kx: f64,
    pub ky: f64,
    pub ktheta: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Gains {
            kx: 1.0,
            ky: 4.0,
            ktheta: 3.0,
        }
    }
}

/// The reference the robot tracks: a desired pose moving at (v_r, ω_r).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    pub pose: Pose,
    /// m/s
    pub v: f64,
    /// rad/s
    pub omega: f64,
}

/// Kanayama's law for the error of eq 4.
#[inline]
pub fn kanayama(e: PostureError, v_r: f64, omega_r: f64, g: Gains) -> Command {
    let (sin, cos) = crate::geometry::sin_cos(e.theta);
    Command::new(
        v_r * cos + g.kx * e.x,
        omega_r + v_r * (g.ky * e.y + g.ktheta * sin),
    )
}

/// The Lyapunov function `V = ½(x_e² + y_e²) + (1 − cos θ_e)/k_y`, m².
pub fn lyapunov(e: PostureError, g: Gains) -> f64 {
    0.5 * (e.x * e.x + e.y * e.y) + (1.0 - crate::geometry::sin_cos(e.theta).1) / g.ky
}

/// `dV/dt` along eq 5 under Kanayama's law: `−k_x x_e² − (v_r k_θ/k_y) sin² θ_e`.
pub fn lyapunov_rate(e: PostureError, v_r: f64, g: Gains) -> f64 {
    let s = e.theta.sin();
    -g.kx * e.x * e.x - v_r * g.ktheta / g.ky * s * s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::integrate;
    use std::f64::consts::PI;

    #[test]
    fn posture_error_is_eq_4() {
        // Robot at (1, 1) facing +y; desired point at (1, 3) facing −x:
        // 2 m straight ahead, heading error +90°.
        let e = posture_error(Pose::new(1.0, 1.0, PI / 2.0), Pose::new(1.0, 3.0, PI));
        assert!((e.x - 2.0).abs() < 1e-12 && e.y.abs() < 1e-12);
        assert!((e.theta - PI / 2.0).abs() < 1e-12);
        // Desired point to the robot's right.
        let e = posture_error(Pose::new(0.0, 0.0, 0.0), Pose::new(0.0, -1.5, 0.0));
        assert!(e.x.abs() < 1e-12 && (e.y + 1.5).abs() < 1e-12);
        // Heading error wraps.
        let e = posture_error(Pose::new(0.0, 0.0, 3.0), Pose::new(0.0, 0.0, -3.0));
        assert!((e.theta - (2.0 * PI - 6.0)).abs() < 1e-12);
    }

    #[test]
    fn error_rate_matches_finite_difference_of_eq_4() {
        let mut r = crate::rng::Rng::new(11);
        for _ in 0..200 {
            let c = Pose::new(
                r.uniform(-3.0, 3.0),
                r.uniform(-3.0, 3.0),
                r.uniform(-3.0, 3.0),
            );
            let d = Pose::new(
                r.uniform(-3.0, 3.0),
                r.uniform(-3.0, 3.0),
                r.uniform(-3.0, 3.0),
            );
            let cmd = Command::new(r.uniform(-1.0, 1.0), r.uniform(-2.0, 2.0));
            let (vr, wr) = (r.uniform(0.0, 1.0), r.uniform(-1.0, 1.0));
            let h = 1e-6;
            let e0 = posture_error(c, d);
            let e1 = posture_error(integrate(c, cmd, h), integrate(d, Command::new(vr, wr), h));
            let rate = error_rate(e0, cmd, vr, wr);
            assert!(((e1.x - e0.x) / h - rate.x).abs() < 1e-4);
            assert!(((e1.y - e0.y) / h - rate.y).abs() < 1e-4);
            assert!((wrap_angle(e1.theta - e0.theta) / h - rate.theta).abs() < 1e-4);
        }
    }

    #[test]
    fn lyapunov_rate_is_the_derivative_along_eq_5() {
        let g = Gains::default();
        let e = PostureError {
            x: 0.3,
            y: -0.7,
            theta: 0.9,
        };
        let (vr, wr) = (0.6, 0.2);
        let cmd = kanayama(e, vr, wr, g);
        let de = error_rate(e, cmd, vr, wr);
        let h = 1e-7;
        let e2 = PostureError {
            x: e.x + h * de.x,
            y: e.y + h * de.y,
            theta: e.theta + h * de.theta,
        };
        let numeric = (lyapunov(e2, g) - lyapunov(e, g)) / h;
        assert!((numeric - lyapunov_rate(e, vr, g)).abs() < 1e-5);
        assert!(lyapunov_rate(e, vr, g) <= 0.0);
    }

    #[test]
    fn v_never_increases_while_tracking_a_circle() {
        // The continuous law, integrated finely: V must not increase beyond
        // the integration error, and must decay toward zero.
        let g = Gains::default();
        let (vr, wr) = (0.5, 0.25);
        let dt = 1e-3;
        let mut d = Pose::new(0.0, 0.0, 0.0);
        let mut c = Pose::new(-0.8, 0.6, -1.0);
        let v0 = lyapunov(posture_error(c, d), g);
        let mut v_prev = v0;
        for _ in 0..40_000 {
            let e = posture_error(c, d);
            let cmd = kanayama(e, vr, wr, g);
            c = integrate(c, cmd, dt);
            d = integrate(d, Command::new(vr, wr), dt);
            let v = lyapunov(posture_error(c, d), g);
            assert!(v <= v_prev + 1e-9, "V rose from {v_prev} to {v}");
            v_prev = v;
        }
        assert!(v_prev < 1e-3 * v0, "V only fell to {v_prev} from {v0}");
    }
}
