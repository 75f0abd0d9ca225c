//! `Simulation::observe`, what a learning environment hands its agents:
//! observing between steps changes no trace, and an observation is what
//! the robot senses (its estimate, its neighbours nearest first, its
//! leader's broadcast, its last decision's slot point and error).

use std::hash::{Hash, Hasher};

use formica_core::sensing::RangeSensor;
use formica_core::simulation::{Role, Simulation};

fn sim(text: &str) -> Simulation {
    let sc = formica_scenario::parse(text, "observe.toml", "observe").unwrap();
    Simulation::new(sc.config)
}

/// The paper's scenario with noisy sensing and odometry + EKF.
fn noisy() -> String {
    format!(
        "{}\n[noise]\npose_sigma = 0.02\nrange_sigma = 0.02\npacket_loss = 0.1\n",
        formica_scenario::PAPER_SIX_ROBOTS
    )
}

fn trace_hash(text: &str, observe: bool) -> u64 {
    let mut sim = sim(text);
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let mut obs = Vec::new();
    let sensor = RangeSensor {
        rays: 16,
        fov: std::f64::consts::TAU,
        max_range: 4.0,
    };
    for _ in 0..600 {
        if observe {
            sim.observe(Some(&sensor), &mut obs);
        }
        sim.step();
        for s in sim.samples() {
            for v in [
                s.pose.pos.x,
                s.pose.pos.y,
                s.pose.theta,
                s.cmd.v,
                s.cmd.omega,
            ] {
                v.to_bits().hash(&mut h);
            }
        }
    }
    h.finish()
}

#[test]
fn observing_between_steps_changes_no_trace() {
    let paper = formica_scenario::PAPER_SIX_ROBOTS;
    assert_eq!(trace_hash(paper, false), trace_hash(paper, true));
    let noisy = noisy();
    assert_eq!(trace_hash(&noisy, false), trace_hash(&noisy, true));
    let ekf = formica_scenario::PAPER_SIX_ROBOTS.replacen(
        "[navigation]",
        "[localization]\nkind = \"ekf\"\n\n[navigation]",
        1,
    );
    assert_eq!(trace_hash(&ekf, false), trace_hash(&ekf, true));
}

#[test]
fn an_observation_is_what_the_robot_senses() {
    let mut sim = sim(formica_scenario::PAPER_SIX_ROBOTS);
    for _ in 0..50 {
        sim.step();
    }
    let mut obs = Vec::new();
    sim.observe(Some(&RangeSensor::default()), &mut obs);
    assert_eq!(obs.len(), sim.robot_count());
    let poses = sim.poses();
    let range = sim.config().robot.neighbour_range_m;
    let leader = sim.squads()[0].leader.unwrap();
    for o in &obs {
        // Without noise the estimate is the truth.
        assert_eq!(o.pose, poses[o.id.index()]);
        // Its neighbours: every other robot within range, nearest first.
        let within = (poses.iter().enumerate())
            .filter(|&(k, p)| k != o.id.index() && p.pos.distance(o.pose.pos) <= range)
            .count();
        assert_eq!(o.neighbours.len(), within);
        let d: Vec<f64> = (o.neighbours.iter())
            .map(|nb| nb.pos.distance(o.pose.pos))
            .collect();
        assert!(d.windows(2).all(|w| w[0] <= w[1]), "{d:?}");
        assert_eq!(o.scan.len(), RangeSensor::default().rays);
        assert!(o
            .scan
            .iter()
            .all(|b| b.distance <= RangeSensor::default().max_range));
        let row = &sim.samples()[o.id.index()];
        match o.role {
            Role::Follower => {
                let m = o.msg.expect("a follower has heard its leader by now");
                assert!(m.leader.pos.distance(poses[leader.index()].pos) < 0.5);
                assert_eq!(o.goal, row.goal);
                assert!(o.goal.is_some());
                assert_eq!(o.error, row.error);
            }
            Role::Leader => {
                assert_eq!(o.id, leader);
                assert!(o.goal.is_none() && o.msg.is_some());
            }
            Role::Lost => panic!("no robot is lost in the paper's run"),
        }
        // The target, where it is (no localization).
        let t = sim.target_states()[0];
        assert_eq!(o.target.pose, t.pose);
    }
}

#[test]
fn a_noisy_robot_observes_its_estimate_not_the_truth() {
    let mut sim = sim(&noisy());
    for _ in 0..20 {
        sim.step();
    }
    let mut obs = Vec::new();
    sim.observe(None, &mut obs);
    let poses = sim.poses();
    let off = obs
        .iter()
        .filter(|o| o.pose.pos != poses[o.id.index()].pos)
        .count();
    assert_eq!(off, obs.len(), "every estimate carries its noise");
    for o in &obs {
        assert!(o.scan.is_empty());
        assert!(o.pose.pos.distance(poses[o.id.index()].pos) < 0.2);
    }
}

/// Poses of `cfg`'s run over `steps` steps, bit for bit.
fn run_bits(cfg: formica_core::config::SimConfig, steps: usize) -> Vec<u64> {
    let mut sim = Simulation::new(cfg);
    for _ in 0..steps {
        sim.step();
    }
    (sim.poses().iter())
        .flat_map(|p| [p.pos.x.to_bits(), p.pos.y.to_bits(), p.theta.to_bits()])
        .collect()
}

#[test]
fn a_scenario_set_up_again_with_a_seed_is_the_one_parsed_with_it() {
    // The paper's random spawn: another seed, other starts, the same as
    // parsing the text with that seed.
    let text = formica_scenario::PAPER_SIX_ROBOTS;
    let (again, sc) = formica_scenario::Reseedable::parse(text, "p.toml", "p").unwrap();
    assert!(sc.seed_places);
    assert_eq!(
        run_bits(again.config(sc.config.seed).unwrap(), 0),
        run_bits(sc.config.clone(), 0)
    );
    for seed in [0, 3, 99, i64::MAX as u64] {
        let parsed = formica_scenario::parse_with_seed(text, "p.toml", "p", seed).unwrap();
        let cfg = again.config(seed).unwrap();
        assert_eq!(cfg.seed, seed);
        assert_eq!(run_bits(cfg, 200), run_bits(parsed.config, 200));
    }
    let starts = |s| run_bits(again.config(s).unwrap(), 0);
    assert_ne!(starts(3), starts(4));
    let e = again.config(u64::MAX).unwrap_err().to_string();
    assert!(
        e.contains("seed") && e.contains("expected an integer"),
        "{e}"
    );
    // Fixed poses: the seed places nothing.
    let fixed = text.replace(
        "spawn = { kind = \"random\", min = [-6.0, -2.0], max = [-2.0, 2.0] }",
        "spawn = { kind = \"poses\", poses = [[-6, 0, 0], [-5, 1, 0], [-5, -1, 0], [-4, 0, 0], [-4, 1.5, 0], [-4, -1.5, 0]] }",
    );
    let (_, sc) = formica_scenario::Reseedable::parse(&fixed, "f.toml", "f").unwrap();
    assert!(!sc.seed_places);
}

#[test]
fn a_leaders_recorded_scan_is_what_it_read() {
    // With range noise and rays dropping out: the scan `leader_scans`
    // gives after a step is the one the leader's decision read as the
    // step began (which `observe` with the robots' own sensor gives then).
    let text = format!("{}ray_dropout = 0.1\n", noisy());
    let mut sim = sim(&text);
    let sensor = sim.config().robot.sensor;
    let (mut obs, mut scans) = (Vec::new(), Vec::new());
    let mut compared = 0;
    for _ in 0..600 {
        sim.observe(Some(&sensor), &mut obs);
        sim.step();
        sim.leader_scans(&mut scans);
        assert!(!scans.is_empty(), "no leader's scan at t = {}", sim.time());
        for s in &scans {
            let o = &obs[s.id.index()];
            assert_eq!(o.role, Role::Leader);
            assert_eq!(s.beams, o.scan, "robot {} at t = {}", s.id.0, s.t);
            let dropped = s.beams.iter().filter(|b| b.obstacle.is_none()).count();
            compared += (dropped < s.beams.len()) as usize;
        }
    }
    assert!(compared > 100, "only {compared} scans saw anything");
}
