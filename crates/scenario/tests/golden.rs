//! Traces kept bit for bit: every scenario in `scenarios/`, the paper run
//! with each method, instances of the sweep families, and a faulty, noisy
//! swarm, each hashed twice (every row, target state and event; and the
//! summary) on one thread and on two, against `golden/hashes.txt`.
//!
//! A refactor must leave every hash as it was. A change of behaviour
//! rewrites the file (`FORMICA_BLESS=1 cargo test -p formica-scenario
//! --test golden`) and says in its commit what moved and why.

use std::fmt::Write as _;
use std::path::PathBuf;

use formica_core::events::Event;
use formica_core::simulation::{run, Recorder, RobotSample, Simulation};
use formica_core::target::TargetState;
use formica_scenario::family::{self, FamilyDef, SweepFile};

/// FNV-1a, 64 bits: stable across Rust releases (std's hasher is not).
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }
    fn u(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }
    fn opt2(&mut self, p: Option<formica_core::geometry::Vec2>) {
        match p {
            Some(p) => {
                self.u(1);
                self.f(p.x);
                self.f(p.y);
            }
            None => self.u(0),
        }
    }
}

impl Recorder for Fnv {
    fn frame(&mut self, robots: &[RobotSample], targets: &[TargetState]) {
        for s in robots {
            self.f(s.t);
            self.u(u64::from(s.id.0));
            self.u(u64::from(s.squad.0));
            self.bytes(format!("{:?}", s.role).as_bytes());
            for x in [
                s.pose.pos.x,
                s.pose.pos.y,
                s.pose.theta,
                s.cmd.v,
                s.cmd.omega,
            ] {
                self.f(x);
            }
            self.u(s.formation as u64);
            self.f(s.scale);
            self.f(s.rotation);
            self.opt2(s.slot);
            self.opt2(s.goal);
            for x in [s.error.x, s.error.y, s.error.theta, s.lyapunov] {
                self.f(x);
            }
            self.opt2(s.gap);
        }
        for t in targets {
            for x in [t.pose.pos.x, t.pose.pos.y, t.pose.theta] {
                self.f(x);
            }
        }
    }
    fn event(&mut self, e: &Event) {
        self.f(e.t);
        self.u(u64::from(e.squad.0));
        self.u(e.robot.map_or(u64::MAX, |r| u64::from(r.0)));
        self.bytes(format!("{:?} {}", e.kind, e.detail).as_bytes());
    }
}

/// The run's hashes on a pool of `threads`: of its trace and events, and
/// of its summary (apart, so that a new summary field shows the trace
/// did not move).
fn hash(text: &str, name: &str, threads: usize) -> String {
    let sc = formica_scenario::parse(text, name, name).unwrap_or_else(|e| panic!("{e}"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = Simulation::new(sc.config.clone());
        let mut h = Fnv::new();
        let summary = run(&mut sim, &mut h, 1, |_| {});
        let mut sh = Fnv::new();
        sh.bytes(format!("{summary:?}").as_bytes());
        format!("{:016x} {:016x}", h.0, sh.0)
    })
}

/// A swarm with everything that can go wrong: sensor and pose noise,
/// lost and late packets, robots failing at random, at a time, and a
/// leader lost.
const FAULTY_SWARM: &str = r#"
name = "faulty-swarm"
seed = 11
[sim]
dt = 0.05
duration = 15.0
[swarm]
squads = 40
robots = 10
field = [100.0, 100.0]
obstacles = 60
[noise]
range_sigma = 0.02
ray_dropout = 0.05
pose_sigma = 0.02
heading_sigma_deg = 1.0
packet_loss = 0.1
comm_delay = 0.1
[[faults]]
rate = 0.005
kind = "stop"
[[faults]]
t = 3.0
robot = 17
kind = "drift"
speed = 0.3
turn_rate = 0.2
[[faults]]
t = 4.0
robot = "leader"
squad = 2
kind = "die"
[recovery]
on_loss = "shrink"
leader_timeout = 0.5
"#;

/// The cases: (name, scenario text).
fn cases() -> Vec<(String, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let mut out: Vec<(String, String)> = files
        .iter()
        .map(|p| {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(p).unwrap())
        })
        .collect();
    out.push(("faulty-swarm".into(), FAULTY_SWARM.into()));
    let sweep: SweepFile = toml::from_str(
        "methods = [\"paper\"]\nduration = 40.0\n[[families]]\nname = \"g\"\nkind = \"gap\"\n[[families]]\nname = \"f\"\nkind = \"field\"\n[[families]]\nname = \"c\"\nkind = \"corridor\"\n[[families]]\nname = \"o\"\nkind = \"open\"\n",
    )
    .unwrap();
    for def in &sweep.families {
        let def: &FamilyDef = def;
        for index in 0..2 {
            let inst = family::instance(def, index, sweep.duration);
            for method in ["paper", "potential_field", "behavioural"] {
                let text = family::with_method_and_seed(&inst.toml, method, 5 + u64::from(index));
                out.push((format!("{}-{index}-{method}", def.name), text));
            }
        }
    }
    out
}

#[test]
fn traces_events_and_summaries_are_bit_for_bit_as_recorded() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/hashes.txt");
    let mut now = String::new();
    for (name, text) in cases() {
        let one = hash(&text, &name, 1);
        let two = hash(&text, &name, 2);
        assert_eq!(one, two, "{name}: one thread and two differ");
        writeln!(now, "{name} {one}").unwrap();
    }
    if std::env::var_os("FORMICA_BLESS").is_some() {
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(&file, &now).unwrap();
        return;
    }
    let recorded = std::fs::read_to_string(&file).expect("golden/hashes.txt (FORMICA_BLESS=1)");
    let was: std::collections::BTreeMap<&str, &str> =
        recorded.lines().filter_map(|l| l.split_once(' ')).collect();
    let diff: Vec<String> = now
        .lines()
        .filter_map(|l| l.split_once(' '))
        .filter(|(name, h)| was.get(name) != Some(h))
        .map(|(name, h)| format!("{name}: recorded {:?}, now {h}", was.get(name)))
        .collect();
    assert!(
        diff.is_empty() && recorded.lines().count() == now.lines().count(),
        "traces moved:\n{}",
        diff.join("\n")
    );
}
