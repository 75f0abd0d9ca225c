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
/// Bytes of a scenario or sweep file (a million obstacles written out fit).
pub const FILE_BYTES: u64 = 256 << 20;
/// Bytes of a results table a command reads whole (`compare`, `merge`).
pub const TABLE_BYTES: u64 = 4 << 30;

/// The text of the file at `path`, read whole but no further than `limit`
/// bytes: a larger file, or a device that never ends (`/dev/zero`), is an
/// error saying the limit (reading it would otherwise never end, or fill
/// the memory).
pub fn read_text(path: &std::path::Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than the {} MiB a file may be", limit >> 20),
        ));
    }
    String::from_utf8(bytes).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        )
    })
}
