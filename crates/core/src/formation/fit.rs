//! A formation that fits where the squad waits. A target that stops near
//! an obstacle leaves the leader on it with the heading it came in with,
//! and the slots behind it (eq 15) may lie in the obstacle: the followers
//! press against it and the formation is never restored. At a still
//! target the leader turns, on the spot, to the heading nearest its own
//! whose slots are all clear of what it has seen, and holds it.
//!
//! What it has seen: the hits of its range scans near the target, kept as
//! cells of a small local map (its scan looks ahead; what lies behind it
//! now it saw on the way in).

use std::collections::HashSet;

use crate::geometry::{wrap_angle, Vec2};
use crate::robot::Pose;
use crate::sensing::Beam;

use super::passage::least_scale;
use super::{gradient, Formation};
use crate::navigation::map::ClearanceMap;

/// Side of a cell of the local map, m.
const CELL_M: f64 = 0.1;

/// Headings looked at, a full turn: every 10 degrees.
const HEADINGS: usize = 36;

/// The leader's memory of what it saw near the target, and the heading
/// it chose to wait at.
#[derive(Clone, Debug, Default)]
pub struct RestFit {
    cells: HashSet<(i32, i32)>,
    /// The heading chosen, while the target stays still.
    pub heading: Option<f64>,
    /// The scale chosen with it, where the formation fits at no heading
    /// at its own ([`RestFit::rest_for`]).
    pub scale: Option<f64>,
    /// Whether the slots were taken afresh at it.
    reassigned: bool,
    /// How many cells had been seen when it was chosen.
    seen_at_choice: usize,
    /// The version of the leader's map round the target taken among what
    /// was seen ([`ClearanceMap::version`]).
    mapped: Option<u64>,
    /// When it was taken, s.
    mapped_t: f64,
    /// Where the leader waits, from the target, where the formation fits
    /// at no heading and scale round the target itself ([`SHIFTS_M`]).
    pub offset: Option<Vec2>,
    /// Whether the leader has been within [`ARRIVED_M`] of the still
    /// target: only then may it wait off it.
    pub arrived: bool,
    /// Whether it had when the rest held was chosen.
    arrived_at_choice: bool,
}

/// How far from a still target (m) the leader may wait, nearest first,
/// where its formation fits at no heading and scale round the target (a
/// ring of 20 among discs had three slots inside them at every heading;
/// 1.5 m aside, it fits). Each at eight bearings round the target's own
/// heading. Within the 2 m at which a run counts its leader as at the
/// target ([`crate::navigation::recovery::ARRIVED_M`]).
const SHIFTS_M: [f64; 3] = [0.5, 1.0, 1.5];

/// The farthest from the target (m) the leader's map is taken in
/// ([`RestFit::note_map`]): each take reads every 0.1 m cell of a square
/// this far round it, and a fuzzed formation reaching kilometres had the
/// fuzz run crawl (slots farther out are kept clear of what the scans saw).
const MAP_WITHIN_M: f64 = 30.0;

/// The map is taken in again at most this often, s, while it changes (a
/// sensed map may change every step).
const RETAKE_S: f64 = 1.0;

/// Within this distance of a still target (m) the leader has arrived at
/// it (well inside the default catch radius, 0.3 m).
pub const ARRIVED_M: f64 = 0.1;

fn cell_of(p: Vec2) -> (i32, i32) {
    ((p.x / CELL_M).floor() as i32, (p.y / CELL_M).floor() as i32)
}

impl RestFit {
    /// Notes this scan's hits within `within` m of `centre`.
    pub fn note(&mut self, pose: Pose, scan: &[Beam], centre: Vec2, within: f64) {
        // A hit within `within` of the centre is that near its range too:
        // the others are passed over before any trigonometry.
        let d = pose.pos.distance(centre);
        let near = |b: &&Beam| b.obstacle.is_some() && (b.distance - d).abs() <= within;
        for b in scan.iter().filter(near) {
            let h = pose.pos + Vec2::from_polar(pose.theta + b.bearing, b.distance);
            if h.distance(centre) <= within {
                self.cells.insert(cell_of(h));
            }
        }
    }

    /// The heading (and [`RestFit::scale`]) to wait at: the one held, while
    /// it clears every slot of what has been seen; chosen afresh
    /// ([`RestFit::rest_for`]) when none is held, or when cells seen since
    /// block a slot of the one held, and taken if it blocks fewer (the
    /// followers then take the slots afresh). A rest chosen on arrival was
    /// held for good: a disc seen only once the leader had turned left
    /// slots inside it, and the formation was never restored.
    pub fn choose(
        &mut self,
        formation: &Formation,
        (scale, rotation): (f64, f64),
        at: Pose,
        clear: f64,
        shrink_to: f64,
    ) -> f64 {
        let blocked = |fit: &Self, h: f64, s: f64, off: Option<Vec2>| {
            let pos = at.pos + off.unwrap_or(Vec2::ZERO);
            fit.blocked_slots(formation, (s, rotation), Pose { pos, theta: h }, clear)
        };
        let held = self.heading.map(|h| {
            (
                h,
                blocked(self, h, self.scale.unwrap_or(scale), self.offset),
            )
        });
        match held {
            Some((h, 0)) => return h,
            Some((h, _))
                if self.cells.len() == self.seen_at_choice
                    && self.arrived == self.arrived_at_choice =>
            {
                return h
            }
            _ => {}
        }
        let (h, s, off) = self.rest_for(formation, (scale, rotation), at, clear, shrink_to);
        let off = (off != Vec2::ZERO).then_some(off);
        self.seen_at_choice = self.cells.len();
        self.arrived_at_choice = self.arrived;
        if let Some((old, n)) = held {
            if blocked(self, h, s, off) >= n {
                return old;
            }
            self.reassigned = false;
        }
        self.heading = Some(h);
        self.scale = (s != scale).then_some(s);
        self.offset = off;
        h
    }

    /// Takes the leader's map (`[navigation]`) within `within` m of a
    /// still target at `centre` (at most [`MAP_WITHIN_M`]) among what it
    /// has seen, at time `t`: once a rest, and again when the map has
    /// changed since, at most every [`RETAKE_S`] (a sensed map takes in
    /// what the followers' proximity sensors read): every cell the map has
    /// an obstacle in. What its scans show of the
    /// ground round the target is what lay in view on the way in; a ring's
    /// slots behind the leader fell inside a disc it never faced, and the
    /// formation was never restored. (A sensed map holds only what the
    /// scans showed, so it adds nothing wrong.)
    pub fn note_map(&mut self, map: &ClearanceMap, centre: Vec2, within: f64, t: f64) {
        let due = match self.mapped {
            None => true,
            Some(v) => v != map.version && t - self.mapped_t >= RETAKE_S,
        };
        if !due {
            return;
        }
        (self.mapped, self.mapped_t) = (Some(map.version), t);
        let within = within.min(MAP_WITHIN_M);
        let (lo, hi) = (
            cell_of(centre - Vec2::new(within, within)),
            cell_of(centre + Vec2::new(within, within)),
        );
        for i in lo.0..=hi.0 {
            for j in lo.1..=hi.1 {
                let c = Vec2::new((i as f64 + 0.5) * CELL_M, (j as f64 + 0.5) * CELL_M);
                // The cell's centre nearer an obstacle than half its diagonal:
                // some of it is inside one.
                if c.distance(centre) <= within
                    && map.clearance(c) < CELL_M * std::f64::consts::FRAC_1_SQRT_2
                {
                    self.cells.insert((i, j));
                }
            }
        }
    }

    /// The target moves again: no heading is held (what was seen stays).
    pub fn release(&mut self) {
        self.heading = None;
        self.scale = None;
        self.reassigned = false;
        self.mapped = None;
        self.offset = None;
        self.arrived = false;
        self.arrived_at_choice = false;
    }

    /// Whether the leader, at heading `theta`, has just turned to the
    /// heading held (within `tolerance` rad): true once, when its
    /// followers should take the slots afresh.
    pub fn just_turned(&mut self, theta: f64, tolerance: f64) -> bool {
        let turned = !self.reassigned
            && self
                .heading
                .is_some_and(|h| wrap_angle(h - theta).abs() < tolerance);
        self.reassigned |= turned;
        turned
    }

    /// Whether a surface seen lies within `clear` m of `p`.
    pub fn blocked(&self, p: Vec2, clear: f64) -> bool {
        let r = (clear / CELL_M).ceil() as i32 + 1;
        let (cx, cy) = cell_of(p);
        (-r..=r).any(|dx| {
            (-r..=r).any(|dy| {
                let c = (cx + dx, cy + dy);
                let centre = Vec2::new((c.0 as f64 + 0.5) * CELL_M, (c.1 as f64 + 0.5) * CELL_M);
                // The cell's nearest point to p, within half a cell.
                self.cells.contains(&c) && centre.distance(p) <= clear + 0.5 * CELL_M
            })
        })
    }

    /// Whether the straight way from `a` to `b` crosses a surface seen
    /// (a cell of a hit on it): a slot deep inside a disc is clear of
    /// every hit near it, but not of the disc's near side.
    fn crossed(&self, a: Vec2, b: Vec2) -> bool {
        let n = (a.distance(b) / (0.5 * CELL_M)).ceil() as usize;
        (1..=n).any(|k| {
            let p = a + (b - a) * (k as f64 / n as f64);
            self.cells.contains(&cell_of(p))
        })
    }

    /// How many slots of `formation` (at `scale`, `rotation`) would be
    /// blocked for a leader at `at` with heading `theta`: near a surface
    /// seen, or beyond one from the leader.
    fn blocked_slots(
        &self,
        formation: &Formation,
        (scale, rotation): (f64, f64),
        at: Pose,
        clear: f64,
    ) -> usize {
        self.slot_blocks(formation, (scale, rotation), at, clear)
            .filter(|&b| b)
            .count()
    }

    /// For each slot of `formation` (at `scale`, `rotation`) of a leader
    /// at `at`, whether it is blocked: near a surface seen, or beyond one
    /// from the leader.
    fn slot_blocks<'a>(
        &'a self,
        formation: &'a Formation,
        (scale, rotation): (f64, f64),
        at: Pose,
        clear: f64,
    ) -> impl Iterator<Item = bool> + 'a {
        formation.slots.iter().map(move |&s| {
            let p = gradient::desired_point(at, gradient::commanded(s, scale, rotation));
            self.blocked(p, clear) || self.crossed(at.pos, p)
        })
    }

    /// The heading, scale and offset from the target to wait at: the
    /// heading nearest the target's own that clears every slot at the
    /// formation's scale; where none does, the largest scale, in tenths
    /// down to `shrink_to` of it (and no nearer together than two robots'
    /// `clear`), at which one does; where none does, once the leader has
    /// [`RestFit::arrived`], the same at the nearest of [`SHIFTS_M`] aside
    /// whose way from the target is clear; else the heading with the
    /// fewest slots blocked, at its own scale, on the target.
    pub fn rest_for(
        &self,
        formation: &Formation,
        (scale, rotation): (f64, f64),
        at: Pose,
        clear: f64,
        shrink_to: f64,
    ) -> (f64, f64, Vec2) {
        let least = least_scale(formation, scale, shrink_to, clear);
        let scales = std::iter::once(scale).chain(
            (1..10)
                .map(|k| scale * (1.0 - 0.1 * k as f64))
                .take_while(|&s| s >= least - 1e-12),
        );
        let fit_at = |pos: Vec2| {
            scales.clone().find_map(|s| {
                let from = Pose { pos, ..at };
                (self.clear_heading(formation, (s, rotation), from, clear)).map(|h| (h, s))
            })
        };
        if let Some((h, s)) = fit_at(at.pos) {
            return (h, s, Vec2::ZERO);
        }
        let bearings = (0..8).map(|k| at.theta + k as f64 * std::f64::consts::FRAC_PI_4);
        let shifts = SHIFTS_M
            .iter()
            .flat_map(|&r| bearings.clone().map(move |b| Vec2::from_polar(b, r)))
            .filter(|&off| self.arrived && !self.blocked(at.pos + off, clear))
            .filter(|&off| !self.crossed(at.pos, at.pos + off));
        for off in shifts {
            if let Some((h, s)) = fit_at(at.pos + off) {
                return (h, s, off);
            }
        }
        let full = self.heading_for(formation, (scale, rotation), at, clear);
        (full, scale, Vec2::ZERO)
    }

    /// The heading nearest `at`'s own, outward in steps of 10 degrees, at
    /// which no slot is blocked, if one is.
    fn clear_heading(
        &self,
        formation: &Formation,
        (scale, rotation): (f64, f64),
        at: Pose,
        clear: f64,
    ) -> Option<f64> {
        let free = |theta: f64| {
            let pose = Pose { theta, ..at };
            !(self.slot_blocks(formation, (scale, rotation), pose, clear)).any(|b| b)
        };
        (0..HEADINGS)
            .map(|k| wrap_angle(at.theta + heading_offset(k)))
            .find(|&h| free(h))
    }

    /// The heading to wait at for a leader at `at`: its own if every slot
    /// is clear by `clear` m, else the nearest to it with the fewest slots
    /// blocked (none, where one exists).
    pub fn heading_for(
        &self,
        formation: &Formation,
        scale_rotation: (f64, f64),
        at: Pose,
        clear: f64,
    ) -> f64 {
        let count =
            |theta: f64| self.blocked_slots(formation, scale_rotation, Pose { theta, ..at }, clear);
        let mut best = (count(at.theta), 0.0, at.theta);
        if best.0 == 0 {
            return at.theta;
        }
        for k in 1..HEADINGS {
            let off = heading_offset(k);
            let theta = wrap_angle(at.theta + off);
            let n = count(theta);
            if n < best.0 {
                best = (n, off.abs(), theta);
                if n == 0 {
                    break;
                }
            }
        }
        best.2
    }
}

/// The `k`th heading looked at, from the leader's own: outward, 0, +10,
/// -10, +20, ... degrees.
fn heading_offset(k: usize) -> f64 {
    let step = k.div_ceil(2) as f64 * std::f64::consts::TAU / HEADINGS as f64;
    if k % 2 == 1 {
        step
    } else {
        -step
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::{Shape, Slot};
    use crate::sensing::RangeSensor;
    use crate::world::{Obstacle, World};

    #[test]
    fn a_disc_behind_the_leader_turns_it_to_a_heading_that_fits() {
        // A leader at the origin heading east; a disc where its triangle's
        // left rear slots would be.
        let world = World::new(vec![Obstacle::Circle {
            center: Vec2::new(-1.2, 0.8),
            radius: 0.5,
        }]);
        let f = Formation::build("triangle", &Shape::Triangle, 5, 1.0);
        let mut fit = RestFit::default();
        let sensor = RangeSensor {
            rays: 181,
            fov: std::f64::consts::PI,
            max_range: 6.0,
        };
        // It saw the disc on the way in, facing west of it, then east.
        let mut scan = Vec::new();
        for theta in [std::f64::consts::PI, 0.0] {
            let pose = Pose::new(0.0, 0.0, theta);
            sensor.scan(&world, pose, &mut scan);
            fit.note(pose, &scan, Vec2::ZERO, 4.0);
        }
        let at = Pose::new(0.0, 0.0, 0.0);
        let clear = 0.25;
        assert!(fit.blocked_slots(&f, (1.0, 0.0), at, clear) > 0);
        let h = fit.heading_for(&f, (1.0, 0.0), at, clear);
        assert!(h.abs() > 0.1, "it turns: {h}");
        assert_eq!(
            fit.blocked_slots(&f, (1.0, 0.0), Pose { theta: h, ..at }, clear),
            0
        );
        // Nothing seen: it keeps its heading.
        let empty = RestFit::default();
        assert_eq!(empty.heading_for(&f, (1.0, 0.0), at, clear), 0.0);
    }

    #[test]
    fn a_disc_on_the_map_but_never_in_view_is_kept_clear_at_rest() {
        // The same disc behind the leader, never in its scans: nothing seen
        // blocks its slots, and the rest is chosen at its own heading;
        // once its map is taken in, the rest held is chosen again and it
        // turns to a heading whose slots are clear (a second call adds
        // nothing).
        let world = World::new(vec![Obstacle::Circle {
            center: Vec2::new(-1.2, 0.8),
            radius: 0.5,
        }]);
        let region = crate::geometry::Aabb {
            min: Vec2::new(-10.0, -10.0),
            max: Vec2::new(10.0, 10.0),
        };
        let map = ClearanceMap::of(&world, region, 3.0);
        let f = Formation::build("triangle", &Shape::Triangle, 5, 1.0);
        let (at, clear) = (Pose::new(0.0, 0.0, 0.0), 0.25);
        let mut fit = RestFit::default();
        assert_eq!(
            fit.choose(&f, (1.0, 0.0), at, clear, 0.6),
            0.0,
            "nothing seen"
        );
        fit.note_map(&map, Vec2::ZERO, 4.0, 0.0);
        let cells = fit.cells.len();
        assert!(cells > 0 && fit.blocked_slots(&f, (1.0, 0.0), at, clear) > 0);
        let h = fit.choose(&f, (1.0, 0.0), at, clear, 0.6);
        assert!(h.abs() > 0.1, "it turns: {h}");
        let s = fit.scale.unwrap_or(1.0);
        assert_eq!(
            fit.blocked_slots(&f, (s, 0.0), Pose { theta: h, ..at }, clear),
            0
        );
        fit.note_map(&map, Vec2::ZERO, 4.0, 0.0);
        assert_eq!(fit.cells.len(), cells);
    }

    /// What a leader at the origin saw of `world`, facing each of
    /// `headings` in turn.
    fn seen(world: &World, headings: &[f64]) -> RestFit {
        let mut fit = RestFit::default();
        let mut scan = Vec::new();
        let sensor = RangeSensor {
            rays: 181,
            fov: std::f64::consts::PI,
            max_range: 6.0,
        };
        for &theta in headings {
            let pose = Pose::new(0.0, 0.0, theta);
            sensor.scan(world, pose, &mut scan);
            fit.note(pose, &scan, Vec2::ZERO, 6.0);
        }
        fit
    }

    #[test]
    fn a_slot_deep_inside_a_disc_seen_from_one_side_is_blocked() {
        // field-44, seed 4: a slot 0.24 m from the centre of a disc of
        // 0.63 m, 0.39 m from its surface, was taken for clear: no hit
        // lies within a robot's clearance of it. The disc's near side
        // lies between it and the leader.
        let world = World::new(vec![Obstacle::Circle {
            center: Vec2::new(2.0, 0.0),
            radius: 0.63,
        }]);
        let fit = seen(&world, &[0.0]);
        let inside = Vec2::new(2.1, 0.0);
        assert!(!fit.blocked(inside, 0.25), "no hit near it");
        assert!(fit.crossed(Vec2::ZERO, inside));
        assert!(!fit.crossed(Vec2::ZERO, Vec2::new(0.0, 1.5)));
        // A custom formation with one slot there counts it blocked.
        let f = Formation::build("one", &Shape::Custom(vec![Slot::new(2.1, 0.0)]), 1, 1.0);
        assert_eq!(
            fit.blocked_slots(&f, (1.0, 0.0), Pose::new(0.0, 0.0, 0.0), 0.25),
            1
        );
    }

    #[test]
    fn where_no_heading_fits_the_formation_shrinks_to_wait() {
        // A ring of discs round the leader, 2.4 m off: a triangle 2 m deep
        // fits at no heading at its own scale, and fits at 0.8 of it.
        let world = World::new(
            (0..12)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 12.0;
                    Obstacle::Circle {
                        center: Vec2::from_polar(a, 2.6),
                        radius: 0.7,
                    }
                })
                .collect(),
        );
        let fit = seen(&world, &[0.0, std::f64::consts::PI]);
        let f = Formation::build("triangle", &Shape::Triangle, 5, 1.0);
        let at = Pose::new(0.0, 0.0, 0.0);
        let (h, s, _) = fit.rest_for(&f, (1.0, 0.0), at, 0.25, 0.6);
        assert!((0.6..1.0).contains(&s), "shrunk: {s}");
        assert_eq!(
            fit.blocked_slots(&f, (s, 0.0), Pose { theta: h, ..at }, 0.25),
            0
        );
        // Not allowed to shrink: its own scale, the fewest blocked.
        let (_, s1, _) = fit.rest_for(&f, (1.0, 0.0), at, 0.25, 1.0);
        assert_eq!(s1, 1.0);
    }

    #[test]
    fn blocked_is_within_the_clearance_of_a_seen_surface() {
        let mut fit = RestFit::default();
        fit.cells.insert(cell_of(Vec2::new(1.0, 1.0)));
        assert!(fit.blocked(Vec2::new(1.2, 1.0), 0.25));
        assert!(!fit.blocked(Vec2::new(1.6, 1.0), 0.25));
    }

    #[test]
    fn where_it_fits_nowhere_round_the_target_the_leader_waits_beside_it() {
        // A ring of 12 round a still target at the origin, a disc of 1 m
        // on its east side: some slot lies in or near the disc at every
        // heading, and at every scale down to 0.6, on the target itself.
        // Arrived, the leader waits aside, west, where one fits.
        let f = Formation::build("ring", &Shape::Ring, 12, 1.0);
        let reach = f.reach();
        let world = World::new(vec![Obstacle::Circle {
            center: Vec2::new(reach, 0.0),
            radius: 1.0,
        }]);
        let region = crate::geometry::Aabb {
            min: Vec2::new(-10.0, -10.0),
            max: Vec2::new(10.0, 10.0),
        };
        let map = ClearanceMap::of(&world, region, 3.0);
        let (at, clear) = (Pose::new(0.0, 0.0, 0.0), 0.25);
        let mut fit = RestFit::default();
        fit.note_map(&map, Vec2::ZERO, reach + 2.0, 0.0);
        fit.choose(&f, (1.0, 0.0), at, clear, 0.6);
        assert_eq!(fit.offset, None, "not arrived: on the target");
        let s = fit.scale.unwrap_or(1.0);
        let h = fit.heading.unwrap();
        assert!(fit.blocked_slots(&f, (s, 0.0), Pose { theta: h, ..at }, clear) > 0);
        fit.arrived = true;
        let h = fit.choose(&f, (1.0, 0.0), at, clear, 0.6);
        let off = fit.offset.expect("it waits aside");
        assert!(off.length() <= 1.5 + 1e-9 && off.x < 0.0, "{off:?}");
        let s = fit.scale.unwrap_or(1.0);
        let pose = Pose::new(off.x, off.y, h);
        assert_eq!(fit.blocked_slots(&f, (s, 0.0), pose, clear), 0);
        // The target moves again: nothing held.
        fit.release();
        assert_eq!((fit.offset, fit.arrived), (None, false));
    }

    #[test]
    fn the_map_is_taken_in_near_the_target_and_not_every_step() {
        // Discs 10 m and 40 m from the target; a formation said to reach
        // a kilometre: only the near disc is taken in (a square 2 km
        // across, cell by cell, had a fuzzed run crawl). The map changed,
        // it is taken again only a second after the last take.
        let world = World::new(vec![
            Obstacle::Circle {
                center: Vec2::new(10.0, 0.0),
                radius: 0.5,
            },
            Obstacle::Circle {
                center: Vec2::new(40.0, 0.0),
                radius: 0.5,
            },
        ]);
        let region = crate::geometry::Aabb {
            min: Vec2::new(-50.0, -50.0),
            max: Vec2::new(50.0, 50.0),
        };
        let mut map = ClearanceMap::of(&world, region, 3.0);
        let mut fit = RestFit::default();
        fit.note_map(&map, Vec2::ZERO, 1000.0, 0.0);
        assert!(fit.blocked(Vec2::new(10.0, 0.0), 0.1), "the near disc");
        assert!(!fit.blocked(Vec2::new(40.0, 0.0), 0.1), "beyond 30 m");
        let first = map.version;
        map.lower_round(Vec2::new(-10.0, 0.5));
        assert!(map.version > first);
        fit.note_map(&map, Vec2::ZERO, 1000.0, 0.5);
        assert_eq!(fit.mapped, Some(first), "not again within a second");
        fit.note_map(&map, Vec2::ZERO, 1000.0, 1.0);
        assert_eq!(fit.mapped, Some(map.version), "taken again");
    }
}
