//! Localize: each robot's estimate of its own pose (`[localization]`,
//! issue #18), moved on by what its wheel encoders read of the step just
//! made and, with the filter, updated by what it measures now: the
//! beacons within its sensor's range, its squad's leader within its
//! neighbour range (against the estimate the leader's broadcast gave, as
//! the communication channel delivers it: late by `comm_delay`, or not at
//! all when the packet is lost or the leader out of range), and an
//! absolute fix every `fix_interval`. Robots in parallel, each drawing
//! from its own random stream in step order, so the estimates are the
//! same whatever the thread count.

use rayon::prelude::*;

use crate::controller::LeaderMsg;
use crate::geometry::Vec2;
use crate::localization::{Estimate, LocalizationKind, LocalizationParams, Localizer, Measurement};
use crate::metrics::LocalizationSummary;
use crate::rng::Rng;
use crate::robot::{integrate, Pose};
use crate::world::World;

use super::state::{Robot, Role};
use super::Simulation;

/// A follower's leader as the follower measures it: where the leader's
/// broadcast says it is, and that belief's covariance, carried forward to
/// now; and where it truly is.
#[derive(Clone, Copy)]
struct Anchor {
    pos: Vec2,
    cov: [[f64; 2]; 2],
    truth: Vec2,
}

impl Anchor {
    /// The leader as a follower last heard it (`inbox`), if that message
    /// is as fresh as the channel allows (`max_age` s: its delay and the
    /// step it takes to arrive), and its sender still leads: the estimate
    /// it gave, moved on along the command it broadcast over the message's
    /// age, with the covariance grown by half that way's length each way
    /// (the safety layer may have cut the command it carried out). A
    /// follower that missed it (a lost packet, out of range) cannot tell
    /// its leader's belief, so it fuses nothing of it this time.
    fn heard(inbox: Option<LeaderMsg>, robots: &[Robot], now: f64, max_age: f64) -> Option<Anchor> {
        let m = inbox?;
        let age = now - m.t;
        if age.is_nan() || age > max_age + 1e-9 {
            return None;
        }
        let sender = robots
            .get(m.from.index())
            .filter(|s| s.role == Role::Leader)?;
        let spread = 0.5 * m.leader_cmd.v.abs() * age;
        let mut cov = m.leader_cov;
        cov[0][0] += spread * spread;
        cov[1][1] += spread * spread;
        Some(Anchor {
            pos: integrate(m.leader, m.leader_cmd, age).pos,
            cov,
            truth: sender.state.pose.pos,
        })
    }
}

impl Simulation {
    pub(super) fn localize(&mut self) {
        let p = &self.cfg.localization;
        if p.kind == LocalizationKind::Truth {
            return;
        }
        let (seed, step) = (self.cfg.seed, self.steps);
        while self.localizers.len() < self.robots.len() {
            let i = self.localizers.len();
            let g = Rng::stream(seed ^ 0x10CA_1157, i as u64);
            let truth = self.robots[i].state.pose;
            self.localizers.push(Localizer::new(p, truth, g));
        }
        let ekf = p.kind == LocalizationKind::Ekf;
        let fix_every = (p.fix_interval_s / self.cfg.dt).round().max(1.0) as u64;
        let fix_now = ekf && p.fix_interval_s > 0.0 && step % fix_every == 0;
        let scan_every = (1.0 / (p.measure_rate_hz * self.cfg.dt)).round().max(1.0) as u64;
        let scan_now = step % scan_every == 0;
        let (sensor_range, neighbour_range) = (
            self.cfg.robot.sensor.max_range,
            self.cfg.robot.neighbour_range_m,
        );
        let (robots, now, world) = (&self.robots[..], self.t, &*self.world);
        let max_age = (self.cfg.noise.comm_delay_steps + 1) as f64 * self.cfg.dt;
        let step_m = self.cfg.robot.limits.v_max * self.cfg.dt;
        let horizon = p.horizon_steps(self.cfg.dt);
        self.localizers
            .par_iter_mut()
            .zip(self.robots.par_iter())
            .zip(self.minds.par_iter())
            .with_min_len(256)
            .for_each(|((loc, r), mind)| {
                if r.role == Role::Lost {
                    return;
                }
                let truth = r.state.pose;
                loc.predict(p, (step_m, horizon), (truth, r.state.cmd.v));
                if !ekf {
                    return;
                }
                // The leader is measured only when the scanner reads.
                let anchor = (scan_now && r.role == Role::Follower)
                    .then(|| Anchor::heard(mind.inbox, robots, now, max_age))
                    .flatten();
                let ranges = (sensor_range, neighbour_range);
                measure(p, world, loc, truth, anchor, ranges, (scan_now, fix_now));
            });
        // The run's error tally at the scanner's rate (successive steps'
        // errors are all but the same: a sample a step costs as much as
        // the updates and tells no more).
        if scan_now {
            let tally = &mut self.loc_tally;
            for (loc, r) in self.localizers.iter().zip(&self.robots) {
                if r.role != Role::Lost {
                    tally.add(&loc.estimate, r.state.pose);
                }
            }
        }
    }
}

/// What robot at `truth` measures this step, fused into `loc`: if its
/// scanner reads now, the beacons within `sensor` m and its leader
/// (`anchor`) within `neighbour` m, each if in sight (no obstacle
/// between); a fix if one is due.
#[allow(clippy::too_many_arguments)]
fn measure(
    p: &LocalizationParams,
    world: &World,
    loc: &mut Localizer,
    truth: Pose,
    anchor: Option<Anchor>,
    (sensor, neighbour): (f64, f64),
    (scan_now, fix_now): (bool, bool),
) {
    let beacons = if scan_now { &p.beacons[..] } else { &[] };
    for &b in beacons {
        if b.distance(truth.pos) <= sensor && world.in_sight(truth.pos, b) {
            let (range, bearing) = Localizer::measure(p, truth, b, &mut loc.rng);
            let m = Measurement::RangeBearing {
                at: b,
                cov: [[0.0; 2]; 2],
                range,
                bearing,
                correlated: false,
            };
            loc.update(p, m);
        }
    }
    if let Some(a) = anchor {
        if a.truth.distance(truth.pos) <= neighbour && world.in_sight(truth.pos, a.truth) {
            let (range, bearing) = Localizer::measure(p, truth, a.truth, &mut loc.rng);
            let m = Measurement::RangeBearing {
                at: a.pos,
                cov: a.cov,
                range,
                bearing,
                correlated: true,
            };
            loc.update(p, m);
        }
    }
    if fix_now {
        let (nx, ny) = loc.rng.normal_pair();
        let z = truth.pos + Vec2::new(nx, ny) * p.fix_sigma_m;
        loc.update(p, Measurement::Fix(z));
    }
}

/// The estimates' errors summed over the run.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Tally {
    err2: f64,
    /// The largest squared position error, m².
    max_err: f64,
    nees: f64,
    within: u64,
    samples: u64,
}

impl Tally {
    fn add(&mut self, e: &Estimate, truth: crate::robot::Pose) {
        let d = e.pose.pos - truth.pos;
        let d2 = d.dot(d);
        self.err2 += d2;
        self.max_err = self.max_err.max(d2);
        self.nees += e.nees(truth).min(1e12);
        // |dx| <= 3 sd, squared.
        let within = d.x * d.x <= 9.0 * e.cov[0][0] && d.y * d.y <= 9.0 * e.cov[1][1];
        self.within += u64::from(within);
        self.samples += 1;
    }

    pub(super) fn summary(&self) -> Option<LocalizationSummary> {
        let n = self.samples as f64;
        (self.samples > 0).then(|| LocalizationSummary {
            rms_position_error_m: (self.err2 / n).sqrt(),
            max_position_error_m: self.max_err.sqrt(),
            mean_nees: self.nees / n,
            within_3_sigma: self.within as f64 / n,
            samples: self.samples,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::trail::TrailMode;
    use crate::robot::{Command, RobotId, SquadId, State};

    fn robot(role: Role, at: Vec2) -> Robot {
        Robot {
            squad: SquadId(0),
            role,
            state: State {
                pose: Pose::new(at.x, at.y, 0.0),
                cmd: Command::new(0.5, 0.0),
            },
        }
    }

    #[test]
    fn a_follower_fuses_its_leader_only_as_the_channel_delivers_it() {
        let msg = LeaderMsg {
            from: RobotId(0),
            leader: Pose::new(1.0, 2.0, 0.0),
            leader_cov: [[0.01, 0.002], [0.002, 0.04]],
            leader_cmd: Command::new(0.5, 0.0),
            formation: 0,
            scale: 1.0,
            rotation: 0.0,
            t: 10.0,
            trail: TrailMode::Off,
        };
        let robots = [
            robot(Role::Leader, Vec2::new(1.1, 2.0)),
            robot(Role::Follower, Vec2::ZERO),
        ];
        // Sent a step (0.05 s) ago: the estimate it gave, moved on along
        // the command it carried, the covariance grown by half that way.
        let a = Anchor::heard(Some(msg), &robots, 10.05, 0.05).expect("fresh");
        assert!(
            (a.pos - Vec2::new(1.025, 2.0)).length() < 1e-12,
            "{:?}",
            a.pos
        );
        let grown = (0.5 * 0.5 * 0.05f64).powi(2);
        assert!((a.cov[0][0] - (0.01 + grown)).abs() < 1e-15);
        assert!((a.cov[1][1] - (0.04 + grown)).abs() < 1e-15);
        assert_eq!(a.cov[0][1], 0.002);
        assert_eq!(a.truth, Vec2::new(1.1, 2.0), "measured where it truly is");
        // A message older than the channel delivers (a lost packet since,
        // out of range): nothing to fuse.
        assert!(Anchor::heard(Some(msg), &robots, 10.1, 0.05).is_none());
        assert!(Anchor::heard(None, &robots, 10.05, 0.05).is_none());
        // Late by the channel's delay (two steps), still as fresh as it can be.
        assert!(Anchor::heard(Some(msg), &robots, 10.15, 0.15).is_some());
        // Its sender no longer leads (lost, replaced).
        let lost = [
            robot(Role::Lost, Vec2::new(1.1, 2.0)),
            robot(Role::Follower, Vec2::ZERO),
        ];
        assert!(Anchor::heard(Some(msg), &lost, 10.05, 0.05).is_none());
    }
}
