//! cargo-fuzz target: the whole command line, in process (issue #17).
//! Any bytes become an argument list drawn from the command line's own
//! shape (`formica::command()`: every command, flag and possible value, so
//! a new flag is fuzzed without being listed here), with good, missing and
//! junk files, hostile numbers and raw strings; then `formica::main_with`
//! runs it. It must return 0, 1 or 2 and never panic (libFuzzer reports a
//! panic, and a case past `-timeout`, as a crash).
//!
//! Sandboxed: the process works in a scratch folder of its own, made again
//! after each case from a pristine copy (a tiny scenario, the smoke sweep,
//! a junk file, a finished run and a sweep's table); raw strings never
//! hold a `/` nor are `.` or `..`, so nothing is written outside it.
//! Size caps: numbers are small (0-300) or invalid (negative, past
//! `u64`, NaN); `bench` always gets `--robots`/`--steps` and `sweep` a
//! `--shard`, so that every case takes at most a second or so. On stable:
//!   cargo fuzz run --sanitizer none argv corpus-argv -- -close_fd_mask=3
#![no_main]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const TINY: &str = "name = \"tiny\"\n[sim]\nduration = 4.0\n[[squads]]\nrobots = 3\nspawn = { kind = \"random\", min = [-2.0, -1.0], max = [0.0, 1.0] }\ntarget = { path = \"line\", from = [1.0, 0.0], to = [3.0, 0.0], speed = 0.3 }\n[[obstacles]]\nkind = \"circle\"\ncenter = [2.0, 2.0]\nradius = 0.5\n";
const SMOKE: &str = include_str!("../../sweeps/smoke.toml");

/// Values that are wrong for any numeric flag, or edge cases of one.
const HOSTILE: &[&str] = &[
    "-1",
    "0",
    "-0",
    "1e309",
    "-1e309",
    "NaN",
    "inf",
    "1e-320",
    "0.5",
    "18446744073709551616",
    "4294967297",
    "",
    " ",
    "1/0",
    "0/2",
    "3/2",
    "1/1",
    "2/3",
    "0-1",
    "2-0",
    "0-99999999999",
    "1,",
    "\u{0}",
    "\u{feff}1",
    "é",
    "--",
    "-",
    "csv",
    "all",
    "reciprocal,rvo2",
    "orca,",
    "1:00:00",
    "0-00:01",
];

/// The files a case may name (relative to the sandbox).
const FILES: &[&str] = &[
    "tiny.toml",
    "smoke.toml",
    "junk.toml",
    "not-there.toml",
    "run",
    "run/trace.csv",
    "run/summary.json",
    "sweep/results.csv",
    "sweep",
    "out",
    "out/a",
    "out/a/m.csv",
    ".",
];

/// The fuzzer's bytes, read one at a time (0xff once used up, which
/// draws a cheap case: libFuzzer starts from inputs of a byte or two).
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn byte(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0xff,
        }
    }
    fn below(&mut self, n: usize) -> usize {
        self.byte() as usize % n.max(1)
    }
    /// A raw string: no `/`, not `.` or `..`, and never a number (which
    /// could be a valid but huge size).
    fn raw(&mut self) -> String {
        let n = self.below(12);
        let mut s: String = (0..n)
            .map(|_| match self.byte() {
                b'/' | 0 => '_',
                b if b < 0x80 => b as char,
                b => char::from_u32(0x100 + b as u32).unwrap_or('?'),
            })
            .collect();
        if s == "." || s == ".." || s.trim().parse::<f64>().is_ok() {
            s.insert(0, 'x');
        }
        s
    }
    /// A value for any flag: one of its own, a file, a hostile or small
    /// number, or a raw string.
    fn value(&mut self, own: &[String]) -> String {
        match self.below(8) {
            0 | 1 if !own.is_empty() => own[self.below(own.len())].clone(),
            0..=2 => FILES[self.below(FILES.len())].into(),
            3 | 4 => HOSTILE[self.below(HOSTILE.len())].into(),
            5 | 6 => self.below(301).to_string(),
            _ => self.raw(),
        }
    }
}

/// The scratch folders, made once: `pristine/` holds the files a case
/// may name, `work/` a copy of them, the process's working folder, made
/// again after every case (a case may overwrite or claim any of them).
fn sandbox() -> &'static PathBuf {
    static BASE: OnceLock<PathBuf> = OnceLock::new();
    BASE.get_or_init(|| {
        let base = std::env::temp_dir().join(format!("formica-fuzz-argv-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let pristine = base.join("pristine");
        std::fs::create_dir_all(&pristine).unwrap();
        std::env::set_current_dir(&pristine).unwrap();
        std::fs::write("tiny.toml", TINY).unwrap();
        std::fs::write("smoke.toml", SMOKE).unwrap();
        std::fs::write("junk.toml", [0xffu8, 0xfe, b'[', b'[', 0, b'=', b'"']).unwrap();
        let made = formica::main_with([
            "formica",
            "run",
            "tiny.toml",
            "--out",
            "run",
            "-q",
            "--no-render",
        ]);
        assert_eq!(made, 0, "the sandbox's run");
        let made = formica::main_with([
            "formica",
            "sweep",
            "smoke.toml",
            "--out",
            "sweep",
            "--shard",
            "1/12",
            "-q",
        ]);
        assert_eq!(made, 0, "the sandbox's sweep");
        fresh(&base);
        base
    })
}

/// `work/` made again from `pristine/`, and the process inside it.
fn fresh(base: &Path) {
    std::env::set_current_dir(base).unwrap();
    let work = base.join("work");
    let _ = std::fs::remove_dir_all(&work);
    copy(&base.join("pristine"), &work);
    std::env::set_current_dir(&work).unwrap();
}

fn copy(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// The argument list the bytes draw.
fn argv(b: &mut Bytes) -> Vec<String> {
    let cli = formica::command();
    let commands: Vec<&clap::Command> = cli.get_subcommands().collect();
    let mut args = vec!["formica".to_string()];
    if b.below(16) == 0 {
        args.push(b.raw());
        return args;
    }
    let cmd = commands[b.below(commands.len())];
    args.push(cmd.get_name().into());
    let flags: Vec<&clap::Arg> = cmd.get_arguments().collect();
    let all: Vec<&clap::Arg> = commands.iter().flat_map(|c| c.get_arguments()).collect();
    for _ in 0..b.below(9) {
        let pick = b.below(10);
        let arg = match pick {
            0..=6 if !flags.is_empty() => flags[b.below(flags.len())],
            7 => all[b.below(all.len())],
            _ => {
                let v = b.value(&[]);
                args.push(v);
                continue;
            }
        };
        let own: Vec<String> = arg
            .get_possible_values()
            .iter()
            .map(|v| v.get_name().to_string())
            .collect();
        if arg.is_positional() {
            let v = b.value(&own);
            args.push(v);
            continue;
        }
        match (arg.get_long(), arg.get_short()) {
            (Some(l), _) => args.push(format!("--{l}")),
            (None, Some(s)) => args.push(format!("-{s}")),
            (None, None) => continue,
        }
        if arg.get_action().takes_values() {
            let v = b.value(&own);
            args.push(v);
        }
    }
    cap(&mut args);
    args
}

/// Size caps: every case ends in about a second. `bench` gets a size and
/// a step count, `sweep` a slice, a picture a short small GIF, where the
/// case gives none; a GIF asked longer than 5 s is cut to 5 s.
fn cap(args: &mut Vec<String>) {
    let has = |a: &[String], f: &str| a.iter().any(|x| x == f);
    let defaults: &[(&str, &str)] = match args[1].as_str() {
        "bench" => &[("--robots", "20"), ("--steps", "2")],
        "sweep" if !has(args, "--slurm") => &[("--shard", "1/40")],
        "run" | "render" => &[("--gif-seconds", "1"), ("--gif-width", "200")],
        _ => &[],
    };
    for (flag, v) in defaults {
        if !has(args, flag) {
            args.extend([flag.to_string(), v.to_string()]);
        }
    }
    for k in 1..args.len() {
        if args[k - 1] == "--gif-seconds" && args[k].parse::<f64>().is_ok_and(|s| s > 5.0) {
            args[k] = "5".into();
        }
    }
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let base = sandbox();
    let mut b = Bytes(data);
    let args = argv(&mut b);
    let code = formica::main_with(args.clone());
    assert!(code <= 2, "formica {args:?}: exit {code}");
    fresh(base);
});
