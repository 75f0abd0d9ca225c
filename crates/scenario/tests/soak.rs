//! A long soak: three robots escort a target round a circle for 10⁶ steps
//! (about 14 simulated hours). No state turns non-finite, the formation
//! does not drift, and memory stays flat.

use formica_core::simulation::Simulation;

fn rss() -> usize {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<usize>().ok())
        .map_or(0, |p| p * 4096)
}

#[test]
fn a_million_steps_without_nan_drift_or_growth() {
    let text = "seed = 2\n[sim]\nduration = 50001.0\nstop_on_catch = false\n[[squads]]\nrobots = 3\nspawn = { kind = \"poses\", poses = [[-6.0, 0.0, 0.0], [-7.0, 0.5, 0.0], [-7.0, -0.5, 0.0]] }\ntarget = { path = \"circle\", center = [0.0, 0.0], radius = 5.0, speed = 0.3 }\n";
    let sc = formica_scenario::parse(text, "soak", "soak").unwrap();
    let mut sim = Simulation::new(sc.config);
    let mut mem_at_100k = 0;
    let mut worst_late = 0.0f64;
    for k in 1..=1_000_000u64 {
        sim.step();
        if k % 10_000 == 0 {
            assert!(
                sim.poses().iter().all(|p| p.is_finite()),
                "non-finite at step {k}"
            );
            let _ = sim.drain_events();
        }
        if k > 20_000 && k % 1000 == 0 {
            worst_late = worst_late.max(sim.squads()[0].max_slot_error);
        }
        if k == 100_000 {
            mem_at_100k = rss();
        }
    }
    assert!(
        worst_late < 0.3,
        "the formation drifted: slot error up to {worst_late} m late in the run"
    );
    let grown = rss().saturating_sub(mem_at_100k);
    assert!(
        grown < 8 << 20,
        "memory grew by {} KiB from step 10^5 to 10^6",
        grown >> 10
    );
    assert_eq!(sim.steps(), 1_000_000);
}
