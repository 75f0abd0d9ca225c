//! The paper's six-robot scenario built in code, without a scenario file:
//! run it, print its events, and check that the target was caught with no
//! collision and a crossing in the line formation.
use formica_core::avoidance::safety::SafetyParams;
use formica_core::config::*;
use formica_core::controller::PaperParams;
use formica_core::formation::assignment::Assignment;
use formica_core::formation::{Formation, Shape};
use formica_core::geometry::Vec2;
use formica_core::rng::Rng;
use formica_core::simulation::{run, Recorder, RobotSample, Role};
use formica_core::target::{Path, Target, TargetState};
use formica_core::world::{Obstacle, World};

/// Prints every event and, every 10 s, where the leader and target are.
struct Print(f64);

impl Recorder for Print {
    fn frame(&mut self, r: &[RobotSample], t: &[TargetState]) {
        if r[0].t >= self.0 {
            self.0 += 10.0;
            let l = r.iter().find(|s| s.role == Role::Leader).expect("a leader");
            println!(
                "t = {:5.1} s  leader ({:6.2}, {:5.2})  target ({:6.2}, {:5.2})",
                l.t, l.pose.pos.x, l.pose.pos.y, t[0].pose.pos.x, t[0].pose.pos.y
            );
        }
    }

    fn event(&mut self, e: &formica_core::events::Event) {
        println!(
            "  {:.2} {:?} {} {}",
            e.t,
            e.robot.map(|r| r.0),
            e.kind.name(),
            e.detail
        );
    }
}

fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .map_or(7, |s| s.parse().expect("a seed"));
    let robot = RobotSpec::default();
    let obstacles = vec![
        Obstacle::Circle {
            center: Vec2::new(6.0, 1.25),
            radius: 1.0,
        },
        Obstacle::Circle {
            center: Vec2::new(6.0, -1.65),
            radius: 1.0,
        },
    ];
    let world = World::new(obstacles.clone());
    let mut rng = Rng::stream(seed, 0);
    let start = formica_core::spawn::random_poses(
        &mut rng,
        6,
        &formica_core::spawn::Region {
            min: Vec2::new(-6.0, -2.0),
            max: Vec2::new(-2.0, 2.0),
            radius: robot.radius,
            gap: 0.3,
        },
        &world,
        &[],
    )
    .unwrap();
    let tri = Formation::build("triangle", &Shape::Triangle, 5, 1.0);
    let line = Formation::build("line", &Shape::Line, 5, 1.0);
    let cfg = SimConfig {
        dt: 0.05,
        duration: 150.0,
        seed,
        robot,
        obstacles,
        squads: vec![SquadSpec {
            name: "paper".into(),
            start,
            target: Target::new(Path::paper(0.05, 5.0 * std::f64::consts::PI), 0.5, 0.0),
            formations: vec![tri, line],
            cruise: 0,
            crossing: 1,
            passage: vec![1],
            schedule: vec![],
            assignment: Assignment::Greedy,
        }],
        method: MethodSpec::Paper(PaperParams {
            cruise_speed: 0.5,
            ..PaperParams::default()
        }),
        safety: SafetyParams::default(),
        catch_radius: 0.3,
        stop_on_catch: true,
        settle_tolerance_m: 0.1,
        after_catch_s: 60.0,
        stall_window_s: 20.0,
        stall_progress_m: 0.25,
        stop_on_stall: false,
        faults: Vec::new(),
        noise: Noise::default(),
        on_loss: LossPolicy::Shrink,
        leader_timeout_s: 1.0,
        settle_s: 5.0,
        navigation: Default::default(),
        localization: Default::default(),
    };
    let mut sim = formica_core::simulation::Simulation::new(cfg);
    let s = run(&mut sim, &mut Print(0.0), 1, |_| {});
    println!("{s:#?}");
    assert!(s.caught, "the target was not caught");
    assert_eq!(s.collisions, 0);
    assert!(s.crossings >= 1 && s.formation_switches >= 2);
}
