//! `formica bench` prints, for every workload, one JSON object per line
//! with the fields the performance page and scripts read. (The figures
//! themselves are measured, never asserted.)

use std::process::Command;

fn bench(args: &[&str]) -> Vec<serde_json::Value> {
    let o = Command::new(env!("CARGO_BIN_EXE_formica"))
        .arg("bench")
        .args(args)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn every_workload_reports_its_fields() {
    let mut rows = bench(&["squads", "--robots", "100", "--steps", "3"]);
    rows.extend(bench(&["kernel", "--robots", "100", "--steps", "3"]));
    rows.extend(bench(&["crowd", "--robots", "30", "--steps", "5"]));
    rows.extend(bench(&["paper"]));
    let names: Vec<&str> = rows
        .iter()
        .map(|r| r["workload"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "squads",
            "kernel",
            "crowd-ring",
            "crowd-ring",
            "crowd-disk",
            "crowd-disk",
            "crowd-random",
            "crowd-random",
            "paper"
        ]
    );
    let planners: Vec<&str> = rows[2..6]
        .iter()
        .map(|r| r["planner"].as_str().unwrap())
        .collect();
    assert_eq!(planners, ["reciprocal", "drive", "reciprocal", "drive"]);
    for r in &rows {
        for k in [
            "workload",
            "robots",
            "threads",
            "steps",
            "robot_steps_per_s",
            "ns_per_robot_step",
            "bytes_per_robot",
        ] {
            assert!(r.get(k).is_some(), "{} lacks {k}", r["workload"]);
        }
        assert!(r["robot_steps_per_s"].as_f64().unwrap() > 0.0);
    }
    assert!(rows[0].get("ns_sense").is_some() && rows[0].get("ns_control").is_some());
    // The safety filter's share and a recorder's cost, timed apart.
    for k in ["ns_safety", "ns_record_csv", "ns_record_binary"] {
        let ns = rows[0][k].as_f64().unwrap_or(-1.0);
        assert!(ns > 0.0, "squads {k} = {ns}");
    }
    assert_eq!(rows[0]["trace_rows"], false);
    assert!(rows[2].get("overlap").is_some() && rows[2].get("steps_until_all_arrived").is_some());
    let arrived = rows[2]["arrived_at_end"].as_u64().unwrap();
    assert!(arrived <= rows[2]["robots"].as_u64().unwrap());
    let share = rows[1]["share_in_lanes"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&share), "{share}");
    assert!(rows[1]["instructions"].as_str().unwrap().contains("lanes"));
    assert!(rows[8]["real_time_factor"].as_f64().unwrap() > 1.0);
    for bad in [
        &["warp"][..],
        &["crowd", "--planner", "rvo"],
        &["crowd", "--planner", "orca,x"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_formica"))
            .arg("bench")
            .args(bad)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
    }
}

#[test]
fn one_planner_of_the_crowd() {
    let rows = bench(&[
        "crowd-ring",
        "--robots",
        "20",
        "--steps",
        "3",
        "--planner",
        "orca",
    ]);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["planner"], "orca");
    let rows = bench(&[
        "crowd-disk",
        "--robots",
        "20",
        "--steps",
        "3",
        "--planner",
        "all",
    ]);
    let planners: Vec<&str> = rows
        .iter()
        .map(|r| r["planner"].as_str().unwrap())
        .collect();
    assert_eq!(planners, ["reciprocal", "orca", "drive", "rvo2"]);
}

/// The claim of issue #16's crowds, small enough for every test run:
/// with reciprocal avoidance, every robot of the symmetric ring and of
/// the packed disk arrives, and no two ever overlap (the sizes where
/// ORCA through a point ahead, or the drive law, jam: rings of 8 to 12
/// froze before right of way).
#[test]
fn reciprocal_crowds_arrive_without_overlap() {
    for (kind, n) in [
        ("crowd-ring", 8),
        ("crowd-ring", 12),
        ("crowd-ring", 50),
        ("crowd-disk", 30),
    ] {
        let rows = bench(&[kind, "--robots", &n.to_string(), "--planner", "reciprocal"]);
        let r = &rows[0];
        assert!(
            r["steps_until_all_arrived"].as_u64().is_some(),
            "{kind} {n}: {r}"
        );
        assert_eq!(r["overlap"], false, "{kind} {n}: {r}");
    }
}
