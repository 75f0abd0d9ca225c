//! The carrot a rejoining follower steers for along its route
//! (`RouteAhead::carrot_round_corners`): it stops at a corner rather
//! than cutting across what the route turns round.

use formica_core::controller::RouteAhead;
use formica_core::geometry::Vec2;

fn route(points: &[Vec2]) -> RouteAhead<'_> {
    RouteAhead {
        points,
        lookahead_m: 1.5,
    }
}

#[test]
fn the_carrot_stops_at_a_corner_and_carries_on_once_it_is_passed() {
    // East 1 m, then north 3 m: a right-angle corner at (1, 0).
    let pts = [
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 3.0),
    ];
    let r = route(&pts);
    let at = Vec2::new(0.2, 0.0);
    // Pure pursuit cuts the corner: 0.8 m to it, 0.7 m up the next leg.
    let cut = r.carrot(at).unwrap();
    assert!((cut - Vec2::new(1.0, 0.7)).length() < 1e-12, "{cut:?}");
    let round = r.carrot_round_corners(at, 0.3).unwrap();
    assert!((round - Vec2::new(1.0, 0.0)).length() < 1e-12, "{round:?}");
    // Within 0.3 m of the corner it counts as passed: up the next leg.
    let near = r.carrot_round_corners(Vec2::new(0.85, 0.0), 0.3).unwrap();
    assert!((near - Vec2::new(1.0, 1.5)).length() < 1e-12, "{near:?}");
}

#[test]
fn a_gentle_bend_is_looked_past_and_the_end_in_reach_gives_none() {
    // A 10° bend: no corner to stop at.
    let b = 10f64.to_radians();
    let pts = [
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0 + 5.0 * b.cos(), 5.0 * b.sin()),
    ];
    let r = route(&pts);
    let c = r.carrot_round_corners(Vec2::new(0.5, 0.0), 0.3).unwrap();
    assert_eq!(Some(c), r.carrot(Vec2::new(0.5, 0.0)));
    let end = r.carrot_round_corners(pts[2] - Vec2::new(1.0 * b.cos(), 1.0 * b.sin()), 0.3);
    assert_eq!(end, None, "the route's end within the lookahead");
}
