//! Optimal reciprocal collision avoidance (van den Berg, Guy, Lin and
//! Manocha, "Reciprocal n-body collision avoidance", 2011) for a disc,
//! and its use by a unicycle through a point ahead of its axle.
//!
//! Each neighbour closer than it can be passed within `horizon` s gives a
//! half-plane of velocities; each robot takes half of the avoidance (the
//! reciprocity that makes a symmetric crowd flow instead of jam). The
//! velocity chosen is the one nearest the preferred velocity within every
//! half-plane and the speed limit (a 2-D linear program solved by
//! incremental insertion); when no velocity satisfies them all, the one
//! that violates them least. A unicycle cannot move sideways, but a point
//! at distance `ahead` in front of its axle can move in any direction:
//! the disc around that point (radius grown by `ahead`) is the agent, and
//! its velocity maps back to exactly one (v, ω).

use crate::geometry::Vec2;
use crate::robot::{Command, Pose};

/// A neighbour as ORCA needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Agent {
    pub pos: Vec2,
    pub vel: Vec2,
}

/// The half-plane of velocities `v` with `dir × (point − v) ≤ 0`: to the
/// left of the directed line through `point` along unit `dir`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    pub point: Vec2,
    pub dir: Vec2,
}

impl Line {
    /// How far `v` lies on the wrong side (≤ 0 inside).
    fn violation(&self, v: Vec2) -> f64 {
        self.dir.cross(self.point - v)
    }
}

const EPS: f64 = 1e-9;

/// The ORCA half-plane of `me` (velocity `vel`) against `other`, for
/// discs whose radii add up to `reach`, over `horizon` s; `dt` is the step
/// (the horizon used when the discs already overlap). `me` takes half of
/// the avoidance.
pub fn half_plane(me: Agent, other: Agent, reach: f64, horizon: f64, dt: f64) -> Line {
    half_plane_shared(me, other, reach, horizon, dt, 0.5)
}

/// [`half_plane`] with `me` taking the share `share` of the avoidance (0.5
/// reciprocal; more toward a neighbour that has right of way).
pub fn half_plane_shared(
    me: Agent,
    other: Agent,
    reach: f64,
    horizon: f64,
    dt: f64,
    share: f64,
) -> Line {
    let rel_pos = other.pos - me.pos;
    let rel_vel = me.vel - other.vel;
    let dist_sq = rel_pos.length_squared();
    let r_sq = reach * reach;
    let (dir, u);
    if dist_sq > r_sq {
        // The velocity obstacle: a cone truncated by the disc of radius
        // reach/horizon around rel_pos/horizon.
        let w = rel_vel - rel_pos * (1.0 / horizon);
        let w_len_sq = w.length_squared();
        let dot = w.dot(rel_pos);
        if dot < 0.0 && dot * dot > r_sq * w_len_sq {
            // Nearest the truncating circle.
            let w_len = w_len_sq.sqrt();
            let unit = w * (1.0 / w_len);
            dir = Vec2::new(unit.y, -unit.x);
            u = unit * (reach / horizon - w_len);
        } else {
            // Nearest one of the cone's legs.
            let leg = (dist_sq - r_sq).sqrt();
            dir = if rel_pos.cross(w) > 0.0 {
                Vec2::new(
                    rel_pos.x * leg - rel_pos.y * reach,
                    rel_pos.x * reach + rel_pos.y * leg,
                ) * (1.0 / dist_sq)
            } else {
                -Vec2::new(
                    rel_pos.x * leg + rel_pos.y * reach,
                    -rel_pos.x * reach + rel_pos.y * leg,
                ) * (1.0 / dist_sq)
            };
            u = dir * rel_vel.dot(dir) - rel_vel;
        }
    } else {
        // Already overlapping: get apart within one step.
        let w = rel_vel - rel_pos * (1.0 / dt);
        let w_len = w.length();
        let unit = if w_len > 0.0 {
            w * (1.0 / w_len)
        } else {
            // Exactly on top of each other: any direction, the same for both.
            Vec2::new(1.0, 0.0)
        };
        dir = Vec2::new(unit.y, -unit.x);
        u = unit * (reach / dt - w_len);
    }
    Line {
        point: me.vel + u * share,
        dir,
    }
}

/// The point of line `k` within `max_speed` and lines `0..k` nearest
/// `target` (or furthest along `target`, a unit vector, if `along`).
fn on_line(lines: &[Line], k: usize, max_speed: f64, target: Vec2, along: bool) -> Option<Vec2> {
    let l = lines[k];
    let dot = l.point.dot(l.dir);
    let disc = dot * dot + max_speed * max_speed - l.point.length_squared();
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let (mut lo, mut hi) = (-dot - s, -dot + s);
    for m in &lines[..k] {
        let den = l.dir.cross(m.dir);
        let num = m.dir.cross(l.point - m.point);
        if den.abs() <= EPS {
            if num < 0.0 {
                return None;
            }
            continue;
        }
        let t = num / den;
        if den >= 0.0 {
            hi = hi.min(t);
        } else {
            lo = lo.max(t);
        }
        if lo > hi {
            return None;
        }
    }
    let t = if along {
        if target.dot(l.dir) > 0.0 {
            hi
        } else {
            lo
        }
    } else {
        l.dir.dot(target - l.point).clamp(lo, hi)
    };
    Some(l.point + l.dir * t)
}

/// The velocity within `max_speed` and every line nearest `target`;
/// `Err(k)` with the best found so far when line `k` cannot be met.
fn solve(lines: &[Line], max_speed: f64, target: Vec2, along: bool) -> Result<Vec2, (usize, Vec2)> {
    let mut v = if along {
        target * max_speed
    } else if target.length_squared() > max_speed * max_speed {
        target.normalized_or_zero() * max_speed
    } else {
        target
    };
    for k in 0..lines.len() {
        if lines[k].violation(v) > 0.0 {
            match on_line(lines, k, max_speed, target, along) {
                Some(w) => v = w,
                None => return Err((k, v)),
            }
        }
    }
    Ok(v)
}

/// When the lines from `from` on cannot all be met: the velocity that
/// violates the worst of them least.
fn least_bad(lines: &[Line], from: usize, max_speed: f64, mut v: Vec2) -> Vec2 {
    let mut worst = 0.0;
    let mut projected: Vec<Line> = Vec::with_capacity(lines.len());
    for k in from..lines.len() {
        let l = lines[k];
        if l.violation(v) <= worst {
            continue;
        }
        projected.clear();
        for m in &lines[..k] {
            let det = l.dir.cross(m.dir);
            let point = if det.abs() <= EPS {
                if l.dir.dot(m.dir) > 0.0 {
                    continue;
                }
                (l.point + m.point) * 0.5
            } else {
                l.point + l.dir * (m.dir.cross(l.point - m.point) / det)
            };
            projected.push(Line {
                point,
                dir: (m.dir - l.dir).normalized_or_zero(),
            });
        }
        let (Ok(w) | Err((_, w))) =
            solve(&projected, max_speed, Vec2::new(-l.dir.y, l.dir.x), true);
        v = w;
        worst = l.violation(v);
    }
    v
}

/// The ORCA velocity of `me` toward `preferred`, within `max_speed`,
/// against `neighbours`.
pub fn velocity(
    me: Agent,
    preferred: Vec2,
    neighbours: &[Agent],
    reach: f64,
    horizon: f64,
    dt: f64,
    max_speed: f64,
) -> Vec2 {
    velocity_shared(
        me,
        preferred,
        neighbours,
        |_| (reach, 0.5),
        horizon,
        dt,
        max_speed,
    )
}

/// [`velocity`] with the discs of `me` and neighbour `k` reaching
/// `pair(k).0` together and `me` taking the share `pair(k).1` of their
/// avoidance (see [`half_plane_shared`]).
pub fn velocity_shared(
    me: Agent,
    preferred: Vec2,
    neighbours: &[Agent],
    pair: impl Fn(usize) -> (f64, f64),
    horizon: f64,
    dt: f64,
    max_speed: f64,
) -> Vec2 {
    // The half-planes in a buffer of this thread's, kept between calls:
    // no allocation a robot a step.
    thread_local! {
        static LINES: std::cell::RefCell<Vec<Line>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    LINES.with(|cell| {
        let mut lines = cell.borrow_mut();
        lines.clear();
        lines.extend(neighbours.iter().enumerate().map(|(k, &o)| {
            let (reach, share) = pair(k);
            half_plane_shared(me, o, reach, horizon, dt, share)
        }));
        match solve(&lines, max_speed, preferred, false) {
            Ok(v) => v,
            Err((k, v)) => least_bad(&lines, k, max_speed, v),
        }
    })
}

/// Whether velocity `v` keeps clear of every neighbour (the half-planes
/// of [`velocity_shared`], same arguments): if so, ORCA would keep it.
pub fn admits(
    me: Agent,
    v: Vec2,
    neighbours: &[Agent],
    pair: impl Fn(usize) -> (f64, f64),
    horizon: f64,
    dt: f64,
) -> bool {
    neighbours.iter().enumerate().all(|(k, &o)| {
        let (reach, share) = pair(k);
        half_plane_shared(me, o, reach, horizon, dt, share).violation(v) <= 0.0
    })
}

/// The point `ahead` m in front of the axle, and its velocity under `cmd`.
pub fn front(pose: Pose, cmd: Command, ahead: f64) -> Agent {
    let h = pose.heading();
    let n = Vec2::new(-h.y, h.x);
    Agent {
        pos: pose.pos + h * ahead,
        vel: h * cmd.v + n * (cmd.omega * ahead),
    }
}

/// The one (v, ω) that moves the point `ahead` m in front of the axle at
/// velocity `u`: v along the heading, ω from the sideways part.
pub fn command_for(pose: Pose, u: Vec2, ahead: f64) -> Command {
    let h = pose.heading();
    let n = Vec2::new(-h.y, h.x);
    Command::new(u.dot(h), u.dot(n) / ahead)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_nothing_near_the_preferred_velocity_is_kept_or_capped() {
        let me = Agent {
            pos: Vec2::ZERO,
            vel: Vec2::ZERO,
        };
        let v = velocity(me, Vec2::new(1.0, 0.5), &[], 3.0, 10.0, 0.25, 2.0);
        assert_eq!(v, Vec2::new(1.0, 0.5));
        let v = velocity(me, Vec2::new(30.0, 40.0), &[], 3.0, 10.0, 0.25, 2.0);
        assert!((v - Vec2::new(1.2, 1.6)).length() < 1e-12);
    }

    #[test]
    fn a_single_half_plane_projects_onto_its_line() {
        // One half-plane; the nearest admissible point is checked against
        // a fine brute-force search, sign convention included.
        let line = Line {
            point: Vec2::new(1.0, 0.0),
            dir: Vec2::new(0.0, 1.0),
        };
        let inside = |v: Vec2| line.violation(v) <= 1e-12;
        let target = Vec2::new(3.0, 0.7);
        let v = match solve(&[line], 10.0, target, false) {
            Ok(v) => v,
            Err(_) => panic!("feasible"),
        };
        assert!(inside(v));
        // Nearest admissible point to the target, by a fine search.
        let mut best = f64::INFINITY;
        for i in -200..=200 {
            for j in -200..=200 {
                let w = Vec2::new(i as f64 * 0.02, j as f64 * 0.02);
                if inside(w) {
                    best = best.min(w.distance(target));
                }
            }
        }
        assert!((v.distance(target) - best).abs() < 0.02, "{v:?}");
    }

    #[test]
    fn the_velocity_meets_every_half_plane_when_it_can() {
        let mut g = crate::rng::Rng::new(9);
        for _ in 0..2000 {
            let me = Agent {
                pos: Vec2::ZERO,
                vel: Vec2::new(g.uniform(-2.0, 2.0), g.uniform(-2.0, 2.0)),
            };
            let others: Vec<Agent> = (0..6)
                .map(|_| Agent {
                    pos: Vec2::from_angle(g.uniform(-3.2, 3.2)) * g.uniform(3.5, 15.0),
                    vel: Vec2::new(g.uniform(-2.0, 2.0), g.uniform(-2.0, 2.0)),
                })
                .collect();
            let pref = Vec2::new(g.uniform(-2.0, 2.0), g.uniform(-2.0, 2.0));
            let v = velocity(me, pref, &others, 3.0, 10.0, 0.25, 2.0);
            assert!(v.length() <= 2.0 + 1e-9);
            let lines: Vec<Line> = others
                .iter()
                .map(|&o| half_plane(me, o, 3.0, 10.0, 0.25))
                .collect();
            if solve(&lines, 2.0, pref, false).is_ok() {
                for l in &lines {
                    assert!(l.violation(v) <= 1e-9, "{l:?} {v:?}");
                }
            }
        }
    }

    #[test]
    fn two_discs_nearly_head_on_pass_each_other_and_arrive() {
        // Exactly head on, the nearest safe velocity is straight ahead,
        // slower (a symmetric stand-off ORCA shares); 5 cm off, each turns
        // its own way and they pass.
        let (dt, reach, horizon) = (0.25, 3.0, 10.0);
        let goal = [Vec2::new(20.0, 0.05), Vec2::new(-20.0, -0.05)];
        let mut a = [
            Agent {
                pos: Vec2::new(-20.0, 0.05),
                vel: Vec2::ZERO,
            },
            Agent {
                pos: Vec2::new(20.0, -0.05),
                vel: Vec2::ZERO,
            },
        ];
        let mut closest = f64::INFINITY;
        for _ in 0..400 {
            let next: Vec<Vec2> = (0..2)
                .map(|i| {
                    let to = goal[i] - a[i].pos;
                    let pref = to.normalized_or_zero() * to.length().min(2.0);
                    velocity(a[i], pref, &[a[1 - i]], reach, horizon, dt, 2.0)
                })
                .collect();
            for i in 0..2 {
                a[i].vel = next[i];
                a[i].pos += next[i] * dt;
            }

            closest = closest.min(a[0].pos.distance(a[1].pos));
        }
        assert!(closest >= reach - 1e-6, "they came {closest} m apart");
        for i in 0..2 {
            assert!(a[i].pos.distance(goal[i]) < 0.1, "{:?}", a[i].pos);
        }
    }

    #[test]
    fn a_share_moves_the_half_plane_from_the_own_velocity_to_the_whole_avoidance() {
        // Head on and closing: share 0 leaves the line through the own
        // velocity, share 1 moves it the whole way u, 0.5 half of it.
        let me = Agent {
            pos: Vec2::ZERO,
            vel: Vec2::new(1.0, 0.0),
        };
        let other = Agent {
            pos: Vec2::new(5.0, 0.3),
            vel: Vec2::new(-1.0, 0.0),
        };
        let at = |s| half_plane_shared(me, other, 3.0, 10.0, 0.25, s);
        let (none, half, all) = (at(0.0), at(0.5), at(1.0));
        assert_eq!(none.point, me.vel);
        assert_eq!(half, half_plane(me, other, 3.0, 10.0, 0.25));
        let u = all.point - me.vel;
        assert!(u.length() > 0.1);
        assert!(((half.point - me.vel) - u * 0.5).length() < 1e-12);
        // The own velocity breaks the whole-avoidance line, not the none.
        assert!(all.violation(me.vel) > 0.0 && none.violation(me.vel).abs() < 1e-12);
        // admits agrees with the lines.
        assert!(!admits(me, me.vel, &[other], |_| (3.0, 1.0), 10.0, 0.25));
        assert!(admits(
            me,
            Vec2::new(0.0, -2.0),
            &[],
            |_| (3.0, 0.5),
            10.0,
            0.25
        ));
    }

    #[test]
    fn the_front_point_maps_to_one_command_and_back() {
        let pose = Pose::new(1.0, 2.0, 0.7);
        let cmd = Command::new(0.8, -1.3);
        let f = front(pose, cmd, 0.5);
        let back = command_for(pose, f.vel, 0.5);
        assert!((back.v - cmd.v).abs() < 1e-12 && (back.omega - cmd.omega).abs() < 1e-12);
    }
}
