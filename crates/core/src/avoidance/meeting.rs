//! Squads that meet: each squad is one disc round its robots, and leaders
//! that hear each other coming (every leader broadcasts its squad's disc
//! and velocity) keep their discs clear of each other with reciprocal
//! avoidance ([`crate::avoidance::reciprocal`]) before their followers
//! jam: both pass on their right, so squads meeting from many sides turn
//! round one another as a roundabout; between two squads that block each
//! other the one of lower right of way (the higher squad id) gives way.
//! The leader steers its squad's velocity; the followers keep their slots
//! and avoid the other squads' robots one by one. The discs kept apart
//! are the squads' cores ([`CORE`]).

use crate::geometry::Vec2;
use crate::robot::{Command, Limits, Pose, SquadId};

use super::orca::Agent;
use super::reciprocal::{self, Others, Reciprocal, Traffic};

/// The share of a squad's disc that other squads' discs keep clear of:
/// squads may interleave at their edges, where each robot avoids the
/// other squad's robots itself. (Whole discs make two squads head on
/// swerve a squad's width apart; the crossing families in
/// `docs/results.md` were run with 0.5, 0.75 and 1.)
const CORE: f64 = 0.5;

/// A squad as the leaders hear it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SquadDisc {
    pub squad: SquadId,
    /// The mean of its robots' positions.
    pub centre: Vec2,
    /// Its robots' mean velocity, m/s.
    pub vel: Vec2,
    /// The farthest of its robots from the centre, plus a body radius, m.
    pub radius: f64,
}

impl SquadDisc {
    /// The disc round `robots` (position, velocity), each of radius
    /// `body`; radius 0 (heard by no one) when there are none.
    pub fn round(
        squad: SquadId,
        robots: impl Iterator<Item = (Vec2, Vec2)> + Clone,
        body: f64,
    ) -> SquadDisc {
        let n = robots.clone().count();
        if n == 0 {
            return SquadDisc {
                squad,
                centre: Vec2::ZERO,
                vel: Vec2::ZERO,
                radius: 0.0,
            };
        }
        let (sum_p, sum_v) = robots
            .clone()
            .fold((Vec2::ZERO, Vec2::ZERO), |(a, b), (p, v)| (a + p, b + v));
        let centre = sum_p * (1.0 / n as f64);
        let far = robots.map(|(p, _)| p.distance(centre)).fold(0.0, f64::max);
        SquadDisc {
            squad,
            centre,
            vel: sum_v * (1.0 / n as f64),
            radius: far + body,
        }
    }

    /// How far off another squad is heard: far enough for two discs
    /// closing at `closing` m/s to meet within the horizon.
    pub fn hearing(&self, other_radius: f64, closing: f64, p: &Reciprocal) -> f64 {
        self.radius + other_radius + closing * p.horizon_s
    }
}

/// What a leader hears of the squads round its own.
#[derive(Clone, Copy, Debug)]
pub struct Meeting<'a> {
    pub own: SquadDisc,
    pub others: &'a [SquadDisc],
}

/// The leader's command when its squad meets others. Its squad would
/// move at `preferred` (toward where the leader steers, at its speed): if
/// that keeps clear of every other disc and none is closing ahead, `want`
/// (its controller's command) stands; else the velocity kept clear
/// reciprocally with the passing side, tracked by the leader and clamped
/// to its limits. The robot-level avoidance and the safety layer still
/// follow.
#[allow(clippy::too_many_arguments)]
pub fn give_way(
    p: &Reciprocal,
    m: &Meeting,
    leader: Pose,
    prev: Command,
    preferred: Vec2,
    want: Command,
    limits: &Limits,
    dt: f64,
) -> Command {
    if m.others.is_empty() {
        return want;
    }
    reciprocal::with_others(
        |Others {
             agents,
             radii,
             ranks,
         }| {
            for o in m.others {
                agents.push(Agent {
                    pos: o.centre,
                    vel: o.vel,
                });
                radii.push(o.radius * CORE);
                ranks.push(Some(o.squad.0));
            }
            let traffic = Traffic {
                pose: Pose {
                    pos: m.own.centre,
                    theta: leader.theta,
                },
                vel: m.own.vel,
                prev,
                radius: m.own.radius * CORE,
                margin_m: 0.0,
                limits,
                dt,
                neighbours: agents,
                radii,
                rank: m.own.squad.0,
                ranks,
            };
            reciprocal::command(p, &traffic, preferred).map_or(want, |(cmd, _)| cmd)
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_disc_holds_every_robot() {
        let pos = [
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(1.0, 3.0),
        ];
        let vel = [Vec2::new(0.3, 0.0); 3];
        let d = SquadDisc::round(SquadId(4), pos.iter().copied().zip(vel), 0.15);
        assert!(d.centre.distance(Vec2::new(1.0, 1.0)) < 1e-12);
        assert!(d.vel.distance(Vec2::new(0.3, 0.0)) < 1e-12);
        for q in pos {
            assert!(q.distance(d.centre) + 0.15 <= d.radius + 1e-12);
        }
        assert!((d.radius - (2.0 + 0.15)).abs() < 1e-12);
        let none = SquadDisc::round(SquadId(1), std::iter::empty(), 0.15);
        assert_eq!(none.radius, 0.0);
    }

    #[test]
    fn a_squad_alone_keeps_its_command_and_one_head_on_turns_it_right() {
        let p = Reciprocal {
            jitter: 0.0,
            ..Reciprocal::default()
        };
        let limits = Limits {
            v_max: 1.0,
            omega_max: 2.0,
            accel_max: None,
            turn_accel_max: None,
        };
        let own = SquadDisc {
            squad: SquadId(0),
            centre: Vec2::new(-1.0, 0.0),
            vel: Vec2::new(0.6, 0.0),
            radius: 1.5,
        };
        let leader = Pose::new(0.0, 0.0, 0.0);
        let want = Command::new(0.6, 0.0);
        let pref = Vec2::new(0.6, 0.0);
        let alone = Meeting { own, others: &[] };
        assert_eq!(
            give_way(&p, &alone, leader, want, pref, want, &limits, 0.05),
            want
        );
        let far = [SquadDisc {
            squad: SquadId(1),
            centre: Vec2::new(30.0, 0.0),
            vel: Vec2::new(-0.6, 0.0),
            radius: 1.5,
        }];
        let m = Meeting { own, others: &far };
        assert_eq!(
            give_way(&p, &m, leader, want, pref, want, &limits, 0.05),
            want
        );
        // Cores (half of each disc) 2.8 m apart, centre to centre, and
        // closing: the passing side turns the leader right.
        let near = [SquadDisc {
            centre: Vec2::new(1.8, 0.0),
            ..far[0]
        }];
        let m = Meeting { own, others: &near };
        let cmd = give_way(&p, &m, leader, want, pref, want, &limits, 0.05);
        assert!(cmd.omega < 0.0, "{cmd:?}");
    }
}
