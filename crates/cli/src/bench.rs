//! `formica bench`: fixed, documented workloads, timed.
//!
//! - `paper`: the six-robot paper scenario, whole runs (also with its files
//!   written), and the real-time factor;
//! - `squads`: many squads of 10 with obstacles, range sensing and the
//!   safety layer on (a `[swarm]` at constant density: N/10 squads, N/5
//!   obstacles, field side 10·√N m);
//! - `crowd`: robots among robots on RVO2's workloads, `ring` (N robots
//!   on a circle of radius 0.8·N heading for the antipodes) and `disk` (a
//!   square lattice of spacing 4 filling a disk, each heading for −p),
//!   and `random` (robots on random sites of a lattice of spacing 4 with
//!   twice the sites, half bound for another's start, half for a free
//!   site, drawn from `--seed`);
//!   radius 1.5, speed 2, step 0.25, neighbour distance 15, at most 10
//!   neighbours, as RVO2's examples set them; each planner of
//!   [`PLANNERS`] before the safety layer, and `rvo2`, RVO2's own
//!   algorithm on holonomic discs without the layer, the reference;
//! - `kernel`: the formation update (eqs 11-15) and tracking alone, struct
//!   of arrays, against the bare unicycle-and-tracking loop.
//!
//! Speeds are medians of repeated timings; the machine is shared and noisy.

use std::io::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use formica_core::columns::{FollowerColumns, KernelParams};
use formica_core::config::{MethodSpec, SimConfig};
use formica_core::controller::{
    FollowerDecision, FollowerMemory, FollowerView, LeaderDecision, LeaderMemory, LeaderView,
    Limited, Method, Paper, Safe,
};
use formica_core::formation::Slot;
use formica_core::geometry::Vec2;
use formica_core::robot::{integrate, Command, Pose};
use formica_core::simulation::{Phase, Recorder, Simulation};
use formica_core::tracking::{kanayama, posture_error, Gains};
use serde_json::json;

use crate::BadInput;

mod crowd;
use crowd::{crowd, PLANNERS};

#[derive(clap::Args)]
pub struct BenchArgs {
    /// paper, squads, crowd-ring, crowd-disk, crowd-random (or crowd: the three), kernel (or all)
    pub workload: String,
    /// Robots [default: 10², 10³, 10⁴, 10⁵ in turn; the paper has six].
    #[arg(long)]
    pub robots: Option<usize>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Steps to time [default: chosen per size].
    #[arg(long)]
    pub steps: Option<u64>,
    /// The crowd's planner: reciprocal (ORCA on the robot's disc with a
    /// passing side), orca (through a point ahead of the axle), drive
    /// (formica's drive law), rvo2 (holonomic discs without the safety
    /// layer: RVO2's algorithm, the reference); a comma list, both
    /// (reciprocal and drive) or all.
    #[arg(long, default_value = "both")]
    pub planner: String,
    /// The squads' localization: truth, odometry or ekf (the filter with
    /// a fix once a second).
    #[arg(long, default_value = "truth")]
    pub localization: String,
    /// The seed of `crowd-random`'s sites and goals.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// One JSON object per line instead of `key=value` lines.
    #[arg(long)]
    pub json: bool,
}

/// Resident memory of this process, bytes (Linux; 0 elsewhere).
fn rss() -> usize {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .nth(1)
                .and_then(|p| p.parse::<usize>().ok())
        })
        .map_or(0, |pages| pages * 4096)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn emit(json: bool, v: serde_json::Value) {
    if json {
        println!("{v}");
        return;
    }
    let mut line = String::new();
    let o = v.as_object().expect("object");
    for (k, x) in o {
        match x {
            serde_json::Value::Number(n) if n.is_f64() => {
                line += &format!("{k}={}  ", human(n.as_f64().unwrap_or(0.0)))
            }
            other => line += &format!("{k}={other}  "),
        }
    }
    println!("{}", line.trim_end());
    let _ = std::io::stdout().flush();
}

/// `x` as a person reads it: whole with thousands separated from 1,000
/// on, four significant digits below.
fn human(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x.abs() >= 1000.0 {
        let digits = format!("{:.0}", x.abs());
        let mut out = String::new();
        for (k, c) in digits.chars().enumerate() {
            if k > 0 && (digits.len() - k) % 3 == 0 {
                out.push(',');
            }
            out.push(c);
        }
        return if x < 0.0 { format!("-{out}") } else { out };
    }
    if x == 0.0 {
        return "0".into();
    }
    let decimals = (3 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    format!("{x:.decimals$}")
}

fn threads() -> usize {
    rayon::current_num_threads()
}

fn paper(json: bool) -> Result<()> {
    let sc = formica_scenario::parse(
        formica_scenario::PAPER_SIX_ROBOTS,
        "paper",
        "paper-six-robots",
    )?;
    let mut walls = Vec::new();
    let mut summary = None;
    for _ in 0..15 {
        let start = Instant::now();
        let mut sim = Simulation::new(sc.config.clone());
        // No trace is kept: no rows (the run with files below writes them).
        sim.set_rows(false);
        while !sim.done() {
            sim.step();
        }
        walls.push(start.elapsed().as_secs_f64());
        summary = Some(sim.summary());
    }
    let s = summary.expect("ran");
    let wall = median(walls);
    // A whole run with its files written, as `formica run --no-render` does.
    let dir = std::env::temp_dir().join(format!("formica-bench-{}", std::process::id()));
    let mut with_files = Vec::new();
    for _ in 0..7 {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)?;
        let start = Instant::now();
        let mut sim = Simulation::new(sc.config.clone());
        formica_scenario::output::write_json(
            &dir.join("world.json"),
            &formica_scenario::output::world_json(&sim, &sc),
        )?;
        let mut rec = formica_scenario::output::RunRecorder::create(&dir, &sim)?;
        let sum = formica_core::simulation::run(&mut sim, &mut rec, 1, |_| {});
        rec.finish()?;
        formica_scenario::output::write_json(
            &dir.join("summary.json"),
            &json!({"steps": sum.steps}),
        )?;
        with_files.push(start.elapsed().as_secs_f64());
    }
    let _ = std::fs::remove_dir_all(&dir);
    let robot_steps = s.steps as f64 * 6.0;
    emit(
        json,
        json!({
            "workload": "paper", "robots": 6, "threads": threads(), "steps": s.steps,
            "robot_steps_per_s": robot_steps / wall, "ns_per_robot_step": wall * 1e9 / robot_steps,
            "wall_run_ms": wall * 1e3, "wall_run_with_files_ms": median(with_files) * 1e3,
            "real_time_factor": s.sim_time / wall, "bytes_per_robot": serde_json::Value::Null,
        }),
    );
    Ok(())
}

fn squads(n: usize, steps: Option<u64>, localization: &str, json: bool) -> Result<()> {
    let squads = (n / 10).max(1);
    let side = 10.0 * (n as f64).sqrt().max(10.0);
    let mut text = format!(
        "seed = 1\n[sim]\nduration = 100000.0\nstop_on_catch = false\n[swarm]\nsquads = {squads}\nrobots = 10\nfield = [{side}, {side}]\nobstacles = {}\ntarget_distance = {}\n",
        n / 5,
        side
    );
    text += &match localization {
        "truth" => String::new(),
        "odometry" => "[localization]\nkind = \"odometry\"\n".into(),
        "ekf" => "[localization]\nkind = \"ekf\"\nfix_interval = 1.0\n".into(),
        other => {
            return Err(BadInput(format!(
                "bench --localization {other:?}: expected truth, odometry or ekf"
            ))
            .into())
        }
    };
    let sc = formica_scenario::parse(&text, "bench", "squads")
        .map_err(|e| BadInput(format!("bench squads --robots {n}: {e}")))?;
    let before = rss();
    let mut sim = Simulation::new(sc.config);
    // Robot-steps, not recording: no trace rows, as in a sweep.
    sim.set_rows(false);
    sim.step();
    let bytes = rss().saturating_sub(before) as f64 / (squads * 10) as f64;
    let steps = steps.unwrap_or(((2e6 / n as f64) as u64).clamp(5, 400));
    sim.time_phases();
    let t0 = sim.phase_times();
    let mut laps = Vec::new();
    for _ in 0..steps {
        let start = Instant::now();
        sim.step();
        laps.push(start.elapsed().as_secs_f64());
    }
    let t1 = sim.phase_times();
    let robots = (squads * 10) as f64;
    let per = median(laps);
    let mut phases = serde_json::Map::new();
    let total: f64 = (0..Phase::ALL.len()).map(|k| (t1[k] - t0[k]) as f64).sum();
    for (k, p) in Phase::ALL.iter().enumerate() {
        phases.insert(
            format!("ns_{}", p.name()),
            json!((t1[k] - t0[k]) as f64 / (steps as f64 * robots)),
        );
    }
    let extra = squads_extra(&mut sim, steps, robots)?;
    let rays = sc_rays(&text) * squads as f64;
    // The leaders scan in the decide phase: sense and decide together
    // bound what the rays cost.
    let (sense, decide) = (Phase::Sense as usize, Phase::Decide as usize);
    let sense_s = (t1[sense] - t0[sense] + t1[decide] - t0[decide]) as f64 * 1e-9;
    let mut v = json!({
        "workload": "squads", "robots": robots as usize, "threads": threads(), "steps": steps,
        "robot_steps_per_s": robots / per, "ns_per_robot_step": per * 1e9 / robots,
        "bytes_per_robot": bytes, "obstacles": n / 5, "trace_rows": false, "localization": localization,
        "ns_per_ray_upper_bound": sense_s * 1e9 / (rays * steps as f64),
        "phase_share": total / (steps as f64 * robots),
    });
    v.as_object_mut().expect("object").extend(phases);
    v.as_object_mut().expect("object").extend(extra);
    emit(json, v);
    Ok(())
}

/// Wall time (ns, every thread together) and calls of a timed method.
#[derive(Default)]
struct Tally {
    ns: AtomicU64,
    calls: AtomicU64,
}

impl Tally {
    fn add(&self, start: Instant) {
        let ns = start.elapsed().as_nanos() as u64;
        self.ns.fetch_add(ns, Ordering::Relaxed);
        self.calls.fetch_add(1, Ordering::Relaxed);
    }

    fn read(&self) -> (u64, u64) {
        (
            self.ns.load(Ordering::Relaxed),
            self.calls.load(Ordering::Relaxed),
        )
    }
}

/// A method whose every decision is timed into its tally.
struct Timed<M> {
    inner: M,
    tally: Arc<Tally>,
}

impl<M: Method> Method for Timed<M> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn lead(&self, mem: &mut LeaderMemory, view: &LeaderView) -> LeaderDecision {
        let start = Instant::now();
        let d = self.inner.lead(mem, view);
        self.tally.add(start);
        d
    }

    fn follow(&self, mem: &mut FollowerMemory, view: &FollowerView) -> FollowerDecision {
        let start = Instant::now();
        let d = self.inner.follow(mem, view);
        self.tally.add(start);
        d
    }
}

/// The paper's method as the simulation runs it (`Safe<Limited<Paper>>`),
/// timed outside the safety layer (`outer`) and inside it (`inner`).
fn timed_paper(cfg: &SimConfig, outer: &Arc<Tally>, inner: &Arc<Tally>) -> Result<Box<dyn Method>> {
    let MethodSpec::Paper(params) = cfg.method else {
        anyhow::bail!("bench squads: the workload runs the paper's method");
    };
    let limited = Timed {
        inner: Limited(Paper { params }),
        tally: inner.clone(),
    };
    let safe = Safe {
        inner: limited,
        params: cfg.safety_params(),
    };
    Ok(Box::new(Timed {
        inner: safe,
        tally: outer.clone(),
    }))
}

/// What the squads' phases hold inside them or leave out, from a few more
/// steps of `sim` (`robots` robots): `ns_safety`, the safety layer's time
/// a robot-step (the method timed outside and inside it, less what an
/// empty timing takes),
/// and `ns_record_csv`, `ns_record_binary`, a recorder's time a
/// robot-step to take every row into a trace of that format (the rows
/// on; the recorder's calls alone, not the rows written in the step).
fn squads_extra(
    sim: &mut Simulation,
    steps: u64,
    robots: f64,
) -> Result<serde_json::Map<String, serde_json::Value>> {
    use formica_scenario::output::{RunRecorder, TraceFormat, TraceOptions};
    let extra = (steps / 4).max(2);
    let mut out = serde_json::Map::new();
    let (outer, inner) = (Arc::new(Tally::default()), Arc::new(Tally::default()));
    let untimed = sim.replace_method(timed_paper(sim.config(), &outer, &inner)?.into());
    for _ in 0..extra {
        sim.step();
    }
    sim.replace_method(untimed);
    // The safety layer's part: the safe method's time less the time of
    // what it wraps, and less the clock's own part of each inner timing
    // (an interval round nothing, at its least: the mean of such
    // intervals on a loaded machine took more than the safety layer
    // itself and left nothing).
    let empty = (0..10_000)
        .map(|_| std::hint::black_box(Instant::now()).elapsed().as_nanos())
        .min()
        .unwrap_or(0) as f64;
    let (outer_ns, _) = outer.read();
    let (inner_ns, calls) = inner.read();
    let spent = (outer_ns as f64 - inner_ns as f64 - calls as f64 * empty).max(0.0);
    out.insert("ns_safety".into(), json!(spent / (extra as f64 * robots)));
    sim.set_rows(true);
    for (name, format) in [("csv", TraceFormat::Csv), ("binary", TraceFormat::Binary)] {
        let dir = std::env::temp_dir().join(format!(
            "formica-bench-record-{}-{name}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)?;
        let opts = TraceOptions {
            robots: None,
            format,
        };
        let mut rec = RunRecorder::with_options(&dir, sim, &opts)?;
        let mut spent = 0.0;
        for _ in 0..extra {
            sim.step();
            let start = Instant::now();
            rec.frame(sim.samples(), sim.target_samples());
            spent += start.elapsed().as_secs_f64();
        }
        rec.finish()?;
        let _ = std::fs::remove_dir_all(&dir);
        out.insert(
            format!("ns_record_{name}"),
            json!(spent * 1e9 / (extra as f64 * robots)),
        );
    }
    sim.set_rows(false);
    Ok(out)
}

fn sc_rays(_text: &str) -> f64 {
    formica_core::sensing::RangeSensor::default().rays as f64
}

/// The formation kernel on `n` followers in struct-of-arrays form.
fn kernel(n: usize, steps: Option<u64>, json: bool) -> Result<()> {
    let steps = steps.unwrap_or(((5e7 / n as f64) as u64).clamp(3, 2000));
    let g = Gains::default();
    let params = KernelParams {
        alpha: 0.05,
        v_r: 0.5,
        omega_r: 0.0,
        gains: g,
        v_max: 1.0,
        omega_max: 2.0,
        dt: 0.05,
    };
    let mut cols = FollowerColumns::default();
    for i in 0..n {
        cols.push(
            Pose::new((i % 100) as f64, (i / 100) as f64, 0.0),
            Slot::new(1.0, 0.5),
            Slot::new(2.0 + (i % 7) as f64 * 0.3, 2.6 - (i % 11) as f64 * 0.5),
        );
    }
    let leader = Pose::new(0.0, 0.0, 0.3);
    let dt = params.dt;
    let time = |f: &mut dyn FnMut()| {
        let mut laps = Vec::new();
        for _ in 0..steps {
            let t = Instant::now();
            f();
            laps.push(t.elapsed().as_secs_f64());
        }
        median(laps)
    };
    let mut in_lanes = 0;
    let formation =
        time(&mut || in_lanes += formica_core::columns::step(&mut cols, leader, &params));
    let mut scalar_cols = cols.clone();
    let scalar =
        time(&mut || formica_core::columns::step_scalar(&mut scalar_cols, leader, &params));
    let (mut x, mut y, mut th) = (cols.x.clone(), cols.y.clone(), cols.theta.clone());
    let bare = time(&mut || {
        for i in 0..n {
            let c = Pose {
                pos: Vec2::new(x[i], y[i]),
                theta: th[i],
            };
            let e = posture_error(c, leader);
            let cmd = kanayama(e, 0.5, 0.0, g);
            let p = integrate(
                c,
                Command::new(cmd.v.clamp(-1.0, 1.0), cmd.omega.clamp(-2.0, 2.0)),
                dt,
            );
            x[i] = p.pos.x;
            y[i] = p.pos.y;
            th[i] = p.theta;
        }
    });
    std::hint::black_box((&x, &y, &th, &cols, &scalar_cols));
    emit(
        json,
        json!({
            "workload": "kernel", "robots": n, "threads": 1, "steps": steps,
            "robot_steps_per_s": n as f64 / formation, "ns_per_robot_step": formation * 1e9 / n as f64,
            "one_robot_at_a_time_robot_steps_per_s": n as f64 / scalar,
            "bare_loop_robot_steps_per_s": n as f64 / bare,
            "bytes_per_robot": FollowerColumns::BYTES_PER_ROBOT,
            "instructions": formica_core::columns::instructions(),
            "share_in_lanes": in_lanes as f64 / (n as f64 * steps as f64),
        }),
    );
    Ok(())
}

pub fn bench(args: &BenchArgs) -> Result<()> {
    crate::set_threads(args.threads)?;
    formica_core::on_pool(|| bench_in_pool(args))
}

fn bench_in_pool(args: &BenchArgs) -> Result<()> {
    let most = formica_scenario::limits::ROBOTS as usize;
    let sizes: Vec<usize> = match args.robots {
        Some(n) if !(1..=most).contains(&n) => {
            return Err(BadInput(format!("--robots {n}: expected 1 to {most}")).into())
        }
        Some(n) => vec![n],
        None => vec![100, 1_000, 10_000, 100_000],
    };
    let planners: Vec<&str> = match args.planner.as_str() {
        "both" => vec!["reciprocal", "drive"],
        "all" => PLANNERS.to_vec(),
        list => {
            let picked: Vec<&str> = list.split(',').map(str::trim).collect();
            if let Some(bad) = picked.iter().find(|p| !PLANNERS.contains(p)) {
                return Err(BadInput(format!(
                    "bench --planner {bad:?}: expected {}, a list of them (comma separated), both (reciprocal and drive) or all",
                    PLANNERS.join(", ")
                ))
                .into());
            }
            picked
        }
    };
    if let Some(n) = args.steps {
        let most = formica_scenario::limits::STEPS as u64;
        if !(1..=most).contains(&n) {
            return Err(BadInput(format!("--steps {n}: expected 1 to {most}")).into());
        }
    }
    if args.workload == "paper" && (args.robots.is_some() || args.steps.is_some()) {
        return Err(BadInput(
            "bench paper: --robots and --steps do not apply (the paper's run has six robots and runs to its end)".into(),
        )
        .into());
    }
    let all = args.workload == "all";
    let mut known = false;
    if all || args.workload == "paper" {
        known = true;
        paper(args.json)?;
    }
    for &n in &sizes {
        if all || args.workload == "squads" {
            known = true;
            squads(n, args.steps, &args.localization, args.json)?;
        }
        for kind in ["ring", "disk", "random"] {
            if all || args.workload == format!("crowd-{kind}") || args.workload == "crowd" {
                known = true;
                for &planner in &planners {
                    crowd(kind, planner, n, args.steps, args.seed, args.json)?;
                }
            }
        }
        if all || args.workload == "kernel" {
            known = true;
            kernel(n, args.steps, args.json)?;
        }
    }
    if !known {
        return Err(BadInput(format!(
            "bench {:?}: expected paper, squads, crowd, crowd-ring, crowd-disk, crowd-random, kernel or all",
            args.workload
        ))
        .into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::human;

    #[test]
    fn numbers_print_as_a_person_reads_them() {
        assert_eq!(human(512_470.4), "512,470");
        assert_eq!(human(1_953.2), "1,953");
        assert_eq!(human(-12_345_678.0), "-12,345,678");
        assert_eq!(human(11.0761), "11.08");
        assert_eq!(human(0.0012345), "0.001234");
        assert_eq!(human(0.0), "0");
        assert_eq!(human(f64::INFINITY), "inf");
    }
}
