//! The recorder both front ends write a run folder with: the trace
//! (`trace.csv`, or `trace.bin`), `target.csv` and `events.csv`, streamed
//! as the run goes, each under a temporary name until it is whole.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::Path;

use formica_core::events::Event;
use formica_core::simulation::{LeaderScan, Recorder, RobotSample, Role, Simulation};
use formica_core::target::TargetState;

use super::rows::{
    EstimateRow, EventRow, TargetRow, TraceLine, ESTIMATE_COLUMNS, EVENT_COLUMNS, SCAN_COLUMNS,
    TARGET_COLUMNS, TRACE_COLUMNS,
};
use super::{
    binary, context, AtomicFile, Result, ESTIMATE_CSV, EVENTS_CSV, SCANS_CSV, TARGET_CSV,
    TRACE_BIN, TRACE_CSV,
};
use formica_core::localization::{LocalizationKind, Localizer};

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
    /// `trace.bin`: packed rows of [`binary::BIN_ROW_BYTES`] bytes
    /// (positions and the rest as f32, time as f64), about a third of the
    /// CSV; the viewer, the plots, `check` and `export` read it as they
    /// read CSV.
    Binary,
}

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
    let mut code = |name: &String| match table.iter().position(|m| m == name) {
        Some(k) => k as u16,
        None => {
            table.push(name.clone());
            (table.len() - 1) as u16
        }
    };
    let codes = (sim.squads().iter())
        .map(|sq| sq.formations.iter().map(|f| code(&f.name)).collect())
        .collect();
    (table, codes)
}

/// A CSV file written under a temporary name.
type CsvFile = AtomicFile<csv::Writer<File>>;

/// The trace, in its format.
enum Trace {
    Csv(Box<CsvFile>),
    Binary(AtomicFile<BufWriter<File>>),
}

/// `scans.csv` and which frames it takes.
struct Scans {
    file: CsvFile,
    /// Every `every`-th frame (so that the file holds about
    /// [`super::SCAN_ROWS`] rows at most).
    every: u64,
    frames: u64,
}

impl Scans {
    /// For a run of `sim`, if its robots have a sensor.
    fn open(dir: &Path, sim: &Simulation) -> Result<Option<Scans>> {
        let cfg = sim.config();
        let rays = cfg.robot.sensor.rays as u64;
        if rays == 0 {
            return Ok(None);
        }
        let frames = (cfg.duration / cfg.dt).ceil().clamp(1.0, 1e15) as u64;
        let rows = frames
            .saturating_mul(sim.squads().len() as u64)
            .saturating_mul(rays);
        let mut file = AtomicFile::csv(&dir.join(SCANS_CSV))?;
        file.writer()
            .write_record(SCAN_COLUMNS)
            .map_err(|e| csv_io(e, file.path()))?;
        Ok(Some(Scans {
            file,
            every: rows.div_ceil(super::SCAN_ROWS).max(1),
            frames: 0,
        }))
    }

    /// The scans as [`super::ScanRow`]s, written field by field with the
    /// number formatters serde uses (ryu, itoa), not through serde: a
    /// scan is a hundred rows a step, and serialising each as a struct
    /// doubled the paper run's time. The same text either way (a test
    /// reads it back as `ScanRow`s).
    fn rows(&mut self, scans: &[LeaderScan], clock: &super::StepClock) -> Result<()> {
        let (mut f, mut i) = (ryu::Buffer::new(), itoa::Buffer::new());
        let mut record = csv::ByteRecord::new();
        let (mut t, mut id) = (Vec::new(), Vec::new());
        for s in scans {
            t.clear();
            id.clear();
            t.extend_from_slice(f.format(clock.time(s.t)).as_bytes());
            id.extend_from_slice(i.format(s.id.0).as_bytes());
            for (k, b) in s.beams.iter().enumerate() {
                record.clear();
                record.push_field(&t);
                record.push_field(&id);
                record.push_field(i.format(k).as_bytes());
                record.push_field(f.format(b.distance).as_bytes());
                match b.obstacle {
                    Some(o) => record.push_field(i.format(o.0).as_bytes()),
                    None => record.push_field(b""),
                }
                self.file
                    .writer()
                    .write_byte_record(&record)
                    .map_err(|e| csv_io(e, self.file.path()))?;
            }
        }
        Ok(())
    }
}

/// Streams a run into the files of the output contract.
pub struct RunRecorder {
    trace: Trace,
    /// Which robots to record, by id (`None`: all).
    keep: Option<Vec<bool>>,
    target: CsvFile,
    events: CsvFile,
    /// `estimate.csv`, with `[localization]` other than the truth.
    estimate: Option<CsvFile>,
    /// `scans.csv`, when the robots have a range sensor.
    scans: Option<Scans>,
    /// Formation names of each squad, by index.
    names: Vec<Vec<String>>,
    /// Binary formation code of each squad's formations.
    codes: Vec<Vec<u16>>,
    /// Times at the step's precision.
    clock: super::StepClock,
    error: Option<std::io::Error>,
}

impl RunRecorder {
    /// Every robot, as CSV.
    pub fn create(dir: &Path, sim: &Simulation) -> Result<RunRecorder> {
        RunRecorder::with_options(dir, sim, &TraceOptions::default())
    }

    pub fn with_options(dir: &Path, sim: &Simulation, opts: &TraceOptions) -> Result<RunRecorder> {
        let names: Vec<Vec<String>> = (sim.squads().iter())
            .map(|s| s.formations.iter().map(|f| f.name.clone()).collect())
            .collect();
        let (table, codes) = formation_codes(sim);
        let (trace, other) = match opts.format {
            TraceFormat::Csv => (
                Trace::Csv(Box::new(AtomicFile::csv(&dir.join(TRACE_CSV))?)),
                TRACE_BIN,
            ),
            TraceFormat::Binary => {
                let mut f = AtomicFile::create(&dir.join(TRACE_BIN))?;
                f.writer().write_all(&binary::header(&table))?;
                (Trace::Binary(f), TRACE_CSV)
            }
        };
        // The other format's file, from an earlier run, must not be read
        // as this run's.
        let other = dir.join(other);
        if other.exists() {
            fs::remove_file(&other).map_err(|e| context(e, "cannot remove", &other))?;
        }
        let keep = opts.robots.as_ref().map(|ids| {
            let mut keep = vec![false; sim.robot_count()];
            for &id in ids {
                if let Some(k) = keep.get_mut(id as usize) {
                    *k = true;
                }
            }
            keep
        });
        let mut rec = RunRecorder {
            trace,
            keep,
            target: AtomicFile::csv(&dir.join(TARGET_CSV))?,
            events: AtomicFile::csv(&dir.join(EVENTS_CSV))?,
            estimate: match sim.config().localization.kind {
                LocalizationKind::Truth => None,
                _ => Some(AtomicFile::csv(&dir.join(ESTIMATE_CSV))?),
            },
            scans: Scans::open(dir, sim)?,
            names,
            codes,
            clock: super::StepClock::new(sim.config().dt),
            error: None,
        };
        rec.headers()?;
        Ok(rec)
    }

    /// The CSV files' headers, written even if no row follows.
    fn headers(&mut self) -> Result<()> {
        if let Trace::Csv(f) = &mut self.trace {
            f.writer()
                .write_record(TRACE_COLUMNS)
                .map_err(|e| csv_io(e, f.path()))?;
        }
        (self.target.writer())
            .write_record(TARGET_COLUMNS)
            .map_err(|e| csv_io(e, self.target.path()))?;
        if let Some(f) = &mut self.estimate {
            f.writer()
                .write_record(ESTIMATE_COLUMNS)
                .map_err(|e| csv_io(e, f.path()))?;
        }
        (self.events.writer())
            .write_record(EVENT_COLUMNS)
            .map_err(|e| csv_io(e, self.events.path()))
    }

    fn kept(&self, s: &RobotSample) -> bool {
        self.keep
            .as_ref()
            .is_none_or(|k| s.role == Role::Leader || k.get(s.id.index()).copied().unwrap_or(false))
    }

    fn rows(&mut self, robots: &[RobotSample], targets: &[TargetState]) -> Result<()> {
        for s in robots {
            if !self.kept(s) {
                continue;
            }
            let (squad, formation) = (s.squad.index(), s.formation);
            let s = &RobotSample {
                t: self.clock.time(s.t),
                ..*s
            };
            match &mut self.trace {
                Trace::Csv(f) => {
                    let line = TraceLine::of(s, &self.names[squad][formation]);
                    f.writer()
                        .serialize(line)
                        .map_err(|e| csv_io(e, f.path()))?;
                }
                Trace::Binary(f) => {
                    let code = self.codes[squad][formation];
                    f.writer()
                        .write_all(&binary::row(s, code))
                        .map_err(|e| context(e, "cannot write", f.path()))?;
                }
            }
        }
        let t = self.clock.time(robots.first().map_or(0.0, |s| s.t));
        for (k, ts) in targets.iter().enumerate() {
            let row = TargetRow::of(t, k as u32, ts);
            self.target
                .writer()
                .serialize(row)
                .map_err(|e| csv_io(e, self.target.path()))?;
        }
        Ok(())
    }

    /// Commits the three files; the caller writes `summary.json` after.
    pub fn finish(self) -> Result<()> {
        if let Some(e) = self.error {
            return Err(e);
        }
        match self.trace {
            Trace::Csv(f) => f.commit()?,
            Trace::Binary(f) => f.commit()?,
        }
        self.target.commit()?;
        if let Some(f) = self.estimate {
            f.commit()?;
        }
        if let Some(s) = self.scans {
            s.file.commit()?;
        }
        self.events.commit()
    }
}

/// A CSV write's error as the I/O error it is, naming the file.
fn csv_io(e: csv::Error, path: &Path) -> std::io::Error {
    let e = match e.into_kind() {
        csv::ErrorKind::Io(e) => e,
        other => std::io::Error::other(format!("{other:?}")),
    };
    context(e, "cannot write", path)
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
        let row = EventRow {
            t: self.clock.time(e.t),
            ..EventRow::of(e)
        };
        if let Err(e) = self.events.writer().serialize(row) {
            self.error = Some(csv_io(e, self.events.path()));
        }
    }

    fn wants_scans(&mut self) -> bool {
        let Some(s) = &mut self.scans else {
            return false;
        };
        s.frames += 1;
        self.error.is_none() && (s.frames - 1).is_multiple_of(s.every)
    }

    fn scans(&mut self, scans: &[LeaderScan]) {
        if let Some(s) = &mut self.scans {
            if let Err(e) = s.rows(scans, &self.clock) {
                self.error = Some(e);
            }
        }
    }

    fn estimates(&mut self, robots: &[RobotSample], estimates: &[Localizer]) {
        if self.error.is_some() || self.estimate.is_none() {
            return;
        }
        for s in robots {
            let Some(l) = estimates.get(s.id.index()) else {
                continue;
            };
            if s.role == Role::Lost || !self.kept(s) {
                continue;
            }
            let row = EstimateRow {
                t: self.clock.time(s.t),
                ..EstimateRow::of(s, &l.estimate)
            };
            let f = self.estimate.as_mut().expect("checked above");
            if let Err(e) = f.writer().serialize(row) {
                self.error = Some(csv_io(e, f.path()));
                return;
            }
        }
    }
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
}
