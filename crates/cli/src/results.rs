//! `results.csv`, a sweep's table: one [`ResultRow`] a run, written and
//! read by the `csv` crate (`sweep`, its resume, `merge`, `compare`).

use std::path::Path;

use anyhow::Result;
use formica_core::metrics::Summary;
use serde::{Deserialize, Serialize};

use crate::BadInput;

/// The columns of `results.csv`, in order: [`ResultRow`]'s fields.
pub const COLUMNS: [&str; 26] = [
    "job",
    "method",
    "family",
    "instance",
    "seed",
    "params",
    "caught",
    "catch_time",
    "stalled",
    "collisions",
    "formation_rms",
    "formation_rms_settled",
    "min_clearance",
    "min_separation",
    "path_length",
    "control_effort",
    "crossings",
    "steps",
    "sim_time",
    "wall_ms",
    "restored",
    "flicker",
    "success",
    "unreachable",
    "position_rms",
    "nees",
];

/// One run of a sweep. A value that is not a finite number (no catch, no
/// obstacle in range) is an empty field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultRow {
    pub job: usize,
    pub method: String,
    pub family: String,
    pub instance: u32,
    pub seed: u64,
    /// The family's drawn parameters, `key=value` joined by `;`.
    pub params: String,
    pub caught: bool,
    pub catch_time: Option<f64>,
    pub stalled: bool,
    pub collisions: u64,
    pub formation_rms: Option<f64>,
    pub formation_rms_settled: Option<f64>,
    pub min_clearance: Option<f64>,
    pub min_separation: Option<f64>,
    pub path_length: Option<f64>,
    pub control_effort: Option<f64>,
    pub crossings: u64,
    pub steps: u64,
    pub sim_time: Option<f64>,
    /// ms, to the microsecond.
    pub wall_ms: f64,
    /// Whether every squad ended in its travel formation, settled
    /// (within `settle_tolerance` of its slots).
    pub restored: bool,
    /// Formation switches that came sooner than the hold time after the
    /// squad's last one.
    pub flicker: u64,
    /// Caught, not stalled, no contact, the formation restored, no
    /// flicker: what the battery counts (issue #15).
    pub success: bool,
    /// No route on the map reached a target that was never caught.
    pub unreachable: bool,
    /// With `[localization]` other than the truth: the RMS of the
    /// robots' position error, m, and their mean NEES.
    #[serde(default)]
    pub position_rms: Option<f64>,
    #[serde(default)]
    pub nees: Option<f64>,
}

/// `x` if it is a finite number.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl ResultRow {
    /// The row of job `job` (`method` on `family`'s instance `instance`,
    /// drawn with `params`, seed `seed`), whose outcome was `s`, in `wall_ms`.
    #[allow(clippy::too_many_arguments)]
    pub fn of(
        job: usize,
        method: &str,
        family: &str,
        instance: u32,
        seed: u64,
        params: String,
        s: &Summary,
        wall_ms: f64,
    ) -> ResultRow {
        ResultRow {
            job,
            method: method.into(),
            family: family.into(),
            instance,
            seed,
            params,
            caught: s.caught,
            catch_time: s.catch_time.and_then(finite),
            stalled: s.stalled,
            collisions: s.collisions,
            formation_rms: finite(s.formation_rms),
            formation_rms_settled: finite(s.formation_rms_settled),
            min_clearance: finite(s.min_obstacle_clearance),
            min_separation: finite(s.min_separation),
            path_length: finite(s.path_length_total),
            control_effort: finite(s.control_effort),
            crossings: s.crossings,
            steps: s.steps,
            sim_time: finite(s.sim_time),
            wall_ms: (wall_ms * 1e3).round() / 1e3,
            restored: false,
            flicker: 0,
            success: false,
            unreachable: s.unreachable,
            position_rms: s.localization.map(|l| l.rms_position_error_m),
            nees: s.localization.and_then(|l| finite(l.mean_nees)),
        }
    }

    /// This row with the judge's findings, and whether the run succeeded.
    pub fn judged(self, restored: bool, flicker: u64) -> ResultRow {
        let success =
            self.caught && !self.stalled && self.collisions == 0 && restored && flicker == 0;
        ResultRow {
            restored,
            flicker,
            success,
            ..self
        }
    }
}

/// A CSV writer for rows, its header to be written by [`header`].
pub fn writer<W: std::io::Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new().has_headers(false).from_writer(w)
}

/// Writes the header.
pub fn header<W: std::io::Write>(w: &mut csv::Writer<W>) -> Result<()> {
    Ok(w.write_record(COLUMNS)?)
}

/// The rows of a results table `text` (header first) from `file`; with
/// `lenient`, a row that does not parse (cut short by an interruption)
/// ends the table instead of failing it.
pub fn parse(text: &str, file: &Path, lenient: bool) -> Result<Vec<ResultRow>> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let head = r
        .headers()
        .map_err(|e| BadInput(format!("{}: {e}", file.display())))?;
    if head.iter().ne(COLUMNS) {
        let why = format!(
            "{}: not a formica results.csv (its header differs)",
            file.display()
        );
        return Err(BadInput(why).into());
    }
    let mut rows = Vec::new();
    for row in r.deserialize() {
        match row {
            Ok(row) => rows.push(row),
            Err(_) if lenient => break,
            Err(e) => {
                let at = e.position().map_or(0, |p| p.line());
                return Err(
                    BadInput(format!("{}:{at}: malformed row: {e}", file.display())).into(),
                );
            }
        }
    }
    Ok(rows)
}

/// The rows of the results table at `path`.
pub fn read(path: &Path) -> Result<Vec<ResultRow>> {
    let text = formica_scenario::limits::read_text(path, formica_scenario::limits::TABLE_BYTES)
        .map_err(|e| BadInput(format!("{}: cannot read: {e}", path.display())))?;
    parse(&text, path, false)
}

/// `params.csv`, beside `results.csv`: the families' drawn parameters,
/// one column a parameter (the union over the sweep's families, in the
/// order they first appear; empty where a family has none of it), one
/// row a job, so that a table joins on `job` without parsing `params`.
pub const PARAMS_CSV: &str = "params.csv";

/// The columns of `params.csv` for a sweep of `instances`.
pub fn params_header(instances: &[formica_scenario::family::Instance]) -> Vec<String> {
    let mut names = vec!["job".to_string()];
    for (k, _) in instances.iter().flat_map(|i| &i.params) {
        if !names.contains(k) {
            names.push(k.clone());
        }
    }
    names
}

/// `params.csv` of `rows` (job and the instance it ran) under `header`.
pub fn params_rows(
    header: &[String],
    rows: &[(usize, &formica_scenario::family::Instance)],
) -> Vec<Vec<String>> {
    rows.iter()
        .map(|(job, inst)| {
            let value = |name: &String| {
                (inst.params.iter())
                    .find(|(k, _)| k == name)
                    .map_or(String::new(), |(_, v)| v.clone())
            };
            std::iter::once(job.to_string())
                .chain(header[1..].iter().map(value))
                .collect()
        })
        .collect()
}

/// `header` and `rows` as the CSV text of `params.csv`.
pub fn params_text(header: &[String], rows: &[Vec<String>]) -> Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for r in rows {
        w.write_record(r)?;
    }
    Ok(String::from_utf8(
        w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?,
    )?)
}

/// The header and rows of the `params.csv` at `path`.
pub fn read_params(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>)> {
    let bad = |e: csv::Error| BadInput(format!("{}: {e}", path.display()));
    let mut r = csv::Reader::from_path(path).map_err(bad)?;
    let header: Vec<String> = r
        .headers()
        .map_err(bad)?
        .iter()
        .map(str::to_string)
        .collect();
    let mut rows = Vec::new();
    for rec in r.records() {
        rows.push(rec.map_err(bad)?.iter().map(str::to_string).collect());
    }
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_is_the_rows_fields_and_a_row_reads_back() {
        let s = Summary {
            caught: true,
            catch_time: Some(47.3),
            min_obstacle_clearance: f64::INFINITY,
            ..Summary::default()
        };
        let row = ResultRow::of(3, "paper", "gap", 2, 5, "w=0.5;n=3".into(), &s, 12.34567);
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(&row).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), COLUMNS.join(","));
        let back = parse(&text, Path::new("r.csv"), false).unwrap();
        assert_eq!(
            back,
            vec![ResultRow {
                wall_ms: 12.346,
                ..row.clone()
            }]
        );
        assert_eq!(back[0].min_clearance, None);
        // Cut short: lenient stops before it, strict names the line.
        let torn = &text[..text.len() - 9];
        assert!(parse(torn, Path::new("r.csv"), true).unwrap().is_empty());
        assert!(parse(torn, Path::new("r.csv"), false).is_err());
    }

    #[test]
    fn success_needs_every_part() {
        let s = Summary {
            caught: true,
            ..Summary::default()
        };
        let row = || ResultRow::of(0, "paper", "gap", 0, 1, String::new(), &s, 1.0);
        assert!(row().judged(true, 0).success);
        assert!(!row().judged(false, 0).success, "not restored");
        assert!(!row().judged(true, 1).success, "a flicker");
        let touched = ResultRow {
            collisions: 1,
            ..row()
        };
        assert!(!touched.judged(true, 0).success, "a contact");
        let missed = ResultRow {
            caught: false,
            ..row()
        };
        assert!(!missed.judged(true, 0).success, "not caught");
    }
}
