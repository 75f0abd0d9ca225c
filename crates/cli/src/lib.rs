//! `formica`: run, validate and inspect swarm formation scenarios.
//!
//! The command line as a library: the `formica` binary (`main.rs`) and the
//! Python wheel's `formica` command (`formica._formica.cli`) both call
//! [`main_with`]; Python's `formica.render` calls [`render::render_files`].
//!
//! Exit codes: 0 success, 1 a failure while running (e.g. a file could
//! not be written), 2 bad input (a scenario file or a command line that is
//! wrong).

mod bench;
mod check;
mod compare;
#[cfg(feature = "mcap")]
mod mcap_out;
pub mod render;
mod results;
#[cfg(feature = "mcap")]
mod ros2;
mod run;
mod slurm;
mod sweep;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "formica",
    version,
    about = "Swarm robots in formation: the paper's method, simulated"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario and write its trace (with no file: the paper's scenario, built in).
    Run(run::RunArgs),
    /// Draw a finished run: the paper's figures (PNG/SVG), an animated GIF, an HTML replay viewer.
    Render(render::RenderArgs),
    /// Run every method on every instance of every family of a sweep file, in parallel.
    Sweep(sweep::SweepArgs),
    /// Time fixed workloads: paper, squads, crowd (ring, disk), kernel.
    Bench(bench::BenchArgs),
    /// Tables and box plots per method from a sweep's results.csv, paired by world.
    Compare(compare::CompareArgs),
    /// Join a sweep's shards: a sweep folder written by `sweep --slurm`
    /// (its shard-K folders), or shard tables given with --out.
    Merge {
        /// The joined table to write [default with a sweep folder:
        /// FOLDER/results.csv].
        #[arg(long)]
        out: Option<PathBuf>,
        /// A sweep folder, or shard tables (results.csv files).
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
    },
    /// Export a finished run: `--mcap` writes run.mcap for Foxglove, `--ros2 DIR` a ROS 2 bag.
    Export {
        /// A run folder written by `formica run`.
        dir: PathBuf,
        /// Write run.mcap (Foxglove's log format: 3D scene, poses, metrics).
        #[arg(long)]
        mcap: bool,
        /// Write a ROS 2 bag (rosbag2, MCAP, CDR) into this folder, for `ros2 bag play`.
        #[arg(long, value_name = "DIR")]
        ros2: Option<PathBuf>,
    },
    /// Judge a finished run from its files: limits, slip, contacts, and the scenario's claims.
    Check {
        /// A run folder written by `formica run`.
        dir: PathBuf,
        /// Print only failures.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Check scenario files without running them.
    Validate {
        /// Scenario files (TOML).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

/// An error that is the user's input, not the program: exit code 2.
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

fn validate(files: &[PathBuf]) -> anyhow::Result<()> {
    let mut bad = Vec::new();
    for f in files {
        match formica_scenario::load(f) {
            Ok(s) => {
                for w in &s.warnings {
                    eprintln!("{}: warning: {w}", f.display());
                }
                let robots: usize = s.config.squads.iter().map(|q| q.start.len()).sum();
                println!(
                    "{}: ok ({} squads, {robots} robots, {} obstacles)",
                    f.display(),
                    s.config.squads.len(),
                    s.config.obstacles.len()
                );
            }
            Err(e) => bad.push(e.to_string()),
        }
    }
    if bad.is_empty() {
        Ok(())
    } else {
        Err(BadInput(bad.join("\n")).into())
    }
}

/// `formica export`: `run.mcap` (`mcap`), a ROS 2 bag (`ros2`), or both.
pub fn export(
    dir: &std::path::Path,
    (mcap, ros2): (bool, Option<&std::path::Path>),
    quiet: bool,
) -> anyhow::Result<()> {
    if !dir.join("summary.json").exists() {
        return Err(BadInput(format!(
            "{}: no summary.json: not a finished run",
            dir.display()
        ))
        .into());
    }
    if !mcap && ros2.is_none() {
        return Err(BadInput("export: say what to export (--mcap, --ros2 DIR)".into()).into());
    }
    #[cfg(feature = "mcap")]
    {
        let mut written = Vec::new();
        if mcap {
            written.push(mcap_out::export(dir)?);
        }
        if let Some(out) = ros2 {
            written.push(ros2::export(dir, out)?);
        }
        if !quiet {
            for out in written {
                println!("  -> {}", out.display());
            }
        }
        Ok(())
    }
    #[cfg(not(feature = "mcap"))]
    {
        let _ = (quiet, ros2);
        Err(BadInput("this formica was built without the `mcap` feature".into()).into())
    }
}

/// Set by SIGINT or SIGTERM while `formica run` runs: at its next step
/// it removes its temporary files and exits 130 (a second signal exits at
/// once).
pub static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[cfg(unix)]
extern "C" fn on_signal(_: libc::c_int) {
    if INTERRUPTED.swap(true, std::sync::atomic::Ordering::SeqCst) {
        // SAFETY: _exit is async-signal-safe.
        unsafe { libc::_exit(130) }
    }
}

/// SIGINT and SIGTERM set [`INTERRUPTED`] instead of ending the process.
pub fn catch_interrupts() {
    #[cfg(unix)]
    // SAFETY: the handler only stores to an atomic (or _exits).
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// The most worker threads a command may ask for.
pub const MAX_THREADS: usize = 1024;

/// `--threads` as asked, checked: 1 to [`MAX_THREADS`].
pub fn check_threads(threads: Option<usize>) -> anyhow::Result<()> {
    match threads {
        Some(n) if !(1..=MAX_THREADS).contains(&n) => {
            Err(BadInput(format!("--threads {n}: expected 1 to {MAX_THREADS}")).into())
        }
        _ => Ok(()),
    }
}

/// Sizes the global worker pool (once; later calls keep the first size).
pub fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    check_threads(threads)?;
    if let Some(n) = threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            // Already sized (a second command in one process) is fine; a
            // pool the system cannot start is not.
            if rayon::current_num_threads() != n {
                anyhow::bail!("cannot start {n} worker threads: {e}");
            }
        }
    }
    Ok(())
}

/// The folder a command is asked to write (`flag` names the option):
/// refused as bad input when it, or the nearest part of its path that
/// exists, is a file rather than a folder (was "File exists (os error
/// 17)", exit 1).
pub fn check_out_dir(dir: &std::path::Path, flag: &str) -> anyhow::Result<()> {
    let there = dir
        .ancestors()
        .find(|a| !a.as_os_str().is_empty() && a.exists());
    match there {
        Some(a) if !a.is_dir() => Err(BadInput(format!(
            "{flag} {}: {} is a file; expected a folder (or a path not made yet)",
            dir.display(),
            a.display()
        ))
        .into()),
        _ => Ok(()),
    }
}

/// Prints the verdicts on the run in `dir`; an error if any claim fails.
pub fn check_dir(dir: &std::path::Path, quiet: bool) -> anyhow::Result<()> {
    if !dir.join("summary.json").exists() {
        return Err(BadInput(format!(
            "{}: no summary.json: not a finished run",
            dir.display()
        ))
        .into());
    }
    let verdicts = check::judge(dir)?;
    let failed = verdicts.iter().filter(|v| !v.ok).count();
    for v in &verdicts {
        if !quiet || !v.ok {
            println!("{} {}", if v.ok { "ok  " } else { "FAIL" }, v.what);
        }
    }
    if failed > 0 {
        anyhow::bail!(
            "{}: {failed} of {} checks failed",
            dir.display(),
            verdicts.len()
        );
    }
    Ok(())
}

/// The command line's shape: every command, its flags and their values
/// (the argv fuzz target draws its cases from it, so that a new flag is
/// fuzzed without being listed there).
pub fn command() -> clap::Command {
    <Cli as clap::CommandFactory>::command()
}

/// The command line with arguments `args` (the program's name first):
/// its exit code. Usage errors print clap's message and give 2 (help and
/// the version give 0), as the binary does.
pub fn main_with<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return u8::try_from(e.exit_code()).unwrap_or(2);
        }
    };
    let result = match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Validate { files } => validate(&files),
        Command::Check { dir, quiet } => check_dir(&dir, quiet),
        Command::Export { dir, mcap, ros2 } => export(&dir, (mcap, ros2.as_deref()), false),
        Command::Sweep(args) => sweep::sweep(&args),
        Command::Bench(args) => bench::bench(&args),
        Command::Compare(args) => compare::compare(&args),
        Command::Merge { out, inputs } => match (inputs.as_slice(), out) {
            ([dir], out) if dir.is_dir() => slurm::merge_folder(dir, out.as_deref()),
            (_, Some(out)) => sweep::merge(&out, &inputs),
            (_, None) => Err(BadInput(
                "merge: --out is required to join tables (or give one sweep folder written by `sweep --slurm`)".into(),
            )
            .into()),
        },
        Command::Render(args) => render::render(&args.dir, &args.options, args.quiet),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            if let Some(b) = e.downcast_ref::<BadInput>() {
                eprintln!("error: {b}");
                2
            } else {
                eprintln!("error: {e:#}");
                1
            }
        }
    }
}
