//! The safety layer: every robot's command passes through it, so no robot
//! ever overlaps an obstacle or another robot, whatever its controller
//! asked for.
//!
//! A step of the unicycle at turn rate ω moves the robot by `Δ = v·u(ω)`
//! (the chord of the arc, see [`crate::robot::arc_displacement`]). Each
//! sensed convex piece of obstacle surface, grown by the robot's radius
//! plus `g_min`, is convex, so the speeds whose chord ends inside it form
//! one interval `(t1, t2)`; the robot may go as far as its near end and no
//! further, which still lets it slide along a surface it touches. A piece it
//! is already too close to gives the half-plane `n·Δ ≥ 0` instead (`n` the
//! unit vector from the piece's nearest point to the robot): it may not get
//! closer. A neighbour j gives the
//! same with half the gap, `n·Δ ≥ −(g − g_min)/2`: if both robots keep
//! their half, the projection of their separation on n, which bounds the
//! distance from below, cannot shrink under `2r + g_min` (the reciprocal
//! split of ORCA, without its velocity space). When a gap is already under
//! g_min, the bound is `n·Δ ≥ 0`: a robot may not close it further.
//!
//! Every constraint is linear in v for the chosen ω, and v = 0 meets all of
//! them, so the filter only ever slows a robot toward zero along its
//! commanded arc: the result is the feasible speed nearest to the one asked
//! for, and it is always feasible.

use crate::avoidance::reciprocal::{self, Others, Reciprocal, Traffic};
use crate::geometry::Vec2;
use crate::robot::{arc_displacement, Command, Limits, Pose, RobotId, SquadId};
use crate::sensing::Neighbour;
use crate::world::SurfacePoint;

/// Settings of the safety layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyParams {
    pub enabled: bool,
    /// The gap kept to obstacles and, split in two, to other robots, m.
    pub margin_m: f64,
    /// How robots keep clear of robots before the filter.
    pub robots: AmongRobots,
    /// How many standard deviations of its position estimate a robot
    /// keeps on top of the margin (`[safety] belief_sigmas`), see
    /// [`SafetyParams::believed`].
    pub belief_sigmas: f64,
    /// The most the margin grows by, m: beyond it the robot's sensors
    /// would not see what it keeps clear of.
    pub belief_cap_m: f64,
}

/// How a robot keeps clear of other robots before the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AmongRobots {
    /// The filter alone (it slows a robot along the arc it chose).
    Filter,
    /// ORCA through a point ahead of the axle ([`orca_command`]).
    Orca(OrcaParams),
    /// ORCA on the robot's own disc with a passing side and right of way
    /// ([`crate::avoidance::reciprocal`], [`reciprocal_command`]).
    Reciprocal(Reciprocal),
}

/// How a robot runs ORCA ([`crate::avoidance::orca`]) in front of the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrcaParams {
    /// Time horizon for other robots, s.
    pub horizon_s: f64,
    /// How far ahead of the axle the point it steers is, m.
    pub ahead_m: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            enabled: true,
            margin_m: 0.02,
            robots: AmongRobots::Filter,
            belief_sigmas: 0.0,
            belief_cap_m: 0.0,
        }
    }
}

impl SafetyParams {
    /// The parameters for a robot whose position estimate has standard
    /// deviation `sd_m` (along its worst axis): the margin grown by
    /// `belief_sigmas`·`sd_m`, at most `belief_cap_m`, so that what the
    /// layer guarantees (no overlap, the margin kept) holds of everything
    /// the robot believes within that many sigma of where it believes
    /// itself.
    pub fn believed(&self, sd_m: f64) -> SafetyParams {
        let grown = (self.belief_sigmas * sd_m).min(self.belief_cap_m);
        SafetyParams {
            margin_m: self.margin_m + grown.max(0.0),
            ..*self
        }
    }
}

/// The command ORCA gives a robot that wants `want`: the velocity its
/// point `ahead` in front of the axle would have under `want`, made
/// reciprocally safe against its neighbours over the horizon, mapped back
/// to (v, ω) and clamped to the limits. [`filter`] still follows.
pub fn orca_command(
    params: &SafetyParams,
    o: &OrcaParams,
    at: &Situation,
    want: Command,
) -> Command {
    use crate::avoidance::orca;
    if at.neighbours.is_empty() {
        return want;
    }
    let me = orca::front(at.pose, at.prev, o.ahead_m);
    let preferred = orca::front(at.pose, want, o.ahead_m).vel;
    let others: Vec<orca::Agent> = at
        .neighbours
        .iter()
        .map(|nb| orca::Agent {
            pos: nb.pos,
            vel: nb.vel,
        })
        .collect();
    // Its point's disc covers the body; a neighbour is its own body.
    let reach = (at.radius + o.ahead_m) + at.radius + params.margin_m;
    let u = orca::velocity(
        me,
        preferred,
        &others,
        reach,
        o.horizon_s,
        at.dt,
        at.limits.v_max,
    );
    at.limits
        .clamp(orca::command_for(at.pose, u, o.ahead_m), at.prev, at.dt)
}

/// The command reciprocal avoidance gives robot `id` of squad `squad`
/// that wants `want`: its chord velocity under `want` is the preferred
/// velocity; the other squads' robots are where it senses them, moving as
/// it senses them (its squad-mates keep their slots, and the filter keeps
/// them apart; a lost robot, which keeps clear of nothing, is avoided
/// wholly by this one). [`filter`] still follows.
pub fn reciprocal_command(
    params: &SafetyParams,
    r: &Reciprocal,
    (id, squad): (RobotId, SquadId),
    at: &Situation,
    want: Command,
) -> Command {
    use crate::avoidance::orca::Agent;
    let other = |nb: &&Neighbour| nb.squad != squad || !nb.active;
    if !at.neighbours.iter().any(|nb| other(&nb)) {
        return want;
    }
    reciprocal::with_others(|Others { agents, ranks, .. }| {
        for nb in at.neighbours.iter().filter(other) {
            agents.push(Agent {
                pos: nb.pos,
                vel: nb.vel,
            });
            ranks.push(nb.active.then_some(nb.id.0));
        }
        let traffic = Traffic {
            pose: at.pose,
            vel: arc_displacement(at.pose.theta, at.prev, at.dt) * (1.0 / at.dt),
            prev: at.prev,
            radius: at.radius,
            margin_m: params.margin_m,
            limits: at.limits,
            dt: at.dt,
            neighbours: agents,
            radii: &[],
            rank: id.0,
            ranks,
        };
        let preferred = arc_displacement(at.pose.theta, want, at.dt) * (1.0 / at.dt);
        reciprocal::command(r, &traffic, preferred).map_or(want, |(cmd, _)| cmd)
    })
}

/// What the filter did to a command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filtered {
    pub cmd: Command,
    /// Whether the speed was cut.
    pub limited: bool,
}

/// Speeds allowed so far: a closed interval containing 0.
struct Speeds {
    lo: f64,
    hi: f64,
}

impl Speeds {
    /// Adds the half-plane `n·(v·u) ≥ −slack` (slack ≥ 0).
    fn half_plane(&mut self, n: Vec2, u: Vec2, slack: f64) {
        let a = n.dot(u);
        // One division and selects, not a branch on the sign of `a` that
        // a crowd mispredicts half the time: `slack / -a` for a < 0 and
        // `-slack / a` for a > 0 are ±(slack / |a|) to the bit.
        let q = slack / a.abs();
        self.hi = if a < 0.0 { self.hi.min(q) } else { self.hi };
        self.lo = if a > 0.0 { self.lo.max(-q) } else { self.lo };
    }
}

fn away(from: Vec2, pose: Pose) -> Vec2 {
    let d = pose.pos - from;
    away_along(d, d.length(), pose)
}

/// [`away`] from the offset `d` = pose − from and its length `dist`,
/// already known.
fn away_along(d: Vec2, dist: f64, pose: Pose) -> Vec2 {
    if dist > 0.0 {
        d * (1.0 / dist)
    } else {
        -pose.heading()
    }
}

/// The speed interval [lo, hi] (containing 0) that keeps every constraint
/// for turn rate `omega`, exact within [−`need`, `need`]: a neighbour far
/// enough to allow every speed up to `need` is passed over (before its
/// square root and divisions), so beyond `need` the interval may be wider
/// than the constraints. The filter asks for |v| of the command it
/// clamps, which the skipped constraints could not have cut.
#[allow(clippy::too_many_arguments)]
pub fn speed_interval(
    pose: Pose,
    radius: f64,
    omega: f64,
    dt: f64,
    g_min: f64,
    need: f64,
    near: &[SurfacePoint],
    neighbours: &[Neighbour],
) -> (f64, f64) {
    let u = arc_displacement(pose.theta, Command::new(1.0, omega), dt);
    // An active neighbour's slack is half its gap, and |n·u| ≤ |u|: one
    // whose gap exceeds 2·need·|u| (padded against rounding) leaves
    // slack / |n·u| above `need`.
    let far = (2.0 * radius + g_min + 2.0 * need * u.length()) * (1.0 + 1e-9) + 1e-9;
    let far2 = far * far;
    let mut sp = Speeds {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };
    for s in near {
        match s.piece.line_interval(pose.pos, u, radius + g_min) {
            Some((t1, _)) if t1 >= 0.0 => sp.hi = sp.hi.min(t1),
            Some((_, t2)) if t2 <= 0.0 => sp.lo = sp.lo.max(t2),
            Some(_) => sp.half_plane(away(s.point, pose), u, 0.0),
            None => {}
        }
    }
    for nb in neighbours {
        // The normal and the distance with one square root.
        let d = pose.pos - nb.pos;
        if nb.active && d.length_squared() > far2 {
            continue;
        }
        let dist = d.length();
        let n = away_along(d, dist, pose);
        let gap = dist - 2.0 * radius - g_min;
        // A robot that keeps clear takes half the gap; one that does not
        // (a lost robot, perhaps drifting) leaves all of it, less what its
        // own motion closes, to this one.
        let slack = if nb.active {
            gap / 2.0
        } else {
            gap - n.dot(nb.vel) * dt
        };
        sp.half_plane(n, u, slack.max(0.0));
    }
    (sp.lo.min(0.0), sp.hi.max(0.0))
}

/// A robot's situation as the filter needs it.
#[derive(Clone, Copy, Debug)]
pub struct Situation<'a> {
    pub pose: Pose,
    /// m
    pub radius: f64,
    /// The command carried out last step.
    pub prev: Command,
    pub limits: &'a Limits,
    /// s
    pub dt: f64,
    pub near: &'a [SurfacePoint],
    pub neighbours: &'a [Neighbour],
}

/// The command nearest to `cmd` (already within the limits) that keeps the
/// robot clear. With acceleration limits the speed stays reachable from the
/// last one; if no reachable speed is safe, the reachable one nearest to
/// the safe interval is taken (the robot cannot brake harder).
#[inline]
pub fn filter(params: &SafetyParams, at: &Situation, cmd: Command) -> Filtered {
    let Situation {
        pose,
        radius,
        prev,
        limits,
        dt,
        near,
        neighbours,
    } = *at;
    if !params.enabled {
        return Filtered {
            cmd,
            limited: false,
        };
    }
    // Allow for the arc bulging off its chord between samples.
    let sagitta = limits.v_max * dt * limits.omega_max * dt / 8.0;
    let g_min = params.margin_m + sagitta;
    let (lo, hi) = speed_interval(
        pose,
        radius,
        cmd.omega,
        dt,
        g_min,
        cmd.v.abs(),
        near,
        neighbours,
    );
    let (alo, ahi) = limits.v_interval(prev.v, dt);
    let v = cmd.v.clamp(lo, hi).clamp(alo, ahi);
    Filtered {
        cmd: Command::new(v, cmd.omega),
        limited: v != cmd.v,
    }
}

#[cfg(test)]
mod tests {
    use super::Situation;
    use super::*;
    use crate::rng::Rng;
    use crate::robot::integrate;
    use crate::world::ObstacleId;

    #[test]
    fn the_margin_grows_with_the_spread_up_to_its_cap() {
        let p = SafetyParams {
            belief_sigmas: 3.0,
            belief_cap_m: 0.5,
            ..SafetyParams::default()
        };
        assert_eq!(p.believed(0.0).margin_m, p.margin_m);
        assert!((p.believed(0.1).margin_m - (p.margin_m + 0.3)).abs() < 1e-12);
        assert_eq!(p.believed(2.0).margin_m, p.margin_m + 0.5);
        // Off (the default): no spread moves it.
        assert_eq!(
            SafetyParams::default().believed(9.0),
            SafetyParams::default()
        );
    }

    #[test]
    fn passing_over_far_neighbours_never_changes_the_command() {
        // The filter skips neighbours that cannot cut |v|; against the
        // interval of every neighbour (need = ∞), the same speed, bit for
        // bit, in random crowds, and some neighbours are skipped.
        let params = SafetyParams::default();
        let limits = Limits::default();
        let mut g = Rng::new(12);
        let (mut skipped, mut cut) = (0, 0);
        for _ in 0..20_000 {
            let pose = Pose::new(0.0, 0.0, g.uniform(-3.2, 3.2));
            let r = 0.15;
            let neighbours: Vec<Neighbour> = (0..8)
                .map(|i| Neighbour {
                    id: crate::robot::RobotId(i),
                    pos: Vec2::from_polar(g.uniform(-3.2, 3.2), g.uniform(0.3, 1.2)),
                    active: g.unit() < 0.9,
                    vel: Vec2::new(g.uniform(-0.5, 0.5), g.uniform(-0.5, 0.5)),
                    squad: crate::robot::SquadId(0),
                })
                .collect();
            let cmd = Command::new(g.uniform(-1.0, 1.0), g.uniform(-2.0, 2.0));
            let at = Situation {
                pose,
                radius: r,
                prev: cmd,
                limits: &limits,
                dt: 0.05,
                near: &[],
                neighbours: &neighbours,
            };
            let got = filter(&params, &at, cmd).cmd;
            let sagitta = limits.v_max * 0.05 * limits.omega_max * 0.05 / 8.0;
            let g_min = params.margin_m + sagitta;
            let all =
                |need: f64| speed_interval(pose, r, cmd.omega, 0.05, g_min, need, &[], &neighbours);
            let (lo, hi) = all(f64::INFINITY);
            let (alo, ahi) = limits.v_interval(cmd.v, 0.05);
            let want = cmd.v.clamp(lo, hi).clamp(alo, ahi);
            assert_eq!(got.v.to_bits(), want.to_bits(), "{cmd:?} {neighbours:?}");
            skipped += usize::from(all(cmd.v.abs()) != (lo, hi));
            cut += usize::from(want != cmd.v);
        }
        assert!(skipped > 1000 && cut > 1000, "skipped {skipped}, cut {cut}");
    }

    #[test]
    fn robot_driving_at_a_wall_stops_at_the_margin() {
        let params = SafetyParams::default();
        let limits = Limits::default();
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        let r = 0.2;
        for _ in 0..400 {
            let q = Vec2::new(2.0, pose.pos.y);
            let piece = crate::world::Primitive::Segment {
                a: Vec2::new(2.0, -50.0),
                b: Vec2::new(2.0, 50.0),
            };
            let near = [SurfacePoint {
                point: q,
                obstacle: ObstacleId(0),
                piece,
            }];
            let f = filter(
                &params,
                &Situation {
                    pose,
                    radius: r,
                    prev: Command::STOP,
                    limits: &limits,
                    dt: 0.05,
                    near: &near,
                    neighbours: &[],
                },
                Command::new(1.0, 0.0),
            );
            pose = integrate(pose, f.cmd, 0.05);
            assert!(2.0 - pose.pos.x >= r + params.margin_m - 1e-12);
        }
        assert!(
            2.0 - pose.pos.x < r + 0.03,
            "stopped too early at {}",
            pose.pos.x
        );
    }

    #[test]
    fn two_robots_charging_each_other_never_overlap() {
        let params = SafetyParams::default();
        let limits = Limits::default();
        let r = 0.15;
        let dt = 0.05;
        let mut rng = Rng::new(1);
        for _ in 0..200 {
            let mut a = Pose::new(0.0, 0.0, rng.uniform(-0.5, 0.5));
            let mut b = Pose::new(
                rng.uniform(0.4, 2.0),
                rng.uniform(-0.3, 0.3),
                std::f64::consts::PI + rng.uniform(-0.5, 0.5),
            );
            let wa = rng.uniform(-2.0, 2.0);
            let wb = rng.uniform(-2.0, 2.0);
            for _ in 0..100 {
                let na = [Neighbour {
                    id: crate::robot::RobotId(1),
                    pos: b.pos,
                    active: true,
                    vel: Vec2::ZERO,
                    squad: crate::robot::SquadId(0),
                }];
                let nb = [Neighbour {
                    id: crate::robot::RobotId(0),
                    pos: a.pos,
                    active: true,
                    vel: Vec2::ZERO,
                    squad: crate::robot::SquadId(0),
                }];
                let fa = filter(
                    &params,
                    &Situation {
                        pose: a,
                        radius: r,
                        prev: Command::STOP,
                        limits: &limits,
                        dt,
                        near: &[],
                        neighbours: &na,
                    },
                    Command::new(1.0, wa),
                );
                let fb = filter(
                    &params,
                    &Situation {
                        pose: b,
                        radius: r,
                        prev: Command::STOP,
                        limits: &limits,
                        dt,
                        near: &[],
                        neighbours: &nb,
                    },
                    Command::new(1.0, wb),
                );
                a = integrate(a, fa.cmd, dt);
                b = integrate(b, fb.cmd, dt);
                assert!(a.pos.distance(b.pos) >= 2.0 * r + params.margin_m - 1e-9);
            }
        }
    }

    #[test]
    fn robot_may_slide_along_a_circle_it_touches() {
        let params = SafetyParams::default();
        let limits = Limits::default();
        let r = 0.2;
        let piece = crate::world::Primitive::Circle {
            center: Vec2::ZERO,
            radius: 1.0,
        };
        let gap = r + params.margin_m + limits.v_max * 0.05 * limits.omega_max * 0.05 / 8.0;
        // Touching the grown circle at (1 + gap, 0), facing along the tangent.
        let pose = Pose::new(1.0 + gap, 0.0, std::f64::consts::FRAC_PI_2);
        let q = Vec2::new(1.0, 0.0);
        let near = [SurfacePoint {
            point: q,
            obstacle: ObstacleId(0),
            piece,
        }];
        let f = filter(
            &params,
            &Situation {
                pose,
                radius: r,
                prev: Command::STOP,
                limits: &limits,
                dt: 0.05,
                near: &near,
                neighbours: &[],
            },
            Command::new(0.5, 0.0),
        );
        assert_eq!(f.cmd.v, 0.5, "tangent motion must be allowed");
        let inward = Pose::new(1.0 + gap, 0.0, std::f64::consts::PI * 0.9);
        let f = filter(
            &params,
            &Situation {
                pose: inward,
                radius: r,
                prev: Command::STOP,
                limits: &limits,
                dt: 0.05,
                near: &near,
                neighbours: &[],
            },
            Command::new(0.5, 0.0),
        );
        assert!(f.cmd.v < 1e-9, "inward motion must be stopped: {}", f.cmd.v);
        // Random commands near the circle never end inside it.
        let mut rng = Rng::new(4);
        for _ in 0..5000 {
            let p = Vec2::from_polar(rng.uniform(-3.2, 3.2), 1.0 + gap + rng.uniform(0.0, 0.3));
            let pose = Pose::new(p.x, p.y, rng.uniform(-3.2, 3.2));
            let q = p * (1.0 / p.length());
            let near = [SurfacePoint {
                point: q,
                obstacle: ObstacleId(0),
                piece,
            }];
            let cmd = Command::new(rng.uniform(-1.0, 1.0), rng.uniform(-2.0, 2.0));
            let f = filter(
                &params,
                &Situation {
                    pose,
                    radius: r,
                    prev: Command::STOP,
                    limits: &limits,
                    dt: 0.05,
                    near: &near,
                    neighbours: &[],
                },
                cmd,
            );
            let next = integrate(pose, f.cmd, 0.05);
            assert!(next.pos.length() >= 1.0 + r + params.margin_m - 1e-9);
        }
    }

    #[test]
    fn free_space_leaves_the_command_alone() {
        let f = filter(
            &SafetyParams::default(),
            &Situation {
                pose: Pose::new(0.0, 0.0, 0.0),
                radius: 0.2,
                prev: Command::STOP,
                limits: &Limits::default(),
                dt: 0.05,
                near: &[],
                neighbours: &[],
            },
            Command::new(0.7, 0.3),
        );
        assert_eq!(f.cmd, Command::new(0.7, 0.3));
        assert!(!f.limited);
    }
}
