//! Navigation on the known map: a target no route reaches is said, once,
//! as `unreachable` (not left to a silent stall); a target behind a wall
//! with a way round is reached by the route round it.

use formica_core::events::EventKind;
use formica_core::simulation::Simulation;

fn run(text: &str) -> (formica_core::metrics::Summary, Vec<EventKind>) {
    let sc = formica_scenario::parse(text, "nav.toml", "nav").unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(sc.config);
    let mut kinds = Vec::new();
    while !sim.done() {
        sim.step();
        kinds.extend(sim.drain_events().into_iter().map(|e| e.kind));
    }
    (sim.summary(), kinds)
}

const BOXED: &str = r#"
[sim]
duration = 20.0
[navigation]
map = "known"
[[obstacles]]
kind = "polygon"
points = [[8.0, -2.0], [12.0, -2.0], [12.0, -1.6], [8.0, -1.6]]
[[obstacles]]
kind = "polygon"
points = [[8.0, 1.6], [12.0, 1.6], [12.0, 2.0], [8.0, 2.0]]
[[obstacles]]
kind = "polygon"
points = [[8.0, -1.6], [8.4, -1.6], [8.4, 1.6], [8.0, 1.6]]
[[obstacles]]
kind = "polygon"
points = [[11.6, -1.6], [12.0, -1.6], [12.0, 1.6], [11.6, 1.6]]
[[squads]]
robots = 3
spawn = { kind = "random", min = [-2.0, -1.0], max = [0.0, 1.0] }
target = { path = "fixed", point = [10.0, 0.0] }
"#;

#[test]
fn a_target_inside_a_closed_box_is_unreachable_and_said_once() {
    let (s, kinds) = run(BOXED);
    assert!(!s.caught);
    assert!(s.unreachable, "the summary says so too");
    let n = kinds
        .iter()
        .filter(|k| **k == EventKind::Unreachable)
        .count();
    assert_eq!(n, 1, "{kinds:?}");
    // Without a map nothing is said.
    let (_, kinds) = run(&BOXED.replace("map = \"known\"", "map = \"none\""));
    assert!(!kinds.contains(&EventKind::Unreachable));
}

#[test]
fn a_target_behind_a_long_wall_is_reached_round_its_end() {
    // A wall across the way, 12 m long, open at its upper end only.
    let text = r#"
[sim]
duration = 150.0
[navigation]
map = "known"
[[obstacles]]
kind = "polygon"
points = [[6.0, -8.0], [6.4, -8.0], [6.4, 4.0], [6.0, 4.0]]
[[squads]]
robots = 3
spawn = { kind = "random", min = [-2.0, -1.0], max = [0.0, 1.0] }
target = { path = "fixed", point = [10.0, 0.0] }
"#;
    let (s, kinds) = run(text);
    assert!(s.caught, "{kinds:?}");
    assert!(!s.unreachable);
    assert_eq!(s.collisions, 0);
    assert!(!kinds.contains(&EventKind::Unreachable));
}

/// A cul-de-sac: a U open toward the squad, the target behind its back
/// wall, the way round the U's outside 10 m long.
const CUL_DE_SAC: &str = r#"
[sim]
duration = 200.0
[navigation]
map = "MAP"
[[obstacles]]
kind = "polygon"
points = [[8.0, -4.0], [8.4, -4.0], [8.4, 4.0], [8.0, 4.0]]
[[obstacles]]
kind = "polygon"
points = [[3.0, 4.0], [8.4, 4.0], [8.4, 4.4], [3.0, 4.4]]
[[obstacles]]
kind = "polygon"
points = [[3.0, -4.4], [8.4, -4.4], [8.4, -4.0], [3.0, -4.0]]
[[squads]]
robots = 3
spawn = { kind = "random", min = [-2.0, -1.0], max = [0.0, 1.0] }
target = { path = "fixed", point = [12.0, 0.0] }
"#;

#[test]
fn a_sensed_map_gets_out_of_a_cul_de_sac_it_had_not_seen() {
    let (s, kinds) = run(&CUL_DE_SAC.replace("MAP", "sensed"));
    assert!(s.caught, "{kinds:?}");
    assert!(!s.unreachable);
    assert_eq!(s.collisions, 0);
    // Known from the start, the way round is taken at once: sooner.
    let (k, _) = run(&CUL_DE_SAC.replace("MAP", "known"));
    assert!(k.caught);
    assert!(
        k.catch_time.unwrap() < s.catch_time.unwrap(),
        "known {:?} vs sensed {:?}",
        k.catch_time,
        s.catch_time
    );
}

#[test]
fn a_closed_box_is_found_unreachable_on_a_sensed_map_once_its_walls_are_seen() {
    // It must go round the box to see every wall: longer than the 20 s.
    let text = BOXED
        .replace("map = \"known\"", "map = \"sensed\"")
        .replace("duration = 20.0", "duration = 120.0");
    let (s, kinds) = run(&text);
    assert!(!s.caught);
    assert!(s.unreachable, "{kinds:?}");
    assert_eq!(s.collisions, 0);
}

#[test]
fn the_baselines_follow_the_same_route_when_there_is_a_map() {
    // The cul-de-sac traps a potential field in its local minimum; the
    // route round it takes the field out, as it does the paper's leader.
    for method in ["potential_field", "behavioural"] {
        let text = |map: &str| {
            CUL_DE_SAC.replace("MAP", map).replace(
                "[navigation]",
                &format!("[method]\nkind = \"{method}\"\n[navigation]"),
            )
        };
        let (lost, _) = run(&text("none"));
        assert!(!lost.caught, "{method} without a map");
        let (s, kinds) = run(&text("known"));
        assert!(s.caught, "{method} on the known map: {kinds:?}");
        assert_eq!(s.collisions, 0, "{method}");
    }
}

#[test]
fn a_gap_the_route_goes_through_but_the_leader_refuses_is_kept_off_the_route() {
    // Two discs 0.49 m apart on the target's line: a cell's centre fits a
    // robot there, so the route goes through; on the spot the gap rule
    // finds it narrower than a robot and its margins and refuses it. The
    // refused gap is blocked on the map and the route goes round.
    for map in ["known", "sensed"] {
        let text = format!(
            r#"
[sim]
duration = 150.0
[method]
cruise_speed = 0.5
[navigation]
map = "{map}"
[[obstacles]]
kind = "circle"
center = [6.0, 1.3021]
radius = 1.0553
[[obstacles]]
kind = "circle"
center = [6.0, -1.3021]
radius = 1.0553
[[squads]]
robots = 10
spawn = {{ kind = "random", min = [-6.5, -2.25], max = [-1.0, 2.25] }}
target = {{ path = "line", from = [2.0, 0.0], to = [18.0, 0.0], speed = 0.4 }}
"#
        );
        let (s, kinds) = run(&text);
        assert!(kinds.contains(&EventKind::GapRefused), "{map}: {kinds:?}");
        assert!(s.caught, "{map}: {kinds:?}");
        assert!(!kinds.contains(&EventKind::Stalled), "{map}: {kinds:?}");
        assert_eq!(s.collisions, 0);
    }
}
