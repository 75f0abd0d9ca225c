//! From the file as written to the core's validated types: every value
//! checked, every default filled in, robots placed. A squad (formations,
//! spawn, schedule) is `squad.rs`, its target `target.rs`.

use formica_core::avoidance::crossing::CrossingParams;
use formica_core::avoidance::reciprocal::Reciprocal;
use formica_core::avoidance::safety::{AmongRobots, OrcaParams, SafetyParams};
use formica_core::config::{MethodSpec, RobotSpec, SimConfig, SquadSpec};
use formica_core::controller::PaperParams;
use formica_core::drive::DriveParams;
use formica_core::events::EventKind;
use formica_core::geometry::{signed_area2, Vec2};
use formica_core::robot::Limits;
use formica_core::sensing::RangeSensor;
use formica_core::tracking::Gains;
use formica_core::world::{Obstacle, World};

use crate::schema;

mod squad;
mod target;

use squad::squad;

pub use crate::invalid::Invalid;
use crate::invalid::{ensure, invalid, non_negative, point_text, points_text, positive, Check};

/// A scenario's `name`, which names its default output folder
/// (`runs/<name>`): letters, digits, '_', '-' and '.', not a path.
fn safe_name(n: String) -> Check<String> {
    let ok = !n.is_empty()
        && n.len() <= 128
        && n != "."
        && n != ".."
        && n.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
    ensure(
        ok,
        "name",
        format!("{n:?}"),
        "1 to 128 letters, digits, '_', '-' or '.' (it names the output folder runs/<name>), not . or ..",
    )?;
    Ok(n)
}

/// `[navigation]`: which map, and how the route is kept.
fn navigation(n: &schema::Navigation) -> Check<formica_core::config::Navigation> {
    use formica_core::config::MapKind;
    let map = match n.map.as_str() {
        "none" => MapKind::None,
        "known" => MapKind::Known,
        "sensed" => MapKind::Sensed,
        other => {
            return invalid(
                "navigation.map",
                format!("{other:?}"),
                "\"none\", \"known\" or \"sensed\"",
            )
        }
    };
    Ok(formica_core::config::Navigation {
        map,
        replan_s: positive("navigation.replan_time", n.replan_time)?,
        replan_distance_m: positive("navigation.replan_distance", n.replan_distance)?,
        lookahead_m: positive("navigation.lookahead", n.lookahead)?,
    })
}

/// `[localization]` and `[[beacons]]`.
fn localization(
    l: &schema::Localization,
    beacons: &[schema::Beacon],
    pose_sigma: f64,
) -> Check<formica_core::localization::LocalizationParams> {
    use formica_core::localization::{Encoders, LocalizationKind, LocalizationParams};
    let kind = match l.kind.as_str() {
        "truth" => LocalizationKind::Truth,
        "odometry" => LocalizationKind::Odometry,
        "ekf" => LocalizationKind::Ekf,
        other => {
            return invalid(
                "localization.kind",
                format!("{other:?}"),
                "\"truth\", \"odometry\" or \"ekf\"",
            )
        }
    };
    ensure(
        kind == LocalizationKind::Truth || pose_sigma == 0.0,
        "noise.pose_sigma",
        pose_sigma,
        "0 with [localization] kind other than \"truth\" (the estimate comes from the filter, not from noise added to the truth)",
    )?;
    let relative = |key: &str, v: f64| -> Check<f64> {
        ensure(
            v.is_finite() && v.abs() < 0.5,
            key,
            v,
            "a relative error between -0.5 and 0.5",
        )?;
        Ok(v)
    };
    let mut at = Vec::with_capacity(beacons.len());
    for (i, b) in beacons.iter().enumerate() {
        let x = finite(&format!("beacons[{i}].at[0]"), b.at[0])?;
        let y = finite(&format!("beacons[{i}].at[1]"), b.at[1])?;
        at.push(formica_core::geometry::Vec2::new(x, y));
    }
    Ok(LocalizationParams {
        kind,
        encoders: Encoders {
            track_m: positive("localization.track", l.track)?,
            k: non_negative("localization.wheel_noise", l.wheel_noise)?,
            wheel_radius_error: relative("localization.wheel_radius_error", l.wheel_radius_error)?,
            track_error: relative("localization.track_error", l.track_error)?,
        },
        measure_rate_hz: positive("localization.measure_rate", l.measure_rate)?,
        range_sigma_m: positive("localization.range_sigma", l.range_sigma)?,
        bearing_sigma_rad: positive("localization.bearing_sigma_deg", l.bearing_sigma_deg)?
            .to_radians(),
        fix_interval_s: non_negative("localization.fix_interval", l.fix_interval)?,
        fix_sigma_m: positive("localization.fix_sigma", l.fix_sigma)?,
        beacons: at,
        start_sigma_m: positive("localization.start_sigma", l.start_sigma)?,
        start_sigma_rad: positive("localization.start_sigma_deg", l.start_sigma_deg)?.to_radians(),
    })
}

/// `[safety] robots`: the filter alone, or ORCA (through a point ahead,
/// or reciprocal on the robot's disc) in front of it.
fn among_robots(s: &crate::schema::Safety, robot: &RobotSpec, dt: f64) -> Check<AmongRobots> {
    let radius = robot.radius;
    // A key of one way of avoiding robots, given with another, would be
    // silently unused.
    for (key, set, mode) in [
        ("safety.orca_ahead", s.orca_ahead.is_some(), "orca"),
        (
            "safety.passing_side_deg",
            s.passing_side_deg.is_some(),
            "reciprocal",
        ),
    ] {
        if set && s.robots != mode {
            return invalid(
                key,
                format!("given with safety.robots = {:?}", s.robots),
                format!("it only with safety.robots = \"{mode}\" (or the key left out)"),
            );
        }
    }
    match s.robots.as_str() {
        "filter" => Ok(AmongRobots::Filter),
        "orca" => {
            let ahead = s.orca_ahead.unwrap_or(0.5 * radius);
            ensure(
                ahead.is_finite() && ahead > 0.0 && ahead <= radius,
                "safety.orca_ahead",
                ahead,
                &format!("a distance > 0 and at most robot.radius = {radius} m"),
            )?;
            Ok(AmongRobots::Orca(OrcaParams {
                horizon_s: positive("safety.orca_horizon", s.orca_horizon)?,
                ahead_m: ahead,
            }))
        }
        "reciprocal" => {
            let side = s.passing_side_deg.unwrap_or(Reciprocal::default().passing_deg);
            ensure(
                side.is_finite() && (0.0..=60.0).contains(&side),
                "safety.passing_side_deg",
                side,
                "an angle from 0 (no passing side) to 60 degrees",
            )?;
            let v_max = robot.limits.v_max;
            Ok(AmongRobots::Reciprocal(Reciprocal {
                horizon_s: positive("safety.orca_horizon", s.orca_horizon)?,
                passing_deg: side,
                // The sideways room of a turn and the perturbation scale
                // with how far a robot goes in a step and how fast.
                tracking_m: v_max * dt / 10.0,
                ..Reciprocal::default()
            }))
        }
        other => invalid(
            "safety.robots",
            format!("{other:?}"),
            "\"filter\" (the safety layer alone), \"reciprocal\" (reciprocal avoidance with a passing side, then the layer) or \"orca\" (reciprocal velocity obstacles through a point ahead of the axle, then the layer)",
        ),
    }
}

fn finite(key: &str, v: f64) -> Check<f64> {
    ensure(v.is_finite(), key, v, "a finite number")?;
    Ok(v)
}

/// How far from the origin anything may be, m.
const FAR: f64 = 1e6;

fn point(key: &str, p: [f64; 2]) -> Check<Vec2> {
    ensure(
        p[0].is_finite() && p[1].is_finite() && p[0].abs() <= FAR && p[1].abs() <= FAR,
        key,
        point_text(&p),
        "a point [x, y] of finite numbers within 10^6 m of the origin",
    )?;
    Ok(Vec2::new(p[0], p[1]))
}

/// A validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub config: SimConfig,
    /// What the scenario claims of its run.
    pub expect: schema::Expect,
    /// Things that are allowed but probably not meant, e.g. a target path
    /// through an obstacle.
    pub warnings: Vec<String>,
    /// Whether the seed placed anything (a `[swarm]`, a random spawn):
    /// if not, the same scenario with another seed differs only in
    /// `config.seed` (what a batch of learning environments relies on to
    /// reset without parsing).
    pub seed_places: bool,
}

/// Checks `file` and builds the run it describes, with the warnings.
pub fn validate(file: schema::File, fallback_name: &str) -> Check<Scenario> {
    let mut sc = build(file, fallback_name)?;
    sc.warnings = target::path_warnings(&sc.config);
    Ok(sc)
}

/// [`validate`] without the warnings (which trace the targets' paths: a
/// scenario set up again with another seed has them already).
pub(crate) fn build(file: schema::File, fallback_name: &str) -> Check<Scenario> {
    let dt = positive("sim.dt", file.sim.dt)?;
    ensure(dt <= 1.0, "sim.dt", dt, "a step of at most 1 s")?;
    let duration = positive("sim.duration", file.sim.duration)?;
    ensure(
        duration / dt <= crate::limits::STEPS,
        "sim.duration",
        duration,
        "at most 10^8 steps of sim.dt",
    )?;
    let robot = robot_spec(&file.robot, dt, file.safety.margin)?;
    let most = crate::limits::OBSTACLES;
    let listed = file.obstacles.len() as u64;
    let swarmed = file.swarm.as_ref().map_or(0, |s| u64::from(s.obstacles));
    ensure(
        listed + swarmed <= most,
        "obstacles",
        format!("{listed} listed and {swarmed} of [swarm]"),
        &format!("at most {most} obstacles in all"),
    )?;
    let mut obstacles = file
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| obstacle(&format!("obstacles[{i}]"), o))
        .collect::<Check<Vec<_>>>()?;
    let mut squads = Vec::new();
    if let Some(sw) = &file.swarm {
        let (sq, obs) = crate::swarm::generate(sw, &robot, file.seed)?;
        squads.extend(sq);
        obstacles.extend(obs);
    }
    let world = World::new(obstacles.clone());
    ensure(
        !file.squads.is_empty() || !squads.is_empty(),
        "squads",
        "[]",
        "at least one [[squads]] table, or a [swarm]",
    )?;
    let listed: u64 = file.squads.iter().map(|s| u64::from(s.robots)).sum();
    let swarmed: u64 = squads.iter().map(|s| s.start.len() as u64).sum();
    ensure(
        listed + swarmed <= crate::limits::ROBOTS,
        "squads",
        format!("{} robots in all", listed + swarmed),
        &format!("at most {} robots in all", crate::limits::ROBOTS),
    )?;
    let mut taken: Vec<Vec2> = squads
        .iter()
        .flat_map(|s: &SquadSpec| s.start.iter().map(|p| p.pos))
        .collect();
    for (i, sq) in file.squads.iter().enumerate() {
        let spec = squad(
            &format!("squads[{i}]"),
            i,
            sq,
            &robot,
            &world,
            &taken,
            file.seed,
        )?;
        taken.extend(spec.start.iter().map(|p| p.pos));
        squads.push(spec);
    }
    let robots_total: usize = squads.iter().map(|s| s.start.len()).sum();
    let squads_total = squads.len();
    let robots_among = among_robots(&file.safety, &robot, dt)?;
    let v_max = robot.limits.v_max;
    let config = SimConfig {
        dt,
        duration,
        seed: file.seed,
        robot,
        obstacles,
        squads,
        method: method(&file.method, &file.crossing, v_max)?,
        safety: SafetyParams {
            enabled: file.safety.enabled,
            margin_m: non_negative("safety.margin", file.safety.margin)?,
            robots: robots_among,
            belief_sigmas: non_negative("safety.belief_sigmas", file.safety.belief_sigmas)?,
            belief_cap_m: 0.0,
        },
        catch_radius: positive("sim.catch_radius", file.sim.catch_radius)?,
        stop_on_catch: file.sim.stop_on_catch,
        settle_tolerance_m: positive("sim.settle_tolerance", file.sim.settle_tolerance)?,
        after_catch_s: non_negative("sim.after_catch", file.sim.after_catch)?,
        stall_window_s: positive("sim.stall_window", file.sim.stall_window)?,
        stall_progress_m: positive("sim.stall_progress", file.sim.stall_progress)?,
        stop_on_stall: file.sim.stop_on_stall,
        faults: faults(&file.faults, robots_total, squads_total)?,
        noise: noise(&file.noise, dt)?,
        on_loss: match file.recovery.on_loss.as_str() {
            "shrink" => formica_core::config::LossPolicy::Shrink,
            "gap" => formica_core::config::LossPolicy::Gap,
            other => return invalid("recovery.on_loss", format!("{other:?}"), "\"shrink\" (the formation shrinks to the robots left) or \"gap\" (it keeps its shape)"),
        },
        leader_timeout_s: non_negative("recovery.leader_timeout", file.recovery.leader_timeout)?,
        settle_s: non_negative("sim.settle_time", file.sim.settle_time)?,
        navigation: navigation(&file.navigation)?,
        localization: localization(&file.localization, &file.beacons, file.noise.pose_sigma)?,
    };
    believed_margin(&config)?;
    expect(&file.expect, &config)?;
    let seed_places = file.swarm.is_some()
        || (file.squads.iter()).any(|s| matches!(s.spawn, schema::Spawn::Random { .. }));
    Ok(Scenario {
        name: match file.name {
            Some(n) => safe_name(n)?,
            None => fallback_name.to_string(),
        },
        description: file.description.unwrap_or_default(),
        config,
        expect: file.expect,
        warnings: Vec::new(),
        seed_places,
    })
}

/// `[safety] belief_sigmas` grows a robot's margin with its estimate's
/// spread: with the truth there is none, and the key would be unused.
fn believed_margin(config: &SimConfig) -> Check<()> {
    use formica_core::localization::LocalizationKind;
    let k = config.safety.belief_sigmas;
    if k > 0.0 && config.localization.kind == LocalizationKind::Truth {
        return invalid(
            "safety.belief_sigmas",
            k,
            "0 unless [localization] kind is \"odometry\" or \"ekf\" (with the truth a robot's position has no spread to keep clear of)",
        );
    }
    Ok(())
}

fn noise(n: &schema::NoiseDef, dt: f64) -> Check<formica_core::config::Noise> {
    let prob = |k: &str, p: f64| -> Check<f64> {
        ensure(
            p.is_finite() && (0.0..=1.0).contains(&p),
            k,
            p,
            "a probability in [0, 1]",
        )?;
        Ok(p)
    };
    Ok(formica_core::config::Noise {
        range_sigma_m: non_negative("noise.range_sigma", n.range_sigma)?,
        ray_dropout: prob("noise.ray_dropout", n.ray_dropout)?,
        pose_sigma_m: non_negative("noise.pose_sigma", n.pose_sigma)?,
        heading_sigma_rad: non_negative("noise.heading_sigma_deg", n.heading_sigma_deg)?
            .to_radians(),
        comm_range_m: n
            .comm_range
            .map(|r| positive("noise.comm_range", r))
            .transpose()?,
        packet_loss: prob("noise.packet_loss", n.packet_loss)?,
        comm_delay_steps: (non_negative("noise.comm_delay", n.comm_delay)? / dt)
            .round()
            .min(10_000.0) as u32,
    })
}

fn faults(
    list: &[schema::FaultDef],
    robots: usize,
    squads: usize,
) -> Check<Vec<formica_core::config::Fault>> {
    use formica_core::config::{Fault, FaultKind, FaultWho};
    let mut out = Vec::new();
    for (i, f) in list.iter().enumerate() {
        let k = |s: &str| format!("faults[{i}].{s}");
        let kind = match f.kind.as_str() {
            "stop" => FaultKind::Stop,
            "die" => FaultKind::Die,
            "drift" => FaultKind::Drift {
                v: finite(&k("speed"), f.speed)?,
                omega: finite(&k("turn_rate"), f.turn_rate)?,
            },
            other => {
                return invalid(
                    k("kind"),
                    format!("{other:?}"),
                    "\"stop\", \"die\" or \"drift\"",
                )
            }
        };
        match (f.t, f.rate) {
            (Some(t), None) => {
                let t = non_negative(&k("t"), t)?;
                ensure(
                    (f.squad as usize) < squads,
                    &k("squad"),
                    f.squad,
                    &format!("a squad index from 0 to {}", squads.saturating_sub(1)),
                )?;
                let who = match &f.robot {
                    Some(toml::Value::String(s)) if s == "leader" => {
                        FaultWho::Leader(formica_core::robot::SquadId(f.squad))
                    }
                    Some(toml::Value::Integer(n)) if *n >= 0 && (*n as usize) < robots => {
                        FaultWho::Robot(formica_core::robot::RobotId(*n as u32))
                    }
                    other => {
                        return invalid(
                            k("robot"),
                            other.as_ref().map_or("nothing".into(), |v| v.to_string()),
                            format!(
                                "a robot id from 0 to {} or \"leader\"",
                                robots.saturating_sub(1)
                            ),
                        )
                    }
                };
                out.push(Fault::At { t, who, kind });
            }
            (None, Some(rate)) => {
                let per_s = non_negative(&k("rate"), rate)?;
                ensure(
                    f.robot.is_none(),
                    &k("robot"),
                    "(given)",
                    "no robot with `rate`: every robot may fail",
                )?;
                out.push(Fault::Rate {
                    per_s,
                    start: non_negative(&k("start"), f.start)?,
                    kind,
                });
            }
            _ => {
                return invalid(
                    k("t"),
                    "(t and rate)",
                    "exactly one of `t` (a time, s) or `rate` (failures per robot per s)",
                )
            }
        }
    }
    Ok(out)
}

fn expect(e: &schema::Expect, cfg: &SimConfig) -> Check<()> {
    let known = |key: &str, name: &Option<String>| -> Check<()> {
        if let Some(n) = name {
            let all: Vec<&str> = cfg
                .squads
                .iter()
                .flat_map(|s| s.formations.iter().map(|f| f.name.as_str()))
                .collect();
            ensure(
                all.contains(&n.as_str()),
                key,
                format!("{n:?}"),
                "the name of a formation of the scenario",
            )?;
        }
        Ok(())
    };
    known("expect.final_formation", &e.final_formation)?;
    known("expect.in_gap_formation", &e.in_gap_formation)?;
    if let Some(t) = e.catch_before {
        positive("expect.catch_before", t)?;
    }
    if let Some(t) = e.final_shape_error {
        positive("expect.final_shape_error", t)?;
    }
    let kinds: Vec<&str> = EventKind::ALL.iter().map(|k| k.name()).collect();
    for (table, map) in [("min_events", &e.min_events), ("max_events", &e.max_events)] {
        for k in map.keys() {
            ensure(
                kinds.contains(&k.as_str()),
                &format!("expect.{table}.{k}"),
                k,
                &format!("an event kind: {}", kinds.join(", ")),
            )?;
        }
    }
    for (i, s) in e.shape.iter().enumerate() {
        let k = format!("expect.shape[{i}]");
        non_negative(&format!("{k}.t"), s.t)?;
        ensure(
            s.t <= cfg.duration,
            &format!("{k}.t"),
            s.t,
            &format!("a time within the run (sim.duration = {} s)", cfg.duration),
        )?;
        positive(&format!("{k}.scale"), s.scale)?;
        finite(&format!("{k}.rotation_deg"), s.rotation_deg)?;
        positive(&format!("{k}.tolerance"), s.tolerance)?;
        known(&format!("{k}.formation"), &Some(s.formation.clone()))?;
    }
    Ok(())
}

fn robot_spec(r: &schema::Robot, dt: f64, margin: f64) -> Check<RobotSpec> {
    let radius = positive("robot.radius", r.radius)?;
    let v_max = positive("robot.max_speed", r.max_speed)?;
    let omega_max = positive("robot.max_turn_rate", r.max_turn_rate)?;
    let accel_max = r
        .max_accel
        .map(|a| positive("robot.max_accel", a))
        .transpose()?;
    let turn_accel_max = r
        .max_turn_accel
        .map(|a| positive("robot.max_turn_accel", a))
        .transpose()?;
    // The safety layer must see anything it could meet within one step.
    let step = v_max * dt;
    let min_prox = radius + step + margin;
    let min_nb = 2.0 * radius + 2.0 * step + margin;
    let proximity = r.proximity_range.unwrap_or((radius + 0.85).max(min_prox));
    let neighbour = r
        .neighbour_range
        .unwrap_or((2.0 * radius + 1.2).max(min_nb));
    ensure(
        proximity.is_finite() && proximity >= min_prox,
        "robot.proximity_range",
        proximity,
        &format!(
            "at least robot.radius + robot.max_speed * sim.dt + safety.margin = {min_prox:.3} m"
        ),
    )?;
    ensure(
        neighbour.is_finite() && neighbour >= min_nb,
        "robot.neighbour_range",
        neighbour,
        &format!("at least 2 * robot.radius + 2 * robot.max_speed * sim.dt + safety.margin = {min_nb:.3} m"),
    )?;
    let s = &r.sensor;
    ensure(
        (1..=100_000).contains(&s.rays),
        "robot.sensor.rays",
        s.rays,
        "between 1 and 100000 rays",
    )?;
    ensure(
        s.fov_deg.is_finite() && s.fov_deg > 0.0 && s.fov_deg <= 360.0,
        "robot.sensor.fov_deg",
        s.fov_deg,
        "a field of view in (0, 360] degrees",
    )?;
    Ok(RobotSpec {
        radius,
        limits: Limits {
            v_max,
            omega_max,
            accel_max,
            turn_accel_max,
        },
        sensor: RangeSensor {
            rays: s.rays as usize,
            fov: s.fov_deg.to_radians(),
            max_range: positive("robot.sensor.range", s.range)?,
        },
        proximity_range_m: proximity,
        neighbour_range_m: neighbour,
    })
}

fn method(m: &schema::Method, c: &schema::Crossing, v_max: f64) -> Check<MethodSpec> {
    const KINDS: [&str; 3] = ["paper", "potential_field", "behavioural"];
    ensure(
        KINDS.contains(&m.kind.as_str()),
        "method.kind",
        format!("{:?}", m.kind),
        "\"paper\" (the paper's method), \"potential_field\" or \"behavioural\" (baselines)",
    )?;
    let cruise = positive("method.cruise_speed", m.cruise_speed)?;
    match m.kind.as_str() {
        "potential_field" => {
            return Ok(MethodSpec::PotentialField(
                formica_core::baseline::potential_field::FieldParams {
                    cruise_speed: cruise,
                    ..Default::default()
                },
            ))
        }
        "behavioural" => {
            return Ok(MethodSpec::Behaviour(
                formica_core::baseline::behaviour::SchemaParams {
                    cruise_speed: cruise,
                    ..Default::default()
                },
            ))
        }
        _ => {}
    }
    ensure(
        m.alpha > 0.0 && m.alpha <= 1.0,
        "method.alpha",
        m.alpha,
        "a learning rate in (0, 1]",
    )?;
    let wait = non_negative("method.wait_error", m.wait_error)?;
    let stop = positive("method.stop_error", m.stop_error)?;
    ensure(
        stop > wait,
        "method.stop_error",
        stop,
        "more than method.wait_error",
    )?;
    ensure(
        (0.0..=1.0).contains(&m.min_speed_factor),
        "method.min_speed_factor",
        m.min_speed_factor,
        "a factor in [0, 1]",
    )?;
    ensure(
        c.confirm_scans >= 1,
        "crossing.confirm_scans",
        c.confirm_scans,
        "at least 1 scan",
    )?;
    let crossing = CrossingParams {
        trigger_range_m: positive("crossing.trigger_range", c.trigger_range)?,
        margin_m: non_negative("crossing.margin", c.margin)?,
        confirm_scans: c.confirm_scans,
        exit_clearance_m: non_negative("crossing.exit_clearance", c.exit_clearance)?,
        max_turn_rad: {
            let d = positive("crossing.max_turn_deg", c.max_turn_deg)?;
            ensure(
                d <= 180.0,
                "crossing.max_turn_deg",
                d,
                "an angle in (0, 180] degrees",
            )?;
            d.to_radians()
        },
        lookahead_m: positive("crossing.lookahead", c.lookahead)?,
        hold_s: non_negative("crossing.hold_time", c.hold_time)?,
        back_off_m: non_negative("crossing.back_off", c.back_off)?,
        shrink_to: {
            let s = c.shrink_to;
            ensure(
                s > 0.0 && s <= 1.0,
                "crossing.shrink_to",
                s,
                "a fraction in (0, 1] (1: the travel formation never shrinks)",
            )?;
            s
        },
    };
    Ok(MethodSpec::Paper(PaperParams {
        alpha: m.alpha,
        drive: DriveParams {
            gains: Gains {
                kx: positive("method.gains.kx", m.gains.kx)?,
                ky: positive("method.gains.ky", m.gains.ky)?,
                ktheta: positive("method.gains.ktheta", m.gains.ktheta)?,
            },
            track_radius_m: positive("method.track_radius", m.track_radius)?,
            heading_gain: positive("method.heading_gain", m.heading_gain)?,
            slide_range_m: non_negative("method.slide_range", m.slide_range)?,
            contact_gap_m: DriveParams::default().contact_gap_m,
        },
        crossing,
        cruise_speed: positive("method.cruise_speed", m.cruise_speed)?,
        catch_up_speed: match m.catch_up_speed {
            Some(v) => {
                let ok = v.is_finite() && v >= m.cruise_speed && v <= v_max;
                let expected = format!(
                    "a speed from cruise_speed ({}) to robot.max_speed ({v_max}) m/s",
                    m.cruise_speed
                );
                ensure(ok, "method.catch_up_speed", v, &expected)?;
                Some(v)
            }
            None => None,
        },
        wait_error_m: wait,
        stop_error_m: stop,
        min_speed_factor: m.min_speed_factor,
    }))
}

/// Two edges of polygon `pts` that are not neighbours and cross, if any
/// (edge k runs from point k to the next).
fn self_crossing(pts: &[Vec2]) -> Option<(usize, usize)> {
    let n = pts.len();
    let edge = |k: usize| (pts[k], pts[(k + 1) % n]);
    (0..n).find_map(|i| {
        (i + 2..n)
            .filter(|&j| !(i == 0 && j == n - 1))
            .find(|&j| {
                let ((a, b), (c, d)) = (edge(i), edge(j));
                formica_core::geometry::segments_cross(a, b, c, d)
            })
            .map(|j| (i, j))
    })
}

fn obstacle(key: &str, o: &schema::Obstacle) -> Check<Obstacle> {
    Ok(match o {
        schema::Obstacle::Circle { center, radius } => Obstacle::Circle {
            center: point(&format!("{key}.center"), *center)?,
            radius: {
                let r = *radius;
                ensure(
                    r.is_finite() && r > 0.0 && r <= FAR,
                    &format!("{key}.radius"),
                    crate::invalid::number(r),
                    "a radius > 0 of at most 10^6 m",
                )?;
                r
            },
        },
        schema::Obstacle::Polygon { points } => {
            let pts = points
                .iter()
                .enumerate()
                .map(|(k, p)| point(&format!("{key}.points[{k}]"), *p))
                .collect::<Check<Vec<_>>>()?;
            ensure(
                pts.len() >= 3,
                &format!("{key}.points"),
                format!("{} points", pts.len()),
                "at least 3 points",
            )?;
            ensure(
                pts.len() <= crate::limits::POLYGON_POINTS,
                &format!("{key}.points"),
                format!("{} points", pts.len()),
                &format!("at most {} points", crate::limits::POLYGON_POINTS),
            )?;
            ensure(
                signed_area2(&pts).abs() > 1e-12,
                &format!("{key}.points"),
                points_text(points),
                "a polygon with non-zero area",
            )?;
            if let Some((i, j)) = self_crossing(&pts) {
                return invalid(
                    format!("{key}.points"),
                    points_text(points),
                    format!("a simple polygon (its edges {i} and {j} cross: a bow-tie)"),
                );
            }
            Obstacle::Polygon { points: pts }
        }
        schema::Obstacle::Segment { from, to } => {
            let a = point(&format!("{key}.from"), *from)?;
            let b = point(&format!("{key}.to"), *to)?;
            ensure(
                a != b,
                &format!("{key}.to"),
                point_text(&to[..]),
                "a point other than `from`",
            )?;
            Obstacle::Segment { a, b }
        }
    })
}
