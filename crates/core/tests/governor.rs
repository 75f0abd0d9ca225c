//! The leader's governor: it waits for followers off their slots, not
//! for those that have dropped out and come back on their own routes.

use formica_core::controller::{Paper, Report};
use formica_core::geometry::Vec2;

fn report(slot_error: f64, rejoining: bool) -> Report {
    Report {
        pos: Vec2::ZERO,
        slot_error,
        rejoining,
    }
}

#[test]
fn the_leader_waits_for_followers_off_their_slots_not_for_those_rejoining() {
    let paper = Paper::default();
    let p = paper.params;
    let on = report(0.1, false);
    assert_eq!(paper.governor(&[on, on]), 1.0, "all on their slots");
    // One far off its slot: the leader slows to its least.
    let off = report(5.0, false);
    assert_eq!(paper.governor(&[on, off]), p.min_speed_factor);
    // Halfway between the wait and stop errors: half speed.
    let mid = report(0.5 * (p.wait_error_m + p.stop_error_m), false);
    assert!((paper.governor(&[on, mid]) - 0.5).abs() < 1e-12);
    // The same follower dropped out, on its own route: not waited for.
    let rejoining = report(5.0, true);
    assert_eq!(paper.governor(&[on, rejoining]), 1.0);
}
