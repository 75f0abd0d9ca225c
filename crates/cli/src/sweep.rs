//! `formica sweep`: every method × family instance × seed, in parallel,
//! one row per run in `results.csv`; `formica merge` joins shards.
//!
//! Rows are computed in any order but written in job order, and no run
//! depends on another, so the table is the same for any number of threads
//! and for any split into shards, but for the `wall_*` columns.
//!
//! Nothing is lost: each finished row is appended at once to
//! `results.partial.csv` (headed by a fingerprint of the sweep); an
//! interrupted sweep started again with the same file and shard skips the
//! runs already there, and `results.csv` appears, whole, only at the end.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use formica_core::avoidance::crossing::CrossingParams;
use formica_core::config::MethodSpec;
use formica_core::events::{Event, EventKind};
use formica_core::simulation::{run_while, Recorder, RobotSample, Simulation};
use formica_core::target::TargetState;
use formica_scenario::family::{self, Instance, SweepFile};
use rayon::prelude::*;

use crate::results::{self, ResultRow};
use crate::BadInput;
use formica_scenario::output::AtomicFile;

#[derive(clap::Args)]
pub struct SweepArgs {
    /// A sweep file (TOML): methods, seeds, families.
    pub file: PathBuf,
    /// Folder for results.csv (and traces/ with --keep-traces).
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only the K-th of N disjoint slices of the jobs, e.g. 2/4.
    #[arg(long)]
    pub shard: Option<String>,
    /// Keep every run's files under traces/.
    #[arg(long)]
    pub keep_traces: bool,
    /// Do not run: write OUT/sweep.sbatch, a Slurm job array of N shards
    /// (task K runs --shard K/N into OUT/shard-K), and print how to submit
    /// it; `formica merge OUT` joins the shards.
    #[arg(long, value_name = "N", conflicts_with = "shard")]
    pub slurm: Option<usize>,
    /// With --slurm: CPUs of each task (its --threads).
    #[arg(long, requires = "slurm", default_value_t = 1)]
    pub cpus_per_task: usize,
    /// With --slurm: the partition to submit to.
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// With --slurm: each task's time limit (minutes, HH:MM:SS, D-HH:MM).
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// One run of a sweep.
struct Job<'a> {
    index: usize,
    inst: &'a Instance,
    seed: u64,
    method: &'a str,
}

fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || {
        BadInput(format!(
            "--shard {s:?}: expected K/N with 1 <= K <= N, e.g. 2/4"
        ))
    };
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || n == 0 || k > n {
        return Err(bad().into());
    }
    Ok((k, n))
}

fn load(file: &Path) -> Result<SweepFile> {
    Ok(load_text(file)?.1)
}

/// The sweep file at `file`: its text, and the sweep it describes, checked.
pub(crate) fn load_text(file: &Path) -> Result<(String, SweepFile)> {
    let text = formica_scenario::limits::read_text(file, formica_scenario::limits::FILE_BYTES)
        .map_err(|e| BadInput(format!("{}: cannot read: {e}", file.display())))?;
    let sweep: SweepFile = toml::from_str(&text)
        .map_err(|e| BadInput(format!("{}: {}", file.display(), e.to_string().trim_end())))?;
    family::check(&sweep).map_err(|e| BadInput(format!("{}: {e}", file.display())))?;
    Ok((text, sweep))
}

/// How many runs the sweep at `file` has (instances × seeds × methods).
pub(crate) fn job_count(file: &Path) -> Result<usize> {
    let sweep = load(file)?;
    Ok(family::instances(&sweep).len() * sweep.seeds.len() * sweep.methods.len())
}

/// A run stopped by SIGINT or SIGTERM ([`crate::INTERRUPTED`]).
#[derive(Debug)]
struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

/// Whether the sweep goes on: no SIGINT or SIGTERM has come.
fn not_interrupted(_: f64) -> bool {
    !crate::INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed)
}

fn run_job(job: &Job, traces: Option<&Path>) -> Result<ResultRow> {
    if !not_interrupted(0.0) {
        return Err(Interrupted.into());
    }
    let text = family::with_method_and_seed(&job.inst.toml, job.method, job.seed);
    let name = format!("{}-{}", job.inst.family, job.inst.index);
    let sc = formica_scenario::parse(&text, &name, &name)
        .map_err(|e| anyhow::anyhow!("instance {name}: {e}"))?;
    let start = Instant::now();
    let mut sim = Simulation::new(sc.config.clone());
    let hold = match sc.config.method {
        MethodSpec::Paper(p) => p.crossing.hold_s,
        _ => CrossingParams::default().hold_s,
    };
    let (s, flicker) = match traces {
        Some(dir) => {
            let d = dir.join(format!("{name}-s{}-{}", job.seed, job.method));
            std::fs::create_dir_all(&d)?;
            std::fs::write(d.join("scenario.toml"), &text)?;
            formica_scenario::output::write_json(
                &d.join("world.json"),
                &formica_scenario::output::world_json(&sim, &sc),
            )?;
            let mut rec = formica_scenario::output::RunRecorder::create(&d, &sim)?;
            let mut judge = Judge::new(hold, Some(&mut rec));
            let s = run_while(&mut sim, &mut judge, 1, not_interrupted);
            let flicker = judge.flicker;
            let Some(s) = s else {
                // An interrupted run's folder holds no finished run.
                drop(rec);
                let _ = std::fs::remove_dir_all(&d);
                return Err(Interrupted.into());
            };
            rec.finish()?;
            (s, flicker)
        }
        None => {
            // Only the summary is kept: no trace rows.
            sim.set_rows(false);
            let mut judge = Judge::new(hold, None);
            let s = run_while(&mut sim, &mut judge, 1, not_interrupted).ok_or(Interrupted)?;
            (s, judge.flicker)
        }
    };
    let tolerance = sc.config.settle_tolerance_m;
    let restored = (sim.squads().iter())
        .all(|q| q.active.formation == q.cruise && q.max_slot_error <= tolerance);
    let wall = start.elapsed().as_secs_f64() * 1e3;
    let params: Vec<String> = job
        .inst
        .params
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let inst = job.inst;
    let row = ResultRow::of(
        job.index,
        job.method,
        &inst.family,
        inst.index,
        job.seed,
        params.join(";"),
        &s,
        wall,
    );
    // Times at the step's precision, as a run's files write them.
    let clock = formica_scenario::output::StepClock::new(sc.config.dt);
    let row = ResultRow {
        catch_time: row.catch_time.map(|t| clock.time(t)),
        sim_time: row.sim_time.map(|t| clock.time(t)),
        ..row
    };
    Ok(row.judged(restored, flicker))
}

/// What a run's events say beyond its summary, passed on to a recorder
/// if there is one: formation switches sooner than `hold` s after the
/// squad's last.
struct Judge<'a> {
    hold: f64,
    inner: Option<&'a mut dyn Recorder>,
    last_switch: std::collections::BTreeMap<u32, f64>,
    flicker: u64,
}

impl<'a> Judge<'a> {
    fn new(hold: f64, inner: Option<&'a mut dyn Recorder>) -> Judge<'a> {
        Judge {
            hold,
            inner,
            last_switch: Default::default(),
            flicker: 0,
        }
    }
}

impl Recorder for Judge<'_> {
    fn frame(&mut self, robots: &[RobotSample], targets: &[TargetState]) {
        if let Some(r) = self.inner.as_deref_mut() {
            r.frame(robots, targets);
        }
    }

    fn event(&mut self, e: &Event) {
        if e.kind == EventKind::FormationSwitched {
            let last = self.last_switch.insert(e.squad.0, e.t);
            if last.is_some_and(|t| e.t - t < self.hold - 1e-9) {
                self.flicker += 1;
            }
        }
        if let Some(r) = self.inner.as_deref_mut() {
            r.event(e);
        }
    }
}

pub fn sweep(args: &SweepArgs) -> Result<()> {
    if let Some(shards) = args.slurm {
        let o = crate::slurm::ArrayOptions {
            shards,
            cpus_per_task: args.cpus_per_task,
            partition: args.partition.as_deref(),
            time: args.time.as_deref(),
        };
        return crate::slurm::write_array(args, &o);
    }
    let sweep = load(&args.file)?;
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    crate::check_threads(args.threads)?;
    let instances = family::instances(&sweep);
    let mut jobs: Vec<Job> = Vec::new();
    for inst in &instances {
        for &seed in &sweep.seeds {
            for method in &sweep.methods {
                let index = jobs.len();
                jobs.push(Job {
                    index,
                    inst,
                    seed,
                    method,
                });
            }
        }
    }
    let total = jobs.len();
    if let Some((k, n)) = shard {
        jobs.retain(|j| j.index % n == k - 1);
    }
    crate::check_out_dir(&args.out, "--out")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let text = std::fs::read_to_string(&args.file).unwrap_or_default();
    let stamp = format!(
        "# formica sweep {:016x} shard {}",
        sweep_id(&text),
        args.shard.as_deref().unwrap_or("all")
    );
    let partial_path = args.out.join("results.partial.csv");
    let shard_name = args.shard.as_deref().unwrap_or("all").to_string();
    let manifest = Manifest {
        sweep: format!("{:016x}", sweep_id(&text)),
        jobs: total,
        shard: Some(shard_name),
    };
    // A finished table of this very sweep and shard (an array submitted
    // again): its runs are done; else an interrupted one's partial table.
    let mut done = finished(&args.out, &manifest);
    if done.is_empty() {
        done = resume(&partial_path, &stamp);
    }
    let resumed = done.len();
    jobs.retain(|j| !done.contains_key(&j.index));
    let partial = std::sync::Mutex::new(open_partial(
        &partial_path,
        &stamp,
        resumed > 0 && partial_path.exists(),
    )?);
    let traces = args.keep_traces.then(|| args.out.join("traces"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("cannot start the worker threads")?;
    let bar = if args.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(jobs.len() as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {per_sec}, ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    // SIGINT and SIGTERM stop the runs under way at their next step.
    crate::catch_interrupts();
    let rows: Vec<Result<ResultRow>> = pool.install(|| {
        jobs.par_iter()
            .map(|j| {
                let r = run_job(j, traces.as_deref())?;
                {
                    let mut f = partial
                        .lock()
                        .map_err(|_| anyhow::anyhow!("a worker failed"))?;
                    f.serialize(&r)?;
                    f.flush()?;
                }
                bar.inc(1);
                Ok(r)
            })
            .collect()
    });
    bar.finish_and_clear();
    if rows
        .iter()
        .any(|r| r.as_ref().is_err_and(|e| e.is::<Interrupted>()))
    {
        // Every finished run's row is in the partial table: the same
        // command again runs the rest.
        drop(partial);
        let finished = rows.iter().filter(|r| r.is_ok()).count() + resumed;
        eprintln!(
            "interrupted: {finished} of {} runs done are in {} (the unfinished runs' files are removed); the same command again runs the rest",
            jobs.len() + resumed,
            partial_path.display()
        );
        std::process::exit(130);
    }
    let mut all: Vec<ResultRow> = done.into_values().collect();
    for r in rows {
        all.push(r?);
    }
    all.sort_by_key(|r| r.job);
    write_results(&args.out.join("results.csv"), &all)?;
    write_params(&args.out, &instances, &all)?;
    formica_scenario::output::write_json(&args.out.join(MANIFEST), &manifest.json())?;
    drop(partial);
    let _ = std::fs::remove_file(&partial_path);
    if resumed > 0 && !args.quiet {
        println!("resumed: {resumed} runs were already done");
    }
    if !args.quiet {
        println!(
            "{} runs ({} of {total} jobs{}) in {:.1} s -> {}",
            jobs.len(),
            jobs.len(),
            shard.map_or(String::new(), |(k, n)| format!(", shard {k}/{n}")),
            start.elapsed().as_secs_f64(),
            args.out.join("results.csv").display()
        );
    }
    Ok(())
}

/// The rows of `out/results.csv` if its manifest is `m` (the same sweep
/// and shard), by job.
fn finished(out: &Path, m: &Manifest) -> std::collections::BTreeMap<usize, ResultRow> {
    let table = out.join("results.csv");
    match Manifest::beside(&table) {
        Ok(Some(was)) if was == *m => {}
        _ => return Default::default(),
    }
    let Ok(text) = std::fs::read_to_string(&table) else {
        return Default::default();
    };
    let rows = results::parse(&text, &table, false).unwrap_or_default();
    rows.into_iter().map(|r| (r.job, r)).collect()
}

fn fnv(start: u64, bytes: &[u8]) -> u64 {
    (bytes.iter()).fold(start, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// What a sweep's tables are known by: its file's text and the formica
/// build that runs it (a hash of the running executable), so that a
/// table or partial table another build left in `--out` is not taken for
/// this one's: run again after a rebuild, a sweep reruns its jobs rather
/// than keep the old build's rows (it did, silently), and `merge` refuses
/// shards of two builds.
pub(crate) fn sweep_id(text: &str) -> u64 {
    static BUILD: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    let build = *BUILD.get_or_init(|| {
        (std::env::current_exe().and_then(std::fs::read))
            .map_or(0, |exe| fnv(0xcbf2_9ce4_8422_2325, &exe))
    });
    fnv(build, text.as_bytes())
}

/// `params.csv` in `out`: the drawn parameters of `rows`' jobs, a column
/// a parameter of the whole sweep (`instances`).
fn write_params(out: &Path, instances: &[Instance], rows: &[ResultRow]) -> Result<()> {
    let header = results::params_header(instances);
    let ran: Vec<(usize, &Instance)> = rows
        .iter()
        .filter_map(|r| {
            let inst =
                (instances.iter()).find(|i| i.family == r.family && i.index == r.instance)?;
            Some((r.job, inst))
        })
        .collect();
    let text = results::params_text(&header, &results::params_rows(&header, &ran))?;
    let mut f = AtomicFile::create(&out.join(results::PARAMS_CSV))?;
    f.writer().write_all(text.as_bytes())?;
    f.commit()?;
    Ok(())
}

/// The `params.csv` tables beside `tables`, joined in job order into
/// `out`'s folder; nothing if a table has none (a sweep of an older
/// formica), and refused if two disagree on the columns.
fn merge_params(out: &Path, tables: &[PathBuf]) -> Result<()> {
    let mut header: Option<Vec<String>> = None;
    let mut rows: Vec<Vec<String>> = Vec::new();
    for t in tables {
        let p = t.with_file_name(results::PARAMS_CSV);
        if !p.exists() {
            return Ok(());
        }
        let (h, r) = results::read_params(&p)?;
        match &header {
            Some(first) if *first != h => {
                let why = format!("{}: its columns are not the other shards'", p.display());
                return Err(BadInput(why).into());
            }
            Some(_) => {}
            None => header = Some(h),
        }
        rows.extend(r);
    }
    let Some(header) = header else {
        return Ok(());
    };
    rows.sort_by_key(|r| r.first().and_then(|j| j.parse::<usize>().ok()));
    let text = results::params_text(&header, &rows)?;
    let mut f = AtomicFile::create(&out.with_file_name(results::PARAMS_CSV))?;
    f.writer().write_all(text.as_bytes())?;
    f.commit()?;
    Ok(())
}

/// `rows` as the results table at `path`, written whole or not at all.
fn write_results(path: &Path, rows: &[ResultRow]) -> Result<()> {
    let mut out = AtomicFile::create(path)?;
    {
        let mut w = results::writer(out.writer());
        results::header(&mut w)?;
        for r in rows {
            w.serialize(r)?;
        }
        w.flush()?;
    }
    out.commit()?;
    Ok(())
}

/// The rows of an interrupted run of the same sweep, by job: the
/// partial table's, if its stamp is this sweep's (a row cut short by the
/// interruption is run again).
fn resume(path: &Path, stamp: &str) -> std::collections::BTreeMap<usize, ResultRow> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Default::default();
    };
    let Some(table) = text.strip_prefix(stamp).and_then(|t| t.strip_prefix('\n')) else {
        return Default::default();
    };
    let rows = results::parse(table, path, true).unwrap_or_default();
    rows.into_iter().map(|r| (r.job, r)).collect()
}

/// The partial table, its stamp and header written if it is new; a torn
/// last line dropped before appending to an old one.
fn open_partial(path: &Path, stamp: &str, append: bool) -> Result<csv::Writer<std::fs::File>> {
    if append {
        let text = std::fs::read_to_string(path)?;
        let keep: String = match text.rfind('\n') {
            Some(i) => text[..=i].to_string(),
            None => String::new(),
        };
        std::fs::write(path, keep)?;
        let f = std::fs::OpenOptions::new().append(true).open(path)?;
        return Ok(results::writer(f));
    }
    let mut f =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    writeln!(f, "{stamp}")?;
    let mut w = results::writer(f);
    results::header(&mut w)?;
    w.flush()?;
    Ok(w)
}

/// `formica merge`: joins shard tables into one, in job order.
/// What a sweep's `results.csv` is a table of, beside it in `sweep.json`:
/// the sweep file's fingerprint and how many jobs the whole sweep has
/// (every shard's table says the same), so that `merge` joins only the
/// shards of one sweep and says when some are missing.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Manifest {
    pub sweep: String,
    pub jobs: usize,
    /// The shard its table holds (`K/N`, or `all`); none in a joined one.
    pub shard: Option<String>,
}

const MANIFEST: &str = "sweep.json";

impl Manifest {
    fn json(&self) -> serde_json::Value {
        match &self.shard {
            Some(k) => serde_json::json!({ "sweep": self.sweep, "jobs": self.jobs, "shard": k }),
            None => serde_json::json!({ "sweep": self.sweep, "jobs": self.jobs }),
        }
    }

    /// The manifest beside results table `table`, if there is one.
    pub(crate) fn beside(table: &Path) -> Result<Option<Manifest>> {
        let path = table.with_file_name(MANIFEST);
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(None);
        };
        let bad = || BadInput(format!("{}: not a formica sweep manifest", path.display()));
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|_| bad())?;
        match (v["sweep"].as_str(), v["jobs"].as_u64()) {
            (Some(s), Some(j)) => Ok(Some(Manifest {
                sweep: s.to_string(),
                jobs: j as usize,
                shard: v["shard"].as_str().map(str::to_string),
            })),
            _ => Err(bad().into()),
        }
    }
}

pub fn merge(out: &Path, inputs: &[PathBuf]) -> Result<()> {
    let mut rows: Vec<ResultRow> = Vec::new();
    let mut sweep: Option<(Manifest, &PathBuf)> = None;
    for f in inputs {
        let text = formica_scenario::limits::read_text(f, formica_scenario::limits::TABLE_BYTES)
            .map_err(|e| BadInput(format!("{}: cannot read: {e}", f.display())))?;
        if !text.is_empty() && !text.ends_with('\n') {
            let why = format!(
                "{}: its last row is cut short (no end of line)",
                f.display()
            );
            return Err(BadInput(why).into());
        }
        if let Some(m) = Manifest::beside(f)? {
            match &sweep {
                Some((first, from)) if first.sweep != m.sweep || first.jobs != m.jobs => {
                    let why = format!(
                        "{} and {} are tables of different sweeps ({} and {})",
                        from.display(),
                        f.display(),
                        first.sweep,
                        m.sweep
                    );
                    return Err(BadInput(why).into());
                }
                Some(_) => {}
                None => sweep = Some((m, f)),
            }
        }
        rows.extend(results::parse(&text, f, false)?);
    }
    rows.sort_by_key(|r| r.job);
    for w in rows.windows(2) {
        if w[0].job == w[1].job {
            let why = format!("job {} appears twice: the shards overlap", w[0].job);
            return Err(BadInput(why).into());
        }
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        crate::check_out_dir(dir, "--out")?;
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    write_results(out, &rows)?;
    merge_params(out, inputs)?;
    if let Some((m, _)) = &sweep {
        if rows.len() < m.jobs {
            eprintln!(
                "warning: {} of the sweep's {} jobs are in these tables: a shard is missing",
                rows.len(),
                m.jobs
            );
        }
        let joined = Manifest {
            shard: None,
            ..m.clone()
        };
        formica_scenario::output::write_json(&out.with_file_name(MANIFEST), &joined.json())?;
    }
    println!(
        "{} rows from {} tables -> {}",
        rows.len(),
        inputs.len(),
        out.display()
    );
    Ok(())
}
