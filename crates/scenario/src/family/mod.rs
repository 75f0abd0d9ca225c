//! Scenario families for experiments: a sweep file names methods, seeds
//! and families; a family is a kind of world with ranges or lists for its
//! parameters, and each drawn instance is reproducible from (family,
//! index): the same file always gives the same worlds.
//!
//! Kinds:
//! - `gap`: two discs with a gap between them on the target's way (from
//!   generous to narrower than a robot);
//! - `field`: a random field of discs between the robots and the target;
//! - `corridor`: a passage between two rectangular blocks;
//! - `open`: no obstacles.
//!
//! Every instance is written as scenario TOML and validated like any
//! scenario file.

mod worlds;

use std::collections::BTreeMap;

use formica_core::rng::Rng;
use serde::Deserialize;

/// A parameter as written: a number, `{ range = [lo, hi] }` (drawn
/// uniformly), or a list (one entry drawn).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Param {
    Number(f64),
    Range { range: [f64; 2] },
    Choice(Vec<toml::Value>),
    Text(String),
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    pub name: Option<String>,
    pub methods: Vec<String>,
    #[serde(default = "default_seeds")]
    pub seeds: Vec<u64>,
    /// Instances per family unless the family says otherwise.
    #[serde(default = "default_instances")]
    pub instances: u32,
    /// Simulated time limit of every run, s.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// The leaders' map in every run (`[navigation] map`): `"known"` (the
    /// default), `"sensed"` or `"none"` (the paper's reactive leader).
    #[serde(default)]
    pub map: Option<String>,
    /// How long after the catch every run goes on for its formation to
    /// settle, s (`[sim] after_catch`, 60 unless set).
    #[serde(default)]
    pub after_catch: Option<f64>,
    /// Every run's `[localization]`, as an inline table (`{ kind =
    /// "ekf", fix_interval = 1.0 }`): its keys as the scenario file's.
    #[serde(default)]
    pub localization: Option<toml::Table>,
    /// Every run's `[safety]`, as an inline table (`{ belief_sigmas = 3
    /// }`): its keys as the scenario file's.
    #[serde(default)]
    pub safety: Option<toml::Table>,
    /// Landmarks at known places in every run (`[[beacons]]`), as
    /// `[[x, y], …]` in the families' frame (they start near the origin
    /// and head along +x).
    #[serde(default)]
    pub beacons: Vec<[f64; 2]>,
    pub families: Vec<FamilyDef>,
}

fn default_seeds() -> Vec<u64> {
    vec![1]
}
fn default_instances() -> u32 {
    10
}
fn default_duration() -> f64 {
    150.0
}

/// One family; keys other than `name`, `kind` and `instances` are its
/// parameters (checked by [`check`]).
#[derive(Clone, Debug, Deserialize)]
pub struct FamilyDef {
    pub name: String,
    pub kind: String,
    pub instances: Option<u32>,
    /// This family's map, over the sweep's (`map`): for a class of world
    /// only a map gets through (`dead_end`).
    #[serde(default)]
    pub map: Option<String>,
    #[serde(flatten)]
    pub params: BTreeMap<String, Param>,
}

/// One drawn world: its family, index, the parameters drawn, and the
/// scenario text (method and seed are set per run).
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    pub family: String,
    pub index: u32,
    pub params: Vec<(String, String)>,
    pub toml: String,
}

fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Draws parameter values.
struct Draw<'a> {
    rng: Rng,
    def: &'a FamilyDef,
    drawn: Vec<(String, String)>,
}

impl Draw<'_> {
    fn param(&self, key: &str) -> Param {
        if let Some(p) = self.def.params.get(key) {
            return p.clone();
        }
        let text = worlds::known(&self.def.kind)
            .and_then(|k| k.iter().find(|(n, _)| *n == key))
            .map(|(_, v)| *v)
            .unwrap_or("0");
        let doc: toml::Table = format!("v = {text}").parse().expect("built-in default");
        Param::deserialize(doc["v"].clone()).expect("built-in default")
    }

    fn num(&mut self, key: &str) -> f64 {
        let v = match self.param(key) {
            Param::Number(x) => x,
            Param::Range { range } => self.rng.uniform(range[0], range[1]),
            Param::Choice(list) => {
                let i = (self.rng.unit() * list.len() as f64) as usize;
                list[i.min(list.len() - 1)]
                    .as_float()
                    .or(list[i.min(list.len() - 1)].as_integer().map(|n| n as f64))
                    .unwrap_or(0.0)
            }
            Param::Text(_) => 0.0,
        };
        self.drawn.push((key.to_string(), format!("{v:.4}")));
        v
    }

    fn text(&mut self, key: &str) -> String {
        let v = match self.param(key) {
            Param::Text(s) => s,
            Param::Choice(list) => {
                let i = ((self.rng.unit() * list.len() as f64) as usize).min(list.len() - 1);
                list[i]
                    .as_str()
                    .map(String::from)
                    .unwrap_or_else(|| list[i].to_string())
            }
            other => format!("{other:?}"),
        };
        self.drawn.push((key.to_string(), v.clone()));
        v
    }
}

/// Checks a sweep file's families; the message names the key.
pub fn check(sweep: &SweepFile) -> Result<(), String> {
    if sweep.methods.is_empty() {
        return Err(
            "methods: expected at least one of \"paper\", \"potential_field\", \"behavioural\""
                .into(),
        );
    }
    for m in &sweep.methods {
        if !["paper", "potential_field", "behavioural"].contains(&m.as_str()) {
            return Err(format!(
                "methods: {m:?}: expected \"paper\", \"potential_field\" or \"behavioural\""
            ));
        }
    }
    let maps = (sweep.map.iter().map(|m| ("map".to_string(), m))).chain(
        sweep
            .families
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.map.as_ref().map(|m| (format!("families[{i}].map"), m))),
    );
    for (key, m) in maps {
        if !["none", "known", "sensed"].contains(&m.as_str()) {
            return Err(format!(
                "{key} = {m:?}: expected \"none\", \"known\" or \"sensed\""
            ));
        }
    }
    if let Some(a) = sweep.after_catch {
        if !(a.is_finite() && a >= 0.0) {
            return Err(format!("after_catch = {a}: expected a finite number >= 0"));
        }
    }
    if sweep.seeds.is_empty() {
        return Err("seeds: expected at least one seed".into());
    }
    for (i, f) in sweep.families.iter().enumerate() {
        let Some(k) = worlds::known(&f.kind) else {
            return Err(format!(
                "families[{i}].kind = {:?}: expected one of {}",
                f.kind,
                worlds::KINDS.join(", ")
            ));
        };
        for key in f.params.keys() {
            if !k.iter().any(|(n, _)| n == key) {
                let names: Vec<&str> = k.iter().map(|(n, _)| *n).collect();
                return Err(format!(
                    "families[{i}].{key}: not a parameter of kind {:?} (it has {})",
                    f.kind,
                    names.join(", ")
                ));
            }
        }
    }
    if sweep.families.is_empty() {
        return Err("families: expected at least one [[families]] table".into());
    }
    check_sizes(sweep)?;
    // Each family's first world, as a scenario: what the parameters drew
    // is checked as any scenario is (robots = [0], an inverted range ...)
    // before a single run starts.
    for (i, f) in sweep.families.iter().enumerate() {
        if !f
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
            || f.name.is_empty()
        {
            return Err(format!(
                "families[{i}].name = {:?}: expected letters, digits, '_', '-' or '.' (it names files and rows)",
                f.name
            ));
        }
        for (key, p) in &f.params {
            if let Param::Range { range: [lo, hi] } = p {
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(format!(
                        "families[{i}].{key} = {{ range = [{lo}, {hi}] }}: expected [least, largest], finite"
                    ));
                }
            }
            // Widths, lengths, radii, counts and speeds are not negative;
            // only offsets and angles are signed.
            let signed = ["offset", "angle_deg", "rotation_deg"].contains(&key.as_str());
            let numbers: Vec<f64> = match p {
                Param::Number(x) => vec![*x],
                Param::Range { range } => range.to_vec(),
                Param::Choice(list) => list
                    .iter()
                    .filter_map(|v| v.as_float().or(v.as_integer().map(|n| n as f64)))
                    .collect(),
                Param::Text(_) => Vec::new(),
            };
            let most = crate::limits::SQUAD_ROBOTS as f64;
            if let Some(x) = numbers
                .iter()
                .find(|x| key == "robots" && !(1.0..=most).contains(*x))
            {
                return Err(format!(
                    "families[{i}].robots: {x}: expected 1 to {most} robots"
                ));
            }
            if let Some(x) = numbers
                .iter()
                .find(|x| !x.is_finite() || (!signed && **x < 0.0))
            {
                return Err(format!(
                    "families[{i}].{key}: {x}: expected a finite number{}",
                    if signed { "" } else { " >= 0" }
                ));
            }
        }
        for index in 0..f.instances.unwrap_or(sweep.instances).min(3) {
            let mut inst = instance(f, index, sweep.duration);
            localize(&mut inst.toml, sweep);
            if let Err(e) = crate::parse(&inst.toml, &format!("families[{i}]"), "check") {
                return Err(format!("families[{i}] ({}), world {index}: {e}", f.name));
            }
        }
    }
    Ok(())
}

/// The sweep's sizes within `crate::limits`, and its duration a number.
fn check_sizes(sweep: &SweepFile) -> Result<(), String> {
    use crate::limits::{FAMILY_INSTANCES, SWEEP_RUNS};
    let d = sweep.duration;
    if !(d.is_finite() && d > 0.0) {
        return Err(format!("duration = {d}: expected a finite number > 0"));
    }
    let mut runs = 0u64;
    for (i, f) in sweep.families.iter().enumerate() {
        let n = f.instances.unwrap_or(sweep.instances);
        if n > FAMILY_INSTANCES {
            return Err(format!(
                "families[{i}].instances = {n}: expected at most {FAMILY_INSTANCES}"
            ));
        }
        runs += u64::from(n);
    }
    let runs = runs * sweep.seeds.len() as u64 * sweep.methods.len() as u64;
    if runs > SWEEP_RUNS {
        return Err(format!(
            "{runs} runs (instances x seeds x methods): expected at most {SWEEP_RUNS}"
        ));
    }
    Ok(())
}

/// The `index`-th instance of family `def`.
pub fn instance(def: &FamilyDef, index: u32, duration: f64) -> Instance {
    let mut d = Draw {
        rng: Rng::stream(fnv(&def.name), index as u64),
        def,
        drawn: Vec::new(),
    };
    let robots = d.num("robots").round().max(1.0) as u32;
    let has_path = worlds::known(&def.kind).is_some_and(|k| k.iter().any(|(n, _)| *n == "path"));
    let path = if has_path {
        d.text("path")
    } else {
        "line".into()
    };
    let world = worlds::world(&def.kind.clone(), &mut d, &path);
    let obs = world.obstacles;
    let spread = 2.0 + 0.25 * robots as f64;
    let target = match world.target {
        Some(t) => t,
        None => worlds::target_line(&path, &mut d.rng),
    };
    let target = match world.squad.is_empty() {
        true => target,
        false => target + "\n" + world.squad.trim_end(),
    };
    let toml = format!(
        "name = \"{}-{index}\"\nseed = 1\n[sim]\nduration = {duration}\nstop_on_stall = true\n[method]\nkind = \"paper\"\ncruise_speed = 0.5\n{obs}[[squads]]\nrobots = {robots}\nspawn = {{ kind = \"random\", min = [{:.3}, {:.3}], max = [-1.0, {:.3}] }}\n{target}\n",
        def.name,
        -2.0 - spread,
        -spread / 2.0,
        spread / 2.0,
    );
    Instance {
        family: def.name.clone(),
        index,
        params: d.drawn,
        toml,
    }
}

/// Every instance of every family of `sweep`, in order.
pub fn instances(sweep: &SweepFile) -> Vec<Instance> {
    sweep
        .families
        .iter()
        .flat_map(|f| {
            (0..f.instances.unwrap_or(sweep.instances)).map(move |i| {
                let mut inst = instance(f, i, sweep.duration);
                if let Some(a) = sweep.after_catch {
                    let with = format!("stop_on_stall = true\nafter_catch = {a}\n");
                    inst.toml = inst.toml.replacen("stop_on_stall = true\n", &with, 1);
                }
                if let Some(map) = f.map.as_ref().or(sweep.map.as_ref()) {
                    inst.toml += &format!("[navigation]\nmap = \"{map}\"\n");
                }
                localize(&mut inst.toml, sweep);
                inst
            })
        })
        .collect()
}

/// A run's `[safety]`, `[localization]` and `[[beacons]]` from the
/// sweep's.
fn localize(toml: &mut String, sweep: &SweepFile) {
    if let Some(s) = &sweep.safety {
        *toml += &format!("[safety]\n{s}");
    }
    if let Some(l) = &sweep.localization {
        *toml += &format!("[localization]\n{l}");
    }
    for [x, y] in &sweep.beacons {
        *toml += &format!("\n[[beacons]]\nat = [{x:?}, {y:?}]\n");
    }
}

/// The sweep fuzz target: read `text` as a sweep file and, if it is one
/// that `check` accepts, draw its instances and validate the scenario of
/// each of the first few with each method. A sweep that passes `check`
/// must make valid scenarios: a refused one panics, for the fuzzer to
/// find (`fuzz/`, and seeded mutations in the test suite).
pub fn exercise(text: &str) {
    let Ok(sweep) = toml::from_str::<SweepFile>(text) else {
        return;
    };
    if check(&sweep).is_err() {
        return;
    }
    for inst in instances(&sweep).iter().take(3) {
        for method in &sweep.methods {
            for &seed in sweep.seeds.iter().take(2) {
                let text = with_method_and_seed(&inst.toml, method, seed);
                let name = format!("{}-{}", inst.family, inst.index);
                if let Err(e) = crate::parse(&text, &name, &name) {
                    panic!("a checked sweep made an invalid scenario: {e}\n{text}");
                }
            }
        }
    }
}

/// The instance's scenario text with `method` and `seed` set.
pub fn with_method_and_seed(toml_text: &str, method: &str, seed: u64) -> String {
    toml_text
        .replacen(
            "kind = \"paper\"\ncruise_speed",
            &format!("kind = \"{method}\"\ncruise_speed"),
            1,
        )
        .replacen("seed = 1\n", &format!("seed = {seed}\n"), 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> SweepFile {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn instances_are_reproducible_and_valid() {
        let s = sweep(
            "methods = [\"paper\"]\ninstances = 4\n[[families]]\nname = \"g\"\nkind = \"gap\"\n[[families]]\nname = \"f\"\nkind = \"field\"\n[[families]]\nname = \"c\"\nkind = \"corridor\"\n[[families]]\nname = \"o\"\nkind = \"open\"\n",
        );
        check(&s).unwrap();
        let a = instances(&s);
        assert_eq!(a, instances(&s));
        assert_eq!(a.len(), 16);
        assert_ne!(a[0].toml, a[1].toml, "instances of a family differ");
        for i in &a {
            for m in ["paper", "potential_field", "behavioural"] {
                let text = with_method_and_seed(&i.toml, m, 3);
                let sc =
                    crate::parse(&text, "instance", "i").unwrap_or_else(|e| panic!("{e}\n{text}"));
                assert_eq!(sc.config.seed, 3);
            }
        }
    }

    #[test]
    fn every_kind_draws_worlds_that_validate() {
        for kind in worlds::KINDS {
            let s = sweep(&format!(
                "methods = [\"paper\"]\ninstances = 6\n[[families]]\nname = \"{kind}\"\nkind = \"{kind}\"\n"
            ));
            check(&s).unwrap();
            for i in instances(&s) {
                let sc = crate::parse(&i.toml, "instance", "i")
                    .unwrap_or_else(|e| panic!("{kind}: {e}\n{}", i.toml));
                assert_eq!(sc.config.squads.len(), 1, "{kind}");
                // A kind without a path parameter draws none.
                let has = worlds::known(kind)
                    .unwrap()
                    .iter()
                    .any(|(n, _)| *n == "path");
                assert_eq!(i.params.iter().any(|(k, _)| k == "path"), has, "{kind}");
            }
        }
    }

    #[test]
    fn the_gaps_of_the_new_kinds_are_as_wide_as_drawn() {
        // The surface-to-surface distance of the first two discs is the
        // drawn gap width, whatever the angle of the gap.
        for kind in ["gaps", "gap_disc", "schedule_gap", "oblique_gap"] {
            let s = sweep(&format!(
                "methods = [\"paper\"]\ninstances = 5\n[[families]]\nname = \"k\"\nkind = \"{kind}\"\n"
            ));
            for i in instances(&s) {
                let w: f64 = i
                    .params
                    .iter()
                    .find(|p| p.0 == "gap_width")
                    .unwrap()
                    .1
                    .parse()
                    .unwrap();
                let sc = crate::parse(&i.toml, "instance", "i").unwrap();
                let discs: Vec<(formica_core::geometry::Vec2, f64)> = (sc.config.obstacles.iter())
                    .filter_map(|o| match o {
                        formica_core::world::Obstacle::Circle { center, radius } => {
                            Some((*center, *radius))
                        }
                        _ => None,
                    })
                    .collect();
                let gap = discs[0].0.distance(discs[1].0) - discs[0].1 - discs[1].1;
                assert!((gap - w).abs() < 1e-3, "{kind}: gap {gap} drawn {w}");
            }
        }
    }

    #[test]
    fn gap_width_is_drawn_in_its_range() {
        let s = sweep("methods = [\"paper\"]\ninstances = 30\n[[families]]\nname = \"g\"\nkind = \"gap\"\ngap_width = { range = [0.6, 0.7] }\n");
        for i in instances(&s) {
            let w: f64 = i
                .params
                .iter()
                .find(|p| p.0 == "gap_width")
                .unwrap()
                .1
                .parse()
                .unwrap();
            assert!((0.6..=0.7).contains(&w));
        }
    }

    #[test]
    fn unknown_parameters_and_kinds_are_refused() {
        let s = sweep(
            "methods = [\"paper\"]\n[[families]]\nname = \"g\"\nkind = \"gap\"\nwidth = 1.0\n",
        );
        assert!(check(&s).unwrap_err().contains("families[0].width"));
        let s = sweep("methods = [\"paper\"]\n[[families]]\nname = \"g\"\nkind = \"maze\"\n");
        assert!(check(&s).unwrap_err().contains("maze"));
        let s = sweep("methods = [\"magic\"]\n[[families]]\nname = \"g\"\nkind = \"gap\"\n");
        assert!(check(&s).unwrap_err().contains("magic"));
    }

    #[test]
    fn a_familys_map_is_taken_over_the_sweeps_and_a_bad_one_is_named() {
        let text = "methods = [\"paper\"]\ninstances = 1\nmap = \"sensed\"\n[[families]]\nname = \"d\"\nkind = \"dead_end\"\nmap = \"known\"\n[[families]]\nname = \"g\"\nkind = \"gap\"\n";
        let s = sweep(text);
        check(&s).unwrap();
        let maps: Vec<_> = instances(&s)
            .iter()
            .map(|i| {
                crate::parse(&i.toml, "i", "i")
                    .unwrap()
                    .config
                    .navigation
                    .map
            })
            .collect();
        use formica_core::config::MapKind;
        assert_eq!(maps, [MapKind::Known, MapKind::Sensed]);
        let s = sweep(&text.replace("map = \"known\"", "map = \"drawn\""));
        let e = check(&s).unwrap_err();
        assert!(e.contains("families[0].map") && e.contains("drawn"), "{e}");
    }

    #[test]
    fn sizes_ranges_names_and_drawn_worlds_are_checked_before_a_run() {
        let base = "methods = [\"paper\"]\n[[families]]\nname = \"g\"\nkind = \"gap\"\n";
        for (extra, needle) in [
            ("instances = 1000000000\n", "at most 100000"),
            ("robots = [0]\n", "robots"),
            (
                "gap_width = { range = [2.0, 1.0] }\n",
                "families[0].gap_width",
            ),
            ("gap_width = { range = [-3.0, -1.0] }\n", "families[0]"),
        ] {
            let e = check(&sweep(&format!("{base}{extra}"))).expect_err(extra);
            assert!(e.contains(needle), "{extra}: {e}");
        }
        let e = check(&sweep(&base.replace("name = \"g\"", "name = \"a\\\"b\""))).unwrap_err();
        assert!(e.contains("families[0].name"), "{e}");
        let e = check(&sweep(&format!("duration = -5.0\n{base}"))).unwrap_err();
        assert!(e.contains("duration = -5"), "{e}");
        check(&sweep(base)).unwrap();
    }
}
