//! Two robots in contact that each want to go through the other's place
//! used to wait on each other for ever: the safety layer allows no motion
//! toward a robot already at the margin, and both drove straight at their
//! goals. Guarded: robots slide around each other and both arrive.

use formica_core::avoidance::safety::{filter, SafetyParams, Situation};
use formica_core::drive::{drive, DriveMode, DriveParams, Surroundings};
use formica_core::geometry::Vec2;
use formica_core::robot::{integrate, Command, Limits, Pose, RobotId};
use formica_core::sensing::Neighbour;
use formica_core::tracking::Reference;

#[test]
fn robots_swapping_places_slide_past_each_other() {
    let r = 0.15;
    let dt = 0.05;
    let limits = Limits::default();
    let params = SafetyParams::default();
    let goal = [Vec2::new(3.0, 0.05), Vec2::new(-3.0, -0.05)];
    // Start at the margin, facing each other.
    let mut pose = [
        Pose::new(-0.16, 0.0, 0.0),
        Pose::new(0.16, 0.0, std::f64::consts::PI),
    ];
    let mut mode = [DriveMode::default(); 2];
    let mut prev = [Command::STOP; 2];
    for _ in 0..2000 {
        let mut next = pose;
        for i in 0..2 {
            let other = Neighbour {
                id: RobotId(1 - i as u32),
                pos: pose[1 - i].pos,
                active: true,
                vel: Vec2::ZERO,
                squad: formica_core::robot::SquadId(0),
            };
            let nb = [other];
            let env = Surroundings {
                radius: r,
                near: &[],
                neighbours: &nb,
            };
            let reference = Reference {
                pose: Pose {
                    pos: goal[i],
                    theta: 0.0,
                },
                v: 0.0,
                omega: 0.0,
            };
            let (cmd, _) = drive(
                &mut mode[i],
                pose[i],
                &reference,
                1.0,
                &env,
                &DriveParams::default(),
            );
            let cmd = limits.clamp(cmd, prev[i], dt);
            let at = Situation {
                pose: pose[i],
                radius: r,
                prev: prev[i],
                limits: &limits,
                dt,
                near: &[],
                neighbours: &nb,
            };
            let cmd = filter(&params, &at, cmd).cmd;
            next[i] = integrate(pose[i], cmd, dt);
            prev[i] = cmd;
        }
        pose = next;
        assert!(pose[0].pos.distance(pose[1].pos) >= 2.0 * r, "overlap");
    }
    for i in 0..2 {
        assert!(
            pose[i].pos.distance(goal[i]) < 0.1,
            "robot {i} stuck at {:?}",
            pose[i].pos
        );
    }
}
