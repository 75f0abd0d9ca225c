//! Sweeps on a Slurm cluster: `formica sweep FILE --out DIR --slurm N`
//! writes `DIR/sweep.sbatch`, a job array whose task K runs shard K/N of
//! the sweep into `DIR/shard-K/`, and `formica merge DIR` joins the shards
//! it finds there, refusing a missing, unfinished or foreign one by name.
//!
//! Each shard is an ordinary `formica sweep --shard K/N`, so it resumes as
//! a sweep does: a re-submitted array skips the runs its shards finished.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::sweep::{self, Manifest, SweepArgs};
use crate::BadInput;

/// The sweep folder's own manifest: which sweep, how many jobs, how many
/// shards, from which file.
const SLURM_MANIFEST: &str = "slurm.json";

/// The most shards an array may have (Slurm's default `MaxArraySize` is
/// 1,001).
pub const MAX_SHARDS: usize = 1000;

/// What `--slurm` was given besides N.
pub struct ArrayOptions<'a> {
    pub shards: usize,
    pub cpus_per_task: usize,
    pub partition: Option<&'a str>,
    pub time: Option<&'a str>,
}

/// `s` in single quotes for the shell.
fn quoted(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// `path` made absolute (a job runs from wherever Slurm starts it).
fn absolute(path: &Path) -> Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("cannot resolve {}", path.display()))
}

/// Checks what goes into `#SBATCH` lines, which Slurm reads without quotes.
fn check_options(o: &ArrayOptions, out: &Path) -> Result<()> {
    let bad = |why: String| Err(BadInput(why).into());
    if !(1..=MAX_SHARDS).contains(&o.shards) {
        return bad(format!(
            "--slurm {}: expected 1 to {MAX_SHARDS} shards",
            o.shards
        ));
    }
    if !(1..=crate::MAX_THREADS).contains(&o.cpus_per_task) {
        return bad(format!(
            "--cpus-per-task {}: expected 1 to {}",
            o.cpus_per_task,
            crate::MAX_THREADS
        ));
    }
    let word = |s: &str| {
        !s.is_empty()
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || "_.-,".contains(c))
    };
    if let Some(p) = o.partition.filter(|p| !word(p)) {
        return bad(format!(
            "--partition {p:?}: expected a partition name (letters, digits, _ . - ,)"
        ));
    }
    let clock = |s: &str| {
        !s.is_empty()
            && s.chars()
                .all(|c| c.is_ascii_digit() || c == ':' || c == '-')
    };
    if let Some(t) = o.time.filter(|t| !clock(t)) {
        return bad(format!(
            "--time {t:?}: expected a Slurm time limit (minutes, MM:SS, HH:MM:SS, D-HH:MM)"
        ));
    }
    let text = out.display().to_string();
    if text
        .chars()
        .any(|c| c.is_whitespace() || c == '%' || c.is_control())
    {
        return bad(format!(
            "--out {text:?}: Slurm reads #SBATCH paths unquoted; expected a folder without spaces or %"
        ));
    }
    Ok(())
}

/// `formica sweep FILE --out DIR --slurm N`: the array script, and how to
/// submit it.
pub fn write_array(args: &SweepArgs, o: &ArrayOptions) -> Result<()> {
    let (text, _) = sweep::load_text(&args.file)?;
    let jobs = sweep::job_count(&args.file)?;
    let out = absolute(&args.out)?;
    crate::check_out_dir(&out, "--out")?;
    check_options(o, &out)?;
    if o.shards > jobs {
        return Err(BadInput(format!(
            "--slurm {}: the sweep has {jobs} runs; expected at most that many shards",
            o.shards
        ))
        .into());
    }
    let file = absolute(&args.file)?;
    let exe = std::env::current_exe().context("cannot find the formica executable")?;
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let n = o.shards;
    let mut s = String::new();
    s += "#!/bin/bash\n";
    s += &format!(
        "# formica sweep {} as a Slurm job array: task K runs shard K/{n} into shard-K/.\n",
        file.display()
    );
    s += &format!(
        "# Submit: sbatch {}/sweep.sbatch    Then: formica merge {}\n",
        out.display(),
        out.display()
    );
    s += "#SBATCH --job-name=formica-sweep\n";
    s += &format!("#SBATCH --array=1-{n}\n");
    s += &format!("#SBATCH --cpus-per-task={}\n", o.cpus_per_task);
    s += &format!("#SBATCH --output={}/slurm-%A_%a.out\n", out.display());
    if let Some(p) = o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = o.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    s += "set -euo pipefail\n";
    s += "K=\"$SLURM_ARRAY_TASK_ID\"\n";
    s += &format!(
        "exec {} sweep {} --out {}/shard-\"$K\" --shard \"$K\"/{n} --threads \"${{SLURM_CPUS_PER_TASK:-{}}}\" -q\n",
        quoted(&exe.display().to_string()),
        quoted(&file.display().to_string()),
        quoted(&out.display().to_string()),
        o.cpus_per_task
    );
    let script = out.join("sweep.sbatch");
    std::fs::write(&script, s).with_context(|| format!("cannot write {}", script.display()))?;
    let manifest = serde_json::json!({
        "sweep": format!("{:016x}", sweep::sweep_id(&text)),
        "jobs": jobs,
        "shards": n,
        "file": file.display().to_string(),
    });
    formica_scenario::output::write_json(&out.join(SLURM_MANIFEST), &manifest)?;
    if !args.quiet {
        println!(
            "{jobs} runs in {n} shards of {} cpus -> {}\nsubmit:  sbatch {}\nwatch:   squeue --me\nthen:    formica merge {}",
            o.cpus_per_task,
            script.display(),
            script.display(),
            out.display()
        );
    }
    Ok(())
}

/// How many of a sweep's `jobs` jobs shard `k` of `n` runs (job j goes to
/// shard j mod n + 1).
fn shard_jobs(jobs: usize, k: usize, n: usize) -> usize {
    (0..jobs).filter(|j| j % n == k - 1).count()
}

/// `formica merge DIR`: every shard of the sweep folder `DIR` joined into
/// `out` (default `DIR/results.csv`).
pub fn merge_folder(dir: &Path, out: Option<&Path>) -> Result<()> {
    let path = dir.join(SLURM_MANIFEST);
    let text = std::fs::read_to_string(&path).map_err(|_| {
        BadInput(format!(
            "{}: no {SLURM_MANIFEST}: not a sweep folder written by `formica sweep --slurm` (to join tables, give them with --out)",
            dir.display()
        ))
    })?;
    let bad = || {
        BadInput(format!(
            "{}: not a formica sweep folder manifest",
            path.display()
        ))
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|_| bad())?;
    let (Some(want), Some(jobs), Some(n)) = (
        v["sweep"].as_str(),
        v["jobs"].as_u64(),
        v["shards"].as_u64(),
    ) else {
        return Err(bad().into());
    };
    let (jobs, n) = (jobs as usize, n as usize);
    if !(1..=MAX_SHARDS).contains(&n) {
        return Err(bad().into());
    }
    let mut problems = Vec::new();
    let mut tables = Vec::new();
    for k in 1..=n {
        let shard = dir.join(format!("shard-{k}"));
        let table = shard.join("results.csv");
        let expected = shard_jobs(jobs, k, n);
        if table.exists() {
            match Manifest::beside(&table)? {
                Some(m) if m.sweep == want && m.jobs == jobs => tables.push(table),
                Some(m) => problems.push(format!(
                    "shard-{k} is a table of another sweep ({}, this folder's is {want})",
                    m.sweep
                )),
                None => problems.push(format!("shard-{k}: no sweep.json beside its table")),
            }
        } else if let Ok(partial) = std::fs::read_to_string(shard.join("results.partial.csv")) {
            // Its stamp and header, then a row a finished run.
            let done = partial.lines().count().saturating_sub(2);
            problems.push(format!(
                "shard-{k} is incomplete ({done} of {expected} runs): still running, or stopped (submit the array again: it resumes)"
            ));
        } else {
            problems.push(format!("shard-{k} is missing (no {})", table.display()));
        }
    }
    if !problems.is_empty() {
        return Err(BadInput(format!(
            "{}: {} of {n} shards cannot be joined: {}",
            dir.display(),
            problems.len(),
            problems.join("; ")
        ))
        .into());
    }
    let out = out.map_or_else(|| dir.join("results.csv"), Path::to_path_buf);
    sweep::merge(&out, &tables)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_the_jobs_as_the_sweep_does() {
        let (jobs, n) = (10, 4);
        let sizes: Vec<usize> = (1..=n).map(|k| shard_jobs(jobs, k, n)).collect();
        assert_eq!(sizes, [3, 3, 2, 2]);
        assert_eq!(sizes.iter().sum::<usize>(), jobs);
    }

    #[test]
    fn the_shell_reads_a_quoted_path_as_it_is() {
        assert_eq!(quoted("/a b/c"), "'/a b/c'");
        assert_eq!(quoted("it's"), r"'it'\''s'");
    }

    #[test]
    fn what_slurm_reads_unquoted_is_checked() {
        let o = |p: Option<&'static str>, t: Option<&'static str>| ArrayOptions {
            shards: 4,
            cpus_per_task: 2,
            partition: p,
            time: t,
        };
        let dir = Path::new("/tmp/sweep");
        assert!(check_options(&o(Some("gpu,cpu"), Some("1-02:00:00")), dir).is_ok());
        assert!(check_options(&o(Some("a\n#SBATCH --x"), None), dir).is_err());
        assert!(check_options(&o(None, Some("1h")), dir).is_err());
        assert!(check_options(&o(None, None), Path::new("/tmp/a b")).is_err());
        assert!(check_options(&o(None, None), Path::new("/tmp/100%")).is_err());
        let zero = ArrayOptions {
            shards: 0,
            ..o(None, None)
        };
        assert!(check_options(&zero, dir).is_err());
    }
}
