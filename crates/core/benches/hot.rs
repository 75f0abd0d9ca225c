//! Criterion benches for the hot functions: a ray cast among 2,000
//! obstacles, a range scan, the safety filter, the gradient step with
//! tracking, the neighbour grid, the column kernel, one step of a 1,000-robot
//! swarm, and a route across a 100 m world of 2,000 obstacles.
//! Run with `cargo bench -p formica-core --features bench`; recorded figures are in
//! docs/performance.md.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use formica_core::avoidance::safety::{filter, SafetyParams, Situation};
use formica_core::columns::{self, FollowerColumns, KernelParams};
use formica_core::drive::{drive, DriveMode, DriveParams, Surroundings};
use formica_core::formation::{gradient, Slot};
use formica_core::geometry::{Aabb, Ray, Vec2};
use formica_core::navigation::{ClearanceMap, Planner, RouteParams};
use formica_core::rng::Rng;
use formica_core::robot::{Command, Limits, Pose, RobotId};
use formica_core::sensing::{Neighbour, RangeSensor, RobotGrid};
use formica_core::tracking::{kanayama, posture_error, Gains, Reference};
use formica_core::world::{Obstacle, World};

fn field(n: usize, side: f64) -> World {
    let mut rng = Rng::new(1);
    World::new(
        (0..n)
            .map(|_| Obstacle::Circle {
                center: Vec2::new(rng.uniform(-side, side), rng.uniform(-side, side)),
                radius: rng.uniform(0.5, 2.0),
            })
            .collect(),
    )
}

fn sensing(c: &mut Criterion) {
    let world = field(2000, 300.0);
    let mut rng = Rng::new(2);
    let rays: Vec<Ray> = (0..1024)
        .map(|_| Ray {
            origin: Vec2::new(rng.uniform(-300.0, 300.0), rng.uniform(-300.0, 300.0)),
            dir: Vec2::from_angle(rng.uniform(-std::f64::consts::PI, std::f64::consts::PI)),
        })
        .collect();
    let mut k = 0;
    c.bench_function("ray cast, 2000 obstacles, 5 m", |b| {
        b.iter(|| {
            k = (k + 1) % rays.len();
            black_box(world.cast_ray(&rays[k], 5.0))
        })
    });
    let sensor = RangeSensor::default();
    let mut out = Vec::new();
    c.bench_function("range scan, 91 rays", |b| {
        b.iter(|| {
            k = (k + 1) % rays.len();
            sensor.scan(
                &world,
                Pose {
                    pos: rays[k].origin,
                    theta: 0.3,
                },
                &mut out,
            );
            black_box(out.len())
        })
    });
    let mut near = Vec::new();
    c.bench_function("obstacle surfaces within 1 m, 2000 obstacles", |b| {
        b.iter(|| {
            k = (k + 1) % rays.len();
            world.surface_near(rays[k].origin, 1.0, &mut near);
            black_box(near.len())
        })
    });
    c.bench_function("obstacle clearance within 1.5 m, 2000 obstacles", |b| {
        b.iter(|| {
            k = (k + 1) % rays.len();
            black_box(world.clearance_within(rays[k].origin, 1.5))
        })
    });
    let positions: Vec<Vec2> = (0..10_000)
        .map(|_| Vec2::new(rng.uniform(-500.0, 500.0), rng.uniform(-500.0, 500.0)))
        .collect();
    let mut grid = RobotGrid::default();
    c.bench_function("neighbour grid rebuild, 10k robots", |b| {
        b.iter(|| grid.rebuild(black_box(&positions), 1.5))
    });
    // RVO2's dense disk: a square lattice of spacing 4, the ten nearest
    // within 15 m, cells of 3.75 m.
    let lattice: Vec<Vec2> = (0..10_000)
        .map(|i| Vec2::new(4.0 * (i % 100) as f64, 4.0 * (i / 100) as f64))
        .collect();
    let mut dense = RobotGrid::default();
    dense.rebuild(&lattice, 3.75);
    let mut best = Vec::with_capacity(11);
    let mut k = 0;
    c.bench_function("ten nearest of 10k on a lattice, 15 m", |b| {
        b.iter(|| {
            k = (k + 7919) % lattice.len();
            dense.nearest(lattice[k], 15.0, 10, k, &mut best);
            black_box(best.len())
        })
    });
}

/// `n` robots on a square lattice of spacing 3.2 m, `per_row` a row, each
/// shaken by up to 0.1 m: a crowd packed as RVO2's disk packs.
fn shaken_lattice(rng: &mut Rng, n: usize, per_row: usize) -> Vec<Vec2> {
    (0..n)
        .map(|i| {
            Vec2::new(
                3.2 * (i % per_row) as f64 + rng.uniform(-0.1, 0.1),
                3.2 * (i / per_row) as f64 + rng.uniform(-0.1, 0.1),
            )
        })
        .collect()
}

/// The packed crowd: a lattice of spacing 3.2 shaken by up to 0.1 m, the
/// ten nearest within 15 m, and within the distance last step's ten give.
fn crowd_neighbours(c: &mut Criterion) {
    let pts = shaken_lattice(&mut Rng::new(9), 10_000, 100);
    let mut grid = RobotGrid::default();
    grid.rebuild(&pts, 3.75);
    let mut best = Vec::with_capacity(11);
    let bound: Vec<f64> = (0..pts.len())
        .map(|i| {
            grid.nearest(pts[i], 15.0, 10, i, &mut best);
            best.last().map_or(15.0, |b| b.0.sqrt() * (1.0 + 1e-12))
        })
        .collect();
    let mut k = 0;
    c.bench_function("ten nearest of 10k, shaken lattice, 15 m", |b| {
        b.iter(|| {
            k = (k + 7919) % pts.len();
            grid.nearest(pts[k], 15.0, 10, k, &mut best);
            black_box(best.len())
        })
    });
    c.bench_function("ten nearest of 10k, shaken lattice, bounded", |b| {
        b.iter(|| {
            k = (k + 7919) % pts.len();
            grid.nearest(pts[k], bound[k], 10, k, &mut best);
            black_box(best.len())
        })
    });
}

/// The crowd's per-robot work after the neighbour search: the drive law
/// (sliding round ten neighbours) and the safety filter, robot after
/// robot of a shaken packed lattice, so that the branches meet varied
/// data as they do in a crowd.
fn crowd_control(c: &mut Criterion) {
    let mut rng = Rng::new(17);
    let n = 2000;
    let pts = shaken_lattice(&mut rng, n, 50);
    let heading: Vec<f64> = (0..n).map(|_| rng.uniform(-3.1, 3.1)).collect();
    let mut grid = RobotGrid::default();
    grid.rebuild(&pts, 3.75);
    let mut best = Vec::new();
    let lists: Vec<Vec<Neighbour>> = (0..n)
        .map(|i| {
            grid.nearest(pts[i], 15.0, 10, i, &mut best);
            best.iter()
                .map(|&(_, k)| Neighbour {
                    id: RobotId(k),
                    pos: pts[k as usize],
                    active: true,
                    vel: Vec2::ZERO,
                    squad: formica_core::robot::SquadId(0),
                })
                .collect()
        })
        .collect();
    let limits = Limits {
        v_max: 2.0,
        omega_max: 4.0,
        accel_max: None,
        turn_accel_max: None,
    };
    let params = SafetyParams::default();
    let drive_params = DriveParams {
        slide_range_m: 2.0,
        contact_gap_m: 0.25,
        ..DriveParams::default()
    };
    let mut k = 0;
    let mut modes = vec![DriveMode::default(); n];
    c.bench_function(
        "drive law + safety filter, shaken crowd, 10 neighbours",
        |b| {
            b.iter(|| {
                k = (k + 7919) % n;
                let pose = Pose::new(pts[k].x, pts[k].y, heading[k]);
                let goal = Reference {
                    pose: Pose::new(-pts[k].x, -pts[k].y, heading[k]),
                    v: 0.0,
                    omega: 0.0,
                };
                let env = Surroundings {
                    radius: 1.5,
                    near: &[],
                    neighbours: &lists[k],
                };
                let (want, _) = drive(&mut modes[k], pose, &goal, 2.0, &env, &drive_params);
                let at = Situation {
                    pose,
                    radius: 1.5,
                    prev: Command::STOP,
                    limits: &limits,
                    dt: 0.25,
                    near: &[],
                    neighbours: &lists[k],
                };
                black_box(filter(
                    &params,
                    &at,
                    limits.clamp(want, Command::STOP, 0.25),
                ))
            })
        },
    );
}

fn control(c: &mut Criterion) {
    let limits = Limits::default();
    let params = SafetyParams::default();
    let neighbours: Vec<Neighbour> = (0..8)
        .map(|i| Neighbour {
            id: RobotId(i),
            pos: Vec2::from_polar(i as f64 * 0.8, 0.6),
            active: true,
            vel: Vec2::ZERO,
            squad: formica_core::robot::SquadId(0),
        })
        .collect();
    let at = Situation {
        pose: Pose::new(0.0, 0.0, 0.2),
        radius: 0.15,
        prev: Command::STOP,
        limits: &limits,
        dt: 0.05,
        near: &[],
        neighbours: &neighbours,
    };
    c.bench_function("safety filter, 8 neighbours", |b| {
        b.iter(|| black_box(filter(&params, black_box(&at), Command::new(0.8, 0.4))))
    });
    let goal = Slot::new(2.0, 2.618);
    let leader = Pose::new(1.0, 2.0, 0.4);
    let mut s = Slot::new(1.0, 0.5);
    c.bench_function("gradient step + eq 15 + tracking law", |b| {
        b.iter(|| {
            s = gradient::step(s, goal, 0.05);
            let d = gradient::desired_point(leader, s);
            let e = posture_error(
                Pose::new(0.0, 0.0, 0.0),
                Pose {
                    pos: d,
                    theta: leader.theta,
                },
            );
            black_box(kanayama(e, 0.5, 0.1, Gains::default()))
        })
    });
}

/// The column kernel on 1,000 followers: the lanes this processor runs,
/// the 4-lane baseline (SSE2) and one robot at a time.
fn columns(c: &mut Criterion) {
    let mut cols = FollowerColumns::default();
    for i in 0..1000 {
        cols.push(
            Pose::new((i % 40) as f64, (i / 40) as f64, 0.1),
            Slot::new(1.0, 0.5),
            Slot::new(2.0 + (i % 7) as f64 * 0.3, 2.6 - (i % 11) as f64 * 0.5),
        );
    }
    let p = KernelParams {
        alpha: 0.05,
        v_r: 0.5,
        omega_r: 0.0,
        gains: Gains::default(),
        v_max: 1.0,
        omega_max: 2.0,
        dt: 0.05,
    };
    let leader = Pose::new(0.0, 0.0, 0.3);
    let name = format!(
        "column kernel, 1000 followers ({})",
        columns::instructions()
    );
    c.bench_function(&name, |b| {
        b.iter(|| black_box(columns::step(&mut cols, leader, &p)))
    });
    c.bench_function("column kernel, 1000 followers (baseline, 4 lanes)", |b| {
        b.iter(|| black_box(columns::step_lanes::<4>(&mut cols, leader, &p)))
    });
    c.bench_function("column kernel, 1000 followers (one at a time)", |b| {
        b.iter(|| columns::step_scalar(&mut cols, leader, &p))
    });
}

/// A route across a 100 m x 100 m world of 2,000 discs (radius 0.2-0.8
/// m, about a sixth of the ground), on the clearance map `of` draws for
/// it (0.2 m cells), from one corner to the other (issue #15 asks for
/// under 10 ms); and the map itself.
fn route(c: &mut Criterion) {
    let mut rng = Rng::new(15);
    let obstacles: Vec<Obstacle> = (0..2000)
        .map(|_| Obstacle::Circle {
            center: Vec2::new(rng.uniform(2.0, 98.0), rng.uniform(2.0, 98.0)),
            radius: rng.uniform(0.2, 0.8),
        })
        .collect();
    let world = World::new(obstacles);
    let region = Aabb::around([Vec2::ZERO, Vec2::new(100.0, 100.0)]);
    let map = ClearanceMap::of(&world, region, 2.0);
    let p = RouteParams::new(0.25, 1.3);
    let (from, to) = (Vec2::new(1.0, 1.0), Vec2::new(99.0, 99.0));
    let mut planner = Planner::default();
    assert!(
        planner.plan(&map, from, to, &p).is_some(),
        "the bench world has a route"
    );
    c.bench_function("route across 100 m x 100 m, 2000 discs, 0.2 m cells", |b| {
        b.iter(|| black_box(planner.plan(&map, from, to, &p)))
    });
    let mut g = c.benchmark_group("clearance map");
    g.sample_size(10);
    g.bench_function("100 m x 100 m, 2000 discs, 0.2 m cells", |b| {
        b.iter(|| black_box(ClearanceMap::of(&world, region, 2.0)))
    });
    g.finish();
}

criterion_group!(
    benches,
    sensing,
    crowd_neighbours,
    crowd_control,
    control,
    columns,
    route
);
criterion_main!(benches);
