//! Every size a scenario or sweep file can ask for, in one place, each
//! checked before anything of that size is allocated (issue #17): a file
//! asking for more is refused with the limit in the message, and these
//! are the numbers `docs/scenario.md` gives.

/// Robots in one `[[squads]]` table.
pub const SQUAD_ROBOTS: u64 = 5_000;
/// Robots in a whole scenario (`[swarm]` or squads).
pub const ROBOTS: u64 = 2_000_000;
/// Obstacles in a whole scenario (listed and `[swarm] obstacles`).
pub const OBSTACLES: u64 = 1_000_000;
/// Points of one polygon (its edges are checked pairwise for crossings).
pub const POLYGON_POINTS: usize = 4_096;
/// Simulated steps of one run (`duration / dt`).
pub const STEPS: f64 = 1e8;
/// Characters of a target's formula.
pub const FORMULA_CHARS: usize = 4_096;
/// Instances of one sweep family, and runs of a whole sweep.
pub const FAMILY_INSTANCES: u32 = 100_000;
pub const SWEEP_RUNS: u64 = 10_000_000;
