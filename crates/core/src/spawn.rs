//! Step A: robots start at random poses in a region, clear of obstacles
//! and of each other.

use crate::geometry::Vec2;
use crate::rng::Rng;
use crate::robot::Pose;
use crate::world::World;

/// Why robots could not be placed.
#[derive(Clone, Debug, PartialEq)]
pub struct SpawnError {
    pub placed: usize,
    pub wanted: usize,
}

/// Where and how robots are placed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    pub min: Vec2,
    pub max: Vec2,
    /// Robot radius, m.
    pub radius: f64,
    /// Least gap between a robot's disc and anything else, m.
    pub gap: f64,
}

/// `n` poses drawn uniformly in the region with headings in [−π, π),
/// each at least `gap` m from the others' discs (and those at `taken`) and
/// from obstacles. Gives up after a bounded number of draws. Linear in `n`:
/// placed robots are kept in a hash grid of one robot diameter plus gap.
pub fn random_poses(
    rng: &mut Rng,
    n: usize,
    region: &Region,
    world: &World,
    taken: &[Vec2],
) -> Result<Vec<Pose>, SpawnError> {
    let Region {
        min,
        max,
        radius,
        gap,
    } = *region;
    let cell = (2.0 * radius + gap).max(1e-6);
    let key = |p: Vec2| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
    let mut grid: std::collections::HashMap<(i64, i64), Vec<Vec2>> =
        std::collections::HashMap::new();
    for &q in taken {
        grid.entry(key(q)).or_default().push(q);
    }
    let clear = |grid: &std::collections::HashMap<(i64, i64), Vec<Vec2>>, p: Vec2| {
        let (cx, cy) = key(p);
        (-1..=1).all(|dx| {
            (-1..=1).all(|dy| {
                grid.get(&(cx + dx, cy + dy))
                    .is_none_or(|v| v.iter().all(|q| q.distance(p) >= cell))
            })
        })
    };
    let mut out: Vec<Pose> = Vec::with_capacity(n);
    let mut tries = 0usize;
    let budget = 1000 * n.max(1);
    while out.len() < n && tries < budget {
        tries += 1;
        let p = Vec2::new(rng.uniform(min.x, max.x), rng.uniform(min.y, max.y));
        let theta = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
        if clear(&grid, p) && world.clearance_within(p, radius + gap + 1.0) >= radius + gap {
            grid.entry(key(p)).or_default().push(p);
            out.push(Pose::new(p.x, p.y, theta));
        }
    }
    if out.len() < n {
        return Err(SpawnError {
            placed: out.len(),
            wanted: n,
        });
    }
    Ok(out)
}
