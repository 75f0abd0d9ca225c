//! A localized run's files (issue #18): `estimate.csv` beside the
//! trace, `localization.png`, the summary's `localization`, and a
//! sweep's `localization` key with its `position_rms` and `nees` columns.

mod common;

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

fn paper() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-six-robots.toml"),
    )
    .unwrap()
}

#[test]
fn a_localized_run_writes_its_estimates_and_their_picture() {
    let d = common::scratch("loc", "run");
    std::fs::create_dir_all(&*d).unwrap();
    let text = paper().replacen(
        "[navigation]",
        "[localization]\nkind = \"ekf\"\nfix_interval = 1.0\nfix_sigma = 0.3\n\n[navigation]",
        1,
    );
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let out = d.join("out");
    formica(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--no-gif",
    ]);
    let est = std::fs::read_to_string(out.join("estimate.csv")).unwrap();
    let mut lines = est.lines();
    assert_eq!(
        lines.next(),
        Some(
            "t,id,est_x,est_y,est_theta,est_sd_x,est_sd_y,est_sd_theta,err_x,err_y,err_theta,nees"
        )
    );
    // Six robots at every recorded time until the catch.
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 6 * 500, "{} rows", rows.len());
    let within = rows
        .iter()
        .filter(|r| r[8].abs() <= 3.0 * r[5] && r[9].abs() <= 3.0 * r[6])
        .count();
    assert!(
        within as f64 >= 0.95 * rows.len() as f64,
        "{within} of {}",
        rows.len()
    );
    // The estimate less the truth of trace.csv at the same time.
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let first = trace.lines().nth(1).unwrap();
    let x: f64 = first.split(',').nth(4).unwrap().parse().unwrap();
    assert!((rows[0][2] - rows[0][8] - x).abs() < 1e-9, "{first}");
    assert!(out.join("localization.png").exists());
    // The viewer draws each robot's estimate beside it.
    let html = std::fs::read_to_string(out.join("viewer.html")).unwrap();
    assert!(html.contains("\"ex\":[") && html.contains("\"esd\":["));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(
        s["localization"]["rms_position_error"].as_f64().unwrap() < 0.3,
        "{s}"
    );

    // The truth: neither file, no summary field.
    let f = d.join("truth.toml");
    std::fs::write(&f, paper()).unwrap();
    let out = d.join("truth");
    formica(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--no-gif",
    ]);
    assert!(!out.join("estimate.csv").exists() && !out.join("localization.png").exists());
    let html = std::fs::read_to_string(out.join("viewer.html")).unwrap();
    assert!(!html.contains("\"ex\":["));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s.get("localization").is_none(), "{s}");
}

#[test]
fn a_sweeps_localization_key_reaches_every_run_and_its_table() {
    let d = common::scratch("loc", "sweep");
    std::fs::create_dir_all(&*d).unwrap();
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        "methods = [\"paper\"]\ninstances = 2\nduration = 60.0\nlocalization = { kind = \"odometry\" }\n[[families]]\nname = \"open\"\nkind = \"open\"\n",
    )
    .unwrap();
    let out = d.join("out");
    for row in sweep_columns(&f, &out, &["position_rms", "nees"]) {
        assert!(row.iter().all(|x| *x > 0.0), "{row:?}");
    }
    // A bad key in it is named.
    std::fs::write(
        &f,
        "methods = [\"paper\"]\ninstances = 2\nlocalization = { kind = \"gps\" }\n[[families]]\nname = \"open\"\nkind = \"open\"\n",
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_formica"))
        .args([
            "sweep",
            f.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("localization.kind"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_sweeps_beacons_reach_every_run() {
    let d = common::scratch("loc", "sweep-beacons");
    std::fs::create_dir_all(&*d).unwrap();
    let f = d.join("s.toml");
    let rms = |beacons: &str| -> Vec<f64> {
        std::fs::write(
            &f,
            format!("methods = [\"paper\"]\ninstances = 2\nduration = 60.0\nlocalization = {{ kind = \"ekf\" }}\n{beacons}[[families]]\nname = \"open\"\nkind = \"open\"\n"),
        )
        .unwrap();
        let out = d.join("out");
        let _ = std::fs::remove_dir_all(&out);
        let rows = sweep_columns(&f, &out, &["position_rms"]);
        rows.into_iter().map(|r| r[0]).collect()
    };
    let alone = rms("");
    let seen = rms("beacons = [[-6.0, 3.5], [0.0, -3.5], [6.0, 3.5], [12.0, -3.5], [18.0, 3.5]]\n");
    assert_eq!(alone.len(), 2);
    for (a, b) in alone.iter().zip(&seen) {
        assert!(b < &(0.5 * a), "position RMS {b} with beacons, {a} without");
    }
}

/// Runs the sweep file `f` into `out` and gives each row's `cols` of
/// its `results.csv`.
fn sweep_columns(f: &std::path::Path, out: &std::path::Path, cols: &[&str]) -> Vec<Vec<f64>> {
    formica(&[
        "sweep",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    let table = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = table.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at: Vec<usize> = cols
        .iter()
        .map(|c| head.iter().position(|h| h == c).unwrap())
        .collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            at.iter().map(|&i| cells[i].parse().unwrap()).collect()
        })
        .collect()
}
