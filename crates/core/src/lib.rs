//! formica-core: the simulation of "Formation Control and Obstacle
//! Avoidance in Swarm Robots" and what it needs, with no file I/O.
//!
//! One module per concept of the paper:
//!
//! | module | paper |
//! | --- | --- |
//! | [`robot`] | eqs 1-3, 7-9: the unicycle, exact arc integration |
//! | [`target`] | section 2: the target on y = 4 sin(x)/(0.95x) and other paths |
//! | [`tracking`] | eqs 4-6: posture error, tracking law, Lyapunov function |
//! | [`formation`] | section 4.1: slots (eq 10), gradient step (eqs 11-15), assignment |
//! | [`avoidance`] | section 4.2: gap rule (eqs 16-21), crossing, safety layer |
//! | [`controller`] | the method as a trait, with limit and safety wrappers |
//! | [`baseline`] | the methods it is compared with: potential field, motor schemas |
//! | [`simulation`] | the loop: sense, decide, communicate, control, integrate |

pub mod avoidance;
pub mod baseline;
#[cfg(feature = "bench")]
pub mod columns;
pub mod config;
pub mod controller;
pub mod drive;
pub mod events;
pub mod formation;
pub mod geometry;
pub mod localization;
pub mod metrics;
pub mod navigation;
pub mod rng;
pub mod robot;
pub mod sensing;
pub mod simulation;
pub mod spawn;
pub mod target;
pub mod tracking;
pub mod world;

/// Runs `f` on a thread of rayon's global pool (build that first, to
/// choose its size), so that a simulation stepped inside starts its
/// parallel phases from within the pool: with few robots a phase is then a
/// call, not a hand-off to a sleeping worker and back (two context
/// switches a phase, which cost more than the phase). Results do not
/// depend on it.
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}
