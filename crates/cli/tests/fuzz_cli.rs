//! A fuzzer of the whole command line (issue #17), beside the scenario
//! one (`crates/scenario/tests/fuzz.rs`): argument lists drawn from a
//! fixed seed over every command, its flags, good and hostile values and
//! good, missing and junk files; and sweep files mutated from the smoke
//! sweep. Every case must end (no hang), exit 0, 1 or 2, and never panic;
//! exit 2 comes with an `error:` line.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::Scratch;

/// A small seeded generator (xorshift64*): the same cases every time.
struct Draw(u64);

impl Draw {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn pick<'a>(&mut self, xs: &[&'a str]) -> &'a str {
        xs[self.below(xs.len())]
    }
    fn chance(&mut self, percent: u64) -> bool {
        self.next() % 100 < percent
    }
}

const TINY: &str = "name = \"tiny\"\n[sim]\nduration = 4.0\n[[squads]]\nrobots = 3\nspawn = { kind = \"random\", min = [-2.0, -1.0], max = [0.0, 1.0] }\ntarget = { path = \"line\", from = [1.0, 0.0], to = [3.0, 0.0], speed = 0.3 }\n[[obstacles]]\nkind = \"circle\"\ncenter = [2.0, 2.0]\nradius = 0.5\n";

/// The files a case may name: good, missing and junk.
struct Files {
    _dir: Scratch,
    tiny: PathBuf,
    junk: PathBuf,
    run: PathBuf,
    results: PathBuf,
    out: PathBuf,
    missing: PathBuf,
}

fn formica() -> Command {
    Command::new(env!("CARGO_BIN_EXE_formica"))
}

fn files() -> Files {
    let dir = common::scratch("fuzz-cli", "files");
    std::fs::create_dir_all(&*dir).unwrap();
    let tiny = dir.join("tiny.toml");
    std::fs::write(&tiny, TINY).unwrap();
    let junk = dir.join("junk.toml");
    std::fs::write(&junk, [0xffu8, 0xfe, b'[', b'[', 0, b'=', b'"']).unwrap();
    let run = dir.join("run");
    let o = formica()
        .args([
            "run",
            tiny.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
            "-q",
            "--no-gif",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    let sweep = dir.join("sweep");
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps/smoke.toml");
    let o = formica()
        .args([
            "sweep",
            smoke.to_str().unwrap(),
            "--out",
            sweep.to_str().unwrap(),
            "--shard",
            "1/8",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    Files {
        tiny,
        junk,
        run,
        results: sweep.join("results.csv"),
        out: dir.join("out"),
        missing: dir.join("not-there"),
        _dir: dir,
    }
}

/// Runs `formica args`; the verdict on how it ended.
fn judge(args: &[String]) -> Result<(), String> {
    let mut child = formica()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            return Err(format!("formica {args:?}: still running after 60 s"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let code = status.code();
    if err.contains("panicked") || !matches!(code, Some(0..=2)) {
        return Err(format!("formica {args:?}: exit {code:?}\n{err}"));
    }
    if code == Some(2) && !err.contains("error:") {
        return Err(format!(
            "formica {args:?}: exit 2 without an error line\n{err}"
        ));
    }
    Ok(())
}

/// One drawn argument list.
fn case(d: &mut Draw, f: &Files, k: usize) -> Vec<String> {
    let s = |p: &Path| p.display().to_string();
    let out = s(&f.out.join(k.to_string()));
    let file = match d.below(5) {
        0 => s(&f.tiny),
        1 => s(&f.junk),
        2 => s(&f.missing),
        3 => s(&f.run),
        _ => s(&f.results),
    };
    let cmd = d.pick(&[
        "run",
        "run",
        "render",
        "sweep",
        "bench",
        "compare",
        "merge",
        "export",
        "check",
        "validate",
        "frobnicate",
    ]);
    let mut a: Vec<String> = vec![cmd.into()];
    let flag = |d: &mut Draw, a: &mut Vec<String>, name: &str, values: &[&str]| {
        if d.chance(40) {
            a.push(name.into());
            a.push(d.pick(values).into());
        }
    };
    let count = ["0", "1", "3", "-1", "abc", "1e99", "18446744073709551616"];
    match cmd {
        "run" => {
            if d.chance(80) {
                a.push(s(&f.tiny));
            } else if d.chance(50) {
                a.push(file);
            }
            a.extend(["--out".into(), out]);
            flag(d, &mut a, "--record-every", &count);
            flag(
                d,
                &mut a,
                "--record-robots",
                &["0-1", "2-0", "x", "0-99999999999", ""],
            );
            flag(d, &mut a, "--trace", &["csv", "binary", "auto", "zip"]);
            flag(d, &mut a, "--threads", &["0", "1", "2", "100000", "-3"]);
            flag(
                d,
                &mut a,
                "--seed",
                &["0", "-1", "18446744073709551616", "x"],
            );
            flag(d, &mut a, "--gif-fps", &["0", "10", "51"]);
            flag(d, &mut a, "--gif-seconds", &["NaN", "-1", "0.5", "1e9"]);
            flag(d, &mut a, "--gif-width", &["1", "300", "99999"]);
            for b in ["-q", "--check", "--mcap", "--no-gif"] {
                if d.chance(40) {
                    a.push(b.into());
                }
            }
            // The GIF of every case would be slow; most cases skip it.
            if d.chance(85) {
                a.push("--no-render".into());
            }
        }
        "sweep" => {
            a.push(if d.chance(70) {
                s(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps/smoke.toml"))
            } else {
                file
            });
            if d.chance(85) {
                a.extend(["--out".into(), out]);
            }
            a.extend([
                "--shard".into(),
                d.pick(&["1/12", "0/2", "3/2", "a/b", "1/0", "12/12"])
                    .into(),
            ]);
            flag(d, &mut a, "--threads", &["0", "1", "100000"]);
            a.push("-q".into());
        }
        "bench" => {
            a.push(
                d.pick(&[
                    "kernel",
                    "crowd-ring",
                    "crowd-disk",
                    "crowd-random",
                    "squads",
                    "paper",
                    "nonsense",
                ])
                .into(),
            );
            a.extend([
                "--robots".into(),
                d.pick(&["0", "20", "50", "10000000000", "x"]).into(),
            ]);
            a.extend(["--steps".into(), d.pick(&["1", "3", "0", "x"]).into()]);
            flag(
                d,
                &mut a,
                "--planner",
                &[
                    "drive",
                    "orca",
                    "both",
                    "reciprocal,rvo2",
                    "all",
                    "x",
                    "orca,",
                ],
            );
            flag(d, &mut a, "--seed", &["0", "7", "-1", "x"]);
            flag(d, &mut a, "--threads", &["0", "1", "100000"]);
            if d.chance(50) {
                a.push("--json".into());
            }
        }
        "merge" => {
            if d.chance(80) {
                a.extend(["--out".into(), format!("{out}/m.csv")]);
            }
            for _ in 0..d.below(3) {
                a.push(if d.chance(60) {
                    s(&f.results)
                } else {
                    s(&f.junk)
                });
            }
        }
        "export" => {
            a.push(file);
            if d.chance(60) {
                a.push("--mcap".into());
            }
        }
        _ => {
            if d.chance(90) {
                a.push(file);
            }
            if d.chance(30) {
                a.push(d.pick(&["-q", "--nonsense", "--out", "-"]).into());
            }
        }
    }
    a
}

/// The smoke sweep with a few lines dropped, doubled or given junk values.
fn mutated_sweep(d: &mut Draw) -> String {
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps/smoke.toml");
    let text = std::fs::read_to_string(smoke).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let junk = [
        "-1",
        "0",
        "1e309",
        "\"x\"",
        "[0]",
        "{ range = [3.0, 1.0] }",
        "1000000000",
        "\"a\\\"b\"",
        "nan",
    ];
    for _ in 0..1 + d.below(3) {
        let k = d.below(lines.len());
        match d.below(3) {
            0 => {
                lines.remove(k);
            }
            1 => {
                let l = lines[k].clone();
                lines.insert(k, l);
            }
            _ => {
                if let Some((key, _)) = lines[k].clone().split_once(" = ") {
                    lines[k] = format!("{key} = {}", d.pick(&junk));
                }
            }
        }
    }
    lines.join("\n") + "\n"
}

#[test]
fn no_command_line_panics_hangs_or_exits_past_2() {
    let f = files();
    let mut d = Draw(0x5eed_f00d_cafe_0017);
    let mut failures = Vec::new();
    for k in 0..300 {
        let args = case(&mut d, &f, k);
        if let Err(e) = judge(&args) {
            failures.push(e);
        }
    }
    for k in 0..60 {
        let path = f.out.join(format!("sweep-{k}.toml"));
        std::fs::create_dir_all(&f.out).unwrap();
        std::fs::write(&path, mutated_sweep(&mut d)).unwrap();
        let out = f.out.join(format!("sweep-{k}"));
        let args: Vec<String> = [
            "sweep",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shard",
            "1/12",
            "-q",
        ]
        .map(String::from)
        .to_vec();
        if let Err(e) = judge(&args) {
            failures.push(e);
        }
    }
    assert!(
        failures.is_empty(),
        "{} cases failed:\n{}",
        failures.len(),
        failures.join("\n\n")
    );
}
