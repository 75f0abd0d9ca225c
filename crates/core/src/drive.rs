//! Reaching a moving reference: far away, steer straight for it (pure
//! pursuit); near it, track it with the law of eq 5 ([`crate::tracking`]).
//!
//! Kanayama's law is stable for small errors but backs up when the
//! reference is behind and barely corrects a lateral error when v_r = 0;
//! robots that start metres from their slot first drive to it. The switch
//! has hysteresis: tracking starts inside `track_radius_m` and stops beyond
//! twice that. While steering for the reference, a robot near an obstacle
//! surface drops the part of its heading that points into it and slides
//! along it instead ("any individual may ... avoid an obstacle without
//! affecting the formation structure").

use crate::geometry::{wrap_angle, Vec2};
use crate::robot::{Command, Pose};
use crate::sensing::Neighbour;
use crate::tracking::{kanayama, posture_error, Gains, PostureError, Reference};
use crate::world::SurfacePoint;

/// Settings of the drive law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveParams {
    pub gains: Gains,
    /// Within this distance of the reference the tracking law takes over, m.
    pub track_radius_m: f64,
    /// Turn-rate gain while steering for the reference, 1/s.
    pub heading_gain: f64,
    /// Gap to an obstacle under which a robot starts sliding along it, m.
    pub slide_range_m: f64,
    /// Gap under which a robot heading into a surface turns fully along
    /// it, and slightly away, m: at contact the safety layer allows no
    /// approach at all, so a heading with any part into the surface would
    /// stall. It must exceed the safety layer's margin plus the arc's bulge
    /// over a step (0.02 m + v_max·ω_max·dt²/8 by default).
    pub contact_gap_m: f64,
}

impl Default for DriveParams {
    fn default() -> Self {
        DriveParams {
            gains: Gains::default(),
            track_radius_m: 0.3,
            heading_gain: 3.0,
            slide_range_m: 0.5,
            contact_gap_m: 0.06,
        }
    }
}

/// Which of the two laws is in force.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DriveMode {
    /// Steering straight for the reference.
    #[default]
    Approach,
    /// Backing up to a reference just behind that faces the robot's way.
    Reverse,
    /// Kanayama's law, for a moving reference nearby.
    Track,
    /// On a still reference: turning to its heading on the spot.
    Park,
}

/// Below this reference speed (m/s) the tracking law cannot correct a
/// sideways error (its ω correction is proportional to v_r): a robot off a
/// still reference drives to it and parks instead.
const STILL_SPEED: f64 = 0.05;

/// Within this distance (m) of a still reference a robot parks.
const PARK_RADIUS_M: f64 = 0.02;

/// The robot's surroundings, for sliding along obstacles and around
/// other robots.
#[derive(Clone, Copy, Debug)]
pub struct Surroundings<'a> {
    pub radius: f64,
    pub near: &'a [SurfacePoint],
    pub neighbours: &'a [Neighbour],
}

/// Takes out of `d` the part that points along −n, weighted by how close
/// (`gap` m, under `range`) the surface is; in contact, points `d` a
/// little away from it.
fn deflect(d: Vec2, n: Vec2, gap: f64, range: f64, contact: f64) -> Vec2 {
    let into = d.dot(n);
    if gap >= range || into >= 0.0 {
        return d;
    }
    let w = ((range - gap) / (range - contact).max(1e-9)).clamp(0.0, 1.0);
    let mut along = d - n * into;
    // Nearly head on, the part along the surface is too small to steer by
    // (and would leave only the push away, straight back): go round by
    // the side the heading leans to, the more the nearer head on. The
    // push round grows smoothly from nothing (a jump here, from a short
    // part along to a whole one, flipped a robot between driving on and
    // backing up from one step to the next, for ever).
    let short = 0.3 * d.length() - along.length();
    if short > 0.0 {
        let side = Vec2::new(-n.y, n.x);
        let s = if along.dot(side) < 0.0 { -1.0 } else { 1.0 };
        along += side * (s * short / 0.3);
    }
    let out = along + n * (into * (1.0 - w));
    if gap < contact {
        out + n * (0.3 * d.length())
    } else {
        out
    }
}

/// `dir` with the part that points into nearby surfaces and robots taken
/// out, the more the closer they are. Robots slide around each other
/// instead of pushing head on: two robots that both want through the
/// other's place would otherwise wait on each other for ever.
/// A surface the robot stops short of on its way (its reference `rho` m
/// off, nearer than the surface along `dir`) deflects nothing: a slot beside
/// a disc is driven to, not circled.
fn slide(dir: Vec2, rho: f64, pos: Vec2, env: &Surroundings, range: f64, contact: f64) -> Vec2 {
    let mut d = dir;
    for s in env.near {
        let n = (pos - s.point).normalized_or_zero();
        let gap = pos.distance(s.point) - env.radius;
        if rho * (-dir.dot(n)) <= gap - contact {
            continue;
        }
        d = deflect(d, n, gap, range, contact);
    }
    // A neighbour at a gap of range/2 or more deflects nothing: those are
    // passed over on the squared distance (with room for rounding), and
    // the rest take one square root for both the normal and the gap.
    let reach = 2.0 * env.radius + range / 2.0;
    let far2 = reach * reach * (1.0 + 1e-9);
    for nb in env.neighbours {
        let o = pos - nb.pos;
        let d2 = o.length_squared();
        if d2 > far2 {
            continue;
        }
        let dist = d2.sqrt();
        let n = if dist > 0.0 {
            o * (1.0 / dist)
        } else {
            Vec2::ZERO
        };
        d = deflect(d, n, dist - 2.0 * env.radius, range / 2.0, contact);
    }
    // A neighbour's deflection may have turned `d` back into a surface the
    // robot touches (wedged between a disc and the leader): there the
    // safety layer allows no approach at all, and a neighbour's gap may
    // still close a little, so the surface has the last word.
    for s in env.near {
        let gap = pos.distance(s.point) - env.radius;
        if gap < contact {
            let n = (pos - s.point).normalized_or_zero();
            d = deflect(d, n, gap, range, contact);
        }
    }
    if d.length() < 1e-9 {
        Vec2::new(-dir.y, dir.x)
    } else {
        d
    }
}

/// Within this distance (m) a robot backs up to a reference behind it that
/// faces its way, rather than turning round (which, for a leader, would
/// swing its whole formation about).
const REVERSE_RANGE_M: f64 = 2.0;

/// Steering for the reference, forward or (in `Reverse`) backing up. The
/// choice has hysteresis: a robot whose goal lies right beside it would
/// otherwise flip between the two each step and turn on the spot for ever.
fn approach(
    mode: &mut DriveMode,
    pose: Pose,
    r: &Reference,
    rho: f64,
    e: PostureError,
    env: &Surroundings,
    p: &DriveParams,
) -> Command {
    use std::f64::consts::PI;
    if rho <= 1e-9 {
        return Command::new(0.0, p.heading_gain * e.theta);
    }
    let to = (r.pose.pos - pose.pos) * (1.0 / rho);
    let dir = slide(to, rho, pose.pos, env, p.slide_range_m, p.contact_gap_m);
    let psi = wrap_angle(dir.angle() - pose.theta);
    // Whether to back up is the reference's bearing's to say, not the
    // way round what is in the way: a slide that swung the way behind
    // the robot for a step had it back up, drive on the next, and so on.
    let bearing = wrap_angle(to.angle() - pose.theta);
    let (enter, leave) = (100f64.to_radians(), 80f64.to_radians());
    *mode = match *mode {
        DriveMode::Approach
            if bearing.abs() > enter && e.theta.abs() < leave && rho < REVERSE_RANGE_M =>
        {
            DriveMode::Reverse
        }
        DriveMode::Reverse
            if bearing.abs() < leave || e.theta.abs() > enter || rho > 1.5 * REVERSE_RANGE_M =>
        {
            DriveMode::Approach
        }
        m => m,
    };
    if *mode == DriveMode::Reverse {
        let psi_back = wrap_angle(psi - PI);
        let v = p.gains.kx * rho * crate::geometry::sin_cos(psi_back).1.max(0.0);
        return Command::new(-v, p.heading_gain * psi_back);
    }
    let v = (r.v.max(0.0) + p.gains.kx * rho) * crate::geometry::sin_cos(psi).1.max(0.0);
    Command::new(v, p.heading_gain * psi)
}

/// The command to reach `r` from `pose`, at most `v_cap` m/s forward, and
/// the posture error it was computed from.
pub fn drive(
    mode: &mut DriveMode,
    pose: Pose,
    r: &Reference,
    v_cap: f64,
    env: &Surroundings,
    p: &DriveParams,
) -> (Command, PostureError) {
    let e = posture_error(pose, r.pose);
    let rho = (r.pose.pos - pose.pos).length();
    let still = r.v.abs() < STILL_SPEED;
    *mode = match *mode {
        _ if still && rho < PARK_RADIUS_M => DriveMode::Park,
        DriveMode::Approach | DriveMode::Reverse if !still && rho < p.track_radius_m => {
            DriveMode::Track
        }
        DriveMode::Track if still || rho > 2.0 * p.track_radius_m => DriveMode::Approach,
        DriveMode::Park if !still || rho > 2.0 * PARK_RADIUS_M => DriveMode::Approach,
        m => m,
    };
    let cmd = match *mode {
        DriveMode::Track => kanayama(e, r.v, r.omega, p.gains),
        DriveMode::Park => Command::new(p.gains.kx * e.x, p.heading_gain * e.theta),
        DriveMode::Approach | DriveMode::Reverse => approach(mode, pose, r, rho, e, env, p),
    };
    (Command::new(cmd.v.clamp(-v_cap, v_cap), cmd.omega), e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::integrate;

    /// Drives from `start` to the still reference `goal`; the speeds seen.
    fn drive_to(start: Pose, goal: Pose) -> (Pose, Vec<f64>, DriveMode) {
        let mut pose = start;
        let r = Reference {
            pose: goal,
            v: 0.0,
            omega: 0.0,
        };
        let env = Surroundings {
            radius: 0.1,
            near: &[],
            neighbours: &[],
        };
        let mut mode = DriveMode::default();
        let mut speeds = Vec::new();
        for _ in 0..2000 {
            let (cmd, _) = drive(&mut mode, pose, &r, 1.0, &env, &DriveParams::default());
            let cmd = Command::new(cmd.v.clamp(-1.0, 1.0), cmd.omega.clamp(-2.0, 2.0));
            speeds.push(cmd.v);
            pose = integrate(pose, cmd, 0.05);
        }
        (pose, speeds, mode)
    }

    #[test]
    fn reaches_a_far_point_behind_it_by_turning_round() {
        let goal = Pose::new(-3.0, 1.0, 0.0);
        let (pose, speeds, mode) = drive_to(Pose::new(0.0, 0.0, 0.0), goal);
        assert!(pose.pos.distance(goal.pos) < 0.05, "{pose:?}");
        assert!(
            speeds[..20].iter().all(|&v| v >= 0.0),
            "should turn, not back up, from 3 m"
        );
        assert_eq!(mode, DriveMode::Park);
        assert!(
            wrap_angle(pose.theta - goal.theta).abs() < 0.05,
            "parked facing {}",
            pose.theta
        );
    }

    #[test]
    fn backs_up_to_a_near_point_behind_facing_its_way() {
        let goal = Pose::new(-1.0, 0.2, 0.0);
        let (pose, speeds, _) = drive_to(Pose::new(0.0, 0.0, 0.0), goal);
        assert!(pose.pos.distance(goal.pos) < 0.05, "{pose:?}");
        assert!(
            speeds[..10].iter().all(|&v| v <= 0.0),
            "should back up: {:?}",
            &speeds[..10]
        );
    }

    #[test]
    fn reaches_a_point_right_beside_it() {
        // Guards the forward/reverse flip-flop on a goal at 90 degrees.
        let goal = Pose::new(0.0, -0.9, 0.0);
        let (pose, _, _) = drive_to(
            Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2 - 0.02),
            goal,
        );
        assert!(pose.pos.distance(goal.pos) < 0.05, "{pose:?}");
    }

    #[test]
    fn a_robot_wedged_between_a_surface_and_a_neighbour_slides_off_the_surface() {
        // field-19 of the battery: a follower touching a disc (0.018 m
        // gap), its leader 0.07 m away on the other side, its slot past
        // both. The neighbour's deflection used to turn the heading back
        // into the disc, where the safety layer allows no speed: stalled.
        use crate::world::{ObstacleId, Primitive};
        let (center, radius) = (Vec2::new(12.8782, -2.8257), 0.7286);
        let pos = Vec2::new(13.71, -2.49);
        let n = (pos - center).normalized_or_zero();
        let near = [SurfacePoint {
            point: center + n * radius,
            obstacle: ObstacleId(0),
            piece: Primitive::Circle { center, radius },
        }];
        let neighbours = [Neighbour {
            id: crate::robot::RobotId(1),
            pos: Vec2::new(14.01, -2.27),
            active: true,
            vel: Vec2::ZERO,
            squad: crate::robot::SquadId(0),
        }];
        let env = Surroundings {
            radius: 0.15,
            near: &near,
            neighbours: &neighbours,
        };
        let to_slot = (Vec2::new(13.2, -1.68) - pos).normalized_or_zero();
        assert!(
            to_slot.dot(n) < 0.0,
            "the slot lies past the disc's tangent"
        );
        let p = DriveParams::default();
        let d = slide(to_slot, 2.0, pos, &env, p.slide_range_m, p.contact_gap_m);
        assert!(d.dot(n) > 0.0, "still into the disc: {d:?}");
    }

    #[test]
    fn a_slot_beside_a_disc_is_driven_to_not_circled() {
        // field-15 of the battery: the slot lies 0.1 m from its follower,
        // straight toward a disc 0.39 m off (the slot itself clear of it
        // by 0.29 m). Sliding along the disc turned the follower aside
        // every time it came near, and it circled the slot for ever.
        use crate::world::{ObstacleId, Primitive};
        let (center, radius) = (Vec2::new(12.5375, 2.0645), 0.608);
        let mut pose = Pose::new(13.05, 1.03, 0.56);
        let slot = Pose::new(13.0, 1.12, 0.59);
        let r = Reference {
            pose: slot,
            v: 0.0,
            omega: 0.0,
        };
        let mut mode = DriveMode::default();
        for _ in 0..200 {
            let n = (pose.pos - center).normalized_or_zero();
            let near = [SurfacePoint {
                point: center + n * radius,
                obstacle: ObstacleId(0),
                piece: Primitive::Circle { center, radius },
            }];
            let env = Surroundings {
                radius: 0.15,
                near: &near,
                neighbours: &[],
            };
            let (cmd, _) = drive(&mut mode, pose, &r, 1.0, &env, &DriveParams::default());
            let cmd = Command::new(cmd.v.clamp(-1.0, 1.0), cmd.omega.clamp(-2.0, 2.0));
            pose = integrate(pose, cmd, 0.05);
        }
        assert!(pose.pos.distance(slot.pos) < 0.03, "{pose:?}");
    }
}
