//! When a run is over: `after_catch` counts from when every leader has
//! stayed near its target since its catch, so a target that gets away
//! after an early catch keeps the run going (a fresh world, `rooms-17`
//! of `examples/worlds/fresh.py` seed 4, was cut short 150 s after a catch
//! at the start while its squad still chased a target gone on ahead).

use formica_core::simulation::Simulation;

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
