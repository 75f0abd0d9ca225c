//! `bench crowd-ring|crowd-disk|crowd-random`: robots among robots on
//! RVO2's workloads, each planner of [`PLANNERS`] in front of the safety
//! layer, and `rvo2`, RVO2's own algorithm on holonomic discs, the
//! reference (see the module above for the workloads).

use std::time::Instant;

use anyhow::Result;
use formica_core::avoidance::orca;
use formica_core::avoidance::reciprocal::{self, Reciprocal, Traffic};
use formica_core::avoidance::safety::{self, SafetyParams, Situation};
use formica_core::drive::{drive, DriveMode, DriveParams, Surroundings};
use formica_core::geometry::Vec2;
use formica_core::robot::{integrate, Command, Limits, Pose, RobotId};
use formica_core::sensing::{Neighbour, RobotGrid};
use formica_core::tracking::Reference;
use serde_json::json;

use super::{emit, median, rss, threads};

/// RVO2's parameters.
const RADIUS: f64 = 1.5;
const SPEED: f64 = 2.0;
const DT: f64 = 0.25;
const NEIGHBOUR_DIST: f64 = 15.0;
const MAX_NEIGHBOURS: usize = 10;

/// How far ahead of the axle the ORCA point is, m: its disc (radius
/// grown by this) must fit the lattice of the dense disk.
const ORCA_AHEAD: f64 = 0.25;
/// The largest random change of the preferred velocity, m/s.
const ORCA_JITTER: f64 = 0.2;
/// ORCA's time horizon for other robots, s (RVO2's example).
const ORCA_HORIZON: f64 = 10.0;

/// The crowd's planners; all but `rvo2` end in the safety layer.
pub(super) const PLANNERS: [&str; 4] = ["reciprocal", "orca", "drive", "rvo2"];

/// `planner`: one of [`PLANNERS`].
pub(super) fn crowd(
    kind: &str,
    planner: &str,
    n: usize,
    steps: Option<u64>,
    seed: u64,
    json: bool,
) -> Result<()> {
    let (start, goal): (Vec<Vec2>, Vec<Vec2>) = match kind {
        "random" => {
            // A square lattice of spacing 4 (as packed as the disk), twice
            // the sites the robots need: each robot starts on one and is
            // bound for another, both drawn at random (seeded).
            let k = ((2 * n) as f64).sqrt().ceil() as usize;
            let mut sites: Vec<Vec2> = (0..k * k)
                .map(|i| Vec2::new(4.0 * (i % k) as f64, 4.0 * (i / k) as f64))
                .collect();
            let mut g = formica_core::rng::Rng::new(seed);
            for i in (1..sites.len()).rev() {
                let j = (g.unit() * (i + 1) as f64) as usize;
                sites.swap(i, j.min(i));
            }
            let start = sites[..n].to_vec();
            let mut goal = sites[n..2 * n].to_vec();
            // Half of them bound for another's start: crossings, not only
            // moves into free room.
            for i in (0..n).step_by(2) {
                goal[i] = start[(i + n / 2) % n];
            }
            (start, goal)
        }
        "ring" => (0..n)
            .map(|i| {
                let p =
                    Vec2::from_polar(std::f64::consts::TAU * i as f64 / n as f64, 0.8 * n as f64);
                (p, -p)
            })
            .unzip(),
        _ => {
            let k = ((n as f64 / std::f64::consts::FRAC_PI_4).sqrt().ceil() as i64) | 1;
            let mut pts: Vec<Vec2> = (0..k * k)
                .map(|i| {
                    Vec2::new(
                        4.0 * ((i % k) - k / 2) as f64,
                        4.0 * ((i / k) - k / 2) as f64,
                    )
                })
                .collect();
            pts.sort_by(|a, b| {
                a.length()
                    .total_cmp(&b.length())
                    .then(a.angle().total_cmp(&b.angle()))
            });
            pts.truncate(n);
            pts.iter().map(|&p| (p, -p)).unzip()
        }
    };
    let n = start.len();
    let limits = Limits {
        v_max: SPEED,
        omega_max: 4.0,
        accel_max: None,
        turn_accel_max: None,
    };
    let params = SafetyParams {
        enabled: true,
        margin_m: 0.05,
        robots: safety::AmongRobots::Filter,
        ..SafetyParams::default()
    };
    let mut pose: Vec<Pose> = start
        .iter()
        .zip(&goal)
        .map(|(p, g)| Pose::new(p.x, p.y, (*g - *p).angle()))
        .collect();
    let mut prev = vec![Command::STOP; n];
    let mut modes = vec![DriveMode::default(); n];
    // The velocity each robot shows its neighbours (reciprocal, rvo2).
    let mut vel = vec![Vec2::ZERO; n];
    let reciprocal = Reciprocal::default();
    // Each robot's ten nearest of the last step.
    type Near = ([u32; MAX_NEIGHBOURS], u8);
    let mut near: Vec<Near> = vec![([0; MAX_NEIGHBOURS], 0); n];
    let mut cmds: Vec<(Command, DriveMode, Near, Vec2)> = Vec::with_capacity(n);
    // Contact gap above the safety margin plus the arc's bulge at this step.
    let drive_params = DriveParams {
        slide_range_m: 2.0,
        contact_gap_m: 0.25,
        ..DriveParams::default()
    };
    let mut grid = RobotGrid::default();
    let mut positions: Vec<Vec2> = Vec::with_capacity(n);
    let max_steps = steps.unwrap_or(if n <= 1000 { 20_000 } else { 400 });
    let mut laps = Vec::new();
    let mut min_sep = f64::INFINITY;
    let mut arrived_at = None;
    let before = rss();
    for step in 0..max_steps {
        let t = Instant::now();
        positions.clear();
        positions.extend(pose.iter().map(|p| p.pos));
        // Cells of a quarter of the range: the ten nearest lie within a few.
        grid.rebuild(&positions, NEIGHBOUR_DIST / 4.0);
        {
            use rayon::prelude::*;
            (0..n)
                .into_par_iter()
                .with_min_len(64)
                .map_init(
                    || {
                        (
                            Vec::with_capacity(MAX_NEIGHBOURS + 1),
                            Vec::with_capacity(MAX_NEIGHBOURS),
                            Vec::with_capacity(MAX_NEIGHBOURS),
                            Vec::with_capacity(MAX_NEIGHBOURS),
                        )
                    },
                    |(best, nbs, others, ranks), i| {
                        let p = pose[i];
                        // The ten nearest within range, as RVO2 keeps them,
                        // the search bounded by last step's ten.
                        let (ids, len) = near[i];
                        let known = &ids[..len as usize];
                        grid.nearest_knowing(
                            p.pos,
                            NEIGHBOUR_DIST,
                            MAX_NEIGHBOURS,
                            i,
                            known,
                            &positions,
                            best,
                        );
                        let mut found = ([0u32; MAX_NEIGHBOURS], best.len() as u8);
                        for (slot, &(_, k)) in found.0.iter_mut().zip(best.iter()) {
                            *slot = k;
                        }
                        nbs.clear();
                        nbs.extend(best.iter().map(|&(_, k)| Neighbour {
                            id: RobotId(k),
                            pos: positions[k as usize],
                            active: true,
                            vel: Vec2::ZERO,
                            squad: formica_core::robot::SquadId(0),
                        }));
                        let nbs: &[Neighbour] = nbs;
                        let at = Situation {
                            pose: p,
                            radius: RADIUS,
                            prev: prev[i],
                            limits: &limits,
                            dt: DT,
                            near: &[],
                            neighbours: nbs,
                        };
                        if planner == "reciprocal" || planner == "rvo2" {
                            others.clear();
                            others.extend(best.iter().map(|&(_, k)| orca::Agent {
                                pos: positions[k as usize],
                                vel: vel[k as usize],
                            }));
                            ranks.clear();
                            ranks.extend(best.iter().map(|&(_, k)| Some(k)));
                            let ranks: &[Option<u32>] = ranks;
                            // RVO2's example: toward the goal at 1 m/s
                            // (less within 1 m).
                            let to = goal[i] - p.pos;
                            let pref = if to.length() > 1.0 {
                                to.normalized_or_zero()
                            } else {
                                to
                            };
                            if planner == "rvo2" {
                                // RVO2 itself: a disc that moves any way,
                                // no passing side, no perturbation.
                                let me = orca::Agent {
                                    pos: p.pos,
                                    vel: vel[i],
                                };
                                let u = orca::velocity(
                                    me,
                                    pref,
                                    others,
                                    2.0 * RADIUS,
                                    ORCA_HORIZON,
                                    DT,
                                    SPEED,
                                );
                                return (Command::STOP, modes[i], found, u);
                            }
                            let traffic = Traffic {
                                pose: p,
                                vel: vel[i],
                                prev: prev[i],
                                radius: RADIUS,
                                margin_m: params.margin_m,
                                limits: &limits,
                                dt: DT,
                                neighbours: others,
                                radii: &[],
                                rank: i as u32,
                                ranks,
                            };
                            let (want, u) = reciprocal::command(&reciprocal, &traffic, pref)
                                .unwrap_or_else(|| {
                                    let cmd = reciprocal::track(p, pref, prev[i].v, &limits, DT);
                                    (limits.clamp(cmd, prev[i], DT), pref)
                                });
                            return (safety::filter(&params, &at, want).cmd, modes[i], found, u);
                        }
                        if planner == "orca" {
                            // RVO2's example: toward the goal at 1 m/s (less
                            // within 1 m), ten neighbours, horizon 10 s.
                            let me = orca::front(p, prev[i], ORCA_AHEAD);
                            others.clear();
                            others.extend(best.iter().map(|&(_, k)| {
                                orca::front(pose[k as usize], prev[k as usize], ORCA_AHEAD)
                            }));
                            let to = goal[i] - me.pos;
                            let pref = if to.length() > 1.0 {
                                to.normalized_or_zero()
                            } else {
                                to
                            };
                            // A perturbation as RVO2's examples add, so
                            // that perfect symmetry cannot hold the crowd
                            // still; seeded per robot and step.
                            let mut g =
                                formica_core::rng::Rng::stream(0x0C4A, (i as u64) << 32 | step);
                            let jitter =
                                Vec2::from_angle(g.uniform(-3.2, 3.2)) * (ORCA_JITTER * g.unit());
                            let pref = pref + jitter;
                            let reach = 2.0 * (RADIUS + ORCA_AHEAD);
                            let u =
                                orca::velocity(me, pref, others, reach, ORCA_HORIZON, DT, SPEED);
                            let want =
                                limits.clamp(orca::command_for(p, u, ORCA_AHEAD), prev[i], DT);
                            return (
                                safety::filter(&params, &at, want).cmd,
                                modes[i],
                                found,
                                Vec2::ZERO,
                            );
                        }
                        // formica's own drive law toward a still goal (it slides
                        // round neighbours), then the safety layer.
                        let reference = Reference {
                            pose: Pose {
                                pos: goal[i],
                                theta: p.theta,
                            },
                            v: 0.0,
                            omega: 0.0,
                        };
                        let env = Surroundings {
                            radius: RADIUS,
                            near: &[],
                            neighbours: nbs,
                        };
                        let mut mode = modes[i];
                        let (want, _) = drive(&mut mode, p, &reference, SPEED, &env, &drive_params);
                        let want = limits.clamp(want, prev[i], DT);
                        (
                            safety::filter(&params, &at, want).cmd,
                            mode,
                            found,
                            Vec2::ZERO,
                        )
                    },
                )
                .collect_into_vec(&mut cmds);
            // Then every robot moves, in parallel too.
            pose.par_iter_mut()
                .zip(&mut prev)
                .zip(&mut modes)
                .zip(&mut near)
                .zip(&mut vel)
                .zip(&cmds)
                .with_min_len(256)
                .for_each(
                    |(((((pose, prev), mode), near), vel), &(cmd, m, found, u))| {
                        *vel = u;
                        if planner == "rvo2" {
                            pose.pos += u * DT;
                        } else {
                            *pose = integrate(*pose, cmd, DT);
                        }
                        *prev = cmd;
                        *mode = m;
                        *near = found;
                    },
                );
        }
        laps.push(t.elapsed().as_secs_f64());
        if n <= 20_000 {
            positions.clear();
            positions.extend(pose.iter().map(|p| p.pos));
            grid.rebuild(&positions, NEIGHBOUR_DIST);
            for (i, &p) in positions.iter().enumerate() {
                grid.for_each_near(p, 4.0 * RADIUS, |k, q| {
                    if k > i {
                        min_sep = min_sep.min(p.distance(q));
                    }
                });
            }
        }
        if arrived_at.is_none()
            && pose
                .iter()
                .zip(&goal)
                .all(|(p, g)| p.pos.distance(*g) < RADIUS)
        {
            arrived_at = Some(step + 1);
            break;
        }
    }
    let bytes = rss().saturating_sub(before) as f64 / n as f64;
    let per = median(laps.clone());
    let arrived = pose
        .iter()
        .zip(&goal)
        .filter(|(p, g)| p.pos.distance(**g) < RADIUS)
        .count();
    emit(
        json,
        json!({
            "workload": format!("crowd-{kind}"), "planner": planner, "robots": n, "threads": threads(), "steps": laps.len(),
            "robot_steps_per_s": n as f64 / per, "ns_per_robot_step": per * 1e9 / n as f64,
            "bytes_per_robot": bytes,
            "steps_until_all_arrived": arrived_at, "arrived_at_end": arrived,
            "overlap": min_sep < 2.0 * RADIUS - 1e-9,
            "min_separation": if min_sep.is_finite() { json!(min_sep) } else { json!(null) },
        }),
    );
    Ok(())
}
