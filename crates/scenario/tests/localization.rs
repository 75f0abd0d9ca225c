//! Localization in whole runs (issue #18): odometry alone drifts over
//! the paper's run, the filter does not and stays consistent, and bad
//! keys are refused.

use formica_core::metrics::{LocalizationSummary, Summary};
use formica_core::simulation::Simulation;

/// The paper's six-robot scenario with `[localization]` `extra` added.
fn paper_with(extra: &str) -> String {
    formica_scenario::PAPER_SIX_ROBOTS.replacen(
        "[navigation]",
        &format!("[localization]\n{extra}\n\n[navigation]"),
        1,
    )
}

fn run(text: &str, threads: usize) -> Summary {
    let sc = formica_scenario::parse(text, "t.toml", "t").unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = Simulation::new(sc.config);
        sim.set_rows(false);
        while !sim.done() {
            sim.step();
        }
        sim.summary()
    })
}

fn loc(s: &Summary) -> LocalizationSummary {
    s.localization.expect("a localization summary")
}

#[test]
fn the_truth_has_no_localization_summary() {
    assert!(run(formica_scenario::PAPER_SIX_ROBOTS, 1)
        .localization
        .is_none());
}

#[test]
fn odometry_alone_drifts_and_the_filter_with_fixes_does_not() {
    let odo = run(&paper_with("kind = \"odometry\""), 2);
    let ekf_text = paper_with("kind = \"ekf\"\nfix_interval = 1.0\nfix_sigma = 0.3");
    let ekf = run(&ekf_text, 2);
    let (o, e) = (loc(&odo), loc(&ekf));
    // The default wheels (radii 0.5 % apart, a track 1 % off) over the
    // paper's run: metres off.
    assert!(o.rms_position_error_m > 0.5, "odometry {o:?}");
    assert!(o.max_position_error_m > 2.0, "odometry {o:?}");
    // Metres off in what they believe, and still no contact: the safety
    // layer works on what a robot senses (relative, put where it believes
    // itself: a rigid move of the scene), so its margin holds in the
    // world whatever the estimate's error; it needs no growing with it.
    assert_eq!(odo.collisions, 0, "odometry {odo:?}");
    assert!(odo.min_obstacle_clearance >= 0.0, "odometry {odo:?}");
    // The filter: a fix of 0.3 m once a second, the leader's range and
    // bearing for the followers.
    assert!(e.rms_position_error_m < 0.3, "ekf {e:?}");
    assert!(e.rms_position_error_m * 4.0 < o.rms_position_error_m);
    assert!(e.within_3_sigma >= 0.95, "ekf {e:?}");
    // Consistent: the mean NEES of a 3-state filter near 3 (a filter
    // that claimed too much would be far above; one that claims too
    // little, the covariance intersection's risk, far below).
    assert!((1.0..6.0).contains(&e.mean_nees), "ekf {e:?}");
    assert!(ekf.caught && ekf.collisions == 0, "{ekf:?}");
    // Whatever the thread count, the same run.
    assert_eq!(format!("{:?}", run(&ekf_text, 1)), format!("{ekf:?}"));
}

#[test]
fn beacons_alone_hold_the_estimate() {
    let beacons: String = (0..8)
        .map(|k| {
            format!(
                "[[beacons]]\nat = [{}.0, {}.0]\n",
                2 * k - 4,
                if k % 2 == 0 { 3 } else { -3 }
            )
        })
        .collect();
    let text = format!("{}\n{beacons}", paper_with("kind = \"ekf\""));
    let s = run(&text, 2);
    let l = loc(&s);
    assert!(l.rms_position_error_m < 0.3, "{l:?}");
    assert!(l.within_3_sigma >= 0.95, "{l:?}");
    assert!(s.caught && s.collisions == 0, "{s:?}");
}

#[test]
fn bad_localization_keys_are_refused_with_the_key() {
    for (extra, key) in [
        ("kind = \"gps\"", "localization.kind"),
        ("kind = \"ekf\"\ntrack = 0.0", "localization.track"),
        (
            "kind = \"ekf\"\nwheel_radius_error = 2.0",
            "localization.wheel_radius_error",
        ),
        ("kind = \"ekf\"\nfix_sigma = -1.0", "localization.fix_sigma"),
        ("kind = \"odometry\"\nwheels = 2", "wheels"),
    ] {
        let e = formica_scenario::parse(&paper_with(extra), "t.toml", "t").unwrap_err();
        assert!(e.to_string().contains(key), "{extra}: {e}");
    }
    let both =
        paper_with("kind = \"ekf\"").replacen("[sim]", "[noise]\npose_sigma = 0.1\n\n[sim]", 1);
    let e = formica_scenario::parse(&both, "t.toml", "t").unwrap_err();
    assert!(e.to_string().contains("noise.pose_sigma"), "{e}");
    let nan = format!(
        "{}\n[[beacons]]\nat = [nan, 0.0]\n",
        paper_with("kind = \"ekf\"")
    );
    let e = formica_scenario::parse(&nan, "t.toml", "t").unwrap_err();
    assert!(e.to_string().contains("beacons[0]"), "{e}");
}

#[test]
fn a_beacon_out_of_sight_is_not_measured() {
    // A beacon at the centre of one of the paper's discs is behind that
    // disc's surface from everywhere: the run is the run with no beacon,
    // to the bit (not one measurement of it, not one random draw). The
    // same beacon 1 m above the disc, in sight, changes the estimates.
    let ekf = paper_with("kind = \"ekf\"");
    let none = run(&ekf, 2);
    let hidden = run(&format!("{ekf}\n[[beacons]]\nat = [6.0, 1.25]\n"), 2);
    assert_eq!(format!("{hidden:?}"), format!("{none:?}"));
    let seen = run(&format!("{ekf}\n[[beacons]]\nat = [6.0, 3.5]\n"), 2);
    assert_ne!(
        loc(&seen).rms_position_error_m,
        loc(&none).rms_position_error_m
    );
}

#[test]
fn the_margin_grows_with_the_estimates_spread() {
    // `[safety] belief_sigmas = 3`: a robot keeps the margin plus three
    // standard deviations of its position estimate (at most what its
    // proximity sensor reaches) from every obstacle surface. The filter's
    // guarantee, step by step: a robot ends each step at least that far
    // off, or no closer than it began. With no fix the filter's spread
    // grows to decimetres over the paper's run.
    let text = paper_with("kind = \"ekf\"").replacen(
        "[navigation]",
        "[safety]\nbelief_sigmas = 3.0\n\n[navigation]",
        1,
    );
    let sc = formica_scenario::parse(&text, "t.toml", "t").unwrap();
    let safety = sc.config.safety_params();
    let r = sc.config.robot.radius;
    let mut sim = Simulation::new(sc.config);
    sim.set_rows(false);
    let clear = |sim: &Simulation, p: formica_core::robot::Pose| sim.world().clearance(p.pos) - r;
    let (mut widest, mut steps) = (0.0_f64, 0);
    while !sim.done() && steps < 4000 {
        let before = sim.poses();
        // The robots' filters start at their first step.
        let grown: Vec<f64> = (0..before.len())
            .map(|i| {
                sim.localizers()
                    .get(i)
                    .map_or(0.0, |l| l.estimate.worst_sd())
            })
            .map(|sd| safety.believed(sd).margin_m)
            .collect();
        let roles = sim.roles();
        sim.step();
        steps += 1;
        for (i, after) in sim.poses().into_iter().enumerate() {
            if roles[i] == formica_core::simulation::Role::Lost {
                continue;
            }
            let (was, now) = (clear(&sim, before[i]), clear(&sim, after));
            widest = widest.max(grown[i] - safety.margin_m);
            assert!(
                now >= grown[i].min(was) - 1e-9,
                "robot {i} at step {steps}: {now:.4} m clear, was {was:.4}, keeps {:.4}",
                grown[i]
            );
        }
    }
    // The spread did grow the margin (by a decimetre or more), and the
    // robots kept it.
    assert!(widest > 0.1, "the margin grew by at most {widest} m");
    let s = sim.summary();
    assert!(s.min_obstacle_clearance > safety.margin_m + 0.05, "{s:?}");
    assert_eq!(s.collisions, 0, "{s:?}");
}

#[test]
fn belief_sigmas_without_an_estimate_is_refused() {
    let text = formica_scenario::PAPER_SIX_ROBOTS.replacen(
        "[navigation]",
        "[safety]\nbelief_sigmas = 3.0\n\n[navigation]",
        1,
    );
    let err = formica_scenario::parse(&text, "t.toml", "t").unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("safety.belief_sigmas"), "{msg}");
    assert!(msg.contains("[localization]"), "{msg}");
}
