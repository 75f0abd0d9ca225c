//! `formica compare RESULTS`: one table per method from a sweep's
//! results.csv (success rate with a 95% Wilson interval, catch time,
//! formation error, clearance, collisions, stalls, path length, control
//! effort), the same per family, and a paired comparison against the
//! paper's method on the same worlds; as Markdown, CSV and box plots.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;

use crate::BadInput;

#[derive(clap::Args)]
pub struct CompareArgs {
    /// A results.csv written by `formica sweep` (or `formica merge`).
    pub results: PathBuf,
    /// Folder for compare.md, compare.csv and boxplots.png [default: beside RESULTS].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One row of results.csv, the fields compare reads.
#[derive(Clone, Debug)]
pub struct Run {
    pub method: String,
    pub family: String,
    pub key: (String, u64, u64),
    pub caught: bool,
    pub catch_time: Option<f64>,
    pub stalled: bool,
    pub collisions: u64,
    pub rms_settled: f64,
    pub min_clearance: f64,
    pub path_length: f64,
    pub effort: f64,
}

pub fn read(path: &Path) -> Result<Vec<Run>> {
    let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
    let runs = crate::results::read(path)?.into_iter().map(|r| Run {
        key: (r.family.clone(), u64::from(r.instance), r.seed),
        method: r.method,
        family: r.family,
        caught: r.caught,
        catch_time: r.catch_time,
        stalled: r.stalled,
        collisions: r.collisions,
        rms_settled: nan(r.formation_rms_settled),
        min_clearance: nan(r.min_clearance),
        path_length: nan(r.path_length),
        effort: nan(r.control_effort),
    });
    Ok(runs.collect())
}

/// Wilson score interval for k successes of n, 95%.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.959964, n as f64, k as f64 / n as f64);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * ((p * (1.0 - p) + z * z / (4.0 * n)) / n).sqrt() / d;
    ((c - h).max(0.0), (c + h).min(1.0))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn f3(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "-".into()
    }
}

/// The per-method statistics, as strings, in a fixed column order.
pub const COLUMNS: [&str; 12] = [
    "method",
    "runs",
    "success",
    "success_ci_lo",
    "success_ci_hi",
    "catch_time_median",
    "formation_rms_settled_mean",
    "min_clearance_median",
    "collisions",
    "stalls",
    "path_length_mean",
    "control_effort_mean",
];

pub fn stats(runs: &[&Run], method: &str) -> Vec<String> {
    let n = runs.len();
    let k = runs.iter().filter(|r| r.caught).count();
    let (lo, hi) = wilson(k, n);
    vec![
        method.to_string(),
        n.to_string(),
        f3(k as f64 / n.max(1) as f64),
        f3(lo),
        f3(hi),
        f3(median(runs.iter().filter_map(|r| r.catch_time).collect())),
        f3(mean(runs.iter().map(|r| r.rms_settled))),
        f3(median(runs.iter().map(|r| r.min_clearance).collect())),
        runs.iter().map(|r| r.collisions).sum::<u64>().to_string(),
        runs.iter().filter(|r| r.stalled).count().to_string(),
        f3(mean(runs.iter().map(|r| r.path_length))),
        f3(mean(runs.iter().map(|r| r.effort))),
    ]
}

fn md_table(out: &mut String, header: &[&str], rows: &[Vec<String>]) {
    let _ = writeln!(out, "| {} |", header.join(" | "));
    let _ = writeln!(
        out,
        "|{}|",
        header.iter().map(|_| " --- ").collect::<Vec<_>>().join("|")
    );
    for r in rows {
        let _ = writeln!(out, "| {} |", r.join(" | "));
    }
    out.push('\n');
}

/// The Markdown report and the CSV table.
pub fn report(runs: &[Run]) -> (String, String) {
    let mut methods: Vec<String> = Vec::new();
    for r in runs {
        if !methods.contains(&r.method) {
            methods.push(r.method.clone());
        }
    }
    let by = |m: &str| runs.iter().filter(|r| r.method == m).collect::<Vec<_>>();
    let rows: Vec<Vec<String>> = methods.iter().map(|m| stats(&by(m), m)).collect();
    let mut md = String::new();
    let _ = writeln!(md, "## All runs\n");
    md_table(&mut md, &COLUMNS, &rows);
    let csv = csv_text(&COLUMNS, &rows);
    let mut families: Vec<String> = Vec::new();
    for r in runs {
        if !families.contains(&r.family) {
            families.push(r.family.clone());
        }
    }
    let _ = writeln!(md, "## Success rate by family\n");
    let mut header = vec!["family"];
    header.extend(methods.iter().map(String::as_str));
    let frows: Vec<Vec<String>> = families
        .iter()
        .map(|f| {
            let mut row = vec![f.clone()];
            for m in &methods {
                let rs: Vec<&Run> = runs
                    .iter()
                    .filter(|r| &r.family == f && &r.method == m)
                    .collect();
                let k = rs.iter().filter(|r| r.caught).count();
                let (lo, hi) = wilson(k, rs.len());
                row.push(format!(
                    "{k}/{} ({:.0}%, CI {:.0}-{:.0}%)",
                    rs.len(),
                    100.0 * k as f64 / rs.len().max(1) as f64,
                    100.0 * lo,
                    100.0 * hi
                ));
            }
            row
        })
        .collect();
    md_table(&mut md, &header, &frows);
    if let Some(base) = methods.iter().find(|m| *m == "paper") {
        let _ = writeln!(
            md,
            "## Paired with the paper's method, on the same worlds\n"
        );
        let base_runs: BTreeMap<_, &Run> =
            by(base).into_iter().map(|r| (r.key.clone(), r)).collect();
        let mut prows = Vec::new();
        for m in methods.iter().filter(|m| *m != base) {
            let (mut both, mut paper_only, mut other_only, mut neither, mut dt) =
                (0, 0, 0, 0, Vec::new());
            for r in by(m) {
                let Some(p) = base_runs.get(&r.key) else {
                    continue;
                };
                match (p.caught, r.caught) {
                    (true, true) => {
                        both += 1;
                        if let (Some(a), Some(b)) = (p.catch_time, r.catch_time) {
                            dt.push(b - a);
                        }
                    }
                    (true, false) => paper_only += 1,
                    (false, true) => other_only += 1,
                    (false, false) => neither += 1,
                }
            }
            prows.push(vec![
                m.clone(),
                both.to_string(),
                paper_only.to_string(),
                other_only.to_string(),
                neither.to_string(),
                f3(median(dt)),
            ]);
        }
        md_table(
            &mut md,
            &[
                "method",
                "both caught",
                "only paper",
                "only this method",
                "neither",
                "median catch time minus paper's (s)",
            ],
            &prows,
        );
    }
    (md, csv)
}

pub fn compare(args: &CompareArgs) -> Result<()> {
    let runs = read(&args.results)?;
    if runs.is_empty() {
        return Err(BadInput(format!("{}: no rows", args.results.display())).into());
    }
    let out = args.out.clone().unwrap_or_else(|| {
        args.results
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default()
    });
    crate::check_out_dir(&out, "--out")?;
    std::fs::create_dir_all(&out)?;
    let (md, csv) = report(&runs);
    let mut f = formica_scenario::output::AtomicFile::create(&out.join("compare.md"))?;
    f.writer()
        .write_all_str(&format!("# Comparison: {}\n\n{md}", args.results.display()))?;
    f.commit()?;
    let mut f = formica_scenario::output::AtomicFile::create(&out.join("compare.csv"))?;
    f.writer().write_all_str(&csv)?;
    f.commit()?;
    let mut methods: Vec<String> = Vec::new();
    for r in &runs {
        if !methods.contains(&r.method) {
            methods.push(r.method.clone());
        }
    }
    let group = |f: &dyn Fn(&Run) -> Option<f64>| -> Vec<(String, Vec<f64>)> {
        methods
            .iter()
            .map(|m| {
                (
                    m.clone(),
                    runs.iter()
                        .filter(|r| &r.method == m)
                        .filter_map(f)
                        .collect(),
                )
            })
            .collect()
    };
    let panels = vec![
        (
            "catch time (caught runs)".to_string(),
            "s".to_string(),
            group(&|r| r.catch_time),
        ),
        (
            "formation RMS error, settled".to_string(),
            "m".to_string(),
            group(&|r| Some(r.rms_settled)),
        ),
        (
            "least obstacle clearance".to_string(),
            "m".to_string(),
            group(&|r| Some(r.min_clearance)),
        ),
    ];
    formica_viz::boxplot::boxplots(&out, "boxplots.png", &panels)?;
    print!("{md}");
    println!(
        "-> {}, {}, {}",
        out.join("compare.md").display(),
        out.join("compare.csv").display(),
        out.join("boxplots.png").display()
    );
    Ok(())
}

/// A CSV table of `header` and `rows`, quoted where a field needs it.
fn csv_text(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(header);
    for r in rows {
        let _ = w.write_record(r);
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

trait WriteStr {
    fn write_all_str(&mut self, s: &str) -> std::io::Result<()>;
}

impl<W: std::io::Write> WriteStr for W {
    fn write_all_str(&mut self, s: &str) -> std::io::Result<()> {
        self.write_all(s.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_brackets_the_rate() {
        let (lo, hi) = wilson(8, 10);
        assert!(lo < 0.8 && hi > 0.8 && lo > 0.4 && hi < 0.98, "{lo} {hi}");
        assert_eq!(wilson(0, 0), (0.0, 1.0));
        let (lo, _) = wilson(0, 20);
        assert_eq!(lo, 0.0);
    }

    fn run(method: &str, inst: u64, caught: bool, t: f64) -> Run {
        Run {
            method: method.into(),
            family: "gap".into(),
            key: ("gap".into(), inst, 1),
            caught,
            catch_time: caught.then_some(t),
            stalled: !caught,
            collisions: 0,
            rms_settled: 0.1,
            min_clearance: 0.2,
            path_length: 10.0,
            effort: 5.0,
        }
    }

    #[test]
    fn paired_table_counts_the_same_worlds() {
        let runs = vec![
            run("paper", 0, true, 40.0),
            run("potential_field", 0, true, 50.0),
            run("paper", 1, true, 40.0),
            run("potential_field", 1, false, 0.0),
            run("paper", 2, false, 0.0),
            run("potential_field", 2, false, 0.0),
        ];
        let (md, csv) = report(&runs);
        assert!(
            md.contains("| potential_field | 1 | 1 | 0 | 1 | 10.000 |"),
            "{md}"
        );
        assert!(
            csv.lines().nth(1).unwrap().starts_with("paper,3,0.667,"),
            "{csv}"
        );
        assert!(csv.contains("potential_field,3,0.333,"), "{csv}");
    }
}
