//! One source of defaults: a scenario that sets nothing gets the core's
//! own defaults (the schema reads them; it once kept copies, and the
//! cruise speed lived in four places).

use formica_core::avoidance::crossing::CrossingParams;
use formica_core::avoidance::safety::SafetyParams;
use formica_core::config::{MethodSpec, RobotSpec};
use formica_core::controller::PaperParams;

const BARE: &str = r#"
[[squads]]
robots = 3
spawn = { kind = "random", min = [-1.0, -1.0], max = [1.0, 1.0] }
target = { path = "line", from = [5.0, 0.0], to = [9.0, 0.0], speed = 0.3 }
"#;

#[test]
fn a_bare_scenario_runs_on_the_cores_defaults() {
    let sc = formica_scenario::parse(BARE, "bare.toml", "bare").unwrap();
    let cfg = &sc.config;
    let MethodSpec::Paper(p) = cfg.method else {
        panic!("the default method is the paper's: {:?}", cfg.method);
    };
    assert_eq!(p, PaperParams::default());
    assert_eq!(p.crossing, CrossingParams::default());
    let core = RobotSpec::default();
    assert_eq!(cfg.robot.radius, core.radius);
    assert_eq!(cfg.robot.limits, core.limits);
    assert_eq!(cfg.robot.sensor.rays, core.sensor.rays);
    assert_eq!(cfg.robot.sensor.fov, core.sensor.fov);
    assert_eq!(cfg.robot.sensor.max_range, core.sensor.max_range);
    let safety = SafetyParams::default();
    assert_eq!(cfg.safety.enabled, safety.enabled);
    assert_eq!(cfg.safety.margin_m, safety.margin_m);
}
