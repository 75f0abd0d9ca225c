//! A run folder read back: the trace (`trace.csv` or `trace.bin`),
//! `target.csv`, `events.csv` and `world.json`, every CSV by the `csv`
//! crate into the rows [`super::rows`] defines, so that what the recorder
//! writes (quotes, newlines inside a field) is what is read.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde_json::Value;

use super::rows::{push_row, EstimateRow, EventRow, Frame, Row, ScanRow, TargetRow, TraceLine};
use super::{
    binary, TraceFormat, ESTIMATE_CSV, EVENTS_CSV, SCANS_CSV, TARGET_CSV, TRACE_BIN, TRACE_CSV,
    WORLD_JSON,
};

/// Why a run folder could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// A file is missing or cannot be opened.
    #[error("cannot read {0}: {1}")]
    Io(String, String),
    /// A file is not what the recorder writes.
    #[error("{0}")]
    Format(String),
}

/// The files of a finished (or unfinished) run.
#[derive(Clone, Debug)]
pub struct RunFiles {
    pub world: Value,
    /// The trace's rows grouped by sampled time.
    pub frames: Vec<Frame>,
    /// Which trace file they came from.
    pub format: TraceFormat,
    pub targets: Vec<TargetRow>,
    pub events: Vec<EventRow>,
    /// `estimate.csv`'s rows, if the run localized its robots (empty if
    /// it has none).
    pub estimates: Vec<EstimateRow>,
    /// `scans.csv`'s rows: what the leaders read (empty if the run has
    /// none: no sensor, or a run from before it was written).
    pub scans: Vec<ScanRow>,
}

/// Reads the run in `dir` (its binary trace if it has one).
pub fn read(dir: &Path) -> Result<RunFiles, ReadError> {
    let world = serde_json::from_slice(&bytes(dir, WORLD_JSON)?)
        .map_err(|e| ReadError::Format(format!("{WORLD_JSON}: {e}")))?;
    let (frames, format) = if dir.join(TRACE_BIN).exists() {
        let frames = binary::parse(&bytes(dir, TRACE_BIN)?)
            .map_err(|m| ReadError::Format(format!("{TRACE_BIN}: {m}")))?;
        (frames, TraceFormat::Binary)
    } else {
        (trace_csv(&bytes(dir, TRACE_CSV)?)?, TraceFormat::Csv)
    };
    Ok(RunFiles {
        world,
        frames,
        format,
        targets: table(&bytes(dir, TARGET_CSV)?, TARGET_CSV)?,
        events: table(&bytes(dir, EVENTS_CSV)?, EVENTS_CSV)?,
        estimates: optional(dir, ESTIMATE_CSV)?,
        scans: optional(dir, SCANS_CSV)?,
    })
}

/// The rows of table `name` in `dir`, none if it is not there.
fn optional<T: DeserializeOwned>(dir: &Path, name: &str) -> Result<Vec<T>, ReadError> {
    if dir.join(name).exists() {
        table(&bytes(dir, name)?, name)
    } else {
        Ok(Vec::new())
    }
}

fn bytes(dir: &Path, name: &str) -> Result<Vec<u8>, ReadError> {
    let p = dir.join(name);
    std::fs::read(&p).map_err(|e| ReadError::Io(p.display().to_string(), e.to_string()))
}

/// A CSV error in `file` as a message that says where.
fn bad(file: &str, e: csv::Error) -> ReadError {
    let at = e
        .position()
        .map_or(String::new(), |p| format!(" line {}:", p.line()));
    let what = match e.kind() {
        csv::ErrorKind::Deserialize { err, .. } => err.to_string(),
        _ => e.to_string(),
    };
    ReadError::Format(format!("{file}:{at} {what}"))
}

/// `trace.csv`'s rows, grouped into frames; one record buffer for all.
fn trace_csv(text: &[u8]) -> Result<Vec<Frame>, ReadError> {
    let mut r = csv::Reader::from_reader(text);
    let head = r.headers().map_err(|e| bad(TRACE_CSV, e))?.clone();
    let mut rec = csv::StringRecord::new();
    let mut frames = Vec::new();
    while r.read_record(&mut rec).map_err(|e| bad(TRACE_CSV, e))? {
        let line: TraceLine = rec
            .deserialize(Some(&head))
            .map_err(|e| bad(TRACE_CSV, e))?;
        push_row(&mut frames, Row::from(line));
    }
    Ok(frames)
}

/// Every row of CSV file `file` (`text`).
fn table<T: DeserializeOwned>(text: &[u8], file: &str) -> Result<Vec<T>, ReadError> {
    csv::Reader::from_reader(text)
        .deserialize()
        .map(|row| row.map_err(|e| bad(file, e)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trace_rows_group_into_frames_and_missing_columns_take_defaults() {
        let text = "t,squad,id,role,x,y,theta,v,omega,formation,slot_x,slot_y\n0,0,0,leader,0,0,0,0,0,triangle,,\n0,0,1,follower,1,0,0,0,0,triangle,0.5,0.5\n0.05,0,0,leader,0.1,0,0,0,0,triangle,,\n";
        let f = trace_csv(text.as_bytes()).unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!(f[0].robots.len(), 2);
        assert_eq!(f[0].robots[1].slot, Some((0.5, 0.5)));
        assert_eq!(f[0].robots[0].slot, None);
        assert_eq!(f[0].robots[0].scale, 1.0);
    }

    #[test]
    fn a_bad_value_is_named_by_file_and_line() {
        let text =
            "t,squad,id,role,x,y,theta,v,omega,formation\n0,0,0,leader,zz,0,0,0,0,triangle\n";
        let e = trace_csv(text.as_bytes()).unwrap_err().to_string();
        assert!(e.starts_with("trace.csv: line 2:"), "{e}");
        let text =
            "t,squad,id,role,x,y,theta,v,omega,formation\n0,0,0,captain,0,0,0,0,0,triangle\n";
        let e = trace_csv(text.as_bytes()).unwrap_err().to_string();
        assert!(
            e.contains("captain") && e.contains("leader, follower or lost"),
            "{e}"
        );
    }

    #[test]
    fn an_event_detail_with_commas_quotes_and_a_newline_reads_back() {
        let detail = "slot 3 (range 2, bearing 150)\n\"quoted\"";
        let mut w = csv::Writer::from_writer(Vec::new());
        let row = EventRow {
            t: 1.5,
            squad: 0,
            id: Some(2),
            kind: "slot_assigned".into(),
            detail: detail.into(),
        };
        w.serialize(&row).unwrap();
        let back: Vec<EventRow> = table(&w.into_inner().unwrap(), EVENTS_CSV).unwrap();
        assert_eq!(back, vec![row]);
    }
}
