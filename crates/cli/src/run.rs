//! `formica run`: one scenario, start to end, into a run folder.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use formica_core::metrics::Summary;
use formica_core::simulation::{run as run_sim, Simulation};
use formica_scenario::Scenario;

use crate::BadInput;
use formica_scenario::output::{self, scenario_hash, RunRecorder, TraceFormat, TraceOptions};

#[derive(clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML); without one, the paper's six-robot scenario.
    pub file: Option<PathBuf>,
    /// Folder for the output files [default: runs/<scenario name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Record every k-th step in trace.csv (the last state is always recorded).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub record_every: u64,
    /// Record only these robots (ids and ranges, e.g. `0-99,250`), and
    /// every squad's leader of the moment [default: all].
    #[arg(long, value_name = "IDS")]
    pub record_robots: Option<String>,
    /// Trace format: `csv` (trace.csv), `binary` (trace.bin, packed, about a
    /// third of the size) or `auto` (binary above 4 million rows).
    #[arg(long, default_value = "auto", value_parser = ["csv", "binary", "auto"])]
    pub trace: String,
    /// Worker threads for the step [default: all cores]; results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
    /// Then judge the run from its files (as `formica check`); exit 1 if a claim fails.
    #[arg(long)]
    pub check: bool,
    /// Also write run.mcap for Foxglove (as `formica export --mcap`).
    #[arg(long)]
    pub mcap: bool,
    /// Do not draw the pictures (as `formica render` would).
    #[arg(long)]
    pub no_render: bool,
    #[command(flatten)]
    pub render: crate::render::RenderOptions,
}

fn load(args: &RunArgs) -> Result<(Scenario, String)> {
    let (text, file) = match &args.file {
        Some(p) => (
            formica_scenario::limits::read_text(p, formica_scenario::limits::FILE_BYTES)
                .map_err(|e| BadInput(format!("{}: cannot read: {e}", p.display())))?,
            p.display().to_string(),
        ),
        None => (
            formica_scenario::PAPER_SIX_ROBOTS.to_string(),
            "(built-in paper-six-robots)".to_string(),
        ),
    };
    let stem = args
        .file
        .as_ref()
        .and_then(|p| p.file_stem())
        .and_then(|s| s.to_str())
        .unwrap_or("paper-six-robots");
    let sc = match args.seed {
        None => formica_scenario::parse(&text, &file, stem),
        Some(seed) => formica_scenario::parse_with_seed(&text, &file, stem, seed),
    }
    .map_err(|e| BadInput(e.to_string()))?;
    Ok((sc, scenario_hash(&text)))
}

pub fn run(args: &RunArgs) -> Result<()> {
    crate::set_threads(args.threads)?;
    formica_core::on_pool(|| run_in_pool(args))
}

fn run_in_pool(args: &RunArgs) -> Result<()> {
    let (scenario, hash) = load(args)?;
    // -q: nothing but errors (`formica validate` still lists warnings).
    if !args.quiet {
        for w in &scenario.warnings {
            eprintln!("warning: {w}");
        }
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    crate::check_out_dir(&out, "--out")?;
    let robots = scenario.config.squads.iter().map(|s| s.start.len()).sum();
    let opts = trace_options(args, &scenario, robots)?;
    let start = Instant::now();
    let mut sim = Simulation::new(scenario.config.clone());
    output::begin(&out, &sim, &scenario)?;
    let mut rec = RunRecorder::with_options(&out, &sim, &opts)?;
    let duration = scenario.config.duration;
    let mut progress = Progress::new(!args.quiet && std::io::stderr().is_terminal());
    crate::catch_interrupts();
    let summary = run_sim(&mut sim, &mut rec, args.record_every, |t| {
        progress.update(t, duration);
        if crate::INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed) {
            abandon(&out);
        }
    });
    progress.clear();
    rec.finish()?;
    let wall = start.elapsed().as_secs_f64();
    output::write_json(
        &out.join("summary.json"),
        &output::summary_json(&summary, &scenario, &hash, wall),
    )?;
    if !args.quiet {
        print_summary(&summary, &scenario, wall, &out);
    }
    if !args.no_render {
        crate::render::render(&out, &args.render, args.quiet)?;
    }
    if args.mcap {
        crate::export(&out, (true, None), args.quiet)?;
    }
    if args.check {
        crate::check_dir(&out, args.quiet)?;
    }
    Ok(())
}

/// An interrupted run: its temporary files removed (nothing in `out`
/// vouches for it: `summary.json` was removed when it began), then exit
/// 130, as a shell reports an interrupt.
fn abandon(out: &std::path::Path) -> ! {
    for name in formica_scenario::output::RUN_FILES {
        let _ = std::fs::remove_file(out.join(format!("{name}.tmp")));
    }
    eprintln!(
        "interrupted: {} holds no finished run (its temporary files are removed)",
        out.display()
    );
    std::process::exit(130)
}

/// Robot ids from `0-99,250`: each below `robots`.
pub fn parse_ids(spec: &str, robots: usize) -> Result<Vec<u32>, BadInput> {
    let bad = |part: &str, why: &str| {
        BadInput(format!(
            "--record-robots {spec:?}: {part:?} {why} (expected ids or ranges like 0-99,250, ids from 0 to {})",
            robots.saturating_sub(1)
        ))
    };
    let mut ids = Vec::new();
    for part in spec.split(',').map(str::trim) {
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        let a: u32 = a.trim().parse().map_err(|_| bad(part, "is not an id"))?;
        let b: u32 = b.trim().parse().map_err(|_| bad(part, "is not an id"))?;
        if a > b {
            return Err(bad(part, "runs backwards"));
        }
        if b as usize >= robots {
            return Err(bad(part, "names a robot the scenario does not have"));
        }
        ids.extend(a..=b);
    }
    ids.sort_unstable();
    ids.dedup();
    Ok(ids)
}

fn trace_options(args: &RunArgs, sc: &Scenario, robots: usize) -> Result<TraceOptions> {
    let ids = match &args.record_robots {
        Some(spec) => Some(parse_ids(spec, robots)?),
        None => None,
    };
    let kept = ids
        .as_ref()
        .map_or(robots, |v| v.len() + sc.config.squads.len()) as u64;
    let frames = (sc.config.duration / sc.config.dt).ceil() as u64 / args.record_every + 2;
    let format = match args.trace.as_str() {
        "csv" => TraceFormat::Csv,
        "binary" => TraceFormat::Binary,
        _ => output::auto_format(kept, frames),
    };
    if args.trace == "auto" && format == TraceFormat::Binary && !args.quiet {
        eprintln!(
            "note: about {} trace rows: writing the packed trace.bin (--trace csv for CSV)",
            kept * frames
        );
    }
    Ok(TraceOptions {
        robots: ids,
        format,
    })
}

fn print_summary(s: &Summary, sc: &Scenario, wall: f64, out: &std::path::Path) {
    let caught = match s.catch_time {
        Some(t) => format!("caught at t = {t:.2} s"),
        None => format!("NOT caught in {:.1} s", s.sim_time),
    };
    println!(
        "{} (seed {}): {caught}, collisions {}, formation error {:.3} m RMS settled ({:.3} m whole run)",
        sc.name, sc.config.seed, s.collisions, s.formation_rms_settled, s.formation_rms
    );
    let metres = |x: f64| {
        if x.is_finite() {
            format!("{x:.3} m")
        } else {
            "none".to_string()
        }
    };
    println!(
        "  min clearance {}, min separation {}, crossings {}, formation switches {}, {} steps in {:.0} ms -> {}",
        metres(s.min_obstacle_clearance),
        metres(s.min_separation),
        s.crossings,
        s.formation_switches,
        s.steps,
        wall * 1e3,
        out.display()
    );
}

/// A one-line progress display on a terminal, for runs that take a while.
struct Progress {
    on: bool,
    started: Instant,
    last: f64,
}

impl Progress {
    fn new(on: bool) -> Progress {
        Progress {
            on,
            started: Instant::now(),
            last: 0.0,
        }
    }

    fn update(&mut self, t: f64, total: f64) {
        if !self.on {
            return;
        }
        let el = self.started.elapsed().as_secs_f64();
        if el > 0.5 && el - self.last > 0.2 {
            self.last = el;
            let frac = (t / total).clamp(0.0, 1.0);
            let bar = (frac * 30.0) as usize;
            let eta = if frac > 0.0 { el / frac - el } else { 0.0 };
            eprint!(
                "\r[{}{}] t = {t:.1}/{total:.1} s, ETA {eta:.0} s ",
                "#".repeat(bar),
                ".".repeat(30 - bar)
            );
        }
    }

    fn clear(&self) {
        if self.on && self.last > 0.0 {
            eprint!("\r{}\r", " ".repeat(60));
        }
    }
}
