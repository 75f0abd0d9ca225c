//! A bounded fuzz run, in the test suite: seeded mutations of every
//! included scenario file go through the parser, the validator and a short
//! run (`formica_scenario::exercise`), and none may panic. `fuzz/` drives
//! the same target with cargo-fuzz for longer runs.

use std::panic;
use std::path::PathBuf;

use formica_core::rng::Rng;

const WEIRD: [&str; 12] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e300",
    "-1e-300",
    "999999999",
    "\"x\"",
    "[]",
    "{}",
    "true",
];

fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for _ in 0..1 + (rng.unit() * 3.0) as usize {
        if lines.is_empty() {
            break;
        }
        let i = (rng.unit() * lines.len() as f64) as usize;
        match (rng.unit() * 6.0) as usize {
            0 => {
                lines.remove(i);
            }
            1 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            2 => {
                // A number (or a value) replaced by something odd.
                if let Some(eq) = lines[i].find('=') {
                    let w = WEIRD[(rng.unit() * WEIRD.len() as f64) as usize];
                    lines[i] = format!("{}= {w}", &lines[i][..eq]);
                }
            }
            3 => {
                let j = (rng.unit() * lines.len() as f64) as usize;
                lines.swap(i, j);
            }
            4 => {
                // Bytes cut out of a line.
                let l = &lines[i];
                let cut = (rng.unit() * l.len() as f64) as usize;
                let mut t = l.clone();
                t.truncate(cut);
                lines[i] = t;
            }
            _ => {
                // Digits scaled.
                lines[i] = lines[i].replace('1', "100").replace('0', "-0");
            }
        }
    }
    lines.join("\n")
}

#[test]
fn mutated_scenarios_never_panic() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut seeds: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap())
        .collect();
    seeds.sort();
    let mut rng = Rng::new(2026);
    let budget = 1500;
    let mut valid = 0;
    for case in 0..budget {
        let text = mutate(&seeds[case % seeds.len()], &mut rng);
        let ok = formica_scenario::parse(&text, "f", "f").is_ok();
        valid += usize::from(ok);
        let r = panic::catch_unwind(|| formica_scenario::exercise(&text));
        assert!(r.is_ok(), "case {case} panicked on:\n{text}");
    }
    // The mutations must reach past the parser often enough to mean something.
    assert!(
        valid > budget / 20,
        "only {valid} of {budget} mutants were valid scenarios"
    );
}

#[test]
fn mutated_sweeps_make_only_valid_scenarios() {
    // The sweep target (`family::exercise`): a sweep file that passes its
    // checks must make scenarios that pass theirs.
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../sweeps");
    let mut seeds: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    seeds.sort();
    let mut rng = Rng::new(2027);
    let budget = 400;
    let mut checked = 0;
    for case in 0..budget {
        let text = mutate(&seeds[case % seeds.len()], &mut rng);
        let sweep = toml::from_str::<formica_scenario::family::SweepFile>(&text);
        checked += usize::from(sweep.is_ok_and(|s| formica_scenario::family::check(&s).is_ok()));
        let r = panic::catch_unwind(|| formica_scenario::family::exercise(&text));
        assert!(r.is_ok(), "case {case} panicked on:\n{text}");
    }
    assert!(
        checked > budget / 20,
        "only {checked} of {budget} mutants passed the checks"
    );
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Rng::new(7);
    for _ in 0..500 {
        let n = (rng.unit() * 200.0) as usize;
        let bytes: Vec<u8> = (0..n).map(|_| (rng.next_u64() & 0x7f) as u8).collect();
        let text = String::from_utf8_lossy(&bytes).into_owned();
        assert!(
            panic::catch_unwind(|| formica_scenario::exercise(&text)).is_ok(),
            "panicked on {text:?}"
        );
    }
}

#[test]
fn fuzz_crash_enormous_radius_is_refused() {
    // The input cargo-fuzz found (see core's huge_obstacle_grid test).
    let text = "[[obstacles]]\nkind = \"circle\"\ncenter = [6.0, 1.2]\nradius = 1999999999999999999999999999999999999999999999999999999999999.0\n[[squads]]\nrobots = 5\nspawn = { kind = \"random\", min = [-2.0, 21.5], max = [1.0, 1.5] }\ntarget = { path = \"line\", from = [2.0, 0.0], to = [14.0, 0.0] }\n";
    let e = formica_scenario::parse(text, "f.toml", "f")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("obstacles[0].radius") && e.contains("at most 10^6 m"),
        "{e}"
    );
    formica_scenario::exercise(text);
}
