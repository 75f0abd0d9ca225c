//! Reciprocal avoidance for unicycles that keeps a crowd flowing: ORCA
//! ([`crate::avoidance::orca`]) on the robot's own disc, grown by a
//! tracking allowance, as in NH-ORCA (Alonso-Mora, Breitenmoser, Rufli,
//! Beardsley and Siegwart, "Optimal reciprocal collision avoidance for
//! multiple non-holonomic robots", 2010), plus the three things a
//! symmetric crowd needs that ORCA alone lacks:
//!
//! - **a consistent passing side**: a robot with another close ahead
//!   turns its preferred velocity by `passing_deg` to the right, so that
//!   robots meeting head on both pass on their right and a crowd meeting
//!   in the middle turns into a roundabout instead of a stand-off;
//! - **a small random perturbation** of the preferred velocity (as RVO2's
//!   own examples add), drawn from the robot's pose, so that exact
//!   symmetry cannot hold it still;
//! - **right of way** between two blocked robots: the one of lower rank
//!   (id) takes less of the avoidance and goes first, so that a ring of
//!   robots jammed shoulder to shoulder, which no perturbation breaks,
//!   unwinds one robot at a time.
//!
//! The holonomic velocity `u` is tracked by turning toward it (or toward
//! its reverse, driving backwards, when that is nearer) and driving at its
//! projection on the step's chord, so the robot moves along `u` or slower;
//! the tracking allowance in the disc covers the sideways error of the
//! turn. The safety layer still filters the result.

use crate::geometry::{sin_cos, wrap_angle, Vec2};
use crate::robot::{arc_displacement, Command, Limits, Pose};

use super::orca::{self, Agent};

/// Settings of reciprocal avoidance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reciprocal {
    /// How far ahead in time other robots are avoided, s.
    pub horizon_s: f64,
    /// Added to the disc's radius beyond the safety margin: the room the
    /// turn toward `u` may take sideways, m.
    pub tracking_m: f64,
    /// How far a robot with another close ahead turns its preferred
    /// velocity to the right, degrees (0: no passing side).
    pub passing_deg: f64,
    /// The largest random change of the preferred velocity, as a share of
    /// its length.
    pub jitter: f64,
    /// Between two blocked robots, how much more of the avoidance the one
    /// of lower right of way takes (and the other less) than half.
    pub right_of_way: f64,
}

/// A robot moving at less than this share of its preferred speed is
/// blocked.
const BLOCKED: f64 = 0.25;

/// How far past the side, rad, a velocity to track must be before a robot
/// reverses its direction of travel.
pub const KEEP_DIRECTION: f64 = 0.5;

impl Default for Reciprocal {
    fn default() -> Self {
        Reciprocal {
            horizon_s: 3.0,
            tracking_m: 0.05,
            passing_deg: 30.0,
            jitter: 0.2,
            right_of_way: 0.4,
        }
    }
}

/// One robot as reciprocal avoidance sees it.
#[derive(Clone, Copy, Debug)]
pub struct Traffic<'a> {
    pub pose: Pose,
    /// Its velocity last step (the one its neighbours see), m/s.
    pub vel: Vec2,
    pub prev: Command,
    pub radius: f64,
    /// The safety layer's margin, m.
    pub margin_m: f64,
    pub limits: &'a Limits,
    pub dt: f64,
    /// Its neighbours' discs and velocities.
    pub neighbours: &'a [Agent],
    /// Their radii (empty: each the robot's own).
    pub radii: &'a [f64],
    /// Its rank in right of way (lower goes first) and its neighbours'
    /// (`None`: one that keeps clear of nothing, a lost robot, which this
    /// robot avoids wholly).
    pub rank: u32,
    pub ranks: &'a [Option<u32>],
}

impl Traffic<'_> {
    /// The sum of its disc's radius and neighbour `k`'s as ORCA keeps
    /// them apart, each grown by half the margin and the tracking room.
    pub fn reach(&self, p: &Reciprocal, k: usize) -> f64 {
        let other = self.radii.get(k).copied().unwrap_or(self.radius);
        self.radius + other + 2.0 * (self.margin_m + p.tracking_m)
    }
}

/// A thread's buffers for the neighbours as [`Traffic`] lists them,
/// kept between calls (no allocation a robot a step).
#[derive(Default)]
pub struct Others {
    pub agents: Vec<Agent>,
    pub radii: Vec<f64>,
    pub ranks: Vec<Option<u32>>,
}

/// Runs `f` on the thread's [`Others`], cleared.
pub fn with_others<R>(f: impl FnOnce(&mut Others) -> R) -> R {
    thread_local! {
        static OTHERS: std::cell::RefCell<Others> = std::cell::RefCell::new(Others::default());
    }
    OTHERS.with_borrow_mut(|o| {
        o.agents.clear();
        o.radii.clear();
        o.ranks.clear();
        f(o)
    })
}

/// The passing side: `preferred` turned `passing_deg` to the right when a
/// neighbour `k` lies within `range(k)` of `at`, within 60° of its
/// direction, and `preferred` would close on it (not one keeping pace).
pub fn keep_side(
    p: &Reciprocal,
    at: Vec2,
    preferred: Vec2,
    neighbours: &[Agent],
    range: impl Fn(usize) -> f64,
) -> Vec2 {
    if p.passing_deg == 0.0 {
        return preferred;
    }
    let dir = preferred.normalized_or_zero();
    let ahead = neighbours.iter().enumerate().any(|(k, o)| {
        let d = o.pos - at;
        let l = d.length();
        l < range(k) && d.dot(dir) > 0.5 * l && (preferred - o.vel).dot(d) > 0.0
    });
    if ahead {
        preferred.rotated_by(sin_cos(-p.passing_deg.to_radians()))
    } else {
        preferred
    }
}

/// The perturbation of a robot's preferred velocity, per m/s of it:
/// uniform in direction, up to `jitter` in length, drawn from the bits of
/// its pose (the same run, the same draws, on any number of threads).
pub fn jitter(p: &Reciprocal, pose: Pose) -> Vec2 {
    if p.jitter == 0.0 {
        return Vec2::ZERO;
    }
    let key = pose.pos.x.to_bits()
        ^ pose.pos.y.to_bits().rotate_left(21)
        ^ pose.theta.to_bits().rotate_left(42);
    let mut g = crate::rng::Rng::stream(0x0C4A, key);
    Vec2::from_angle(g.uniform(-std::f64::consts::PI, std::f64::consts::PI)) * (p.jitter * g.unit())
}

/// The (v, ω) that moves a unicycle along the holonomic velocity `u`:
/// turn toward `u`, or toward `−u` driving backwards when that is the
/// nearer heading, as fast as the turn rate allows, and drive at `u`'s
/// projection on the step's chord. A robot keeps the direction it drove
/// in (`prev_v`'s sign) until `u` is [`KEEP_DIRECTION`] past the side, so
/// that a `u` near the side does not flip it between ahead and back.
pub fn track(pose: Pose, u: Vec2, prev_v: f64, limits: &Limits, dt: f64) -> Command {
    if u == Vec2::ZERO {
        return Command::STOP;
    }
    let mut e = wrap_angle(u.angle() - pose.theta);
    let side = std::f64::consts::FRAC_PI_2;
    let backwards = if prev_v < 0.0 {
        e.abs() > side - KEEP_DIRECTION
    } else {
        e.abs() > side + KEEP_DIRECTION
    };
    if backwards {
        e = wrap_angle(e - std::f64::consts::PI);
    }
    let omega = (e / dt).clamp(-limits.omega_max, limits.omega_max);
    let chord = arc_displacement(pose.theta, Command::new(1.0, omega), dt).normalized_or_zero();
    Command::new(u.dot(chord), omega)
}

/// The command for a robot that would move at `preferred`: `None` when
/// that keeps clear of every neighbour and none is closing ahead (the
/// robot's own command stands); otherwise its velocity kept clear of its
/// neighbours reciprocally (the passing side and the perturbation first),
/// tracked by the unicycle and clamped to its limits, and the holonomic
/// velocity chosen, which its neighbours should see next step. The safety
/// layer is still to follow.
pub fn command(p: &Reciprocal, at: &Traffic, preferred: Vec2) -> Option<(Command, Vec2)> {
    let me = Agent {
        pos: at.pose.pos,
        vel: at.vel,
    };
    let slow = BLOCKED * preferred.length();
    let blocked = at.vel.length() < slow;
    let pair = |k: usize| {
        let share = match at.ranks[k] {
            None => 1.0,
            Some(_) if !blocked || at.neighbours[k].vel.length() >= slow => 0.5,
            Some(rank) if at.rank < rank => 0.5 - p.right_of_way,
            Some(_) => 0.5 + p.right_of_way,
        };
        (at.reach(p, k), share)
    };
    let side = keep_side(p, me.pos, preferred, at.neighbours, |k| {
        2.0 * at.reach(p, k)
    });
    if side == preferred && orca::admits(me, preferred, at.neighbours, pair, p.horizon_s, at.dt) {
        return None;
    }
    let pref = side + jitter(p, at.pose) * preferred.length();
    let u = orca::velocity_shared(
        me,
        pref,
        at.neighbours,
        pair,
        p.horizon_s,
        at.dt,
        at.limits.v_max,
    );
    let cmd = at.limits.clamp(
        track(at.pose, u, at.prev.v, at.limits, at.dt),
        at.prev,
        at.dt,
    );
    Some((cmd, u))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Limits {
        Limits {
            v_max: 2.0,
            omega_max: 4.0,
            accel_max: None,
            turn_accel_max: None,
        }
    }

    #[test]
    fn a_velocity_ahead_is_driven_straight_and_one_behind_backwards() {
        let pose = Pose::new(0.0, 0.0, 0.3);
        let l = limits();
        let ahead = track(pose, Vec2::from_angle(0.3) * 1.5, 0.0, &l, 0.25);
        assert!((ahead.v - 1.5).abs() < 1e-12 && ahead.omega.abs() < 1e-12);
        let behind = track(pose, Vec2::from_angle(0.3) * -1.0, 0.0, &l, 0.25);
        assert!((behind.v + 1.0).abs() < 1e-12 && behind.omega.abs() < 1e-12);
        // Sideways: turn at the limit, and drive at u's share along the
        // chord (never more than |u|, and on u's side).
        let side = track(pose, Vec2::from_angle(0.3 + 1.2) * 1.0, 0.0, &l, 0.25);
        assert_eq!(side.omega, 4.0);
        let d = arc_displacement(pose.theta, side, 0.25);
        assert!(d.dot(Vec2::from_angle(1.5)) > 0.0);
        assert!(side.v.abs() <= 1.0);
    }

    #[test]
    fn a_robot_close_ahead_turns_the_preferred_velocity_right() {
        let p = Reciprocal::default();
        let other = [Agent {
            pos: Vec2::new(4.0, 0.5),
            vel: Vec2::ZERO,
        }];
        let pref = Vec2::new(1.0, 0.0);
        let v = keep_side(&p, Vec2::ZERO, pref, &other, |_| 6.4);
        assert!((v.angle() + 30f64.to_radians()).abs() < 1e-12, "{v:?}");
        // Behind, aside, out of range or keeping pace: unchanged.
        for (pos, vel) in [
            (Vec2::new(-4.0, 0.0), Vec2::ZERO),
            (Vec2::new(0.0, 4.0), Vec2::ZERO),
            (Vec2::new(7.0, 0.0), Vec2::ZERO),
            (Vec2::new(4.0, 0.5), pref),
        ] {
            let o = [Agent { pos, vel }];
            assert_eq!(keep_side(&p, Vec2::ZERO, pref, &o, |_| 6.4), pref);
        }
    }

    #[test]
    fn the_perturbation_is_bounded_and_a_function_of_the_pose() {
        let p = Reciprocal::default();
        let mut seen = Vec::new();
        for k in 0..500 {
            let pose = Pose::new(k as f64 * 0.37, -(k as f64) * 0.11, 0.5);
            let j = jitter(&p, pose);
            assert!(j.length() <= p.jitter + 1e-12);
            assert_eq!(j, jitter(&p, pose));
            seen.push(j);
        }
        // Spread over every direction, not one.
        let mean = seen.iter().fold(Vec2::ZERO, |a, &b| a + b) * (1.0 / seen.len() as f64);
        assert!(mean.length() < 0.03, "{mean:?}");
    }

    #[test]
    fn two_unicycles_head_on_pass_on_their_right_and_arrive() {
        // Exactly head on and without a perturbation: the passing side
        // alone breaks the symmetry (plain ORCA stands off here).
        let p = Reciprocal {
            jitter: 0.0,
            ..Reciprocal::default()
        };
        let l = limits();
        let dt = 0.25;
        let goal = [Vec2::new(20.0, 0.0), Vec2::new(-20.0, 0.0)];
        let mut pose = [
            Pose::new(-20.0, 0.0, 0.0),
            Pose::new(20.0, 0.0, std::f64::consts::PI),
        ];
        let mut vel = [Vec2::ZERO; 2];
        let mut prev = [Command::STOP; 2];
        let mut closest = f64::INFINITY;
        let mut passed_right = false;
        for _ in 0..400 {
            let next: Vec<(Command, Vec2)> = (0..2)
                .map(|i| {
                    let o = [Agent {
                        pos: pose[1 - i].pos,
                        vel: vel[1 - i],
                    }];
                    let at = Traffic {
                        pose: pose[i],
                        vel: vel[i],
                        prev: prev[i],
                        radius: 1.5,
                        margin_m: 0.05,
                        limits: &l,
                        dt,
                        neighbours: &o,
                        radii: &[],
                        rank: i as u32,
                        ranks: &[Some(1 - i as u32)],
                    };
                    let to = goal[i] - pose[i].pos;
                    let pref = to.normalized_or_zero() * to.length().min(1.0);
                    command(&p, &at, pref)
                        .unwrap_or((track(pose[i], pref, prev[i].v, &l, dt), pref))
                })
                .collect();
            for i in 0..2 {
                pose[i] = crate::robot::integrate(pose[i], next[i].0, dt);
                vel[i] = next[i].1;
                prev[i] = next[i].0;
            }
            let gap = pose[0].pos.distance(pose[1].pos);
            closest = closest.min(gap);
            if (pose[0].pos.x - pose[1].pos.x).abs() < 0.5 {
                // Abreast: the east-bound one is on the south (its right).
                passed_right = pose[0].pos.y < pose[1].pos.y;
            }
        }
        assert!(passed_right);
        assert!(closest > 3.0, "{closest}");
        for i in 0..2 {
            assert!(pose[i].pos.distance(goal[i]) < 0.2, "{:?}", pose[i]);
        }
    }
}
