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
/// from obstacles. Gives up after a bounded number of draws.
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
    let mut out: Vec<Pose> = Vec::with_capacity(n);
    let mut tries = 0usize;
    let budget = 1000 * n.max(1);
    while out.len() < n && tries < budget {
        tries += 1;
        let p = Vec2::new(rng.uniform(min.x, max.x), rng.uniform(min.y, max.y));
        let theta = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
        let clear_of_robots = out
            .iter()
            .map(|q| q.pos)
            .chain(taken.iter().copied())
            .all(|q| q.distance(p) >= 2.0 * radius + gap);
        if clear_of_robots && world.clearance(p) >= radius + gap {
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
