//! Sweeps end to end: the smoke sweep runs; its table is the same with 1
//! and 2 threads and as 2 merged shards (but for the wall-time column);
//! compare reads it; the baselines behave as their textbooks say.

use std::path::Path;
use std::process::Command;

fn formica(args: &[&str]) -> std::process::Output {
    let o = Command::new(env!("CARGO_BIN_EXE_formica"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "formica {args:?}:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

mod common;
use common::Scratch;

fn scratch(name: &str) -> Scratch {
    common::scratch("sweep", name)
}

fn smoke() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../sweeps/smoke.toml")
        .display()
        .to_string()
}

/// The smoke sweep's shard `shard` (`K/N`) into `out`.
fn smoke_shard(out: &Path, shard: &str) -> std::process::Output {
    formica(&[
        "sweep",
        &smoke(),
        "--out",
        out.to_str().unwrap(),
        "--shard",
        shard,
        "-q",
    ])
}

/// The table without its wall-time column.
fn table(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].starts_with("wall"))
        .collect();
    text.lines()
        .map(|l| {
            let p: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| p[i]).collect::<Vec<_>>().join(",")
        })
        .collect()
}

#[test]
fn sweep_is_the_same_for_any_threads_and_shards() {
    let (a, b, s1, s2) = (scratch("t1"), scratch("t2"), scratch("s1"), scratch("s2"));
    formica(&[
        "sweep",
        &smoke(),
        "--out",
        a.to_str().unwrap(),
        "--threads",
        "1",
        "-q",
    ]);
    formica(&[
        "sweep",
        &smoke(),
        "--out",
        b.to_str().unwrap(),
        "--threads",
        "2",
        "-q",
    ]);
    smoke_shard(&s1, "1/2");
    smoke_shard(&s2, "2/2");
    let merged_dir = scratch("merged");
    let merged = merged_dir.join("results.csv");
    std::fs::create_dir_all(merged.parent().unwrap()).unwrap();
    formica(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        s1.join("results.csv").to_str().unwrap(),
        s2.join("results.csv").to_str().unwrap(),
    ]);
    let t1 = table(&a.join("results.csv"));
    assert_eq!(t1.len(), 1 + 24, "4 families x 2 instances x 3 methods");
    assert_eq!(t1, table(&b.join("results.csv")), "1 and 2 threads differ");
    assert_eq!(t1, table(&merged), "merged shards differ");
    assert!(table(&s1.join("results.csv")).len() < t1.len());
    // Compare reads it and writes its three files.
    let o = formica(&["compare", a.join("results.csv").to_str().unwrap()]);
    let md = String::from_utf8_lossy(&o.stdout);
    assert!(
        md.contains("| paper | 8 |") && md.contains("potential_field") && md.contains("Paired"),
        "{md}"
    );
    for f in ["compare.md", "compare.csv", "boxplots.png"] {
        assert!(a.join(f).exists(), "{f}");
    }
}

#[test]
fn overlapping_shards_do_not_merge() {
    let s = scratch("dup");
    smoke_shard(&s, "1/3");
    let r = s.join("results.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_formica"))
        .args([
            "merge",
            "--out",
            s.join("m.csv").to_str().unwrap(),
            r.to_str().unwrap(),
            r.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("twice"));
    let o = Command::new(env!("CARGO_BIN_EXE_formica"))
        .args([
            "sweep",
            &smoke(),
            "--out",
            s.to_str().unwrap(),
            "--shard",
            "4/3",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

fn run_scenario(text: &str, name: &str) -> serde_json::Value {
    let d = scratch(name);
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    formica(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        d.join("out").to_str().unwrap(),
        "-q",
        "--no-render",
    ]);
    serde_json::from_str(&std::fs::read_to_string(d.join("out/summary.json")).unwrap()).unwrap()
}

#[test]
fn potential_field_reaches_its_goal_in_open_space() {
    let s = run_scenario(
        "[method]\nkind = \"potential_field\"\n[[squads]]\nrobots = 1\nspawn = { kind = \"poses\", poses = [[0.0, 0.0, 90.0]] }\ntarget = { path = \"fixed\", point = [8.0, 3.0] }\n",
        "apf-open",
    );
    assert_eq!(s["caught"], true, "{s}");
    assert_eq!(s["stalled"], false);
}

#[test]
fn potential_field_is_stalled_in_a_u_shaped_trap() {
    // A U opening toward the robot, the target behind its bottom: the
    // field's local minimum inside the U. Without a map (the local rule
    // alone) it is trapped; on the world's map (the default) it steers
    // along the route round the U.
    let u = "[navigation]\nmap = \"none\"\n[[obstacles]]\nkind = \"polygon\"\npoints = [[3.0, -2.0], [5.0, -2.0], [5.0, 2.0], [3.0, 2.0], [3.0, 1.6], [4.6, 1.6], [4.6, -1.6], [3.0, -1.6]]\n";
    let scenario = |method: &str| {
        format!("[sim]\nduration = 120.0\nstop_on_stall = true\n[method]\nkind = \"{method}\"\n{u}[[squads]]\nrobots = 1\nspawn = {{ kind = \"poses\", poses = [[0.0, 0.0, 0.0]] }}\ntarget = {{ path = \"fixed\", point = [8.0, 0.0] }}\n")
    };
    let s = run_scenario(&scenario("potential_field"), "apf-u");
    assert_eq!(s["caught"], false, "{s}");
    assert_eq!(
        s["stalled"], true,
        "a trapped run must be reported as stalled, not slow: {s}"
    );
    assert!(
        s["sim_time"].as_f64().unwrap() < 119.0,
        "stop_on_stall ends it early"
    );
    // The paper's leader sees the lone obstacle and goes round it.
    let p = run_scenario(&scenario("paper"), "paper-u");
    assert_eq!(p["caught"], true, "{p}");
    let routed = scenario("potential_field").replace("map = \"none\"", "map = \"known\"");
    let r = run_scenario(&routed, "apf-u-route");
    assert_eq!(r["caught"], true, "on the route the field gets out: {r}");
}

#[test]
fn merge_joins_only_one_sweeps_whole_tables_into_any_folder() {
    let s = scratch("two-sweeps");
    let (a, b) = (s.join("a"), s.join("b"));
    smoke_shard(&a, "1/2");
    // Another sweep: the smoke sweep with one more seed.
    let other = s.join("other.toml");
    let text = std::fs::read_to_string(smoke()).unwrap();
    std::fs::write(&other, format!("{text}\n# another sweep\n")).unwrap();
    formica(&[
        "sweep",
        other.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
        "--shard",
        "2/2",
        "-q",
    ]);
    let merge = |out: &Path, inputs: &[&Path]| {
        let mut args = vec![
            "merge".to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        args.extend(inputs.iter().map(|p| p.display().to_string()));
        Command::new(env!("CARGO_BIN_EXE_formica"))
            .args(&args)
            .output()
            .unwrap()
    };
    let (ra, rb) = (a.join("results.csv"), b.join("results.csv"));
    let o = merge(&s.join("m.csv"), &[&ra, &rb]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("different sweeps"),
        "{o:?}"
    );
    // A table cut short in its last row.
    let cut = s.join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let whole = std::fs::read_to_string(&ra).unwrap();
    std::fs::write(cut.join("results.csv"), &whole[..whole.len() - 3]).unwrap();
    let o = merge(&s.join("m.csv"), &[&cut.join("results.csv")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("cut short"),
        "{o:?}"
    );
    // One shard alone, into a folder that is not there yet: merged, with
    // a warning that a shard is missing.
    let out = s.join("new/folder/results.csv");
    let o = merge(&out, &[&ra]);
    assert!(o.status.success(), "{o:?}");
    assert!(out.exists());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("a shard is missing"),
        "{o:?}"
    );
}

#[test]
fn params_csv_has_a_column_a_parameter_and_merges_as_the_whole_sweeps() {
    let dir = scratch("params");
    let all = dir.join("all");
    formica(&["sweep", &smoke(), "--out", all.to_str().unwrap(), "-q"]);
    let text = std::fs::read_to_string(all.join("params.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header[0], "job");
    assert!(header.contains(&"gap_width"), "{header:?}");
    // Row by row, the columns say what results.csv's packed `params` says.
    let results = std::fs::read_to_string(all.join("results.csv")).unwrap();
    let packed: Vec<&str> = results
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(5).unwrap())
        .collect();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), packed.len());
    for (row, params) in rows.iter().zip(&packed) {
        for kv in params.split(';') {
            let (k, v) = kv.split_once('=').unwrap();
            let col = header.iter().position(|h| *h == k).unwrap();
            assert_eq!(row[col], v, "{row:?} vs {params}");
        }
    }
    for k in 1..=2 {
        let shard = format!("{k}/2");
        let out = dir.join(format!("s{k}"));
        smoke_shard(&out, &shard);
    }
    let joined = dir.join("joined/results.csv");
    let (s1, s2) = (dir.join("s1/results.csv"), dir.join("s2/results.csv"));
    formica(&[
        "merge",
        "--out",
        joined.to_str().unwrap(),
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
    ]);
    assert_eq!(
        std::fs::read_to_string(dir.join("joined/params.csv")).unwrap(),
        text
    );
}

/// A finished table of the same sweep is kept when the sweep is run again
/// into its folder (a job array submitted again); one another formica
/// build wrote is not: its jobs are run afresh (a sweep run again after a
/// rebuild kept the old build's rows, silently). The build here is told
/// apart by the manifest's sweep id (the file's text and a hash of the
/// executable), which is what another build writes differently.
#[test]
fn a_table_another_build_left_is_run_again_not_kept() {
    let s = scratch("another-build");
    let out = s.join("out");
    let run = || smoke_shard(&out, "1/8");
    run();
    let results = out.join("results.csv");
    let mark = |table: &Path| {
        let text = std::fs::read_to_string(table).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let header: Vec<&str> = lines[0].split(',').collect();
        let k = header.iter().position(|h| *h == "steps").unwrap();
        let mut row: Vec<String> = lines[1].split(',').map(String::from).collect();
        row[k] = "424242".into();
        lines[1] = row.join(",");
        std::fs::write(table, lines.join("\n") + "\n").unwrap();
    };
    // This build's own finished table: kept as it is.
    mark(&results);
    run();
    assert!(std::fs::read_to_string(&results)
        .unwrap()
        .contains(",424242,"));
    // The same table as another build would have left it.
    let manifest = out.join("sweep.json");
    let m = std::fs::read_to_string(&manifest).unwrap();
    let v: serde_json::Value = serde_json::from_str(&m).unwrap();
    let other = m.replace(v["sweep"].as_str().unwrap(), "0123456789abcdef");
    std::fs::write(&manifest, other).unwrap();
    run();
    let after = std::fs::read_to_string(&results).unwrap();
    assert!(!after.contains(",424242,"), "{after}");
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    assert_eq!(again["sweep"], v["sweep"], "this build's id again");
}
