//! One bad scenario per kind of mistake: each must be refused with a
//! message that names the key and says what was expected.

use formica_scenario::{parse, ScenarioError};

const GOOD: &str = r#"
[[squads]]
robots = 4
spawn = { kind = "random", min = [-3.0, -3.0], max = [0.0, 3.0] }
target = { path = "line", from = [2.0, 0.0], to = [10.0, 0.0] }
"#;

fn refuse(text: &str) -> String {
    match parse(text, "bad.toml", "bad") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with("bad.toml: "),
                "message must name the file: {msg}"
            );
            msg
        }
    }
}

#[test]
fn the_good_base_is_accepted() {
    let sc = parse(GOOD, "good.toml", "good").unwrap();
    assert_eq!(sc.config.squads[0].start.len(), 4);
    assert_eq!(sc.name, "good");
}

#[test]
fn each_mistake_names_its_key_and_the_problem() {
    let cases: &[(&str, &str, &[&str])] = &[
        ("malformed toml", "seed = = 1", &["line 1", "column"]),
        (
            "unknown top-level key",
            "sede = 1\n",
            &["unknown field `sede`"],
        ),
        (
            "unknown nested key",
            "[sim]\ndtt = 0.1\n",
            &["unknown field `dtt`", "dt"],
        ),
        (
            "wrong type",
            "[sim]\ndt = \"fast\"\n",
            &["invalid type", "dt"],
        ),
        (
            "a formula too long to parse quickly",
            Box::leak(
                format!(
                    "[[squads]]\nrobots = 3\nspawn = {{ kind = \"random\", min = [0.0, 0.0], max = [3.0, 3.0] }}\ntarget = {{ path = \"formula\", x_range = [0.0, 5.0], formula = \"{}x\" }}\n",
                    "x+".repeat(40_000)
                )
                .into_boxed_str(),
            ),
            &["formula", "80001 characters", "at most 4096"],
        ),
        (
            "unknown map",
            "[navigation]\nmap = \"drawn\"\n",
            &[
                "navigation.map",
                "drawn",
                "\"none\", \"known\" or \"sensed\"",
            ],
        ),
        (
            "catch-up speed above the top speed",
            "[method]\ncatch_up_speed = 3.0\n",
            &["method.catch_up_speed", "3", "robot.max_speed"],
        ),
        (
            "catch-up speed below cruise",
            "[method]\ncruise_speed = 0.5\ncatch_up_speed = 0.2\n",
            &["method.catch_up_speed", "0.2", "cruise_speed (0.5)"],
        ),
        (
            "negative step",
            "[sim]\ndt = -0.1\n",
            &["sim.dt", "-0.1", "> 0"],
        ),
        (
            "unknown robot avoidance",
            "[safety]\nrobots = \"rvo\"\n",
            &["safety.robots", "\"rvo\"", "\"orca\"", "\"reciprocal\""],
        ),
        (
            "orca point behind the axle",
            "[safety]\nrobots = \"orca\"\norca_ahead = -0.1\n",
            &["safety.orca_ahead", "-0.1", "at most robot.radius"],
        ),
        (
            "orca horizon of zero",
            "[safety]\nrobots = \"orca\"\norca_horizon = 0.0\n",
            &["safety.orca_horizon", "> 0"],
        ),
        (
            "passing side past 60 degrees",
            "[safety]\nrobots = \"reciprocal\"\npassing_side_deg = 90.0\n",
            &["safety.passing_side_deg", "90", "0 (no passing side) to 60"],
        ),
        (
            "passing side without reciprocal avoidance",
            "[safety]\npassing_side_deg = 15.0\n",
            &["safety.passing_side_deg", "\"filter\"", "only with safety.robots = \"reciprocal\""],
        ),
        (
            "orca point without orca",
            "[safety]\nrobots = \"reciprocal\"\norca_ahead = 0.05\n",
            &["safety.orca_ahead", "\"reciprocal\"", "only with safety.robots = \"orca\""],
        ),
        (
            "reciprocal horizon of zero",
            "[safety]\nrobots = \"reciprocal\"\norca_horizon = 0.0\n",
            &["safety.orca_horizon", "> 0"],
        ),
        (
            "nan speed",
            "[robot]\nmax_speed = nan\n",
            &["robot.max_speed", "NaN", "finite"],
        ),
        (
            "infinite radius",
            "[robot]\nradius = inf\n",
            &["robot.radius", "inf"],
        ),
        (
            "alpha above one",
            "[method]\nalpha = 1.5\n",
            &["method.alpha", "(0, 1]"],
        ),
        (
            "unknown method",
            "[method]\nkind = \"magic\"\n",
            &["method.kind", "magic", "paper"],
        ),
        (
            "sensor fov",
            "[robot.sensor]\nfov_deg = 400\n",
            &["robot.sensor.fov_deg", "400"],
        ),
        (
            "short neighbour range",
            "[robot]\nneighbour_range = 0.1\n",
            &["robot.neighbour_range", "at least"],
        ),
        (
            "obstacle radius",
            "[[obstacles]]\nkind = \"circle\"\ncenter = [1.0, 1.0]\nradius = 0\n",
            &["obstacles[0].radius", "> 0"],
        ),
        (
            "unknown obstacle kind",
            "[[obstacles]]\nkind = \"blob\"\n",
            &["unknown variant `blob`", "circle"],
        ),
        (
            "an asymmetric bow-tie polygon",
            "[[obstacles]]\nkind = \"polygon\"\npoints = [[0.0,0.0],[3.0,2.0],[3.0,0.0],[0.0,1.0]]\n",
            &["obstacles[0].points", "bow-tie"],
        ),
        (
            "degenerate polygon",
            "[[obstacles]]\nkind = \"polygon\"\npoints = [[0.0,0.0],[1.0,1.0],[2.0,2.0]]\n",
            &["obstacles[0].points", "non-zero area"],
        ),
        (
            "a noise so large its products overflow",
            "[noise]\npose_sigma = 1e300\n",
            &["noise.pose_sigma", "1e300", "at most 1e9"],
        ),
        (
            "a table written as an array (read by position)",
            "sim = [1, 2]\n",
            &["bad.toml: sim = an array", "a table"],
        ),
        (
            "gains written as an array",
            "[method]\ngains = [1.0, 4.0, 3.0]\n",
            &["method.gains = an array", "a table"],
        ),
        (
            "no scans to confirm a gap (was taken as 1)",
            "[crossing]\nconfirm_scans = 0\n",
            &["crossing.confirm_scans = 0", "at least 1"],
        ),
        (
            "a shrink to nothing",
            "[crossing]\nshrink_to = 0.0\n",
            &["crossing.shrink_to = 0", "a fraction in (0, 1]"],
        ),
        (
            "a shrink that grows",
            "[crossing]\nshrink_to = 1.5\n",
            &["crossing.shrink_to = 1.5", "a fraction in (0, 1]"],
        ),
        (
            "a name that is a path",
            "name = \"../../../x\"\n",
            &["name", "../../../x", "letters, digits"],
        ),
        ("a name that is the parent folder", "name = \"..\"\n", &["name", "not . or .."]),
        (
            "a billion swarm obstacles, refused before any is made",
            "[swarm]\nsquads = 1\nrobots = 3\nfield = [100.0, 100.0]\nobstacles = 1000000000\n",
            &["obstacles", "1000000000", "at most 1000000 obstacles"],
        ),
        (
            "swarm squads times robots past the limit (no overflow)",
            "[swarm]\nsquads = 4000000000\nrobots = 4000000000\nfield = [100.0, 100.0]\n",
            &["swarm.robots", "4000000000 squads of 4000000000", "at most 2000000"],
        ),
    ];
    for (what, extra, needles) in cases {
        let msg = refuse(&format!("{extra}\n{GOOD}"));
        for n in *needles {
            assert!(msg.contains(n), "{what}: {msg:?} should contain {n:?}");
        }
    }
}

fn squad_with(extra: &str, target: &str, spawn: &str) -> String {
    format!("[[squads]]\nrobots = 4\n{extra}\nspawn = {spawn}\ntarget = {target}\n")
}

const SPAWN: &str = r#"{ kind = "random", min = [-3.0, -3.0], max = [0.0, 3.0] }"#;
const TARGET: &str = r#"{ path = "line", from = [2.0, 0.0], to = [10.0, 0.0] }"#;

#[test]
fn squad_mistakes_are_refused() {
    let cases: &[(&str, String, &[&str])] = &[
        ("no squads", "seed = 1\nsquads = []\n".to_string(), &["squads"]),
        ("unknown formation", squad_with("formation = \"blob\"", TARGET, SPAWN), &["squads[0].formation", "blob", "triangle"]),
        ("bad assignment", squad_with("assignment = \"random\"", TARGET, SPAWN), &["squads[0].assignment", "greedy"]),
        (
            "too few custom slots",
            squad_with("formation = \"mine\"\nformations = [{ name = \"mine\", shape = \"custom\", slots = [[1.0, 180.0]] }]", TARGET, SPAWN),
            &["squads[0].formations[0].slots", "one slot per follower (3)"],
        ),
        ("formula does not parse", squad_with("", r#"{ path = "formula", formula = "4*sin(x", x_range = [0.1, 5.0] }"#, SPAWN), &["squads[0].target.formula", "expression"]),
        (
            "formula undefined on its range",
            squad_with("", r#"{ path = "formula", formula = "4*sin(x)/(0.95*x)", x_range = [0.0, 5.0] }"#, SPAWN),
            &["squads[0].target.formula", "at x = 0", "paper"],
        ),
        ("formula in two variables", squad_with("", r#"{ path = "formula", formula = "x*y", x_range = [0.1, 5.0] }"#, SPAWN), &["one variable x"]),
        (
            "formula across a pole (finite at every sample)",
            squad_with("", r#"{ path = "formula", formula = "tan(x)", x_range = [0.0, 3.0] }"#, SPAWN),
            &["squads[0].target.formula", "continuous", "near x = 1.5707"],
        ),
        (
            "formula with a step",
            squad_with("", r#"{ path = "formula", formula = "3*floor(x/2)", x_range = [0.1, 3.0] }"#, SPAWN),
            &["squads[0].target.formula", "continuous", "near x = 2.0000"],
        ),
        ("line without end", squad_with("", r#"{ path = "line", from = [0.0, 0.0] }"#, SPAWN), &["squads[0].target.to", "missing"]),
        ("unknown path", squad_with("", r#"{ path = "spiral" }"#, SPAWN), &["squads[0].target.path", "spiral"]),
        ("negative target speed", squad_with("", r#"{ path = "fixed", point = [3.0, 0.0], speed = -1.0 }"#, SPAWN), &["squads[0].target.speed"]),
        (
            "overlapping poses",
            squad_with("", TARGET, r#"{ kind = "poses", poses = [[0.0,0.0,0.0],[0.1,0.0,0.0],[2.0,2.0,0.0],[3.0,3.0,0.0]] }"#),
            &["squads[0].spawn.poses[1]", "overlapping"],
        ),
        ("wrong pose count", squad_with("", TARGET, r#"{ kind = "poses", poses = [[0.0,0.0,0.0]] }"#), &["squads[0].spawn.poses", "one pose per robot (4)"]),
        (
            "crowded spawn region",
            "seed = 1\n[[squads]]\nrobots = 4000\nspawn = { kind = \"random\", min = [0.0, 0.0], max = [1.0, 1.0] }\ntarget = { path = \"fixed\", point = [3.0, 0.0] }\n".to_string(),
            &["squads[0].spawn.max", "region of at least"],
        ),
        (
            "a million robots in one squad",
            "seed = 1\n[[squads]]\nrobots = 1000000\nspawn = { kind = \"random\", min = [0.0, 0.0], max = [1.0, 1.0] }\ntarget = { path = \"fixed\", point = [3.0, 0.0] }\n".to_string(),
            &["squads[0].robots", "at most 5000"],
        ),
        ("bad fault kind", format!("{GOOD}\n[[faults]]\nt = 1.0\nrobot = 0\nkind = \"explode\"\n"), &["faults[0].kind", "die"]),
        ("fault on a robot that is not there", format!("{GOOD}\n[[faults]]\nt = 1.0\nrobot = 9\nkind = \"die\"\n"), &["faults[0].robot", "0 to 3"]),
        ("fault on a robot given as -1", format!("{GOOD}\n[[faults]]\nt = 1.0\nrobot = -1\nkind = \"die\"\n"), &["faults[0].robot = -1:", "0 to 3"]),
        ("fault for a squad that is not there", format!("{GOOD}\n[[faults]]\nt = 1.0\nsquad = 3\nrobot = \"leader\"\nkind = \"die\"\n"), &["faults[0].squad", "3", "from 0 to 0"]),
        ("a shape claimed after the run", format!("{GOOD}\n[expect]\nshape = [{{ t = 1e9, formation = \"triangle\" }}]\n"), &["expect.shape[0].t", "within the run"]),
        ("bad loss policy", format!("[recovery]\non_loss = \"panic\"\n{GOOD}"), &["recovery.on_loss", "shrink"]),
        ("unknown passage formation", squad_with("passage_formations = [\"columns\", \"blob\"]", TARGET, SPAWN), &["squads[0].passage_formations[1]", "blob", "a formation name"]),
        ("bad schedule formation", squad_with("schedule = [{ t = 5.0, formation = \"blob\" }]", TARGET, SPAWN), &["squads[0].schedule[0].formation"]),
        ("bad schedule scale", squad_with("schedule = [{ t = 5.0, scale = 0.0 }]", TARGET, SPAWN), &["squads[0].schedule[0].scale"]),
        ("bad expectation", format!("{GOOD}\n[expect]\nfinal_formation = \"blob\"\n"), &["expect.final_formation"]),
        ("bad event kind", format!("{GOOD}\n[expect]\nmin_events = {{ explosion = 1 }}\n"), &["expect.min_events.explosion", "event kind"]),
    ];
    for (what, text, needles) in cases {
        let msg = refuse(text);
        for n in *needles {
            assert!(msg.contains(n), "{what}: {msg:?} should contain {n:?}");
        }
    }
}

#[test]
fn spawn_inside_an_obstacle_is_refused() {
    let text = format!(
        "[[obstacles]]\nkind = \"circle\"\ncenter = [0.0, 0.0]\nradius = 2.0\n{}",
        squad_with(
            "",
            TARGET,
            r#"{ kind = "poses", poses = [[0.0,0.0,0.0],[5.0,0.0,0.0],[5.0,2.0,0.0],[5.0,4.0,0.0]] }"#
        )
    );
    let msg = refuse(&text);
    assert!(
        msg.contains("squads[0].spawn.poses[0]") && msg.contains("clear of every obstacle"),
        "{msg}"
    );
}

#[test]
fn errors_are_typed() {
    assert!(matches!(
        parse("seed = = 1", "f", "f"),
        Err(ScenarioError::Parse { .. })
    ));
    assert!(matches!(
        parse(&format!("[sim]\ndt = -1.0\n{GOOD}"), "f", "f"),
        Err(ScenarioError::Invalid { .. })
    ));
}

#[test]
fn a_target_path_through_an_obstacle_is_a_warning_not_an_error() {
    let text =
        format!("[[obstacles]]\nkind = \"circle\"\ncenter = [6.0, 0.0]\nradius = 1.0\n{GOOD}");
    let sc = parse(&text, "w.toml", "w").unwrap();
    assert_eq!(sc.warnings.len(), 1, "{:?}", sc.warnings);
    assert!(
        sc.warnings[0].contains("squads[0].target")
            && sc.warnings[0].contains("through an obstacle")
    );
    assert!(parse(GOOD, "g.toml", "g").unwrap().warnings.is_empty());
}

#[test]
fn a_misspelt_key_gets_the_nearest_key_suggested() {
    let msg = refuse(&format!("[sim]\nduraton = 3.0\n{GOOD}"));
    assert!(msg.contains("did you mean `duration`?"), "{msg}");
    let msg = refuse(&format!("sede = 1\n{GOOD}"));
    assert!(msg.contains("did you mean `seed`?"), "{msg}");
    // Nothing near: no suggestion.
    let msg = refuse(&format!("[sim]\nzzzzzzzzzzzz = 3.0\n{GOOD}"));
    assert!(!msg.contains("did you mean"), "{msg}");
}
