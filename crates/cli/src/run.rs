//! `formica run`: one scenario, start to end, into a run folder.

use std::fs;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use formica_core::metrics::Summary;
use formica_core::simulation::{run as run_sim, Simulation};
use formica_scenario::Scenario;
use serde_json::json;

use crate::output::{world_json, write_json, CsvRecorder};
use crate::BadInput;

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

/// FNV-1a, 64 bits: a stable fingerprint of the scenario text.
fn fnv1a(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn load(args: &RunArgs) -> Result<(Scenario, String)> {
    let (text, file) = match &args.file {
        Some(p) => (
            fs::read_to_string(p)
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
    let mut sc =
        formica_scenario::parse(&text, &file, stem).map_err(|e| BadInput(e.to_string()))?;
    if let Some(seed) = args.seed {
        // Re-validate so that random spawns are drawn from the new seed.
        let text2 = override_seed(&text, seed);
        sc = formica_scenario::parse(&text2, &file, stem).map_err(|e| BadInput(e.to_string()))?;
    }
    Ok((sc, fnv1a(&text)))
}

/// The scenario text with its top-level `seed` replaced.
fn override_seed(text: &str, seed: u64) -> String {
    let mut doc: toml::Table = text.parse().unwrap_or_default();
    doc.insert("seed".into(), toml::Value::Integer(seed as i64));
    doc.to_string()
}

pub fn run(args: &RunArgs) -> Result<()> {
    crate::set_threads(args.threads)?;
    let (scenario, hash) = load(args)?;
    for w in &scenario.warnings {
        eprintln!("warning: {w}");
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    // A summary from an earlier run must not vouch for this one's files.
    let summary_path = out.join("summary.json");
    if summary_path.exists() {
        fs::remove_file(&summary_path)
            .with_context(|| format!("cannot remove {}", summary_path.display()))?;
    }
    let start = Instant::now();
    let mut sim = Simulation::new(scenario.config.clone());
    write_json(&out.join("world.json"), &world_json(&sim, &scenario))?;
    let mut rec = CsvRecorder::create(&out, &sim)?;
    let duration = scenario.config.duration;
    let mut progress = Progress::new(!args.quiet && std::io::stderr().is_terminal());
    let summary = run_sim(&mut sim, &mut rec, args.record_every, |t| {
        progress.update(t, duration)
    });
    progress.clear();
    rec.finish()?;
    let wall = start.elapsed().as_secs_f64();
    write_json(
        &summary_path,
        &summary_json(&summary, &scenario, &hash, wall),
    )?;
    if !args.quiet {
        print_summary(&summary, &scenario, wall, &out);
    }
    if !args.no_render {
        crate::render::render(&out, &args.render, args.quiet)?;
    }
    if args.mcap {
        crate::export(&out, true, args.quiet)?;
    }
    if args.check {
        crate::check_dir(&out, args.quiet)?;
    }
    Ok(())
}

fn summary_json(s: &Summary, sc: &Scenario, hash: &str, wall: f64) -> serde_json::Value {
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
        "wall_time_s": wall,
        "seed": sc.config.seed,
        "scenario_hash": hash,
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
