//! Found by cargo-fuzz: a circle of radius ~2·10⁶¹ made the obstacle grid
//! allocate one list per cell of a 4096×4096 grid and push the circle into
//! every one, and the fuzzer died of memory. Guarded: the grid's cell count
//! is bounded by the number of obstacles, whatever area they span.

use formica_core::geometry::{Ray, Vec2};
use formica_core::world::{Obstacle, World};

#[test]
fn an_enormous_obstacle_builds_a_small_grid() {
    let w = World::new(vec![
        Obstacle::Circle {
            center: Vec2::new(6.0, 1.2),
            radius: 2e61,
        },
        Obstacle::Circle {
            center: Vec2::new(6.0, -1.2),
            radius: 1.0,
        },
    ]);
    let hit = w.cast_ray(
        &Ray {
            origin: Vec2::new(0.0, 0.0),
            dir: Vec2::new(1.0, 0.0),
        },
        5.0,
    );
    assert!(
        hit.is_some(),
        "inside the huge circle every ray hits at once"
    );
    assert!(w.clearance(Vec2::new(0.0, 0.0)) < 0.0);
}
