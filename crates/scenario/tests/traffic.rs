//! Squads among squads (issue #16): what one leader hears of the others
//! (the gaps they cross, where they are bound) goes by radio, so
//! `[noise] comm_range` bounds it: out of range, a squad takes no lane in
//! a gap another crosses and joins no ring.

use formica_core::events::Event;
use formica_core::simulation::Simulation;

fn events(text: &str) -> Vec<Event> {
    let sc =
        formica_scenario::parse(text, "traffic.toml", "traffic").unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(sc.config);
    let mut out = Vec::new();
    while !sim.done() {
        sim.step();
        out.extend(sim.drain_events());
    }
    out
}

/// `scenarios/squads-gap-lanes.toml` with `extra` added at its top.
fn lanes_with(extra: &str) -> String {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/squads-gap-lanes.toml"
    );
    let text = std::fs::read_to_string(file).unwrap();
    // The `[expect]` table is the file's last: the run needs none.
    let body = text.split("[expect]").next().unwrap();
    format!("{extra}\n{body}")
}

#[test]
fn a_lane_is_taken_only_where_the_other_leader_is_heard() {
    let in_lane = |evs: &[Event]| {
        evs.iter()
            .filter(|e| e.detail.contains("in the lane on the right"))
            .count()
    };
    let heard = events(&lanes_with(""));
    assert!(in_lane(&heard) >= 1, "{heard:?}");
    // 0.5 m of radio: the other leader's claim, on a gap 4 m off when it
    // is made, is never heard (the followers hear little either: only the
    // leaders are looked at here).
    let deaf = lanes_with("").replacen("[sim]", "[noise]\ncomm_range = 0.5\n\n[sim]", 1);
    let deaf = events(&deaf);
    assert_eq!(in_lane(&deaf), 0, "{deaf:?}");
}
