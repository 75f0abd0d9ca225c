//! Localization (the paper's objectives D and E): each robot's own
//! estimate of where it is, from what it senses (issue #18).
//!
//! `kind = "truth"` hands every robot its true pose (the paper's
//! simulation, the default); `"odometry"` dead-reckons from simulated
//! wheel encoders ([`odometry`]); `"ekf"` filters the odometry with what
//! the robot measures ([`ekf`]): range and bearing to known beacons in
//! sensor range, to its squad's leader in neighbour range (with the
//! leader's own estimate and covariance, fused by covariance
//! intersection), and an absolute fix now and then. A leader fuses no
//! follower: the squad's anchor is its leader, and the leader's is the
//! world (beacons, fixes).
//!
//! A robot senses its surroundings relative to itself; the simulation
//! puts what it senses (surfaces, neighbours, the target) where the
//! robot believes itself to be, so that the controllers, the gap rule
//! and the safety layer work in the robot's belief and never see the
//! truth; the truth stays in the trace for judging.

pub mod ekf;
pub mod odometry;

use crate::geometry::Vec2;
use crate::rng::Rng;
use crate::robot::Pose;

pub use ekf::Estimate;
pub use odometry::{Encoders, Ticks};

/// Where a robot's pose comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LocalizationKind {
    /// Its true pose (with `[noise] pose` added if set).
    #[default]
    Truth,
    /// Dead reckoning from its wheel encoders.
    Odometry,
    /// An extended Kalman filter: odometry and measurements.
    Ekf,
}

/// `[localization]`. The defaults model a small differential-drive
/// robot (a TurtleBot3 Burger's 0.16 m track) with uncalibrated wheels of
/// the size Borenstein and Feng's UMBmark (1996) reports: radii 0.5 %
/// apart, a track 1 % off, and a random error of 1 % of a wheel's travel
/// over a metre; a laser range-bearing of 2 cm and 1° at 10 Hz (an
/// RPLIDAR's rate); no absolute fix.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalizationParams {
    pub kind: LocalizationKind,
    pub encoders: Encoders,
    /// How often a robot measures ranges and bearings (to beacons and its
    /// leader), Hz: a laser scanner's rate.
    pub measure_rate_hz: f64,
    /// Range and bearing measurements' standard deviations, m and rad.
    pub range_sigma_m: f64,
    pub bearing_sigma_rad: f64,
    /// Seconds between absolute fixes (0: none), and their standard
    /// deviation, m.
    pub fix_interval_s: f64,
    pub fix_sigma_m: f64,
    /// Known landmarks (`[[beacons]]`), measured within the sensor's range.
    pub beacons: Vec<Vec2>,
    /// How well each robot knows its start: standard deviations, m, rad.
    pub start_sigma_m: f64,
    pub start_sigma_rad: f64,
}

impl Default for LocalizationParams {
    fn default() -> Self {
        LocalizationParams {
            kind: LocalizationKind::Truth,
            encoders: Encoders {
                track_m: 0.16,
                k: 0.01,
                wheel_radius_error: 0.005,
                track_error: 0.01,
            },
            measure_rate_hz: 10.0,
            range_sigma_m: 0.02,
            bearing_sigma_rad: 1f64.to_radians(),
            fix_interval_s: 0.0,
            fix_sigma_m: 0.5,
            beacons: Vec::new(),
            start_sigma_m: 0.01,
            start_sigma_rad: 0.01,
        }
    }
}

impl LocalizationParams {
    /// The encoders as the filter models them, for steps of at most
    /// `step_m` m, a step whose wheels read `d` m of travel (the mean of
    /// the two) after `travel` m since the robot last measured something
    /// outside itself (a beacon, a fix, its leader): the systematic
    /// errors, which it cannot know, taken as a random error whose
    /// variance grows with the travel since. Wheels off by `e` a metre
    /// are off by `e·D` after `D` m, a variance of `(e·D)²`; a white
    /// error of variance `e²((D + d)² − D²) = e²(2D + d)·d` at each step
    /// sums to just that: so the filter trusts its dead reckoning as
    /// little as a coherent drift deserves however long it goes
    /// uncorrected, and a robot that stands, or jiggles on the spot, adds
    /// next to nothing (counted in steps, a robot waiting a minute by its
    /// target grew a 30 m spread it had not earned). Never less than
    /// `horizon` steps of `step_m` ([`LocalizationParams::horizon_steps`]):
    /// corrected often, the estimate still lags a drift that the
    /// corrections do not take away (the wheels stay as they are; only
    /// states for them would track it), and a variance reset with every
    /// correction made the filter overconfident (robustness.md). Taken on
    /// each wheel, the error overstates the heading's drift (by four to
    /// seven times on a long straight run) to cover the position's, which
    /// a coherent heading error makes grow faster than any white one
    /// could (modelled on the heading alone, the filter was overconfident
    /// everywhere).
    pub fn filter_encoders(&self, step_m: f64, horizon: f64, (travel, d): (f64, f64)) -> Encoders {
        let e = &self.encoders;
        let sys = 0.5 * e.wheel_radius_error.abs() + e.track_error.abs();
        let coherent = (horizon * step_m).max(2.0 * travel + d);
        Encoders {
            // k² |w| + sys² (2D + d) |w| for a wheel's travel w.
            k: (e.k * e.k + coherent * sys * sys).sqrt(),
            wheel_radius_error: 0.0,
            track_error: 0.0,
            ..*e
        }
    }

    /// The least horizon of [`LocalizationParams::filter_encoders`] for
    /// steps of `dt` s, in steps: the time between absolute fixes
    /// (`fix_interval`, or 5 s without fixes).
    pub fn horizon_steps(&self, dt: f64) -> f64 {
        let horizon_s = if self.fix_interval_s > 0.0 {
            self.fix_interval_s
        } else {
            5.0
        };
        (horizon_s / dt).max(1.0)
    }
}

/// What a robot measures this step besides its encoders.
#[derive(Clone, Copy, Debug)]
pub enum Measurement {
    /// Range and bearing to a point believed at `at` within `cov`;
    /// `correlated`: the point is a neighbour's estimate.
    RangeBearing {
        at: Vec2,
        cov: [[f64; 2]; 2],
        range: f64,
        bearing: f64,
        correlated: bool,
    },
    /// An absolute position fix.
    Fix(Vec2),
}

/// One robot's localization: its estimate, the true pose it last
/// reckoned from (to read the encoders of the motion since), its wheels'
/// travel since it last measured something outside itself, and its own random
/// stream (its sensors' noise, drawn in step order whatever the threads).
#[derive(Clone, Debug)]
pub struct Localizer {
    pub estimate: Estimate,
    last_truth: Pose,
    unaided: f64,
    pub rng: Rng,
}

impl Localizer {
    /// A robot starting at `truth`, knowing it to within the start's
    /// standard deviations (its first estimate drawn from them by `g`,
    /// which then draws its sensors' noise).
    pub fn new(p: &LocalizationParams, truth: Pose, mut g: Rng) -> Localizer {
        let (nx, ny) = g.normal_pair();
        let pose = Pose::new(
            truth.pos.x + p.start_sigma_m * nx,
            truth.pos.y + p.start_sigma_m * ny,
            truth.theta + p.start_sigma_rad * g.normal(),
        );
        Localizer {
            estimate: Estimate::new(pose, p.start_sigma_m, p.start_sigma_rad),
            last_truth: truth,
            unaided: 0.0,
            rng: g,
        }
    }

    /// The robot moved to `truth` by a command of speed `v`, steps of at
    /// most `step_m` m: its encoders read the motion since the last step
    /// (noise from its stream), and the estimate is predicted with the filter's
    /// model of them ([`LocalizationParams::filter_encoders`]).
    pub fn predict(
        &mut self,
        p: &LocalizationParams,
        (step_m, horizon): (f64, f64),
        (truth, v): (Pose, f64),
    ) {
        let (ds, dth) = odometry::motion_made(self.last_truth, truth, v);
        self.last_truth = truth;
        let (n_r, n_l) = self.rng.normal_pair();
        let ticks = p.encoders.read(ds, dth, n_r, n_l);
        let d = 0.5 * (ticks.right.abs() + ticks.left.abs());
        let model = p.filter_encoders(step_m, horizon, (self.unaided, d));
        self.unaided += d;
        self.estimate.predict(&model, ticks);
    }

    /// The estimate updated from `m`.
    pub fn update(&mut self, p: &LocalizationParams, m: Measurement) {
        self.unaided = 0.0;
        match m {
            Measurement::RangeBearing {
                at,
                cov,
                range,
                bearing,
                correlated,
            } => self.estimate.update_range_bearing(
                at,
                cov,
                range,
                bearing,
                p.range_sigma_m,
                p.bearing_sigma_rad,
                correlated,
            ),
            Measurement::Fix(z) => self.estimate.update_position(z, p.fix_sigma_m),
        }
    }

    /// The range and bearing from `truth` to a point truly at `target`,
    /// as the robot measures them (noise from `g`).
    pub fn measure(p: &LocalizationParams, truth: Pose, target: Vec2, g: &mut Rng) -> (f64, f64) {
        let d = target - truth.pos;
        let (n_r, n_b) = g.normal_pair();
        let range = d.length() + p.range_sigma_m * n_r;
        let bearing =
            crate::geometry::wrap_angle(d.y.atan2(d.x) - truth.theta + p.bearing_sigma_rad * n_b);
        (range, bearing)
    }
}

/// Where a robot believes what it senses to be: a point sensed relative
/// to its true pose, put relative to its believed pose instead.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    truth: Pose,
    belief: Pose,
    cos: f64,
    sin: f64,
}

impl Frame {
    pub fn new(truth: Pose, belief: Pose) -> Frame {
        let (sin, cos) =
            crate::geometry::sin_cos(crate::geometry::wrap_angle(belief.theta - truth.theta));
        Frame {
            truth,
            belief,
            cos,
            sin,
        }
    }

    /// A direction (a velocity) turned by the heading's error.
    pub fn vector(&self, v: Vec2) -> Vec2 {
        Vec2::new(
            self.cos * v.x - self.sin * v.y,
            self.sin * v.x + self.cos * v.y,
        )
    }

    /// A point where the robot believes it.
    pub fn point(&self, p: Vec2) -> Vec2 {
        self.belief.pos + self.vector(p - self.truth.pos)
    }

    /// A heading as the robot believes it.
    pub fn angle(&self, a: f64) -> f64 {
        crate::geometry::wrap_angle(a + self.belief.theta - self.truth.theta)
    }

    /// A pose as the robot believes it.
    pub fn pose(&self, p: Pose) -> Pose {
        let at = self.point(p.pos);
        Pose::new(at.x, at.y, self.angle(p.theta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{integrate, Command};

    /// Dead reckoning with the default wheels (their systematic errors
    /// the filter cannot know) over two minutes, one hundred runs: the
    /// covariance keeps up with the coherent drift, so the NEES stays
    /// at or below 3 to the end. With the variance of a 5 s horizon
    /// only (before), the last minute's mean NEES was in the tens.
    #[test]
    fn dead_reckoning_stays_consistent_with_wheels_it_cannot_know() {
        let p = LocalizationParams::default();
        let dt = 0.05;
        let horizon = p.horizon_steps(dt);
        let steps = 2400;
        let (mut late, mut within, mut n) = (0.0, 0usize, 0usize);
        for run in 0..100 {
            let mut truth = Pose::new(0.0, 0.0, 0.0);
            let mut loc = Localizer::new(&p, truth, Rng::stream(17, run));
            for step in 0..steps {
                let omega = 0.2 * (step as f64 * dt / 7.0).sin();
                truth = integrate(truth, Command::new(0.5, omega), dt);
                loc.predict(&p, (0.5 * dt, horizon), (truth, 0.5));
                if step >= steps / 2 {
                    late += loc.estimate.nees(truth);
                    let d = loc.estimate.pose.pos - truth.pos;
                    let c = loc.estimate.cov;
                    within += usize::from(d.x * d.x <= 9.0 * c[0][0] && d.y * d.y <= 9.0 * c[1][1]);
                    n += 1;
                }
            }
        }
        let late = late / n as f64;
        assert!(late <= 3.5, "mean NEES over the last minute {late}");
        assert!(
            within as f64 >= 0.95 * n as f64,
            "{within} of {n} within 3 sigma"
        );
    }
}
