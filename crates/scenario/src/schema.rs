//! The scenario file exactly as written: every key, its type, its default.
//! Unknown keys are rejected here; values are checked in `validate`.
//! Every key is documented in `docs/scenario.md`.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct File {
    pub name: Option<String>,
    pub description: Option<String>,
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub sim: Sim,
    #[serde(default)]
    pub robot: Robot,
    #[serde(default)]
    pub method: Method,
    #[serde(default)]
    pub crossing: Crossing,
    #[serde(default)]
    pub safety: Safety,
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    #[serde(default)]
    pub squads: Vec<Squad>,
    /// Many squads at once, generated.
    pub swarm: Option<Swarm>,
    #[serde(default)]
    pub faults: Vec<FaultDef>,
    #[serde(default)]
    pub recovery: Recovery,
    #[serde(default)]
    pub noise: NoiseDef,
    #[serde(default)]
    pub navigation: Navigation,
    #[serde(default)]
    pub localization: Localization,
    /// Known landmarks the robots measure (`[localization] kind = "ekf"`).
    #[serde(default)]
    pub beacons: Vec<Beacon>,
    #[serde(default)]
    pub expect: Expect,
}

/// `[localization]`: where each robot's pose comes from.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Localization {
    /// "truth", "odometry" or "ekf".
    pub kind: String,
    pub track: f64,
    pub wheel_noise: f64,
    pub wheel_radius_error: f64,
    pub track_error: f64,
    pub measure_rate: f64,
    pub range_sigma: f64,
    pub bearing_sigma_deg: f64,
    pub fix_interval: f64,
    pub fix_sigma: f64,
    pub start_sigma: f64,
    pub start_sigma_deg: f64,
}

impl Default for Localization {
    fn default() -> Self {
        let core = formica_core::localization::LocalizationParams::default();
        Localization {
            kind: "truth".into(),
            track: core.encoders.track_m,
            wheel_noise: core.encoders.k,
            wheel_radius_error: core.encoders.wheel_radius_error,
            track_error: core.encoders.track_error,
            measure_rate: core.measure_rate_hz,
            range_sigma: core.range_sigma_m,
            bearing_sigma_deg: core.bearing_sigma_rad.to_degrees(),
            fix_interval: core.fix_interval_s,
            fix_sigma: core.fix_sigma_m,
            start_sigma: core.start_sigma_m,
            start_sigma_deg: core.start_sigma_rad.to_degrees(),
        }
    }
}

/// `[[beacons]]`: a landmark at a known place.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Beacon {
    pub at: [f64; 2],
}

/// `[navigation]`: the leaders' map and route.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Navigation {
    /// "known" (the default), "sensed" or "none".
    pub map: String,
    pub replan_time: f64,
    pub replan_distance: f64,
    pub lookahead: f64,
}

impl Default for Navigation {
    fn default() -> Self {
        let core = formica_core::config::Navigation::default();
        Navigation {
            map: "known".into(),
            replan_time: core.replan_s,
            replan_distance: core.replan_distance_m,
            lookahead: core.lookahead_m,
        }
    }
}

/// A fault: at time `t` a robot (by id, or "leader" of `squad`) fails;
/// or, with `rate`, every robot may fail at random.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultDef {
    pub t: Option<f64>,
    pub rate: Option<f64>,
    #[serde(default)]
    pub start: f64,
    pub robot: Option<toml::Value>,
    #[serde(default)]
    pub squad: u32,
    pub kind: String,
    #[serde(default = "default_drift_speed")]
    pub speed: f64,
    #[serde(default)]
    pub turn_rate: f64,
}

fn default_drift_speed() -> f64 {
    0.3
}

/// Sensor and communication realism, all off by default.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseDef {
    pub range_sigma: f64,
    pub ray_dropout: f64,
    pub pose_sigma: f64,
    pub heading_sigma_deg: f64,
    pub comm_range: Option<f64>,
    pub packet_loss: f64,
    pub comm_delay: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Recovery {
    pub on_loss: String,
    pub leader_timeout: f64,
}

impl Default for Recovery {
    fn default() -> Self {
        Recovery {
            on_loss: "shrink".into(),
            leader_timeout: 1.0,
        }
    }
}

/// A generator: `squads` squads of `robots`, each on its own patch of a
/// `field`, each with a target driving off in a random direction, among
/// `obstacles` random discs.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Swarm {
    pub squads: u32,
    pub robots: u32,
    /// Width and height of the field, centred on the origin, m.
    pub field: [f64; 2],
    #[serde(default)]
    pub obstacles: u32,
    #[serde(default = "default_obstacle_radius")]
    pub obstacle_radius: [f64; 2],
    #[serde(default = "default_target_speed")]
    pub target_speed: f64,
    /// How far each target drives, m.
    #[serde(default = "default_target_distance")]
    pub target_distance: f64,
    #[serde(default = "default_formation")]
    pub formation: String,
    #[serde(default = "default_spacing")]
    pub spacing: f64,
}

fn default_obstacle_radius() -> [f64; 2] {
    [0.5, 2.0]
}

fn default_target_distance() -> f64 {
    20.0
}

/// What the scenario claims of its run, checked by `formica check` and by
/// the test suite.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    pub caught: Option<bool>,
    pub catch_before: Option<f64>,
    pub max_collisions: Option<u64>,
    pub final_formation: Option<String>,
    pub final_shape_error: Option<f64>,
    pub in_gap_formation: Option<String>,
    /// Every follower in a passage holds a formation that fits its width.
    pub passage_fit: Option<bool>,
    pub min_crossings: Option<u64>,
    /// Least number of events of each kind, e.g. `{ gap_refused = 1 }`.
    #[serde(default)]
    pub min_events: std::collections::BTreeMap<String, u64>,
    /// Most events of each kind, e.g. `{ crossing_started = 0 }`.
    #[serde(default)]
    pub max_events: std::collections::BTreeMap<String, u64>,
    #[serde(default)]
    pub shape: Vec<ShapeAt>,
}

/// The formation's shape at a time: followers within `tolerance` m of the
/// slots of `formation` at `scale` and `rotation_deg`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShapeAt {
    pub t: f64,
    pub formation: String,
    #[serde(default = "one")]
    pub scale: f64,
    #[serde(default)]
    pub rotation_deg: f64,
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
}

fn one() -> f64 {
    1.0
}

fn default_tolerance() -> f64 {
    0.15
}

fn default_seed() -> u64 {
    1
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sim {
    pub dt: f64,
    pub duration: f64,
    pub stop_on_catch: bool,
    pub catch_radius: f64,
    pub settle_time: f64,
    pub settle_tolerance: f64,
    pub after_catch: f64,
    pub stall_window: f64,
    pub stall_progress: f64,
    pub stop_on_stall: bool,
}

impl Default for Sim {
    fn default() -> Self {
        Sim {
            dt: 0.05,
            duration: 120.0,
            stop_on_catch: true,
            catch_radius: 0.3,
            settle_time: 5.0,
            settle_tolerance: 0.1,
            after_catch: 60.0,
            stall_window: 20.0,
            stall_progress: 0.25,
            stop_on_stall: false,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Robot {
    pub radius: f64,
    pub max_speed: f64,
    pub max_turn_rate: f64,
    pub max_accel: Option<f64>,
    pub max_turn_accel: Option<f64>,
    pub proximity_range: Option<f64>,
    pub neighbour_range: Option<f64>,
    pub sensor: Sensor,
}

impl Default for Robot {
    fn default() -> Self {
        let core = formica_core::config::RobotSpec::default();
        Robot {
            radius: core.radius,
            max_speed: core.limits.v_max,
            max_turn_rate: core.limits.omega_max,
            max_accel: core.limits.accel_max,
            max_turn_accel: core.limits.turn_accel_max,
            proximity_range: None,
            neighbour_range: None,
            sensor: Sensor::default(),
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensor {
    pub rays: u32,
    pub fov_deg: f64,
    pub range: f64,
}

impl Default for Sensor {
    fn default() -> Self {
        let core = formica_core::sensing::RangeSensor::default();
        Sensor {
            rays: core.rays as u32,
            fov_deg: core.fov.to_degrees(),
            range: core.max_range,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Method {
    pub kind: String,
    pub alpha: f64,
    pub cruise_speed: f64,
    pub catch_up_speed: Option<f64>,
    pub gains: Gains,
    pub track_radius: f64,
    pub heading_gain: f64,
    pub slide_range: f64,
    pub wait_error: f64,
    pub stop_error: f64,
    pub min_speed_factor: f64,
}

impl Default for Method {
    fn default() -> Self {
        let core = formica_core::controller::PaperParams::default();
        Method {
            kind: "paper".into(),
            alpha: core.alpha,
            cruise_speed: core.cruise_speed,
            catch_up_speed: core.catch_up_speed,
            gains: Gains::default(),
            track_radius: core.drive.track_radius_m,
            heading_gain: core.drive.heading_gain,
            slide_range: core.drive.slide_range_m,
            wait_error: core.wait_error_m,
            stop_error: core.stop_error_m,
            min_speed_factor: core.min_speed_factor,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gains {
    pub kx: f64,
    pub ky: f64,
    pub ktheta: f64,
}

impl Default for Gains {
    fn default() -> Self {
        let core = formica_core::tracking::Gains::default();
        Gains {
            kx: core.kx,
            ky: core.ky,
            ktheta: core.ktheta,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Crossing {
    pub trigger_range: f64,
    pub margin: f64,
    pub confirm_scans: u32,
    pub exit_clearance: f64,
    pub max_turn_deg: f64,
    pub lookahead: f64,
    pub hold_time: f64,
    pub back_off: f64,
    pub shrink_to: f64,
}

impl Default for Crossing {
    fn default() -> Self {
        let core = formica_core::avoidance::crossing::CrossingParams::default();
        Crossing {
            trigger_range: core.trigger_range_m,
            margin: core.margin_m,
            confirm_scans: core.confirm_scans,
            exit_clearance: core.exit_clearance_m,
            max_turn_deg: core.max_turn_rad.to_degrees(),
            lookahead: core.lookahead_m,
            hold_time: core.hold_s,
            back_off: core.back_off_m,
            shrink_to: core.shrink_to,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Safety {
    pub enabled: bool,
    pub margin: f64,
    /// "filter" (the default), "reciprocal" or "orca".
    pub robots: String,
    pub orca_horizon: f64,
    /// "reciprocal": how far a robot with another ahead turns right, deg;
    /// default the core's.
    pub passing_side_deg: Option<f64>,
    /// m; default half the robot radius.
    pub orca_ahead: Option<f64>,
    /// Standard deviations of a robot's position estimate added to its
    /// margin (`[localization]`).
    pub belief_sigmas: f64,
}

impl Default for Safety {
    fn default() -> Self {
        let core = formica_core::avoidance::safety::SafetyParams::default();
        Safety {
            enabled: core.enabled,
            margin: core.margin_m,
            robots: "filter".into(),
            orca_horizon: 3.0,
            passing_side_deg: None,
            orca_ahead: None,
            belief_sigmas: core.belief_sigmas,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    Circle { center: [f64; 2], radius: f64 },
    Polygon { points: Vec<[f64; 2]> },
    Segment { from: [f64; 2], to: [f64; 2] },
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Squad {
    pub name: Option<String>,
    pub robots: u32,
    #[serde(default = "default_assignment")]
    pub assignment: String,
    #[serde(default = "default_spacing")]
    pub spacing: f64,
    #[serde(default = "default_formation")]
    pub formation: String,
    #[serde(default = "default_crossing_formation")]
    pub crossing_formation: String,
    /// The formations a passage may be crossed in (the crossing
    /// formation with them): by default the two columns; `[]`: the
    /// crossing formation alone.
    #[serde(default = "default_passage_formations")]
    pub passage_formations: Vec<String>,
    pub spawn: Spawn,
    pub target: Target,
    #[serde(default)]
    pub formations: Vec<FormationDef>,
    #[serde(default)]
    pub schedule: Vec<Keyframe>,
}

fn default_assignment() -> String {
    "greedy".into()
}
fn default_spacing() -> f64 {
    1.0
}
fn default_formation() -> String {
    "triangle".into()
}
fn default_passage_formations() -> Vec<String> {
    vec!["columns".into()]
}

fn default_crossing_formation() -> String {
    "line".into()
}

#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Spawn {
    Random {
        min: [f64; 2],
        max: [f64; 2],
        #[serde(default = "default_spawn_gap")]
        gap: f64,
    },
    Poses {
        /// [x, y, heading_deg] per robot.
        poses: Vec<[f64; 3]>,
    },
}

fn default_spawn_gap() -> f64 {
    0.3
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    pub path: String,
    #[serde(default = "default_target_speed")]
    pub speed: f64,
    #[serde(default)]
    pub start_delay: f64,
    /// paper, formula
    pub x_range: Option<[f64; 2]>,
    /// formula
    pub formula: Option<String>,
    /// line
    pub from: Option<[f64; 2]>,
    pub to: Option<[f64; 2]>,
    /// circle
    pub center: Option<[f64; 2]>,
    pub radius: Option<f64>,
    pub start_deg: Option<f64>,
    pub clockwise: Option<bool>,
    /// polyline
    pub points: Option<Vec<[f64; 2]>>,
    #[serde(rename = "loop")]
    pub looped: Option<bool>,
    /// fixed
    pub point: Option<[f64; 2]>,
    pub heading_deg: Option<f64>,
}

fn default_target_speed() -> f64 {
    0.4
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationDef {
    pub name: String,
    pub shape: String,
    pub half_angle_deg: Option<f64>,
    pub columns: Option<u32>,
    /// custom: [range, bearing_deg] per follower, range in spacings.
    pub slots: Option<Vec<[f64; 2]>>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    pub t: f64,
    pub scale: Option<f64>,
    pub rotation_deg: Option<f64>,
    pub formation: Option<String>,
}
