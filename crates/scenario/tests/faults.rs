//! Faults survived: a lost leader is replaced within its bound and the
//! mission goes on; a lost follower's slots are reassigned and the shape
//! error comes back under its tolerance within a bounded time.

use std::path::PathBuf;

use formica_core::events::EventKind;
use formica_core::simulation::{Role, Simulation};

fn scenario(name: &str) -> formica_scenario::Scenario {
    formica_scenario::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(name),
    )
    .unwrap()
}

#[test]
fn a_lost_leader_is_replaced_within_the_timeout_and_the_target_is_caught() {
    let sc = scenario("lost-leader.toml");
    let timeout = sc.config.leader_timeout_s;
    let mut sim = Simulation::new(sc.config.clone());
    let mut lost_at = None;
    let mut elected_after = None;
    while !sim.done() {
        sim.step();
        for e in sim.drain_events() {
            match e.kind {
                EventKind::LeaderLost => lost_at = Some(e.t),
                EventKind::LeaderElected if lost_at.is_some() => {
                    elected_after = Some(e.t - lost_at.unwrap())
                }
                _ => {}
            }
        }
    }
    let after = elected_after.expect("a new leader");
    assert!(
        after <= timeout + sc.config.dt + 1e-9,
        "new leader after {after} s"
    );
    let s = sim.summary();
    assert!(s.caught, "the mission did not go on");
    assert_eq!(s.collisions, 0);
    let roles = sim.roles();
    assert_eq!(roles.iter().filter(|r| **r == Role::Leader).count(), 1);
    assert_eq!(roles.iter().filter(|r| **r == Role::Lost).count(), 1);
}

#[test]
fn a_lost_follower_leaves_a_formation_that_reforms() {
    let sc = scenario("lost-follower.toml");
    let mut sim = Simulation::new(sc.config.clone());
    let mut lost_at = None;
    let mut recovered_after = None;
    while !sim.done() && recovered_after.is_none() {
        sim.step();
        if sim
            .drain_events()
            .iter()
            .any(|e| e.kind == EventKind::SlotsReassigned)
            && lost_at.is_none()
        {
            lost_at = Some(sim.time());
        }
        if let Some(t0) = lost_at {
            let worst = sim.squads()[0].max_slot_error;
            if sim.time() - t0 > 1.0 && worst < 0.15 {
                recovered_after = Some(sim.time() - t0);
            }
        }
    }
    let after = recovered_after.expect("the formation never re-formed");
    assert!(after < 15.0, "took {after} s to re-form");
    // The stopped robot is out of every formation: four followers left.
    let followers = sim.roles().iter().filter(|r| **r == Role::Follower).count();
    assert_eq!(followers, 4);
}

#[test]
fn random_failures_are_seeded_and_thread_independent() {
    let text = "seed = 4\n[sim]\nduration = 20.0\n[[faults]]\nrate = 0.02\nkind = \"die\"\n[swarm]\nsquads = 10\nrobots = 10\nfield = [100.0, 100.0]\n";
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let sc = formica_scenario::parse(text, "f", "f").unwrap();
                let mut sim = Simulation::new(sc.config);
                let mut lost = Vec::new();
                while !sim.done() {
                    sim.step();
                    lost.extend(
                        sim.drain_events()
                            .into_iter()
                            .filter(|e| e.kind == EventKind::RobotLost)
                            .map(|e| (e.robot, e.t.to_bits())),
                    );
                }
                lost
            })
    };
    let a = run(1);
    assert!(a.len() >= 10, "{} failures", a.len());
    assert_eq!(a, run(2));
}

/// The trace has a row for every robot at every step, written that step;
/// a robot lost during a step keeps the row of what it was when the step
/// began (its role then, its pose and command), and the lost after it
/// their bare rows.
#[test]
fn every_row_is_of_its_step_and_a_robot_lost_keeps_what_it_was() {
    let text = "seed = 9\n[sim]\nduration = 12.0\nstop_on_catch = false\n[[faults]]\nrate = 0.03\nkind = \"drift\"\n[[faults]]\nrobot = \"leader\"\nsquad = 2\nt = 3.0\nkind = \"stop\"\n[swarm]\nsquads = 6\nrobots = 8\nfield = [80.0, 80.0]\n";
    let sc = formica_scenario::parse(text, "f", "f").unwrap();
    let mut sim = Simulation::new(sc.config);
    let (mut lost_in_step, mut promoted) = (0, 0);
    while !sim.done() {
        let t = sim.time();
        let (roles, poses) = (sim.roles(), sim.poses());
        sim.step();
        let now = sim.roles();
        for (i, row) in sim.samples().iter().enumerate() {
            assert_eq!(row.t.to_bits(), t.to_bits(), "robot {i}: a stale row");
            assert_eq!(row.id.index(), i);
            let lost_now = now[i] == Role::Lost && roles[i] != Role::Lost;
            if now[i] == Role::Lost {
                // Lost this step or before: the row is the state the step
                // found, with the role it had then.
                assert_eq!(row.role, roles[i], "robot {i}");
                assert_eq!(row.pose, poses[i], "robot {i}");
                assert!(row.slot.is_none() && row.goal.is_none());
                lost_in_step += usize::from(lost_now);
            } else {
                assert_eq!(row.role, now[i], "robot {i}");
                promoted += usize::from(now[i] == Role::Leader && roles[i] != Role::Leader);
            }
        }
    }
    assert!(lost_in_step >= 5, "{lost_in_step} robots lost");
    assert!(promoted >= 1, "no leader elected after a loss");
}

#[test]
fn a_robot_gone_non_finite_is_quarantined_and_poisons_no_one() {
    let sc = scenario("form-up.toml");
    let mut sim = Simulation::new(sc.config.clone());
    for _ in 0..100 {
        sim.step();
    }
    let victim = formica_core::robot::RobotId(3);
    sim.set_pose(
        victim,
        formica_core::robot::Pose {
            pos: formica_core::geometry::Vec2::new(f64::NAN, 1.0),
            theta: 0.0,
        },
    );
    let mut quarantined = false;
    for _ in 0..400 {
        sim.step();
        quarantined |= sim
            .drain_events()
            .iter()
            .any(|e| e.kind == EventKind::Quarantined && e.robot == Some(victim));
        for (i, p) in sim.poses().iter().enumerate() {
            assert!(
                p.is_finite(),
                "robot {i} turned non-finite at t = {}",
                sim.time()
            );
        }
    }
    assert!(quarantined, "no quarantine event");
    assert_eq!(sim.roles()[3], Role::Lost);
}

fn noisy_paper(noise: &str, seed: u64) -> formica_core::metrics::Summary {
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-six-robots.toml"),
    )
    .unwrap();
    let i = text.find("[expect]").unwrap();
    let text = format!("{}[noise]\n{noise}\n{}", &text[..i], &text[i..])
        .replace("seed = 7", &format!("seed = {seed}"));
    let sc = formica_scenario::parse(&text, "noisy", "noisy").unwrap();
    let mut sim = Simulation::new(sc.config);
    while !sim.done() {
        sim.step();
    }
    sim.summary()
}

#[test]
fn with_mild_noise_the_paper_scenario_still_succeeds_over_many_seeds() {
    let noise = "range_sigma = 0.02\npose_sigma = 0.01\nheading_sigma_deg = 0.5\npacket_loss = 0.05\nray_dropout = 0.02\ncomm_delay = 0.1";
    let runs: Vec<_> = (1..=12).map(|s| noisy_paper(noise, s)).collect();
    let caught = runs.iter().filter(|s| s.caught).count();
    assert!(caught >= 11, "caught {caught} of 12");
    assert!(
        runs.iter().all(|s| s.collisions == 0),
        "contacts with mild noise"
    );
}

#[test]
fn followers_that_hear_nothing_keep_still() {
    let s = noisy_paper("packet_loss = 1.0", 7);
    assert!(
        !s.caught,
        "the leader must wait for a formation that cannot form"
    );
    let paths: f64 =
        s.path_length.iter().sum::<f64>() - s.path_length.iter().copied().fold(0.0, f64::max);
    assert!(paths < 1e-9, "followers moved {paths} m without a message");
}

#[test]
fn with_strong_noise_the_widened_margin_keeps_robots_apart() {
    let noise = "range_sigma = 0.1\npose_sigma = 0.05\nheading_sigma_deg = 2.0\npacket_loss = 0.3\nray_dropout = 0.1\ncomm_delay = 0.1";
    let runs: Vec<_> = (1..=8).map(|s| noisy_paper(noise, s)).collect();
    assert!(runs.iter().filter(|s| s.caught).count() >= 7);
    assert!(
        runs.iter().all(|s| s.collisions == 0),
        "contacts under strong noise"
    );
}

/// Rows off changes what is written, not what happens: with faults, a
/// quarantine and noise, the poses, roles and events of every step and
/// the summary are the same bit for bit with and without trace rows, and
/// no rows are kept when they are off.
#[test]
fn trace_rows_off_change_nothing_but_the_rows() {
    let text = "seed = 4\n[sim]\nduration = 8.0\nstop_on_catch = false\n[noise]\npose_sigma = 0.01\npacket_loss = 0.1\n[[faults]]\nrate = 0.02\nkind = \"drift\"\n[[faults]]\nrobot = \"leader\"\nsquad = 1\nt = 2.0\nkind = \"stop\"\n[swarm]\nsquads = 5\nrobots = 6\nfield = [70.0, 70.0]\n";
    let sc = formica_scenario::parse(text, "f", "f").unwrap();
    let run = |rows: bool| {
        let mut sim = Simulation::new(sc.config.clone());
        sim.set_rows(rows);
        let mut steps = Vec::new();
        while !sim.done() {
            if sim.steps() == 30 {
                let bad = formica_core::robot::Pose {
                    pos: formica_core::geometry::Vec2::new(f64::INFINITY, 0.0),
                    theta: 0.0,
                };
                sim.set_pose(formica_core::robot::RobotId(7), bad);
            }
            sim.step();
            assert_eq!(sim.samples().is_empty(), !rows, "rows {rows}");
            let events: Vec<String> = sim
                .drain_events()
                .iter()
                .map(|e| format!("{} {:?} {:?} {}", e.t, e.robot, e.kind, e.detail))
                .collect();
            let poses: Vec<[u64; 3]> = (sim.poses().iter())
                .map(|p| [p.pos.x.to_bits(), p.pos.y.to_bits(), p.theta.to_bits()])
                .collect();
            steps.push((poses, sim.roles(), events));
        }
        (steps, format!("{:?}", sim.summary()))
    };
    let (on, off) = (run(true), run(false));
    let quarantined =
        on.0.iter()
            .flat_map(|s| &s.2)
            .any(|e| e.contains("Quarantined"));
    assert!(quarantined, "the quarantine did not run");
    assert_eq!(on.0.len(), off.0.len());
    for (k, (a, b)) in on.0.iter().zip(&off.0).enumerate() {
        assert_eq!(a, b, "step {k}");
    }
    assert_eq!(on.1, off.1);
}
