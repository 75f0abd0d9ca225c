//! The output contract: `trace.csv` (or `trace.bin`), `target.csv`,
//! `events.csv`, `world.json` and `summary.json` in a run folder, written
//! the same way by the command line and the Python package ([`record`]),
//! and read back by the pictures, `check`, `export` ([`read`]). One module
//! writes and reads: the rows are types of [`rows`], the packed trace is
//! [`binary`], the JSON files are here.
//!
//! Nothing half-written ever looks complete: each file is written under a
//! `.tmp` name and renamed when whole, and `summary.json`, written last, is
//! removed first when a run starts in an existing folder. A folder without
//! `summary.json` holds an unfinished run.

pub mod binary;
pub mod read;
pub mod record;
pub mod rows;

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use formica_core::metrics::Summary;
use formica_core::simulation::Simulation;
use formica_core::world::Obstacle;
use serde_json::{json, Value};

use crate::Scenario;

pub use binary::{role_code, BIN_F32_COLUMNS, BIN_MAGIC, BIN_ROLES, BIN_ROW_BYTES};
pub use read::{read, ReadError, RunFiles};
pub use record::{
    auto_format, formation_codes, RunRecorder, TraceFormat, TraceOptions, AUTO_BINARY_ROWS,
};
pub use rows::{
    EstimateRow, EventRow, Frame, Row, ScanRow, TargetRow, ESTIMATE_COLUMNS, SCAN_COLUMNS,
};

/// The files of a run folder.
pub const TRACE_CSV: &str = "trace.csv";
pub const TRACE_BIN: &str = "trace.bin";
pub const TARGET_CSV: &str = "target.csv";
pub const EVENTS_CSV: &str = "events.csv";
/// Each robot's estimate of its pose (with `[localization]` other than
/// the truth): [`EstimateRow`]s.
pub const ESTIMATE_CSV: &str = "estimate.csv";
/// What each leader read, beam by beam, at the sampled times
/// ([`ScanRow`]s; at most [`SCAN_ROWS`] in all, so every few frames on a
/// long run of many squads).
pub const SCANS_CSV: &str = "scans.csv";
/// The most rows `scans.csv` is planned to hold (about 20 MB).
pub const SCAN_ROWS: u64 = 1_000_000;
/// Its picture: each robot's estimate error with its 3-sigma band.
pub const LOCALIZATION_PNG: &str = "localization.png";
pub const WORLD_JSON: &str = "world.json";
pub const SUMMARY_JSON: &str = "summary.json";

type Result<T> = std::io::Result<T>;

/// `e` with what was being done to which file in front of its message.
fn context(e: std::io::Error, what: &str, path: &Path) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{what} {}: {e}", path.display()))
}

/// A file written under a temporary name and renamed into place, through
/// a writer `W` (buffered, or a CSV writer). One dropped uncommitted (an
/// error on the way, a full disk) removes its temporary file: a failed run
/// leaves nothing behind.
pub struct AtomicFile<W = BufWriter<File>> {
    tmp: Temporary,
    path: PathBuf,
    out: W,
}

/// A temporary file's name, removed when dropped unless it was renamed.
struct Temporary(Option<PathBuf>);

impl Temporary {
    fn path(&self) -> &Path {
        self.0.as_deref().unwrap_or(Path::new(""))
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            let _ = fs::remove_file(p);
        }
    }
}

/// A writer whose file an [`AtomicFile`] commits: it flushes and hands
/// the file back.
pub trait IntoFile {
    fn into_file(self) -> std::result::Result<File, std::io::Error>;
}

impl IntoFile for BufWriter<File> {
    fn into_file(self) -> std::result::Result<File, std::io::Error> {
        self.into_inner().map_err(|e| e.into_error())
    }
}

impl IntoFile for csv::Writer<File> {
    fn into_file(self) -> std::result::Result<File, std::io::Error> {
        self.into_inner().map_err(|e| e.into_error())
    }
}

/// `path`'s temporary name, and the file opened under it.
fn temporary(path: &Path) -> Result<(Temporary, File)> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let tmp = path.with_extension(format!("{ext}.tmp"));
    let f = File::create(&tmp).map_err(|e| context(e, "cannot create", &tmp))?;
    Ok((Temporary(Some(tmp)), f))
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<AtomicFile> {
        let (tmp, f) = temporary(path)?;
        let path = path.to_path_buf();
        Ok(AtomicFile {
            tmp,
            path,
            out: BufWriter::new(f),
        })
    }
}

impl AtomicFile<csv::Writer<File>> {
    /// A CSV file; the caller writes its header (the rows' own fields).
    pub fn csv(path: &Path) -> Result<Self> {
        let (tmp, f) = temporary(path)?;
        let out = csv::WriterBuilder::new().has_headers(false).from_writer(f);
        Ok(AtomicFile {
            tmp,
            path: path.to_path_buf(),
            out,
        })
    }
}

impl<W: IntoFile> AtomicFile<W> {
    pub fn writer(&mut self) -> &mut W {
        &mut self.out
    }

    /// The file's name once committed (for messages).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes, syncs and renames the file into place.
    pub fn commit(self) -> Result<()> {
        let mut tmp = self.tmp;
        let f = self
            .out
            .into_file()
            .map_err(|e| context(e, "cannot write", tmp.path()))?;
        f.sync_all().ok();
        fs::rename(tmp.path(), &self.path).map_err(|e| {
            let to = format!("cannot rename {} to", tmp.path().display());
            context(e, &to, &self.path)
        })?;
        tmp.0 = None;
        Ok(())
    }
}

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_json(path: &Path, value: &Value) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    serde_json::to_writer_pretty(f.writer(), value).map_err(std::io::Error::other)?;
    writeln!(f.writer())?;
    f.commit()
}

fn obstacle_json(o: &Obstacle) -> Value {
    match o {
        Obstacle::Circle { center, radius } => {
            json!({"kind": "circle", "center": [center.x, center.y], "radius": radius})
        }
        Obstacle::Polygon { points } => {
            json!({"kind": "polygon", "points": points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()})
        }
        Obstacle::Segment { a, b } => {
            json!({"kind": "segment", "from": [a.x, a.y], "to": [b.x, b.y]})
        }
    }
}

/// `world.json`: what a reader of the trace needs to judge it.
pub fn world_json(sim: &Simulation, scenario: &Scenario) -> Value {
    let cfg = sim.config();
    let mut top = serde_json::Map::new();
    let squads: Vec<Value> = sim
        .squads()
        .iter()
        .zip(&cfg.squads)
        .map(|(sq, spec)| {
            let mut forms = serde_json::Map::new();
            for f in sq.formations.iter() {
                let slots: Vec<[f64; 2]> = f.slots.iter().map(|s| [s.range, s.bearing]).collect();
                top.entry(f.name.clone()).or_insert_with(|| json!(slots));
                forms.insert(f.name.clone(), json!(slots));
            }
            let schedule: Vec<Value> = spec
                .schedule
                .iter()
                .map(|k| {
                    json!({"t": k.t, "scale": k.scale, "rotation": k.rotation,
                           "formation": k.formation.map(|i| sq.formations[i].name.clone())})
                })
                .collect();
            json!({
                "name": sq.name,
                "robots": sq.members.iter().map(|r| r.0).collect::<Vec<_>>(),
                "formation": sq.formations[spec.cruise].name,
                "crossing_formation": sq.formations[spec.crossing].name,
                "formations": forms,
                "schedule": schedule,
                "target_path": format!("{:?}", sq.target.path),
            })
        })
        .collect();
    json!({
        "scenario": scenario.name,
        "expect": serde_json::to_value(&scenario.expect).unwrap_or(Value::Null),
        "method": sim.method_name(),
        "robot_radius": cfg.robot.radius,
        "catch_radius": cfg.catch_radius,
        "dt": cfg.dt,
        "v_max": cfg.robot.limits.v_max,
        "omega_max": cfg.robot.limits.omega_max,
        "accel_max": cfg.robot.limits.accel_max,
        "seed": cfg.seed,
        "sensor": {"rays": cfg.robot.sensor.rays, "fov": cfg.robot.sensor.fov, "range": cfg.robot.sensor.max_range},
        "obstacles": cfg.obstacles.iter().map(obstacle_json).collect::<Vec<_>>(),
        "formations": Value::Object(top),
        "squads": squads,
    })
}

/// FNV-1a, 64 bits: a stable fingerprint of the scenario text.
pub fn scenario_hash(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Times as the files print them: a step's time is `steps × dt`, which in
/// binary floating point is 47.300000000000004 for 946 × 0.05 s; printed
/// at `dt`'s decimals it is the 47.3 it stands for. Only what is written
/// is rounded (the run's own clock, and its traces' hashes, keep every
/// bit); a `dt` of more than nine decimals leaves times as they are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepClock {
    /// 10^d for `dt`'s d decimals.
    scale: Option<f64>,
}

impl StepClock {
    pub fn new(dt: f64) -> StepClock {
        let scale = (0..=9).map(|d| 10f64.powi(d)).find(|&p| {
            let steps = dt * p;
            steps.is_finite() && (steps - steps.round()).abs() <= 1e-6
        });
        StepClock { scale }
    }

    /// `t` at the step's precision.
    pub fn time(&self, t: f64) -> f64 {
        match self.scale {
            Some(p) if t.is_finite() && (t * p).abs() < 1e15 => (t * p).round() / p,
            _ => t,
        }
    }
}

/// `summary.json`: the outcome, with what it came from.
pub fn summary_json(s: &Summary, sc: &Scenario, hash: &str, wall_s: f64) -> Value {
    let finite = |x: f64| if x.is_finite() { json!(x) } else { json!(null) };
    let clock = StepClock::new(sc.config.dt);
    let at = |t: Option<f64>| t.map(|t| clock.time(t));
    let mut out = json!({
        "scenario": sc.name,
        "caught": s.caught,
        "catch_time": at(s.catch_time),
        "squad_catch_times": s.squad_catch_times.iter().map(|&t| at(t)).collect::<Vec<_>>(),
        "collisions": s.collisions,
        "min_obstacle_clearance": finite(s.min_obstacle_clearance),
        // Centre to centre; the gap between the discs, surface to surface
        // as `min_obstacle_clearance` is, beside it.
        "min_robot_separation": finite(s.min_separation),
        "min_robot_gap": finite(s.min_separation - 2.0 * sc.config.robot.radius),
        "formation_rms_error": s.formation_rms,
        "formation_rms_error_settled": s.formation_rms_settled,
        "formation_max_error_settled": s.max_settled_rms,
        "path_length_total": s.path_length_total,
        "path_lengths": s.path_length,
        "control_effort": s.control_effort,
        "stalled": s.stalled,
        "unreachable": s.unreachable,
        "crossings": s.crossings,
        "formation_switches": s.formation_switches,
        "steps": s.steps,
        "sim_time": clock.time(s.sim_time),
        "wall_time_s": wall_s,
        "seed": sc.config.seed,
        "scenario_hash": hash,
    });
    if let Some(l) = s.localization {
        out["localization"] = json!({
            "rms_position_error": l.rms_position_error_m,
            "max_position_error": l.max_position_error_m,
            "mean_nees": finite(l.mean_nees),
            "within_3_sigma": l.within_3_sigma,
            "samples": l.samples,
        });
    }
    out
}

/// Every file a run writes into its folder (`formica run`, its pictures
/// and exports): what an earlier run left there, and the `.tmp` files of
/// an interrupted one, are removed before a new run begins. Nothing else
/// in the folder is touched.
pub const RUN_FILES: [&str; 21] = [
    SUMMARY_JSON,
    WORLD_JSON,
    TRACE_CSV,
    TRACE_BIN,
    "target.csv",
    "events.csv",
    ESTIMATE_CSV,
    SCANS_CSV,
    LOCALIZATION_PNG,
    "trajectories.png",
    "trajectories.svg",
    "formation_error.png",
    "formation_error.svg",
    "posture_error.png",
    "posture_error.svg",
    "lyapunov.png",
    "lyapunov.svg",
    "curves.png",
    "curves.svg",
    "animation.gif",
    "viewer.html",
];

/// Prepares run folder `dir` for a new run: creates it, removes first an
/// earlier `summary.json` (which must not vouch for this run's files),
/// then every other file an earlier run wrote there ([`RUN_FILES`],
/// `run.mcap`, and their `.tmp` files), and writes `world.json`.
pub fn begin(dir: &Path, sim: &Simulation, scenario: &Scenario) -> Result<()> {
    fs::create_dir_all(dir).map_err(|e| context(e, "cannot create", dir))?;
    for name in RUN_FILES.iter().chain(&["run.mcap"]) {
        let path = dir.join(name);
        let tmp = dir.join(format!("{name}.tmp"));
        for p in [path, tmp] {
            if p.exists() {
                fs::remove_file(&p).map_err(|e| context(e, "cannot remove", &p))?;
            }
        }
    }
    write_json(&dir.join(WORLD_JSON), &world_json(sim, scenario))
}

#[cfg(test)]
mod tests {
    use super::{AtomicFile, StepClock};
    use std::io::Write;

    #[test]
    fn an_atomic_file_dropped_uncommitted_leaves_nothing() {
        let dir = std::env::temp_dir().join(format!("formica-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trace.csv");
        let tmp = dir.join("trace.csv.tmp");
        let mut f = AtomicFile::create(&path).unwrap();
        f.writer().write_all(b"t,id\n").unwrap();
        assert!(tmp.exists(), "written under its temporary name");
        drop(f);
        assert!(
            !tmp.exists() && !path.exists(),
            "an error on the way left a file"
        );
        let mut f = AtomicFile::create(&path).unwrap();
        f.writer().write_all(b"t,id\n").unwrap();
        f.commit().unwrap();
        assert!(!tmp.exists());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "t,id\n");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_steps_time_prints_at_the_steps_decimals() {
        for (dt, decimals) in [(0.05, 2), (0.1, 1), (0.025, 3), (1.0, 0), (0.001, 3)] {
            let clock = StepClock::new(dt);
            for k in 0..20_000u64 {
                let t = clock.time(k as f64 * dt);
                let text = format!("{t}");
                let shown = text.split('.').nth(1).map_or(0, str::len);
                assert!(shown <= decimals, "dt {dt}, step {k}: {text}");
                assert!(
                    (t - k as f64 * dt).abs() < 1e-9,
                    "dt {dt}, step {k}: {text}"
                );
            }
        }
        // 946 steps of 0.05 s: 47.300000000000004 in binary, 47.3 printed.
        assert_eq!(format!("{}", 946.0 * 0.05), "47.300000000000004");
        assert_eq!(
            format!("{}", StepClock::new(0.05).time(946.0 * 0.05)),
            "47.3"
        );
        // A step of no short decimal leaves times as they are.
        let third = StepClock::new(1.0 / 3.0);
        assert_eq!(third.time(7.0 / 3.0).to_bits(), (7.0f64 / 3.0).to_bits());
        assert!(StepClock::new(0.05).time(f64::NAN).is_nan());
    }
}
