//! The output contract: `trace.csv`, `target.csv`, `events.csv`,
//! `world.json` and `summary.json` in a run folder, written the same way
//! by the command line and the Python package.
//!
//! Nothing half-written ever looks complete: each file is written under a
//! `.tmp` name and renamed when whole, and `summary.json`, written last, is
//! removed first when a run starts in an existing folder. A folder without
//! `summary.json` holds an unfinished run.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use formica_core::events::Event;
use formica_core::metrics::Summary;
use formica_core::simulation::{Recorder, RobotSample, Role, Simulation};
use formica_core::target::TargetState;
use formica_core::world::Obstacle;
use serde_json::{json, Value};

use crate::Scenario;

type Result<T> = std::io::Result<T>;

/// `e` with what was being done to which file in front of its message.
fn context(e: std::io::Error, what: &str, path: &Path) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{what} {}: {e}", path.display()))
}

/// A file written under a temporary name and renamed into place.
pub struct AtomicFile {
    tmp: PathBuf,
    path: PathBuf,
    out: BufWriter<File>,
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<AtomicFile> {
        let tmp = path.with_extension(format!(
            "{}.tmp",
            path.extension().and_then(|e| e.to_str()).unwrap_or("")
        ));
        let f = File::create(&tmp).map_err(|e| context(e, "cannot create", &tmp))?;
        Ok(AtomicFile {
            tmp,
            path: path.to_path_buf(),
            out: BufWriter::new(f),
        })
    }

    pub fn writer(&mut self) -> &mut BufWriter<File> {
        &mut self.out
    }

    /// Flushes, syncs and renames the file into place.
    pub fn commit(self) -> Result<()> {
        let tmp = self.tmp;
        let f = self
            .out
            .into_inner()
            .map_err(|e| context(e.into_error(), "cannot write", &tmp))?;
        f.sync_all().ok();
        fs::rename(&tmp, &self.path).map_err(|e| {
            let to = format!("cannot rename {} to", tmp.display());
            context(e, &to, &self.path)
        })
    }
}

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_json(path: &Path, value: &Value) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    serde_json::to_writer_pretty(f.writer(), value).map_err(std::io::Error::other)?;
    writeln!(f.writer())?;
    f.commit()
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}

/// How the trace is written: every robot or a subset, as CSV or packed
/// binary.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TraceOptions {
    /// Only these robot ids (and every squad's leader of the moment);
    /// `None`: every robot.
    pub robots: Option<Vec<u32>>,
    pub format: TraceFormat,
}

/// The trace file's format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TraceFormat {
    /// `trace.csv`: full precision, any tool reads it.
    #[default]
    Csv,
    /// `trace.bin`: packed rows of [`BIN_ROW_BYTES`] bytes (positions and
    /// the rest as f32, time as f64), about a third of the CSV; the
    /// viewer, the plots, `check` and `export` read it as they read CSV.
    Binary,
}

/// The magic of `trace.bin`, then a little-endian u32 header length, the
/// header (JSON: version, columns, role and formation names), and rows.
pub const BIN_MAGIC: &[u8; 8] = b"FMTRACE1";
/// t f64, squad u32, id u32, role u8, formation u16, then 17 f32 columns.
pub const BIN_ROW_BYTES: usize = 8 + 4 + 4 + 1 + 2 + 17 * 4;
/// The f32 columns of a `trace.bin` row, in order; NaN where the CSV is
/// empty.
pub const BIN_F32_COLUMNS: [&str; 17] = [
    "x", "y", "theta", "v", "omega", "scale", "rotation", "slot_x", "slot_y", "goal_x", "goal_y",
    "xe", "ye", "thetae", "lyapunov", "gap_x", "gap_y",
];
/// Role codes of `trace.bin`.
pub const BIN_ROLES: [&str; 3] = ["leader", "follower", "lost"];

/// Above this many trace rows, `--trace auto` writes binary: the CSV
/// would pass about 1 GB.
pub const AUTO_BINARY_ROWS: u64 = 4_000_000;

/// The format `auto` chooses for a run of `robots` recorded `frames` times.
pub fn auto_format(robots: u64, frames: u64) -> TraceFormat {
    if robots.saturating_mul(frames) > AUTO_BINARY_ROWS {
        TraceFormat::Binary
    } else {
        TraceFormat::Csv
    }
}

/// Every formation name of the run once, and for each squad the index in
/// that table of each of its formations: how `trace.bin` and the Python
/// package code the `formation` column.
pub fn formation_codes(sim: &Simulation) -> (Vec<String>, Vec<Vec<u16>>) {
    let mut table: Vec<String> = Vec::new();
    let codes = sim
        .squads()
        .iter()
        .map(|sq| {
            sq.formations
                .iter()
                .map(|f| match table.iter().position(|m| *m == f.name) {
                    Some(k) => k as u16,
                    None => {
                        table.push(f.name.clone());
                        (table.len() - 1) as u16
                    }
                })
                .collect()
        })
        .collect();
    (table, codes)
}

/// The code of a role in `trace.bin` and the Python package: its index
/// in [`BIN_ROLES`].
pub fn role_code(role: Role) -> u8 {
    match role {
        Role::Leader => 0,
        Role::Follower => 1,
        Role::Lost => 2,
    }
}

/// Streams a run into the files of the output contract.
pub struct RunRecorder {
    trace: AtomicFile,
    format: TraceFormat,
    /// Which robots to record, by id (`None`: all).
    keep: Option<Vec<bool>>,
    target: AtomicFile,
    events: AtomicFile,
    /// Formation names of each squad, by index.
    names: Vec<Vec<String>>,
    /// Binary formation code of each squad's formations.
    codes: Vec<Vec<u16>>,
    error: Option<std::io::Error>,
}

impl RunRecorder {
    /// Every robot, as CSV.
    pub fn create(dir: &Path, sim: &Simulation) -> Result<RunRecorder> {
        RunRecorder::with_options(dir, sim, &TraceOptions::default())
    }

    pub fn with_options(dir: &Path, sim: &Simulation, opts: &TraceOptions) -> Result<RunRecorder> {
        let names: Vec<Vec<String>> = sim
            .squads()
            .iter()
            .map(|s| s.formations.iter().map(|f| f.name.clone()).collect())
            .collect();
        let (table, codes) = formation_codes(sim);
        let trace = match opts.format {
            TraceFormat::Csv => {
                let mut f = AtomicFile::create(&dir.join("trace.csv"))?;
                writeln!(
                    f.writer(),
                    "t,squad,id,role,x,y,theta,v,omega,formation,scale,rotation,slot_x,slot_y,goal_x,goal_y,xe,ye,thetae,lyapunov,gap_x,gap_y"
                )?;
                f
            }
            TraceFormat::Binary => {
                let mut f = AtomicFile::create(&dir.join("trace.bin"))?;
                let columns: Vec<&str> = ["t", "squad", "id", "role", "formation"]
                    .into_iter()
                    .chain(BIN_F32_COLUMNS)
                    .collect();
                let header = json!({
                    "version": 1,
                    "row_bytes": BIN_ROW_BYTES,
                    "columns": columns,
                    "roles": BIN_ROLES,
                    "formations": table,
                })
                .to_string();
                let w = f.writer();
                w.write_all(BIN_MAGIC)?;
                w.write_all(&(header.len() as u32).to_le_bytes())?;
                w.write_all(header.as_bytes())?;
                f
            }
        };
        // The other format's file, from an earlier run, must not be read
        // as this run's.
        let other = match opts.format {
            TraceFormat::Csv => "trace.bin",
            TraceFormat::Binary => "trace.csv",
        };
        if dir.join(other).exists() {
            fs::remove_file(dir.join(other))
                .map_err(|e| context(e, "cannot remove", &dir.join(other)))?;
        }
        let keep = opts.robots.as_ref().map(|ids| {
            let n = sim.poses().len();
            let mut keep = vec![false; n];
            for &id in ids {
                if let Some(k) = keep.get_mut(id as usize) {
                    *k = true;
                }
            }
            keep
        });
        let mut target = AtomicFile::create(&dir.join("target.csv"))?;
        writeln!(target.writer(), "t,squad,x,y,theta,v,omega")?;
        let mut events = AtomicFile::create(&dir.join("events.csv"))?;
        writeln!(events.writer(), "t,squad,id,event,detail")?;
        Ok(RunRecorder {
            trace,
            format: opts.format,
            keep,
            target,
            events,
            names,
            codes,
            error: None,
        })
    }

    fn kept(&self, s: &RobotSample) -> bool {
        self.keep
            .as_ref()
            .is_none_or(|k| s.role == Role::Leader || k.get(s.id.index()).copied().unwrap_or(false))
    }

    fn bin_row(&mut self, s: &RobotSample) -> std::io::Result<()> {
        let mut row = [0u8; BIN_ROW_BYTES];
        row[0..8].copy_from_slice(&s.t.to_le_bytes());
        row[8..12].copy_from_slice(&s.squad.0.to_le_bytes());
        row[12..16].copy_from_slice(&s.id.0.to_le_bytes());
        row[16] = role_code(s.role);
        row[17..19].copy_from_slice(&self.codes[s.squad.index()][s.formation].to_le_bytes());
        let nan = f64::NAN;
        let cols = [
            s.pose.pos.x,
            s.pose.pos.y,
            s.pose.theta,
            s.cmd.v,
            s.cmd.omega,
            s.scale,
            s.rotation,
            s.slot.map_or(nan, |p| p.x),
            s.slot.map_or(nan, |p| p.y),
            s.goal.map_or(nan, |p| p.x),
            s.goal.map_or(nan, |p| p.y),
            s.error.x,
            s.error.y,
            s.error.theta,
            s.lyapunov,
            s.gap.map_or(nan, |p| p.x),
            s.gap.map_or(nan, |p| p.y),
        ];
        for (k, v) in cols.into_iter().enumerate() {
            row[19 + 4 * k..23 + 4 * k].copy_from_slice(&(v as f32).to_le_bytes());
        }
        self.trace.writer().write_all(&row)
    }

    fn rows(&mut self, robots: &[RobotSample], targets: &[TargetState]) -> std::io::Result<()> {
        for s in robots {
            if !self.kept(s) {
                continue;
            }
            if self.format == TraceFormat::Binary {
                self.bin_row(s)?;
                continue;
            }
            let w = self.trace.writer();
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                s.t,
                s.squad.0,
                s.id.0,
                s.role.name(),
                s.pose.pos.x,
                s.pose.pos.y,
                s.pose.theta,
                s.cmd.v,
                s.cmd.omega,
                self.names[s.squad.index()][s.formation],
                s.scale,
                s.rotation,
                opt(s.slot.map(|p| p.x)),
                opt(s.slot.map(|p| p.y)),
                opt(s.goal.map(|p| p.x)),
                opt(s.goal.map(|p| p.y)),
                s.error.x,
                s.error.y,
                s.error.theta,
                s.lyapunov,
                opt(s.gap.map(|p| p.x)),
                opt(s.gap.map(|p| p.y))
            )?;
        }
        let t = robots.first().map_or(0.0, |s| s.t);
        let w = self.target.writer();
        for (k, ts) in targets.iter().enumerate() {
            writeln!(
                w,
                "{},{},{},{},{},{},{}",
                t, k, ts.pose.pos.x, ts.pose.pos.y, ts.pose.theta, ts.v, ts.omega
            )?;
        }
        Ok(())
    }

    /// Commits the three files; the caller writes `summary.json` after.
    pub fn finish(self) -> Result<()> {
        if let Some(e) = self.error {
            return Err(std::io::Error::new(
                e.kind(),
                format!("cannot write the trace: {e}"),
            ));
        }
        self.trace.commit()?;
        self.target.commit()?;
        self.events.commit()
    }
}

fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

impl Recorder for RunRecorder {
    fn frame(&mut self, robots: &[RobotSample], targets: &[TargetState]) {
        if self.error.is_none() {
            if let Err(e) = self.rows(robots, targets) {
                self.error = Some(e);
            }
        }
    }

    fn event(&mut self, e: &Event) {
        if self.error.is_some() {
            return;
        }
        let id = e.robot.map_or(String::new(), |r| r.0.to_string());
        let r = writeln!(
            self.events.writer(),
            "{},{},{},{},{}",
            e.t,
            e.squad.0,
            id,
            e.kind.name(),
            csv_text(&e.detail)
        );
        if let Err(e) = r {
            self.error = Some(e);
        }
    }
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

/// `summary.json`: the outcome, with what it came from.
pub fn summary_json(s: &Summary, sc: &Scenario, hash: &str, wall_s: f64) -> Value {
    let finite = |x: f64| if x.is_finite() { json!(x) } else { json!(null) };
    json!({
        "scenario": sc.name,
        "caught": s.caught,
        "catch_time": s.catch_time,
        "squad_catch_times": s.squad_catch_times,
        "collisions": s.collisions,
        "min_obstacle_clearance": finite(s.min_obstacle_clearance),
        "min_robot_separation": finite(s.min_separation),
        "formation_rms_error": s.formation_rms,
        "formation_rms_error_settled": s.formation_rms_settled,
        "formation_max_error_settled": s.max_settled_rms,
        "path_length_total": s.path_length_total,
        "path_lengths": s.path_length,
        "control_effort": s.control_effort,
        "stalled": s.stalled,
        "crossings": s.crossings,
        "formation_switches": s.formation_switches,
        "steps": s.steps,
        "sim_time": s.sim_time,
        "wall_time_s": wall_s,
        "seed": sc.config.seed,
        "scenario_hash": hash,
    })
}

/// Prepares run folder `dir` for a new run: creates it, removes an
/// earlier `summary.json` (which must not vouch for this run's files) and
/// writes `world.json`.
pub fn begin(dir: &Path, sim: &Simulation, scenario: &Scenario) -> Result<()> {
    fs::create_dir_all(dir).map_err(|e| context(e, "cannot create", dir))?;
    let summary = dir.join("summary.json");
    if summary.exists() {
        fs::remove_file(&summary).map_err(|e| context(e, "cannot remove", &summary))?;
    }
    write_json(&dir.join("world.json"), &world_json(sim, scenario))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_writes_binary_only_when_the_csv_would_be_huge() {
        assert_eq!(auto_format(6, 1000), TraceFormat::Csv);
        assert_eq!(auto_format(1000, 4000), TraceFormat::Csv);
        assert_eq!(auto_format(1000, 4001), TraceFormat::Binary);
        assert_eq!(auto_format(100_000, 100), TraceFormat::Binary);
        assert_eq!(auto_format(u64::MAX, u64::MAX), TraceFormat::Binary);
    }

    #[test]
    fn a_binary_row_is_the_size_its_header_says() {
        assert_eq!(BIN_ROW_BYTES, 19 + 4 * BIN_F32_COLUMNS.len());
    }
}
