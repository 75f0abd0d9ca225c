//! Wheel odometry of a differential-drive robot: what its encoders read
//! when it moves, and the pose it reckons from them.
//!
//! A robot's true motion over a step (a unicycle's arc: `ds` along, `dθ`
//! round) is what its wheels travel: `d_r = ds + dθ·b/2`, `d_l = ds −
//! dθ·b/2` for a track `b`. The encoders read each wheel's travel with a
//! random error of variance `k²·|d|` (proportional to the distance, the
//! usual model: Thrun, Burgard and Fox, *Probabilistic Robotics*, 5.4;
//! Borenstein and Feng's UMBmark) and a systematic one: the wheels'
//! radii differ from the nominal (`wheel_radius_error`, the right wheel
//! too large by half of it and the left too small by half) and the true
//! track differs from the nominal (`track_error`). Dead reckoning then
//! takes the nominal track.

use crate::geometry::{sin_cos, wrap_angle};
use crate::robot::Pose;

/// What a robot's encoders are like.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Encoders {
    /// The nominal track (distance between the wheels), m.
    pub track_m: f64,
    /// A wheel's random error: standard deviation `k·√|d|` over a travel
    /// `d`, so `k` in √m.
    pub k: f64,
    /// Relative difference of the wheels' radii (right − left over
    /// nominal): a robot that drives straight reckons a curve.
    pub wheel_radius_error: f64,
    /// Relative error of the nominal track (true = nominal · (1 + it)).
    pub track_error: f64,
}

/// One step's encoder readings: each wheel's travel, m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ticks {
    pub right: f64,
    pub left: f64,
}

impl Encoders {
    /// What the encoders read when the robot truly moves `ds` m along and
    /// `dtheta` rad round, given two standard normal draws `n_r`, `n_l`.
    pub fn read(&self, ds: f64, dtheta: f64, n_r: f64, n_l: f64) -> Ticks {
        let half = 0.5 * self.track_m * (1.0 + self.track_error);
        let (r, l) = (ds + dtheta * half, ds - dtheta * half);
        let e = 0.5 * self.wheel_radius_error;
        Ticks {
            right: r * (1.0 + e) + self.k * r.abs().sqrt() * n_r,
            left: l * (1.0 - e) + self.k * l.abs().sqrt() * n_l,
        }
    }

    /// The motion the readings say, on the nominal track: along and round.
    pub fn motion(&self, t: Ticks) -> (f64, f64) {
        (0.5 * (t.right + t.left), (t.right - t.left) / self.track_m)
    }

    /// The variance of each wheel's reading for that reading, m²
    /// (the filter's model of the random error, with a small floor).
    pub fn variance(&self, t: Ticks) -> (f64, f64) {
        let floor = 1e-12;
        (
            self.k * self.k * t.right.abs() + floor,
            self.k * self.k * t.left.abs() + floor,
        )
    }
}

/// `pose` moved on by `ds` along and `dtheta` round (the arc's midpoint
/// heading: exact to second order).
pub fn advance(pose: Pose, ds: f64, dtheta: f64) -> Pose {
    let (s, c) = sin_cos(pose.theta + 0.5 * dtheta);
    Pose::new(
        pose.pos.x + ds * c,
        pose.pos.y + ds * s,
        wrap_angle(pose.theta + dtheta),
    )
}

/// The true motion from `a` to `b` over one step, as along and round: the
/// chord's length, signed by whether it went forward, and the turn.
pub fn motion_between(a: Pose, b: Pose) -> (f64, f64) {
    let dtheta = wrap_angle(b.theta - a.theta);
    let d = b.pos - a.pos;
    let (s, c) = sin_cos(a.theta + 0.5 * dtheta);
    let along = d.x * c + d.y * s;
    (d.length().copysign(along), dtheta)
}

/// [`motion_between`] for a step made by a command of speed `v`: the
/// chord signed as `v` is (an arc never turns its direction of travel
/// within a step), with no trigonometry.
pub fn motion_made(a: Pose, b: Pose, v: f64) -> (f64, f64) {
    let dtheta = wrap_angle(b.theta - a.theta);
    ((b.pos - a.pos).length().copysign(v), dtheta)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc() -> Encoders {
        Encoders {
            track_m: 0.2,
            k: 0.0,
            wheel_radius_error: 0.0,
            track_error: 0.0,
        }
    }

    #[test]
    fn exact_encoders_give_back_the_motion_that_made_them() {
        let a = Pose::new(1.0, 2.0, 0.3);
        let b = advance(a, 0.05, 0.02);
        let (ds, dth) = motion_between(a, b);
        assert!((ds - 0.05).abs() < 1e-6 && (dth - 0.02).abs() < 1e-12);
        let t = enc().read(ds, dth, 0.7, -1.3);
        assert!((t.right - (0.05 + 0.02 * 0.1)).abs() < 1e-6);
        let (s, th) = enc().motion(t);
        assert!((s - ds).abs() < 1e-12 && (th - dth).abs() < 1e-12);
        // Backwards is negative travel.
        let back = motion_between(b, a);
        assert!(back.0 < 0.0);
        // The command's sign says the same, with no trigonometry.
        assert_eq!(motion_made(a, b, 0.5), (ds, dth));
        assert_eq!(motion_made(b, a, -0.5), back);
    }

    #[test]
    fn unequal_wheels_reckon_a_straight_run_as_a_curve() {
        let e = Encoders {
            wheel_radius_error: 0.01,
            ..enc()
        };
        let mut p = Pose::new(0.0, 0.0, 0.0);
        for _ in 0..100 {
            let (s, th) = e.motion(e.read(0.1, 0.0, 0.0, 0.0));
            p = advance(p, s, th);
        }
        // 10 m straight: the right wheel reads 0.5 % more, the left 0.5 %
        // less; the heading turns by 0.01·10/0.2 = 0.5 rad.
        assert!((p.theta - 0.5).abs() < 1e-9, "{}", p.theta);
        assert!(p.pos.y > 1.0, "{:?}", p.pos);
    }

    #[test]
    fn a_wheels_random_error_grows_with_the_root_of_its_travel() {
        let e = Encoders { k: 0.01, ..enc() };
        let t = e.read(4.0, 0.0, 1.0, -1.0);
        assert!((t.right - 4.02).abs() < 1e-12 && (t.left - 3.98).abs() < 1e-12);
        let (vr, vl) = e.variance(t);
        assert!((vr - 1e-4 * 4.02).abs() < 1e-9 && (vl - 1e-4 * 3.98).abs() < 1e-9);
    }
}
