//! Nothing lost: a run killed halfway (SIGKILL, SIGINT) leaves no file
//! that looks complete but is not, and an interrupted sweep, started
//! again, skips the runs it had finished and ends with the same table.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_formica"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("formica-int-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The long run as a child that is killed, and its folder removed, however
/// the test ends: a failed assertion must not leave it writing its trace
/// until the disk is full.
struct Child {
    child: std::process::Child,
    dir: PathBuf,
}

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

const LONG: &str = "[sim]\nduration = 600.0\nstop_on_catch = false\n[swarm]\nsquads = 100\nrobots = 10\nfield = [300.0, 300.0]\nobstacles = 200\n";

fn wait_for(path: &Path, what: impl Fn(&Path) -> bool) {
    let start = Instant::now();
    while !what(path) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn killed_run(signal: i32, name: &str, format: &str) {
    let trace = if format == "csv" {
        "trace.csv"
    } else {
        "trace.bin"
    };
    let d = scratch(name);
    let f = d.join("long.toml");
    std::fs::write(&f, LONG).unwrap();
    let out = d.join("out");
    let child = bin()
        .args([
            "run",
            f.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-render",
            "-q",
            "--trace",
            format,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = Child {
        child,
        dir: d.clone(),
    };
    // Halfway: the trace is being written.
    wait_for(&out.join(format!("{trace}.tmp")), |p| {
        std::fs::metadata(p).is_ok_and(|m| m.len() > 100_000)
    });
    // SAFETY: sending a signal to our own child process.
    unsafe {
        libc::kill(child.child.id() as i32, signal);
    }
    let status = child.child.wait().unwrap();
    if signal != libc::SIGKILL {
        // Caught: the run stops, removes its temporary files, exits 130.
        assert_eq!(status.code(), Some(130), "{status:?}");
        let left: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect();
        assert!(left.is_empty(), "temporary files left: {left:?}");
    }
    assert!(
        !out.join("summary.json").exists(),
        "a summary vouches for a run that did not finish"
    );
    for f in [trace, "target.csv", "events.csv"] {
        assert!(
            !out.join(f).exists(),
            "{f} looks complete but the run was killed"
        );
    }
    let o = bin()
        .args(["check", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "check must refuse an unfinished run"
    );
    let o = bin()
        .args(["render", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "render must refuse an unfinished run"
    );
}

#[test]
fn a_killed_run_leaves_nothing_that_looks_complete() {
    killed_run(libc::SIGKILL, "kill", "csv");
    killed_run(libc::SIGKILL, "kill-bin", "binary");
}

#[test]
fn an_interrupted_run_leaves_nothing_that_looks_complete() {
    killed_run(libc::SIGINT, "int", "csv");
    killed_run(libc::SIGTERM, "term", "binary");
}

/// The table without its wall-time column.
fn table(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|c| *c == "wall_ms").unwrap();
    text.lines()
        .map(|l| {
            let mut p: Vec<&str> = l.split(',').collect();
            p.remove(wall);
            p.join(",")
        })
        .collect()
}

#[test]
fn an_interrupted_sweep_resumes_where_it_stopped() {
    let d = scratch("sweep");
    let f = d.join("sweep.toml");
    std::fs::write(&f, "methods = [\"paper\", \"potential_field\"]\nseeds = [1, 2]\nduration = 60.0\n[[families]]\nname = \"o\"\nkind = \"open\"\ninstances = 60\nrobots = [10]\n").unwrap();
    let out = d.join("out");
    let mut child = bin()
        .args([
            "sweep",
            f.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "1",
            "-q",
        ])
        .spawn()
        .unwrap();
    let partial = out.join("results.partial.csv");
    wait_for(&partial, |p| {
        std::fs::read_to_string(p).is_ok_and(|t| t.lines().count() > 12)
    });
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !out.join("results.csv").exists(),
        "results.csv appeared before the sweep ended"
    );
    let o = bin()
        .args(["sweep", f.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("resumed: "), "{said}");
    assert!(!partial.exists());
    let fresh = d.join("fresh");
    let o = bin()
        .args([
            "sweep",
            f.to_str().unwrap(),
            "--out",
            fresh.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    let (a, b) = (
        table(&out.join("results.csv")),
        table(&fresh.join("results.csv")),
    );
    assert_eq!(a.len(), 1 + 240);
    assert_eq!(a, b, "the resumed table differs from a fresh one");
    let _ = std::fs::remove_dir_all(&d);
}

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_sweep_interrupted_while_it_keeps_traces_leaves_only_finished_runs() {
    let d = scratch("sweep-traces");
    let f = d.join("sweep.toml");
    std::fs::write(&f, "methods = [\"paper\"]\nseeds = [1, 2]\nduration = 60.0\n[[families]]\nname = \"o\"\nkind = \"open\"\ninstances = 60\nrobots = [10]\n").unwrap();
    let out = d.join("out");
    let child = bin()
        .args([
            "sweep",
            f.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "2",
            "--keep-traces",
            "-q",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = Child {
        child,
        dir: d.join("never"),
    };
    let partial = out.join("results.partial.csv");
    wait_for(&partial, |p| {
        std::fs::read_to_string(p).is_ok_and(|t| t.lines().count() > 8)
    });
    // SAFETY: a signal to the child we spawned.
    unsafe { libc::kill(child.child.id() as i32, libc::SIGINT) };
    let status = child.child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    let mut said = String::new();
    std::io::Read::read_to_string(child.child.stderr.as_mut().unwrap(), &mut said).unwrap();
    assert!(said.contains("interrupted: "), "{said}");
    // No temporary file is left, and every run folder kept is whole: as
    // many as the partial table has rows.
    let files = files_under(&out);
    assert!(
        !files.iter().any(|p| p.to_string_lossy().ends_with(".tmp")),
        "{files:?}"
    );
    let runs: Vec<PathBuf> = std::fs::read_dir(out.join("traces"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    for r in &runs {
        for name in ["scenario.toml", "world.json", "trace.csv", "events.csv"] {
            assert!(r.join(name).exists(), "{} lacks {name}", r.display());
        }
    }
    let text = std::fs::read_to_string(&partial).unwrap();
    // The stamp line and the header are not rows.
    let rows = text.lines().filter(|l| !l.starts_with('#')).count() - 1;
    assert_eq!(
        runs.len(),
        rows,
        "run folders against rows of the partial table"
    );
    // The same command again finishes the sweep.
    let o = bin()
        .args([
            "sweep",
            f.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--keep-traces",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(table(&out.join("results.csv")).len(), 1 + 120);
    assert_eq!(std::fs::read_dir(out.join("traces")).unwrap().count(), 120);
    let _ = std::fs::remove_dir_all(&d);
}
