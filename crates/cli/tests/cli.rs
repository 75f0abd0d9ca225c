//! The `formica` binary end to end: every included scenario runs and passes
//! `formica check`, the output contract holds, bad input exits with 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_formica"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

mod common;
use common::Scratch;

fn scratch(name: &str) -> Scratch {
    common::scratch("test", name)
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run formica")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn scenario_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_included_scenario_does_what_it_claims() {
    for f in scenario_files() {
        let out = scratch("sc");
        let o = run(&[
            "run",
            f.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--check",
            "--gif-seconds",
            "1",
            "--gif-width",
            "300",
        ]);
        assert!(o.status.success(), "{}:\n{}", f.display(), text(&o));
        let t = text(&o);
        assert!(t.contains("caught at t ="), "{}: {t}", f.display());
        assert!(!t.contains("FAIL"), "{t}");
        assert!(
            out.join("trajectories.png").exists()
                && out.join("viewer.html").exists()
                && out.join("animation.gif").exists()
        );
    }
}

fn header(path: &Path) -> String {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string()
}

/// Decimals of a number as written.
fn decimals(text: &str) -> usize {
    text.split('.').nth(1).map_or(0, str::len)
}

#[test]
fn quiet_prints_no_warning_and_the_warning_does_not_say_never() {
    let dir = scratch("quiet");
    std::fs::create_dir_all(&*dir).unwrap();
    let f = dir.join("through.toml");
    // The target's line crosses a disc: a warning, and still a catch at
    // its far end.
    std::fs::write(&f, "[sim]\nduration = 60.0\n[[obstacles]]\nkind = \"circle\"\ncenter = [3.0, 0.0]\nradius = 0.5\n[[squads]]\nrobots = 1\nspawn = { kind = \"poses\", poses = [[0.0, 2.0, 0.0]] }\ntarget = { path = \"line\", from = [1.0, 0.0], to = [6.0, 0.0], speed = 0.3 }\n").unwrap();
    let out = dir.join("run");
    let loud = run(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-render",
    ]);
    let t = text(&loud);
    assert!(loud.status.success(), "{t}");
    assert!(
        t.contains("warning: squads[0].target: its path passes through an obstacle"),
        "{t}"
    );
    assert!(
        t.contains("while it is inside") && !t.contains("cannot catch it there"),
        "{t}"
    );
    let quiet = run(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-render",
        "-q",
    ]);
    assert!(quiet.status.success(), "{}", text(&quiet));
    assert!(
        quiet.stderr.is_empty() && quiet.stdout.is_empty(),
        "{}",
        text(&quiet)
    );
}

#[test]
fn times_print_at_the_steps_precision() {
    // dt = 0.05: every time in the files has at most two decimals (946
    // steps of 0.05 s are 47.300000000000004 in binary, written 47.3).
    let out = scratch("times");
    let o = run(&["run", "--out", out.to_str().unwrap(), "--no-render", "-q"]);
    assert!(o.status.success(), "{}", text(&o));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&summary).unwrap();
    for key in ["catch_time", "sim_time"] {
        let t = v[key].to_string();
        assert!(decimals(&t) <= 2, "{key} = {t}");
    }
    for t in v["squad_catch_times"].as_array().unwrap() {
        assert!(decimals(&t.to_string()) <= 2, "squad_catch_times: {t}");
    }
    for file in ["events.csv", "trace.csv", "target.csv"] {
        let body = std::fs::read_to_string(out.join(file)).unwrap();
        for line in body.lines().skip(1) {
            let t = line.split(',').next().unwrap();
            assert!(decimals(t) <= 2, "{file}: t = {t} in {line}");
        }
    }
}

#[test]
fn run_without_a_file_runs_the_paper_scenario_and_writes_the_contract() {
    let out = scratch("builtin");
    let o = run(&["run", "--out", out.to_str().unwrap(), "--no-render"]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("paper-six-robots") && t.contains("collisions 0"),
        "{t}"
    );
    let trace = header(&out.join("trace.csv"));
    for c in [
        "t",
        "squad",
        "id",
        "role",
        "x",
        "y",
        "theta",
        "v",
        "omega",
        "formation",
        "slot_x",
        "slot_y",
        "lyapunov",
    ] {
        assert!(
            trace.split(',').any(|h| h == c),
            "trace.csv lacks {c}: {trace}"
        );
    }
    assert!(header(&out.join("target.csv")).starts_with("t,squad,x,y,theta"));
    assert_eq!(header(&out.join("events.csv")), "t,squad,id,event,detail");
    let world: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("world.json")).unwrap()).unwrap();
    for k in [
        "robot_radius",
        "catch_radius",
        "dt",
        "v_max",
        "omega_max",
        "seed",
        "obstacles",
        "formations",
    ] {
        assert!(world.get(k).is_some(), "world.json lacks {k}");
    }
    assert_eq!(world["obstacles"][0]["kind"], "circle");
    assert_eq!(world["formations"]["triangle"].as_array().unwrap().len(), 5);
    assert_eq!(world["formations"]["line"][4][0].as_f64().unwrap(), 5.0);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "caught",
        "catch_time",
        "collisions",
        "min_obstacle_clearance",
        "min_robot_separation",
        "formation_rms_error",
        "formation_rms_error_settled",
        "path_lengths",
        "control_effort",
        "steps",
        "wall_time_s",
        "seed",
        "scenario_hash",
        "unreachable",
    ] {
        assert!(summary.get(k).is_some(), "summary.json lacks {k}");
    }
    assert_eq!(summary["caught"], true);
    assert_eq!(summary["collisions"], 0);
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    for e in [
        "leader_elected",
        "slot_assigned",
        "crossing_started",
        "formation_switched",
        "crossing_ended",
        "caught",
    ] {
        assert!(events.contains(e), "no {e} event");
    }
    let roles: Vec<String> = std::fs::read_to_string(out.join("trace.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().to_string())
        .collect();
    assert!(roles.iter().all(|r| r == "leader" || r == "follower"));
    assert_eq!(
        roles.iter().filter(|r| *r == "leader").count() * 6,
        roles.len()
    );
    assert!(!out.read_dir().unwrap().any(|e| e
        .unwrap()
        .path()
        .to_string_lossy()
        .ends_with(".tmp")));
}

#[test]
fn same_seed_same_files() {
    let (a, b) = (scratch("a"), scratch("b"));
    for d in [&a, &b] {
        let o = run(&["run", "--out", d.to_str().unwrap(), "-q", "--no-render"]);
        assert!(o.status.success(), "{}", text(&o));
    }
    for f in ["trace.csv", "target.csv", "events.csv", "world.json"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs between two runs"
        );
    }
    let c = scratch("c");
    let o = run(&[
        "run",
        "--out",
        c.to_str().unwrap(),
        "-q",
        "--seed",
        "99",
        "--no-render",
    ]);
    assert!(o.status.success());
    assert!(
        std::fs::read(a.join("trace.csv")).unwrap() != std::fs::read(c.join("trace.csv")).unwrap(),
        "the seed changes nothing"
    );
}

#[test]
fn decimated_trace_still_checks() {
    let out = scratch("every");
    let o = run(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--record-every",
        "10",
        "--check",
        "-q",
        "--no-gif",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let full = scratch("full");
    run(&["run", "--out", full.to_str().unwrap(), "-q", "--no-render"]);
    let n = |d: &Path| {
        std::fs::read_to_string(d.join("trace.csv"))
            .unwrap()
            .lines()
            .count()
    };
    assert!(n(&out) * 8 < n(&full), "{} vs {}", n(&out), n(&full));
}

#[test]
fn bad_input_exits_with_2_and_names_the_key() {
    let dir = scratch("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.toml");
    std::fs::write(&f, "[sim]\ndt = -1\n[[squads]]\nrobots = 3\nspawn = { kind = \"random\", min = [0.0, 0.0], max = [3.0, 3.0] }\ntarget = { path = \"fixed\", point = [5.0, 0.0] }\n").unwrap();
    for cmd in ["run", "validate"] {
        let o = run(&[cmd, f.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {}", text(&o));
        let t = text(&o);
        assert!(
            t.contains("bad.toml") && t.contains("sim.dt") && t.contains("> 0"),
            "{t}"
        );
        assert!(!t.contains("panicked"));
    }
    let o = run(&["run", dir.join("missing.toml").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("missing.toml"));
    let o = run(&["check", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let o = run(&["run", "--record-every", "0"]);
    assert_eq!(o.status.code(), Some(2));
    // Found by the command-line fuzzer: no steps to time was a panic.
    let o = run(&["bench", "kernel", "--robots", "20", "--steps", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("--steps 0: expected 1 to"),
        "{}",
        text(&o)
    );
    // A huge length is shown as 1e300, not three hundred digits.
    let o = run(&[
        "run",
        "--out",
        dir.join("g").to_str().unwrap(),
        "-q",
        "--gif-seconds",
        "1e300",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("--gif-seconds 1e300: expected a length in (0, 600] s"),
        "{}",
        text(&o)
    );
    // An output folder that is a file, and a file that never ends.
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    for out in [file.clone(), file.join("sub")] {
        let o = run(&["run", "--out", out.to_str().unwrap(), "-q", "--no-render"]);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(
            text(&o).contains("a-file is a file; expected a folder"),
            "{}",
            text(&o)
        );
    }
    #[cfg(unix)]
    for cmd in ["run", "validate", "sweep"] {
        let o = run(
            &[cmd, "/dev/zero", "--out", dir.join("z").to_str().unwrap()]
                [..if cmd == "validate" { 2 } else { 4 }],
        );
        assert_eq!(o.status.code(), Some(2), "{cmd}: {}", text(&o));
        assert!(
            text(&o).contains("/dev/zero: cannot read: larger than the 256 MiB"),
            "{}",
            text(&o)
        );
    }
    // More threads than any machine starts: refused, not a panic.
    for cmd in [
        &["run", "--threads", "100000"][..],
        &["bench", "paper", "--threads", "100000"],
    ] {
        let o = run(cmd);
        assert_eq!(o.status.code(), Some(2), "{cmd:?}: {}", text(&o));
        assert!(text(&o).contains("expected 1 to 1024"), "{}", text(&o));
        assert!(!text(&o).contains("panicked"));
    }
}

#[test]
fn validate_accepts_every_included_scenario() {
    let files: Vec<String> = scenario_files()
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let mut args = vec!["validate"];
    args.extend(files.iter().map(String::as_str));
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(text(&o).matches(": ok").count(), files.len());
}

#[test]
fn check_catches_a_tampered_trace() {
    let out = scratch("tamper");
    assert!(
        run(&["run", "--out", out.to_str().unwrap(), "-q", "--no-render"])
            .status
            .success()
    );
    // Move one follower sideways in one row: slip, and a speed excess.
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines: Vec<String> = trace.lines().map(String::from).collect();
    let k = 400;
    let mut cols: Vec<String> = lines[k].split(',').map(String::from).collect();
    let y: f64 = cols[5].parse().unwrap();
    cols[5] = (y + 0.2).to_string();
    lines[k] = cols.join(",");
    std::fs::write(out.join("trace.csv"), lines.join("\n") + "\n").unwrap();
    let o = run(&["check", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("FAIL no sideways slip"), "{}", text(&o));
}

/// The paper's run into a fresh folder (`--record-every every`), and its
/// trace as lines of fields.
fn traced(name: &str, every: &str) -> (Scratch, Vec<Vec<String>>) {
    let out = scratch(name);
    let o = run(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--no-render",
        "--record-every",
        every,
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let rows = trace
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (out, rows)
}

fn write_trace(dir: &Path, rows: &[Vec<String>]) {
    let text: Vec<String> = rows.iter().map(|r| r.join(",")).collect();
    std::fs::write(dir.join("trace.csv"), text.join("\n") + "\n").unwrap();
}

/// `formica check` on `dir`: it must fail, and say `what`.
fn fails_saying(dir: &Path, what: &str, case: &str) {
    let o = run(&["check", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{case}: {}", text(&o));
    assert!(
        text(&o).contains(&format!("FAIL {what}")),
        "{case}: {}",
        text(&o)
    );
}

#[test]
fn check_is_not_fooled_by_sparse_samples_holes_swaps_or_stale_commands() {
    let col = |rows: &[Vec<String>], name: &str| rows[0].iter().position(|c| c == name).unwrap();
    // Every other step recorded: a robot mirrored through the first disc's
    // centre (6, 1.44) between two samples moves farther than it can.
    let (dir, mut rows) = traced("sparse", "2");
    let (xi, yi, idi) = (col(&rows, "x"), col(&rows, "y"), col(&rows, "id"));
    let k = rows.len() / 3;
    let (x, y): (f64, f64) = (rows[k][xi].parse().unwrap(), rows[k][yi].parse().unwrap());
    rows[k][xi] = (12.0 - x).to_string();
    rows[k][yi] = (2.88 - y).to_string();
    write_trace(&dir, &rows);
    fails_saying(&dir, "speed <=", "mirrored");

    // Full trace from here on.
    let (dir, rows) = traced("holes", "1");
    let (xi, vi, ti) = (col(&rows, "x"), col(&rows, "v"), col(&rows, "t"));
    let id_of = |r: &Vec<String>| r[idi].clone();
    // Robot 1's samples deleted for 2 s in mid-run.
    let t_of = |r: &Vec<String>| r[ti].parse::<f64>().unwrap_or(-1.0);
    let dropped: Vec<Vec<String>> = (rows.iter())
        .filter(|r| !(id_of(r) == "1" && (20.0..22.0).contains(&t_of(r))))
        .cloned()
        .collect();
    write_trace(&dir, &dropped);
    fails_saying(&dir, "", "2 s dropped");
    assert!(text(&run(&["check", dir.to_str().unwrap()])).contains("robot 1 missing"));

    // A teleport of 0.5 m with the samples either side of it deleted.
    let mut tp = rows.clone();
    for r in tp.iter_mut().skip(1) {
        if id_of(r) == "2" && t_of(r) >= 30.0 {
            let x: f64 = r[xi].parse().unwrap();
            r[xi] = (x + 0.5).to_string();
        }
    }
    let tp: Vec<Vec<String>> = (tp.into_iter())
        .filter(|r| !(id_of(r) == "2" && (29.9..30.15).contains(&t_of(r))))
        .collect();
    write_trace(&dir, &tp);
    fails_saying(&dir, "", "teleport");

    // Two robots' ids swapped from t = 25 s on.
    let mut sw = rows.clone();
    for r in sw.iter_mut().skip(1) {
        if t_of(r) >= 25.0 {
            let id = id_of(r);
            r[idi] = match id.as_str() {
                "0" => "2".into(),
                "2" => "0".into(),
                _ => id,
            };
        }
    }
    write_trace(&dir, &sw);
    fails_saying(&dir, "speed <=", "ids swapped");

    // v = 0 recorded for a robot that moves.
    let mut still = rows.clone();
    for r in still.iter_mut().skip(1) {
        if id_of(r) == "0" {
            r[vi] = "0".into();
        }
    }
    write_trace(&dir, &still);
    fails_saying(&dir, "each step's motion", "v = 0");

    // A NaN position.
    let mut nan = rows.clone();
    let last = nan.len() - 1;
    nan[last][xi] = "NaN".into();
    write_trace(&dir, &nan);
    fails_saying(&dir, "", "NaN");
    assert!(text(&run(&["check", dir.to_str().unwrap()])).contains("not finite"));

    // Untouched, it passes.
    write_trace(&dir, &rows);
    let o = run(&["check", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_new_run_leaves_nothing_of_an_earlier_one_and_render_needs_a_finished_run() {
    let dir = scratch("claimed");
    let d = dir.to_str().unwrap();
    let o = run(&["run", "--out", d, "-q", "--no-gif"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(dir.join("trajectories.png").exists());
    std::fs::write(dir.join("trace.csv.tmp"), "left by an interrupted run").unwrap();
    std::fs::write(dir.join("notes.txt"), "the user's").unwrap();
    let o = run(&["run", "--out", d, "-q", "--no-render"]);
    assert!(o.status.success(), "{}", text(&o));
    for stale in [
        "trajectories.png",
        "curves.png",
        "viewer.html",
        "trace.csv.tmp",
    ] {
        assert!(
            !dir.join(stale).exists(),
            "{stale} of the earlier run is still there"
        );
    }
    assert!(
        dir.join("notes.txt").exists(),
        "a file formica did not write is kept"
    );
    // A folder whose run did not finish is not drawn.
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    let o = run(&["render", d, "-q"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("not a finished run"), "{}", text(&o));
}

#[test]
fn check_sees_a_formation_too_wide_for_its_passage() {
    // The triangle shrinks through a 3 m gap; rewritten at full scale in
    // the gap (3.8 m wide with its margins), the claim fails.
    let out = scratch("passage-fit");
    let sc = root().join("scenarios/shrink-through-gap.toml");
    let o = run(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--no-render",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let ok = run(&["check", out.to_str().unwrap()]);
    assert!(ok.status.success(), "{}", text(&ok));
    assert!(
        text(&ok).contains("each in a formation that fits"),
        "{}",
        text(&ok)
    );
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut rows: Vec<Vec<String>> = trace
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    let col = rows[0].iter().position(|c| c == "scale").unwrap();
    let mut moved = 0;
    for r in rows.iter_mut().skip(1) {
        if r[col] != "1.0" {
            r[col] = "1.0".into();
            moved += 1;
        }
    }
    assert!(moved > 0, "the run shrank nothing");
    write_trace(&out, &rows);
    fails_saying(&out, "", "a triangle at full scale in the gap");
    let o = run(&["check", out.to_str().unwrap()]);
    assert!(
        text(&o).contains("FAIL") && text(&o).contains("in triangle at scale 1.00"),
        "{}",
        text(&o)
    );
}
