//! `formica sweep --slurm N` and `formica merge DIR` without a cluster:
//! the array script runs each shard as Slurm would (the task id in the
//! environment); the merged table is the one-process sweep's; a missing,
//! unfinished or foreign shard is refused by name with exit 2; a shard
//! run again skips what it finished. (`.ci/slurm` runs the same round trip
//! on a real one-node Slurm cluster.)

use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::Scratch;

fn formica(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_formica"))
        .args(args)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn scratch(name: &str) -> Scratch {
    common::scratch("slurm", name)
}

fn smoke() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../sweeps/smoke.toml")
        .display()
        .to_string()
}

/// Task `k` of the array, as Slurm starts it.
fn task(dir: &Path, k: usize) -> Output {
    Command::new("bash")
        .arg(dir.join("sweep.sbatch"))
        .env("SLURM_ARRAY_TASK_ID", k.to_string())
        .env("SLURM_CPUS_PER_TASK", "1")
        .output()
        .unwrap()
}

/// A results table without its wall-time column.
fn table(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .map(|l| {
            let p: Vec<&str> = l.split(',').collect();
            [&p[..19], &p[20..]].concat().join(",")
        })
        .collect()
}

#[test]
fn an_array_of_shards_merges_into_the_one_process_table() {
    let dir = scratch("round-trip");
    let d = dir.to_str().unwrap();
    let o = formica(&[
        "sweep",
        &smoke(),
        "--out",
        d,
        "--slurm",
        "3",
        "--cpus-per-task",
        "1",
        "--partition",
        "batch",
        "--time",
        "0:10:00",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains(&format!("sbatch {d}/sweep.sbatch")),
        "{}",
        text(&o)
    );
    let script = std::fs::read_to_string(dir.join("sweep.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=1-3",
        "#SBATCH --cpus-per-task=1",
        "#SBATCH --partition=batch",
        "#SBATCH --time=0:10:00",
    ] {
        assert!(script.contains(line), "{line} not in\n{script}");
    }
    // Nothing ran yet: every shard is missing.
    let early = formica(&["merge", d]);
    assert_eq!(early.status.code(), Some(2), "{}", text(&early));
    assert!(text(&early).contains("3 of 3 shards") && text(&early).contains("shard-1 is missing"));
    for k in 1..=3 {
        let t = task(&dir, k);
        assert!(t.status.success(), "task {k}: {}", text(&t));
    }
    let m = formica(&["merge", d]);
    assert!(m.status.success(), "{}", text(&m));
    let one = scratch("one-process");
    let o = formica(&["sweep", &smoke(), "--out", one.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        table(&dir.join("results.csv")),
        table(&one.join("results.csv"))
    );
    // Submitted again, a finished shard runs nothing and keeps its table.
    let before = std::fs::read_to_string(dir.join("shard-2/results.csv")).unwrap();
    let again = task(&dir, 2);
    assert!(again.status.success(), "{}", text(&again));
    assert_eq!(
        std::fs::read_to_string(dir.join("shard-2/results.csv")).unwrap(),
        before
    );
}

#[test]
fn merge_names_the_shards_it_cannot_join() {
    let dir = scratch("refused");
    let d = dir.to_str().unwrap();
    assert!(
        formica(&["sweep", &smoke(), "--out", d, "--slurm", "2", "-q"])
            .status
            .success()
    );
    assert!(task(&dir, 1).status.success());
    // Shard 2 stopped part way: its partial table, no results.csv.
    assert!(task(&dir, 2).status.success());
    let full = std::fs::read_to_string(dir.join("shard-2/results.csv")).unwrap();
    std::fs::remove_file(dir.join("shard-2/results.csv")).unwrap();
    let mut lines: Vec<&str> = full.lines().take(3).collect();
    lines.insert(0, "# formica sweep 0000000000000000 shard 2/2");
    std::fs::write(
        dir.join("shard-2/results.partial.csv"),
        lines.join("\n") + "\n",
    )
    .unwrap();
    let o = formica(&["merge", d]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("shard-2 is incomplete (2 of 12 runs)"),
        "{}",
        text(&o)
    );
    // Shard 2 of another sweep.
    let other = scratch("other");
    let file = other.join("other.toml");
    std::fs::create_dir_all(&*other).unwrap();
    let sweep = std::fs::read_to_string(smoke())
        .unwrap()
        .replacen("seeds = [", "seeds = [99, ", 1);
    std::fs::write(&file, sweep).unwrap();
    let o = formica(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        dir.join("shard-2").to_str().unwrap(),
        "--shard",
        "2/2",
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = formica(&["merge", d]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("shard-2 is a table of another sweep"),
        "{}",
        text(&o)
    );
}

#[test]
fn bad_array_options_exit_2_with_the_option_named() {
    let dir = scratch("bad");
    let d = dir.to_str().unwrap();
    for (args, says) in [
        (vec!["--slurm", "0"], "--slurm 0"),
        (vec!["--slurm", "100000"], "--slurm 100000"),
        (vec!["--slurm", "2", "--partition", "a b"], "--partition"),
        (vec!["--slurm", "2", "--time", "1h"], "--time"),
        (
            vec!["--slurm", "2", "--cpus-per-task", "0"],
            "--cpus-per-task",
        ),
    ] {
        let s = smoke();
        let mut all = vec!["sweep", &s, "--out", d];
        all.extend(args.iter().copied());
        let o = formica(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(says), "{args:?}: {}", text(&o));
    }
    // Not a sweep folder; tables without --out.
    std::fs::create_dir_all(&*dir).unwrap();
    let o = formica(&["merge", d]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("not a sweep folder"), "{}", text(&o));
    let o = formica(&["merge", "some/results.csv"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--out is required"), "{}", text(&o));
}
