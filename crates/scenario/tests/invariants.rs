//! Every included scenario, run in process, checked at every step rather
//! than only at the end: speed and turn limits, no sideways slip, no
//! overlap, finite state, and the same trace for the same seed.

use std::path::PathBuf;

use formica_core::geometry::wrap_angle;
use formica_core::simulation::{RobotSample, Role, Simulation};
use formica_scenario::{load, Scenario};

fn scenario_files() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("scenarios/")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 4,
        "expected the included scenarios in {}",
        dir.display()
    );
    files
}

fn check_step(sc: &Scenario, prev: &[RobotSample], now: &[RobotSample], sim: &Simulation) {
    let cfg = &sc.config;
    let lim = cfg.robot.limits;
    let r = cfg.robot.radius;
    for s in now {
        assert!(
            s.pose.is_finite(),
            "{}: robot {} not finite at t = {}",
            sc.name,
            s.id.0,
            s.t
        );
        assert!(
            s.cmd.v.abs() <= lim.v_max + 1e-12,
            "{}: speed {} at t = {}",
            sc.name,
            s.cmd.v,
            s.t
        );
        assert!(
            s.cmd.omega.abs() <= lim.omega_max + 1e-12,
            "{}: turn {} at t = {}",
            sc.name,
            s.cmd.omega,
            s.t
        );
        let clear = sim.world().clearance(s.pose.pos) - r;
        assert!(
            clear >= 0.0,
            "{}: robot {} {clear} m into an obstacle at t = {}",
            sc.name,
            s.id.0,
            s.t
        );
    }
    for (i, a) in now.iter().enumerate() {
        for b in &now[i + 1..] {
            let d = a.pose.pos.distance(b.pose.pos);
            assert!(
                d >= 2.0 * r,
                "{}: robots {} and {} overlap ({d} m) at t = {}",
                sc.name,
                a.id.0,
                b.id.0,
                a.t
            );
        }
    }
    for (p, n) in prev.iter().zip(now) {
        assert_eq!(p.id, n.id);
        let chord = n.pose.pos - p.pose.pos;
        let mid = p.pose.theta + wrap_angle(n.pose.theta - p.pose.theta) / 2.0;
        let slip = chord
            .cross(formica_core::geometry::Vec2::from_angle(mid))
            .abs();
        assert!(
            slip < 1e-9,
            "{}: robot {} slipped {slip} m sideways at t = {}",
            sc.name,
            n.id.0,
            n.t
        );
        assert!(chord.length() <= lim.v_max * cfg.dt + 1e-12);
    }
}

#[test]
fn every_step_of_every_scenario_keeps_the_invariants() {
    for f in scenario_files() {
        let sc = load(&f).unwrap_or_else(|e| panic!("{e}"));
        let mut sim = Simulation::new(sc.config.clone());
        let mut prev: Vec<RobotSample> = Vec::new();
        while !sim.done() {
            sim.step();
            let now = sim.samples().to_vec();
            assert_eq!(
                now.len(),
                sc.config
                    .squads
                    .iter()
                    .map(|s| s.start.len())
                    .sum::<usize>()
            );
            if !prev.is_empty() {
                check_step(&sc, &prev, &now, &sim);
            }
            prev = now;
        }
        // One leader a squad, but a squad whose every robot is lost.
        let roles = sim.roles();
        let alive = (sim.squads().iter())
            .filter(|q| q.members.iter().any(|m| roles[m.index()] != Role::Lost))
            .count();
        assert_eq!(roles.iter().filter(|r| **r == Role::Leader).count(), alive);
    }
}

#[test]
fn same_seed_gives_the_same_trace_bit_for_bit() {
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-six-robots.toml");
    let trace = |seed: Option<u64>| {
        let mut sc = load(&f).unwrap();
        if let Some(s) = seed {
            sc.config.seed = s;
        }
        let mut sim = Simulation::new(sc.config);
        let mut bits: Vec<u64> = Vec::new();
        while !sim.done() {
            sim.step();
            for s in sim.samples() {
                bits.extend([
                    s.pose.pos.x.to_bits(),
                    s.pose.pos.y.to_bits(),
                    s.pose.theta.to_bits(),
                    s.lyapunov.to_bits(),
                ]);
            }
        }
        bits
    };
    let a = trace(None);
    let b = trace(None);
    assert!(!a.is_empty());
    assert!(a == b, "two runs of one scenario differ");
}

#[test]
fn leader_is_the_robot_nearest_the_target() {
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-six-robots.toml");
    let sc = load(&f).unwrap();
    let sim = Simulation::new(sc.config.clone());
    let target = sc.config.squads[0].target.state().pose.pos;
    let nearest = sc.config.squads[0]
        .start
        .iter()
        .enumerate()
        .min_by(|a, b| {
            a.1.pos
                .distance(target)
                .total_cmp(&b.1.pos.distance(target))
        })
        .unwrap()
        .0;
    assert_eq!(sim.roles()[nearest], Role::Leader);
    assert_eq!(sim.squads()[0].leader.unwrap().index(), nearest);
}

#[test]
fn lyapunov_of_followers_falls_once_the_formation_holds() {
    // In the open-field scenario, the followers' V, averaged over windows,
    // must fall from its start toward zero as they settle into their slots.
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/form-up.toml");
    let sc = load(&f).unwrap();
    let mut sim = Simulation::new(sc.config);
    let mut first = None;
    let mut last = 0.0;
    while !sim.done() {
        sim.step();
        let v: f64 = sim
            .samples()
            .iter()
            .filter(|s| s.role == Role::Follower)
            .map(|s| s.lyapunov)
            .sum();
        first.get_or_insert(v);
        last = v;
    }
    let first = first.unwrap();
    assert!(
        last < 0.05 * first,
        "followers' total V went from {first} to {last}"
    );
}

const SWARM: &str = "seed = 9\n[sim]\nduration = 8.0\n[swarm]\nsquads = 40\nrobots = 10\nfield = [200.0, 200.0]\nobstacles = 150\n";

/// Every robot's state, bit for bit, over a whole run.
fn bits_of_run(text: &str) -> Vec<u64> {
    let sc = formica_scenario::parse(text, "swarm", "swarm").unwrap();
    let mut sim = Simulation::new(sc.config);
    let mut bits = Vec::new();
    while !sim.done() {
        sim.step();
        for s in sim.samples() {
            bits.extend([
                s.pose.pos.x.to_bits(),
                s.pose.pos.y.to_bits(),
                s.pose.theta.to_bits(),
                s.cmd.v.to_bits(),
                s.lyapunov.to_bits(),
            ]);
        }
    }
    bits
}

#[test]
fn the_trace_does_not_depend_on_the_thread_count() {
    let run_on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| bits_of_run(SWARM))
    };
    let one = run_on(1);
    assert!(one.len() > 100_000);
    assert!(one == run_on(2), "1 and 2 threads differ");
    assert!(one == run_on(3), "1 and 3 threads differ");
    // Stepped from inside the global pool (as the CLI and Python do) or
    // from outside it: the same.
    assert!(
        one == formica_core::on_pool(|| bits_of_run(SWARM)),
        "inside the pool differs"
    );
    assert!(one == bits_of_run(SWARM), "outside the pool differs");
}

#[test]
fn swarm_generator_places_many_squads_clear_of_each_other_and_of_obstacles() {
    let sc = formica_scenario::parse(SWARM, "swarm", "swarm").unwrap();
    assert_eq!(sc.config.squads.len(), 40);
    assert!(sc.config.obstacles.len() > 100);
    let world = formica_core::world::World::new(sc.config.obstacles.clone());
    let all: Vec<_> = sc
        .config
        .squads
        .iter()
        .flat_map(|s| s.start.iter().map(|p| p.pos))
        .collect();
    assert_eq!(all.len(), 400);
    for (i, p) in all.iter().enumerate() {
        assert!(
            world.clearance(*p) > sc.config.robot.radius,
            "robot {i} in an obstacle"
        );
        for q in &all[i + 1..] {
            assert!(
                p.distance(*q) > 2.0 * sc.config.robot.radius,
                "robots overlap at {p:?}"
            );
        }
    }
    let mut sim = Simulation::new(sc.config.clone());
    for _ in 0..100 {
        sim.step();
    }
    assert_eq!(sim.summary().collisions, 0);
    assert_eq!(
        sim.roles().iter().filter(|r| **r == Role::Leader).count(),
        40
    );
    // A field too small for its squads is refused, naming the key.
    let e = formica_scenario::parse(
        "[swarm]\nsquads = 1000\nrobots = 10\nfield = [50.0, 50.0]\n",
        "s.toml",
        "s",
    )
    .unwrap_err();
    assert!(e.to_string().contains("swarm.field"), "{e}");
}

#[test]
fn no_two_formation_switches_of_a_squad_come_within_the_hold_time() {
    use formica_core::config::MethodSpec;
    use formica_core::events::EventKind;
    // `hold_time` holds always (issue #15): over every included scenario
    // and a battery of drawn worlds of every family, each squad's
    // formation switches are at least the hold time apart.
    let mut cases: Vec<formica_scenario::Scenario> = scenario_files()
        .iter()
        .map(|f| load(f).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    let sweep: formica_scenario::family::SweepFile = toml::from_str(
        "methods = [\"paper\"]\nduration = 120.0\ninstances = 6\n[[families]]\nname = \"a\"\nkind = \"gaps\"\n[[families]]\nname = \"b\"\nkind = \"bend\"\n[[families]]\nname = \"c\"\nkind = \"funnel\"\n[[families]]\nname = \"d\"\nkind = \"schedule_gap\"\n[[families]]\nname = \"e\"\nkind = \"oblique_gap\"\n[[families]]\nname = \"f\"\nkind = \"field\"\n",
    )
    .unwrap();
    for def in &sweep.families {
        for index in 0..6 {
            let inst = formica_scenario::family::instance(def, index, sweep.duration);
            let text = formica_scenario::family::with_method_and_seed(&inst.toml, "paper", 1);
            cases.push(formica_scenario::parse(&text, "drawn.toml", "drawn").unwrap());
        }
    }
    let mut switches = 0;
    for sc in cases {
        let MethodSpec::Paper(p) = &sc.config.method else {
            continue;
        };
        let hold = p.crossing.hold_s;
        let mut sim = Simulation::new(sc.config.clone());
        let mut last: std::collections::HashMap<u32, f64> = Default::default();
        while !sim.done() {
            sim.step();
            for e in sim.drain_events() {
                if e.kind != EventKind::FormationSwitched {
                    continue;
                }
                switches += 1;
                if let Some(t0) = last.insert(e.squad.0, e.t) {
                    assert!(
                        e.t - t0 >= hold - 1e-9,
                        "{}: squad {} switched at {t0} and again at {} (hold {hold} s)",
                        sc.name,
                        e.squad.0,
                        e.t
                    );
                }
            }
        }
    }
    assert!(switches > 40, "too few switches to judge: {switches}");
}

/// Every bit of a step's samples, for comparing runs exactly.
fn sample_bits(sim: &Simulation) -> Vec<u64> {
    sim.samples()
        .iter()
        .flat_map(|s| {
            [
                s.pose.pos.x.to_bits(),
                s.pose.pos.y.to_bits(),
                s.pose.theta.to_bits(),
                s.cmd.v.to_bits(),
                s.cmd.omega.to_bits(),
            ]
        })
        .collect()
}

#[test]
fn a_copy_of_a_simulation_goes_on_as_the_original_does_bit_for_bit() {
    // Every scenario, and the paper's with a filter per robot and with a
    // map of its own scans (their state is the copy's too): copied 10 s in,
    // the copy and the original stepped in turn to the end, equal to the
    // bit at every step (a copy that shared anything it writes with the
    // original, or missed any of its state, would drift from it).
    let mut worlds: Vec<Scenario> = scenario_files()
        .iter()
        .map(|f| load(f).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    let paper = |from: &str, to: &str| {
        let f =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-six-robots.toml");
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.contains(from), "{from}");
        formica_scenario::parse(&text.replace(from, to), "paper.toml", "paper").unwrap()
    };
    let filter = "[localization]\nkind = \"ekf\"\nfix_interval = 1.0\n\n[expect]";
    worlds.push(paper("[expect]", filter));
    worlds.push(paper("map = \"none\"", "map = \"sensed\""));
    for sc in worlds {
        let mut sim = Simulation::new(sc.config.clone());
        while sim.time() < 10.0 && !sim.done() {
            sim.step();
        }
        let mut copy = sim.clone();
        let mut steps = 0;
        while !sim.done() {
            sim.step();
            copy.step();
            assert_eq!(
                sample_bits(&copy),
                sample_bits(&sim),
                "{} at step {}",
                sc.name,
                sim.steps()
            );
            steps += 1;
        }
        assert!(copy.done() && steps > 0, "{}", sc.name);
        assert_eq!(copy.summary(), sim.summary(), "{}", sc.name);
        assert_eq!(copy.drain_events(), sim.drain_events(), "{}", sc.name);
    }
}
