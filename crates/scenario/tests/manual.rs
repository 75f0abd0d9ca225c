//! Driving robots from outside (`Simulation::command`, which the Python
//! package's `set_commands` calls): the command is carried out for one
//! step, within the robot's limits, and through the safety layer unless
//! that is turned off.

use formica_core::geometry::Vec2;
use formica_core::robot::{Command, RobotId};
use formica_core::simulation::{CommandError, Role, Simulation};

/// Two robots; robot 0 (nearer the target) leads, robot 1 follows. A
/// wall of a circle stands 1 m ahead of the follower.
const WALL_AHEAD: &str = r#"
name = "manual"
seed = 1
[sim]
dt = 0.05
duration = 60.0
[[obstacles]]
kind = "circle"
center = [1.5, -3.0]
radius = 0.5
[[squads]]
name = "two"
robots = 2
formation = "line"
spawn = { kind = "poses", poses = [[0.0, 3.0, 0.0], [0.0, -3.0, 0.0]] }
target = { path = "fixed", point = [0.0, 8.0] }
[[faults]]
t = 1.0
robot = 0
kind = "stop"
"#;

fn sim() -> Simulation {
    let sc = formica_scenario::parse(WALL_AHEAD, "manual.toml", "manual").unwrap();
    Simulation::new(sc.config)
}

#[test]
fn a_command_is_carried_out_for_one_step_within_the_limits() {
    let mut s = sim();
    let lim = s.config().robot.limits;
    let before = s.poses()[1];
    s.command(RobotId(1), Command::new(0.1, 0.2), false)
        .unwrap();
    s.step();
    let row = s.samples()[1];
    let expect = lim.clamp(Command::new(0.1, 0.2), Command::STOP, s.config().dt);
    assert_eq!(row.cmd, expect);
    assert_eq!(
        s.poses()[1],
        formica_core::robot::integrate(before, expect, s.config().dt)
    );
    // Asking for more than the limits gets the limits.
    s.command(RobotId(1), Command::new(1e3, -1e3), false)
        .unwrap();
    s.step();
    let prev = row.cmd;
    assert_eq!(
        s.samples()[1].cmd,
        lim.clamp(Command::new(1e3, -1e3), prev, s.config().dt)
    );
    // A command lasts one step: the controller drives again after it.
    let odd = Command::new(0.0123, 0.0456);
    s.command(RobotId(1), odd, false).unwrap();
    s.step();
    assert_eq!(s.samples()[1].cmd, odd);
    s.step();
    assert_ne!(s.samples()[1].cmd, odd);
}

/// Straight at the circle at full speed for 8 s: with the safety layer
/// the robot stops short of it, without it the robot hits it.
fn ram(safety: bool) -> f64 {
    let mut s = sim();
    let centre = Vec2::new(1.5, -3.0);
    let mut nearest = f64::INFINITY;
    // Turn robot 1 to face the circle first.
    s.set_pose(
        RobotId(1),
        formica_core::robot::Pose {
            pos: Vec2::new(0.0, -3.0),
            theta: 0.0,
        },
    );
    for _ in 0..160 {
        s.command(RobotId(1), Command::new(10.0, 0.0), safety)
            .unwrap();
        s.step();
        let d = s.poses()[1].pos.distance(centre) - 0.5 - s.config().robot.radius;
        nearest = nearest.min(d);
    }
    nearest
}

#[test]
fn the_safety_layer_still_applies_unless_turned_off() {
    let with = ram(true);
    let without = ram(false);
    assert!(with >= 0.0, "with the safety layer, clearance {with}");
    assert!(without < 0.0, "without it the robot drives in: {without}");
}

#[test]
fn bad_commands_are_refused_with_a_reason() {
    let mut s = sim();
    let e = s.command(RobotId(7), Command::STOP, true).unwrap_err();
    assert_eq!(e, CommandError::NoRobot(7, 1));
    assert_eq!(e.to_string(), "no robot 7 (ids run from 0 to 1)");
    let e = s
        .command(RobotId(1), Command::new(f64::NAN, 0.0), true)
        .unwrap_err();
    assert!(e.to_string().contains("v = NaN"), "{e}");
    while s.time() < 1.5 {
        s.step();
    }
    assert_eq!(s.roles()[0], Role::Lost);
    assert_eq!(
        s.command(RobotId(0), Command::STOP, true),
        Err(CommandError::Lost(0))
    );
}

/// Contacts are measured from the step's neighbour lists, not a
/// second pass over all robots: with the safety layer off and robots
/// crowding a point, the count of contacts begun and the least
/// separation must be those of a brute-force pass over every pair.
#[test]
fn contacts_from_the_neighbour_lists_are_those_of_every_pair() {
    contacts_are_those_of_every_pair(None);
}

/// With a neighbour range too short for the lists to hold every pair that
/// can touch over a step (a scenario file may not ask it, the library
/// may), the contacts are counted from a grid of the new positions: still
/// those of every pair (the least separation within the range).
#[test]
fn contacts_with_a_short_neighbour_range_are_those_of_every_pair() {
    contacts_are_those_of_every_pair(Some(0.35));
}

fn contacts_are_those_of_every_pair(range: Option<f64>) {
    let text = r#"
name = "crowding"
seed = 3
[sim]
dt = 0.05
duration = 30.0
stop_on_catch = false
[safety]
enabled = false
[[squads]]
name = "a"
robots = 12
formation = "line"
spawn = { kind = "random", min = [-3.0, -3.0], max = [3.0, 3.0] }
target = { path = "fixed", point = [0.0, 0.0] }
[[squads]]
name = "b"
robots = 12
formation = "line"
spawn = { kind = "random", min = [-3.0, -3.0], max = [3.0, 3.0] }
target = { path = "fixed", point = [0.5, 0.0] }
"#;
    let mut sc = formica_scenario::parse(text, "crowding.toml", "crowding").unwrap();
    if let Some(range) = range {
        sc.config.robot.neighbour_range_m = range;
    }
    let r = sc.config.robot.radius;
    let reach = (2.0 * r).max(sc.config.robot.neighbour_range_m);
    let mut s = Simulation::new(sc.config);
    let mut touching = std::collections::BTreeSet::new();
    let (mut begun, mut least) = (0u64, f64::INFINITY);
    while !s.done() {
        s.step();
        let p = s.poses();
        for i in 0..p.len() {
            for k in i + 1..p.len() {
                let d = p[i].pos.distance(p[k].pos);
                if d <= reach {
                    least = least.min(d);
                }
                if d < 2.0 * r {
                    begun += u64::from(touching.insert((i, k)));
                } else {
                    touching.remove(&(i, k));
                }
            }
        }
    }
    let m = s.metrics();
    assert!(begun > 0, "the test must make contacts to count");
    assert_eq!(m.collisions, begun);
    assert_eq!(m.min_separation, least);
}

#[test]
fn each_new_touch_of_an_obstacle_counts_once() {
    // Robot 1 driven (safety off) through the circle ahead and back, twice:
    // a collision each time it enters, whatever the steps spent inside.
    let mut s = sim();
    let r = s.config().robot.radius;
    let (center, radius) = (Vec2::new(1.5, -3.0), 0.5);
    let (mut touching, mut begun) = (false, 0u64);
    for step in 0..400 {
        let v = if (step / 100) % 2 == 0 { 0.5 } else { -0.5 };
        s.command(RobotId(1), Command::new(v, 0.0), false).unwrap();
        s.step();
        let now = s.poses()[1].pos.distance(center) - radius - r < 0.0;
        begun += u64::from(now && !touching);
        touching = now;
    }
    assert!(begun >= 2, "the drive must touch more than once: {begun}");
    assert_eq!(s.metrics().collisions, begun);
}

/// A leader takes a command from outside as a follower does: for one
/// step, within its limits, and it is the command its followers hear.
#[test]
fn a_leader_is_commanded_for_one_step_too() {
    let mut s = sim();
    s.step();
    assert_eq!(s.roles()[0], Role::Leader);
    let lim = s.config().robot.limits;
    let (before, prev) = (s.poses()[0], s.samples()[0].cmd);
    let odd = Command::new(0.0123, -0.0456);
    s.command(RobotId(0), odd, false).unwrap();
    s.step();
    let expect = lim.clamp(odd, prev, s.config().dt);
    assert_eq!(s.samples()[0].cmd, expect);
    assert_eq!(s.samples()[0].role, Role::Leader);
    assert_eq!(
        s.poses()[0],
        formica_core::robot::integrate(before, expect, s.config().dt)
    );
    s.step();
    assert_ne!(
        s.samples()[0].cmd,
        expect,
        "the command lasted a second step"
    );
    // With rows off the leader still carries it out.
    let mut a = sim();
    let mut b = sim();
    b.set_rows(false);
    for k in 0..6 {
        if k == 3 {
            a.command(RobotId(0), odd, true).unwrap();
            b.command(RobotId(0), odd, true).unwrap();
        }
        a.step();
        b.step();
        assert_eq!(a.poses(), b.poses(), "step {k}");
    }
}
