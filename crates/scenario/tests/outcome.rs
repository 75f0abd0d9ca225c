//! When a run is over: `after_catch` counts from when every leader has
//! stayed near its target since its catch, so a target that gets away
//! after an early catch keeps the run going (a fresh world, `rooms-17`
//! of `examples/worlds/fresh.py` seed 4, was cut short 150 s after a catch
//! at the start while its squad still chased a target gone on ahead).

use formica_core::simulation::Simulation;

/// Ten robots in a triangle after a still target at the origin, 300 s.
fn still_target(seed: u64, after_catch: f64) -> String {
    format!(
        r#"
name = "still"
seed = {seed}
[sim]
dt = 0.05
duration = 300.0
after_catch = {after_catch}
[robot]
max_speed = 1.0
[[squads]]
robots = 10
formation = "triangle"
spawn = {{ kind = "random", min = [-6.0, -3.0], max = [-2.0, 3.0] }}
target = {{ path = "fixed", point = [0.0, 0.0] }}
"#
    )
}

fn run(text: &str) -> formica_core::metrics::Summary {
    let sc = formica_scenario::parse(text, "t.toml", "t").unwrap();
    let mut sim = Simulation::new(sc.config);
    sim.set_rows(false);
    while !sim.done() {
        sim.step();
    }
    sim.summary()
}

#[test]
fn a_target_that_gets_away_after_the_catch_keeps_the_run_going() {
    // The target waits 1 s in the midst of the squad (caught: the
    // catch radius is wide; the formation never settled: a tolerance of nothing),
    // then runs off at twice the robots' top
    // speed for 12 s (24 m) and stops there; `after_catch` is 5 s.
    let text = r#"
name = "away"
seed = 1
[sim]
dt = 0.05
duration = 200.0
after_catch = 5.0
catch_radius = 1.5
settle_tolerance = 1e-9
[robot]
max_speed = 1.0
[[squads]]
robots = 10
formation = "triangle"
spawn = { kind = "random", min = [-2.0, -2.0], max = [1.0, 2.0] }
target = { path = "polyline", points = [[0.0, 0.0], [24.0, 0.0]], speed = 2.0, start_delay = 1.0 }
"#;
    let s = run(text);
    assert!(s.caught, "{s:?}");
    let first = s.catch_time.unwrap();
    assert!(first < 1.0, "caught while it waits: {first}");
    // Not over 5 s after that catch: the target stops at 13 s, the
    // leader gets there later still, and the run waits its 5 s after.
    assert!(s.sim_time > 13.0 + 5.0, "over at {} s", s.sim_time);
    assert!(s.sim_time < 200.0, "over at {} s", s.sim_time);
}

#[test]
fn a_formation_settled_away_from_a_still_target_is_not_done() {
    // Ten robots catch a still target; then their leader is put 6 m from
    // it and held there (stopped from outside, step by step) for 60 s:
    // its followers settle round it, and the run goes on, for its squad
    // is not at its target. Let go, the leader comes back and the run
    // ends settled with the leader near the target.
    let text = still_target(1, 200.0);
    use formica_core::robot::{Command, Pose};
    let sc = formica_scenario::parse(&text, "t.toml", "t").unwrap();
    let mut sim = Simulation::new(sc.config);
    sim.set_rows(false);
    while sim.squads()[0].caught_at.is_none() {
        assert!(!sim.done(), "over before the catch");
        sim.step();
    }
    let leader = sim.squads()[0].leader.unwrap();
    sim.set_pose(leader, Pose::new(6.0, 0.0, 0.0));
    let mut settled = 0;
    for _ in 0..1200 {
        sim.command(leader, Command::STOP, true).unwrap();
        sim.step();
        assert!(!sim.done(), "over at {} s, the leader 6 m off", sim.time());
        settled += usize::from(sim.squads()[0].max_slot_error <= 0.1);
    }
    // The formation did settle out there (so the old rule would have
    // ended the run).
    assert!(settled > 100, "settled {settled} steps of 1200");
    while !sim.done() {
        sim.step();
    }
    let s = sim.summary();
    assert!(s.sim_time < 300.0, "{s:?}");
    let (pose, _) = sim.robot(leader).unwrap();
    assert!(
        pose.pos.length() <= 2.0,
        "ended with the leader at {pose:?}"
    );
}

#[test]
fn a_leader_turning_at_a_still_target_has_not_settled() {
    // Ten robots catch a still target, their formation settled round it:
    // the run is over, and a step more leaves it so. Had the leader begun
    // a turn on that step, its followers' slots were measured where its
    // last heading put them, within the tolerance, and the old rule ended
    // the run then (fresh worlds, rooms-14 of seed 4: a triangle 0.36 m
    // off its slots at the end). Turning, it has not settled.
    let text = still_target(2, 250.0);
    use formica_core::robot::Command;
    let sc = formica_scenario::parse(&text, "t.toml", "t").unwrap();
    let tolerance = sc.config.settle_tolerance_m;
    let mut sim = Simulation::new(sc.config);
    sim.set_rows(false);
    while !sim.done() {
        sim.step();
    }
    assert!(sim.squads()[0].caught_at.is_some(), "{:?}", sim.summary());
    let mut still = sim.clone();
    still.step();
    assert!(still.done(), "a step more, still over");
    let leader = sim.squads()[0].leader.unwrap();
    sim.command(leader, Command::new(0.0, 2.0), true).unwrap();
    sim.step();
    assert!(sim.squads()[0].max_slot_error <= tolerance);
    assert!(!sim.done(), "over at {} s, its leader turning", sim.time());
}
