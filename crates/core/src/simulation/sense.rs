//! Sense: what each robot knows of itself and shows the others, and what
//! it reads round it (range scan, obstacle surfaces, neighbours) as its
//! decision begins.
//!
//! The sense phase fills only the columns every robot reads of the others
//! (pose estimate, position, velocity, role) and the grid of positions. A
//! robot reads its own surroundings as its decision begins ([`sense_round`],
//! leaders in the decide phase, followers in the control phase), into a
//! buffer of the thread's ([`Senses`]), so that what it reads never goes
//! through memory. All of it is read from the state the step began with,
//! so the order is immaterial.
//!
//! [`sense_round`]: Perception::sense_round

use rayon::prelude::*;

use crate::avoidance::meeting::SquadDisc;
use crate::avoidance::reciprocal::Reciprocal;
use crate::avoidance::safety::AmongRobots;
use crate::config::{RobotSpec, SimConfig};
use crate::controller::Readings;
use crate::geometry::Vec2;
use crate::localization::Frame;
use crate::rng::Rng;
use crate::robot::{Pose, RobotId, SquadId, State};
use crate::sensing::{Beam, Neighbour, RangeSensor, RobotGrid};
use crate::world::{Primitive, SurfacePoint, World};

use super::state::Role;
use super::Simulation;

/// What every robot shows the others this step, in columns by id, and the
/// grid of their positions.
#[derive(Clone, Default)]
pub(super) struct Perception {
    pub(super) positions: Vec<Vec2>,
    pub(super) grid: RobotGrid,
    /// Whether `grid` indexes `positions` as they are, in cells of the
    /// neighbour range (the measure phase builds it for the next step).
    pub(super) grid_fresh: bool,
    /// Each robot's estimate of its own pose (the truth without noise).
    estimates: Vec<Pose>,
    /// Each robot's velocity (last command along its heading), as its
    /// neighbours sense it.
    velocities: Vec<Vec2>,
    /// Each robot's role as the step began (whether it keeps clear on its
    /// own), so that sensing need not read the robots.
    roles: Vec<Role>,
    squads: Vec<SquadId>,
    /// Where each robot believes what it senses (with `[localization]`
    /// other than the truth; empty otherwise).
    frames: Vec<Frame>,
    /// How unsure of its position each robot is, m (its estimate's worst
    /// axis; empty unless `frames` is not).
    spreads: Vec<f64>,
    /// Each squad's disc as its leader broadcasts it to the others, by
    /// squad (with `[safety] robots = "reciprocal"`; empty otherwise;
    /// radius 0: a squad with no robot left), and the grid of their
    /// centres.
    pub(super) discs: Vec<SquadDisc>,
    pub(super) disc_grid: RobotGrid,
    /// How far a leader hears the farthest squad that could meet its own
    /// within the horizon, m.
    pub(super) disc_hearing: f64,
}

/// What one robot senses, as its decision is taken: a buffer a thread,
/// kept from robot to robot (see [`with_senses`]).
#[derive(Default)]
pub(super) struct Senses {
    pub(super) scan: Vec<Beam>,
    pub(super) near: Vec<SurfacePoint>,
    pub(super) neighbours: Vec<Neighbour>,
    /// The other squads its leader hears.
    pub(super) heard: Vec<SquadDisc>,
    /// Where the other squads near it are bound, and the gaps their
    /// leaders are crossing, as its leader hears them.
    pub(super) intents: Vec<crate::avoidance::roundabout::Intent>,
    pub(super) claims: Vec<crate::avoidance::crossing::Claim>,
}

thread_local! {
    /// The thread's [`Senses`], each robot's in turn.
    static SCRATCH: std::cell::RefCell<Senses> = const {
        std::cell::RefCell::new(Senses {
            scan: Vec::new(),
            near: Vec::new(),
            neighbours: Vec::new(),
            heard: Vec::new(),
            intents: Vec::new(),
            claims: Vec::new(),
        })
    };
}

/// Runs `f` on the thread's [`Senses`] buffer.
#[inline]
pub(super) fn with_senses<R>(f: impl FnOnce(&mut Senses) -> R) -> R {
    SCRATCH.with_borrow_mut(f)
}

impl Perception {
    /// The other squads the leader of squad `s` hears, into `out` (cleared).
    pub(super) fn heard(&self, s: usize, r: &Reciprocal, out: &mut Vec<SquadDisc>) {
        out.clear();
        let p = self;
        let Some(own) = p.discs.get(s) else {
            return;
        };
        if own.radius == 0.0 {
            return;
        }
        let blank = *own;
        p.disc_grid
            .gather_near(own.centre, p.disc_hearing, s, out, blank, |k, _| p.discs[k]);
        out.retain(|o| {
            let closing = (own.vel - o.vel).length() + 1e-9;
            o.radius > 0.0
                && o.centre.distance(own.centre)
                    < own.hearing(o.radius, closing.max(own.vel.length()), r)
        });
    }
    /// Robot `i` senses round it, from where the step found every robot:
    /// the obstacle surfaces within the proximity range, and the robots
    /// within the neighbour range (not itself), into `out`.
    pub(super) fn sense_round(&self, world: &World, spec: &RobotSpec, i: usize, out: &mut Senses) {
        let at = self.positions[i];
        out.near.clear();
        world.append_surface_near(at, spec.proximity_range_m, &mut out.near);
        out.neighbours.clear();
        let blank = Neighbour {
            id: RobotId(0),
            pos: Vec2::ZERO,
            active: false,
            vel: Vec2::ZERO,
            squad: SquadId(0),
        };
        self.grid.gather_near(
            at,
            spec.neighbour_range_m,
            i,
            &mut out.neighbours,
            blank,
            |k, pos| Neighbour {
                id: RobotId(k as u32),
                pos,
                active: self.roles[k] != Role::Lost,
                vel: self.velocities[k],
                squad: self.squads[k],
            },
        );
        if let Some(f) = self.frames.get(i) {
            // Sensed relative to the robot: put where it believes itself.
            for s in &mut out.near {
                s.point = f.point(s.point);
                s.piece = match s.piece {
                    Primitive::Circle { center, radius } => Primitive::Circle {
                        center: f.point(center),
                        radius,
                    },
                    Primitive::Segment { a, b } => Primitive::Segment {
                        a: f.point(a),
                        b: f.point(b),
                    },
                };
            }
            for nb in &mut out.neighbours {
                nb.pos = f.point(nb.pos);
                nb.vel = f.vector(nb.vel);
            }
        }
    }

    /// Whether the robots estimate their poses (`[localization]` other
    /// than the truth): what they sense is put where they believe it.
    pub(super) fn localized(&self) -> bool {
        !self.frames.is_empty()
    }

    /// What robot `i` believes of a thing it senses at `pose` (its
    /// target): where it is relative to the robot, put where the robot
    /// believes itself.
    pub(super) fn believed(&self, i: usize, pose: Pose) -> Pose {
        self.frames.get(i).map_or(pose, |f| f.pose(pose))
    }

    /// The ids of the robots within the neighbour range of robot `i` (not
    /// itself), appended to `ids`, in the order [`Self::sense_round`]
    /// gives them.
    pub(super) fn neighbour_ids(&self, spec: &RobotSpec, i: usize, ids: &mut Vec<u32>) {
        let at = self.positions[i];
        (self.grid).gather_near(at, spec.neighbour_range_m, i, ids, 0, |k, _| k as u32);
    }

    /// What robot `i`, whose state is `state`, reads this step: its pose
    /// estimate, its last command, and what it sensed (`senses`).
    pub(super) fn readings<'a>(&self, i: usize, state: &State, senses: &'a Senses) -> Readings<'a> {
        Readings {
            pose: self.estimates.get(i).copied().unwrap_or(state.pose),
            pose_sd_m: self.spreads.get(i).copied().unwrap_or(0.0),
            prev_cmd: state.cmd,
            scan: &senses.scan,
            near: &senses.near,
            neighbours: &senses.neighbours,
        }
    }
}

/// Robot `i`'s range scan from `pose` into `out` (cleared first), with
/// the sensor's noise: rays that drop out read nothing, the others read
/// their distance give or take `range_sigma` (each robot its own random
/// stream, whatever the thread count).
pub(super) fn scan(
    cfg: &SimConfig,
    world: &World,
    i: usize,
    pose: Pose,
    step: u64,
    out: &mut Vec<Beam>,
) {
    scan_with(&cfg.robot.sensor, cfg, world, i, pose, step, out);
}

/// [`scan`] with a sensor other than the robot's own (an observer's,
/// see [`Simulation::observe`]), under the same noise.
pub(super) fn scan_with(
    sensor: &RangeSensor,
    cfg: &SimConfig,
    world: &World,
    i: usize,
    pose: Pose,
    step: u64,
    out: &mut Vec<Beam>,
) {
    let noise = &cfg.noise;
    sensor.scan(world, pose, out);
    if noise.range_sigma_m > 0.0 || noise.ray_dropout > 0.0 {
        let mut g = Rng::stream(cfg.seed ^ 0x5CA4, (i as u64) << 32 | step);
        for b in out.iter_mut() {
            if g.unit() < noise.ray_dropout {
                b.distance = sensor.max_range;
                b.obstacle = None;
            } else if b.obstacle.is_some() {
                b.distance =
                    (b.distance + noise.range_sigma_m * g.normal()).clamp(0.0, sensor.max_range);
            }
        }
    }
}

impl Simulation {
    /// Sense: what each robot knows of itself and shows the others (its
    /// pose estimate, position, velocity and role), robots in parallel,
    /// and the grid of their positions (left by the last step's measure
    /// phase unless a pose was set from outside since).
    pub(super) fn sense(&mut self) {
        let n = self.robots.len();
        let Perception {
            positions,
            grid,
            grid_fresh,
            estimates,
            velocities,
            roles,
            squads,
            frames,
            spreads,
            ..
        } = &mut self.perception;
        let localized = &self.localizers;
        frames.clear();
        spreads.clear();
        if !localized.is_empty() {
            let truth = self.robots.iter().map(|r| r.state.pose);
            let belief = localized.iter().map(|l| l.estimate.pose);
            frames.extend(truth.zip(belief).map(|(t, b)| Frame::new(t, b)));
            spreads.extend(localized.iter().map(|l| l.estimate.worst_sd()));
        }
        let noise = self.cfg.noise;
        let (seed, step) = (self.cfg.seed, self.steps);
        let exact = noise.pose_sigma_m == 0.0 && noise.heading_sigma_rad == 0.0;
        estimates.resize(n, Pose::default());
        positions.resize(n, Vec2::ZERO);
        velocities.resize(n, Vec2::ZERO);
        roles.resize(n, Role::Lost);
        squads.resize(n, SquadId(0));
        estimates
            .par_iter_mut()
            .zip(positions.par_iter_mut())
            .zip(velocities.par_iter_mut())
            .zip(roles.par_iter_mut())
            .zip(squads.par_iter_mut())
            .zip(self.robots.par_iter())
            .enumerate()
            .with_min_len(512)
            .for_each(|(i, (((((est, pos), vel), role), squad), r))| {
                let p = r.state.pose;
                *est = if let Some(l) = localized.get(i) {
                    l.estimate.pose
                } else if exact {
                    p
                } else {
                    let mut g = Rng::stream(seed ^ 0x9051, (i as u64) << 32 | step);
                    Pose::new(
                        p.pos.x + noise.pose_sigma_m * g.normal(),
                        p.pos.y + noise.pose_sigma_m * g.normal(),
                        p.theta + noise.heading_sigma_rad * g.normal(),
                    )
                };
                *pos = p.pos;
                *vel = p.heading() * r.state.cmd.v;
                *role = r.role;
                *squad = r.squad;
            });
        if !*grid_fresh {
            grid.rebuild(positions, self.cfg.robot.neighbour_range_m);
        }
        *grid_fresh = false;
        self.hear_squads();
    }

    /// Every leader broadcasts its squad's disc (see
    /// [`crate::avoidance::meeting`]), when squads give way as squads.
    fn hear_squads(&mut self) {
        let (enabled, AmongRobots::Reciprocal(r)) =
            (self.cfg.safety.enabled, self.cfg.safety.robots)
        else {
            return;
        };
        if !enabled {
            return;
        }
        let p = &mut self.perception;
        let body = self.cfg.robot.radius;
        let (positions, velocities, roles) = (&p.positions, &p.velocities, &p.roles);
        p.discs.clear();
        p.discs.par_extend(self.squads.par_iter().map(|sq| {
            let active = (sq.members.iter().map(|m| m.index()))
                .filter(|&k| roles[k] != Role::Lost)
                .map(|k| (positions[k], velocities[k]));
            SquadDisc::round(sq.id, active, body)
        }));
        let widest = p.discs.iter().map(|d| d.radius).fold(0.0, f64::max);
        let v_max = self.cfg.robot.limits.v_max;
        p.disc_hearing = 2.0 * widest + 2.0 * v_max * r.horizon_s;
        let centres: Vec<Vec2> = p.discs.iter().map(|d| d.centre).collect();
        p.disc_grid.rebuild(&centres, p.disc_hearing.max(1e-3));
    }
}
