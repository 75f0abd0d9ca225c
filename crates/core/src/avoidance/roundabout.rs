//! Squads meeting from many sides (issue #16): a roundabout. Every leader
//! hears where the others are bound (an [`Intent`]: where its leader is,
//! where its target is, how wide its squad is). Where the straight ways of
//! three squads or more cross one another, each leader whose way crosses
//! the others' takes the ring round the centre of those crossings, counter-
//! clockwise (the centre kept on its left, as right-hand traffic does), and
//! leaves it where the way to its target no longer cuts the ring: squads
//! that met at one point follow one another round the ring instead.
//!
//! Two squads head on (their ways within 35 degrees of opposite, each
//! ahead of the other, no third squad as near) pass side by side: each
//! keeps to its right by half of what their widths still need
//! ([`pass_right`]), so that neither threads its squad through the other.
//! Both leaders measure the same offset between them, so they agree on
//! the side without a word: each with the other on its left, unless the
//! other is already more than half of the way past on its right.
//!
//! Squads meet where their ways cross if they come there at about one time
//! (at one speed). Every leader that hears the same squads finds the same
//! ring: its centre is the mean of where they meet, its size set by how
//! many squads and how wide.

use crate::geometry::Vec2;
use crate::robot::SquadId;

/// Where a squad is bound, as the other leaders hear it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intent {
    pub squad: SquadId,
    /// Its leader's position, and its target's.
    pub from: Vec2,
    pub to: Vec2,
    /// How far its robots reach from its leader, m.
    pub radius: f64,
}

/// A roundabout: traffic keeps `centre` on its left at `radius` m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ring {
    pub centre: Vec2,
    pub radius: f64,
}

/// How far a leader hears the others' intents, m.
pub const HEARING_M: f64 = 60.0;

/// The fewest squads whose ways cross that make a roundabout.
pub const MIN_SQUADS: usize = 3;

/// Two squads whose ways cross come there at about one time when their
/// distances to the crossing differ by no more than their widths and
/// this, m.
const SLACK_M: f64 = 4.0;

/// Room on the ring for each squad, as a multiple of its width.
const ROOM: f64 = 1.2;

/// Where the ways `a` and `b` (from, to) cross, if they do.
fn crossing(a: (Vec2, Vec2), b: (Vec2, Vec2)) -> Option<Vec2> {
    let (r, s) = (a.1 - a.0, b.1 - b.0);
    let den = r.cross(s);
    if den.abs() < 1e-9 {
        return None;
    }
    let q = b.0 - a.0;
    let (t, u) = (q.cross(s) / den, q.cross(r) / den);
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then(|| a.0 + r * t)
}

/// Where squads `a` and `b` meet: where their ways cross, if they come
/// there at about one time (at one speed: within their widths and
/// [`SLACK_M`] of one another along their ways).
fn meet(a: &Intent, b: &Intent) -> Option<Vec2> {
    crossing((a.from, a.to), (b.from, b.to)).filter(|x| {
        (x.distance(a.from) - x.distance(b.from)).abs() <= 2.0 * (a.radius + b.radius) + SLACK_M
    })
}

/// The ring of the squads whose ways cross `own`'s, among `heard` (the
/// other squads): `None` unless [`MIN_SQUADS`] or more ways, `own`'s
/// with them, cross.
pub fn ring(own: &Intent, heard: &[Intent]) -> Option<Ring> {
    // Those whose ways meet `own`'s, looked at again rather than kept: a
    // plan allocates nothing.
    let member = |o: &&Intent| meet(own, o).is_some();
    let members = || heard.iter().filter(member);
    if 1 + members().count() < MIN_SQUADS {
        return None;
    }
    let (mut sum, mut n) = (Vec2::ZERO, 0usize);
    let mut add = |x: Option<Vec2>| {
        if let Some(x) = x {
            sum += x;
            n += 1;
        }
    };
    for (k, a) in heard.iter().enumerate().filter(|(_, o)| member(o)) {
        add(meet(own, a));
        for b in heard[k + 1..].iter().filter(member) {
            add(meet(a, b));
        }
    }
    let widths: f64 = 2.0 * own.radius + members().map(|i| 2.0 * i.radius).sum::<f64>();
    let widest = members().map(|i| i.radius).fold(own.radius, f64::max);
    Some(Ring {
        centre: sum * (1.0 / n as f64),
        radius: (ROOM * widths / std::f64::consts::TAU).max(widest + 1.0),
    })
}

/// The point a leader at `pos` bound for `target` steers for, `ahead` m
/// on, round `ring` counter-clockwise; `None` where its way to the target
/// does not cut the ring (it goes straight).
pub fn steer(ring: &Ring, pos: Vec2, target: Vec2, ahead: f64) -> Option<Vec2> {
    let (c, r) = (ring.centre, ring.radius);
    let to = target - pos;
    let off = pos - c;
    let d = off.length();
    // The way ahead cuts the ring: its nearest point to the centre lies
    // ahead, within the ring, and short of the target.
    let along = (c - pos).dot(to.normalized_or_zero());
    let nearest = pos + to.normalized_or_zero() * along.clamp(0.0, to.length());
    if nearest.distance(c) >= r || along <= 0.0 {
        return None;
    }
    if d > r + 1e-6 {
        // Outside: for the tangent point that keeps the centre on the
        // left, turn right of the centre's direction by asin(r / d).
        let half = (r / d).asin();
        let dir = (c - pos).normalized_or_zero().rotated(-half);
        return Some(pos + dir * ahead);
    }
    // On the ring: on round it, counter-clockwise.
    let at = if d > 1e-9 {
        off * (r / d)
    } else {
        Vec2::new(r, 0.0)
    };
    Some(c + at.rotated(ahead / r))
}

/// Two ways are head on when their directions are within this of
/// opposite (cosine of 35 degrees).
const HEAD_ON_COS: f64 = 0.82;

/// Room kept between two squads passing head on, m.
const PASSING_ROOM_M: f64 = 0.3;

/// The point a leader at `own.from`, steering for `toward`, makes for to
/// pass the nearest squad of `heard` coming head on: `ahead` m on, moved
/// to the side by its half of what the two squads' widths still need.
/// `None` when no squad comes head on, or they already pass clear, or a
/// third squad is as near as that one (traffic of more than two is the
/// ring's, or the robots' own avoidance's), or the ground between them is
/// not `open` (asked with the other's position and the room the two need
/// either side of the way between them: a gap or a corridor between them
/// is the lanes' ([`crate::avoidance::crossing`])).
pub fn pass_right(
    own: &Intent,
    toward: Vec2,
    heard: &[Intent],
    ahead: f64,
    open: impl Fn(Vec2, f64) -> bool,
) -> Option<Vec2> {
    let u = (toward - own.from).normalized_or_zero();
    let right = Vec2::new(u.y, -u.x);
    let reach = own.from.distance(own.to);
    let head_on = |b: &Intent| {
        let v = (b.to - b.from).normalized_or_zero();
        let rel = b.from - own.from;
        let along = u.dot(rel);
        // Ahead of each other, nearly opposite, short of own target.
        u.dot(v) < -HEAD_ON_COS && along > 0.0 && v.dot(-rel) > 0.0 && along < reach + b.radius
    };
    let (k, b) = (heard.iter().enumerate())
        .filter(|(_, b)| head_on(b))
        .min_by(|a, b| {
            own.from
                .distance(a.1.from)
                .total_cmp(&own.from.distance(b.1.from))
        })?;
    let near = own.from.distance(b.from);
    let third = (heard.iter().enumerate())
        .any(|(j, c)| j != k && own.from.distance(c.from) <= near + c.radius);
    let need = own.radius + b.radius + PASSING_ROOM_M;
    if third || !open(b.from, need) {
        return None;
    }
    let lateral = right.dot(b.from - own.from);
    // Both measure one lateral offset (how far the other is on one's
    // right, m): each passes with the other on its left unless the other
    // is already more than half of the way past on its right.
    let shift = if lateral > 0.5 * need {
        -(need - lateral).max(0.0)
    } else {
        need + lateral
    };
    (shift.abs() > 1e-3).then(|| own.from + u * ahead + right * (0.5 * shift))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn squads(k: usize, distance: f64) -> Vec<Intent> {
        (0..k)
            .map(|j| {
                let b = std::f64::consts::TAU * j as f64 / k as f64;
                let from = Vec2::from_angle(b) * distance;
                Intent {
                    squad: SquadId(j as u32),
                    from,
                    to: -from,
                    radius: 1.5,
                }
            })
            .collect()
    }

    #[test]
    fn squads_from_every_side_share_one_ring_round_their_meeting_point() {
        for k in [3, 4, 8, 16] {
            let all = squads(k, 20.0);
            let rings: Vec<Ring> = (0..k)
                .map(|j| {
                    let others: Vec<Intent> = all
                        .iter()
                        .filter(|o| o.squad.0 != j as u32)
                        .copied()
                        .collect();
                    ring(&all[j], &others).expect("a ring")
                })
                .collect();
            for r in &rings {
                assert!(r.centre.length() < 1e-9, "{k}: {r:?}");
                assert!((r.radius - rings[0].radius).abs() < 1e-12);
                // Room for every squad's width round it.
                assert!(std::f64::consts::TAU * r.radius >= k as f64 * 3.0);
            }
        }
        // Two squads make no roundabout.
        let two = squads(2, 20.0);
        assert_eq!(ring(&two[0], &two[1..]), None);
        // Nor do three whose ways cross where they come at different
        // times: one of them 20 m further back.
        let mut late = squads(3, 20.0);
        late[2].from = late[2].from * 2.0;
        assert_eq!(ring(&late[0], &late[1..]), None);
    }

    #[test]
    fn squads_head_on_each_keep_right_by_half_of_what_they_need() {
        let a = Intent {
            squad: SquadId(0),
            from: Vec2::new(-10.0, 0.0),
            to: Vec2::new(10.0, 0.0),
            radius: 1.5,
        };
        let b = Intent {
            squad: SquadId(1),
            from: a.to,
            to: a.from,
            radius: 1.0,
        };
        // On one line: each moves right (a bound east: south) by half of
        // 1.5 + 1.0 + the room.
        let need = 2.5 + PASSING_ROOM_M;
        let pa = pass_right(&a, a.to, &[b], 2.0, |_, _| true).unwrap();
        let pb = pass_right(&b, b.to, &[a], 2.0, |_, _| true).unwrap();
        assert!(
            (pa - Vec2::new(-8.0, -0.5 * need)).length() < 1e-12,
            "{pa:?}"
        );
        assert!((pb - Vec2::new(8.0, 0.5 * need)).length() < 1e-12, "{pb:?}");
        // Already their widths apart (here the other on the right): nothing.
        let apart = Intent {
            from: Vec2::new(10.0, -need),
            to: Vec2::new(-10.0, -need),
            ..b
        };
        assert_eq!(pass_right(&a, a.to, &[apart], 2.0, |_, _| true), None);
        // Most of the way to passing with the other on the right: on to
        // the left, by the half of what is missing.
        let left = Intent {
            from: Vec2::new(10.0, -0.8 * need),
            to: Vec2::new(-10.0, -0.8 * need),
            ..b
        };
        let p = pass_right(&a, a.to, &[left], 2.0, |_, _| true).unwrap();
        assert!((p.y - 0.1 * need).abs() < 1e-12, "{p:?}");
        // Most of the way on the right (the other on the left): on right.
        let right = Intent {
            from: Vec2::new(10.0, 0.8 * need),
            to: Vec2::new(-10.0, 0.8 * need),
            ..b
        };
        let p = pass_right(&a, a.to, &[right], 2.0, |_, _| true).unwrap();
        assert!((p.y + 0.1 * need).abs() < 1e-12, "{p:?}");
        // Behind, beyond the target, or crossing at right angles: nothing.
        let behind = Intent {
            from: Vec2::new(-15.0, 0.0),
            to: Vec2::new(-30.0, 0.0),
            ..b
        };
        let beyond = Intent {
            from: Vec2::new(30.0, 0.0),
            to: Vec2::new(12.0, 0.0),
            ..b
        };
        let across = Intent {
            from: Vec2::new(0.0, 10.0),
            to: Vec2::new(0.0, -10.0),
            ..b
        };
        for o in [behind, beyond, across] {
            assert_eq!(pass_right(&a, a.to, &[o], 2.0, |_, _| true), None, "{o:?}");
        }
        // A third squad as near as the one head on: not two squads alone.
        let third = Intent {
            squad: SquadId(2),
            from: Vec2::new(0.0, 12.0),
            to: Vec2::new(0.0, -12.0),
            ..b
        };
        assert_eq!(pass_right(&a, a.to, &[b, third], 2.0, |_, _| true), None);
        let far = Intent {
            from: Vec2::new(0.0, 40.0),
            ..third
        };
        let open = |_, _| true;
        assert_eq!(pass_right(&a, a.to, &[b, far], 2.0, open), Some(pa));
        // Ground between them that is not open (a wall with a gap): the
        // lanes', not this.
        let asked = std::cell::Cell::new(None);
        let walled = |at: Vec2, room: f64| {
            asked.set(Some((at, room)));
            false
        };
        assert_eq!(pass_right(&a, a.to, &[b], 2.0, walled), None);
        assert_eq!(asked.get(), Some((b.from, need)));
    }

    #[test]
    fn the_ring_is_taken_counter_clockwise_and_left_toward_the_target() {
        let ring = Ring {
            centre: Vec2::ZERO,
            radius: 4.0,
        };
        // From the west, bound east: the centre kept on the left, it
        // passes south of it.
        let p = steer(&ring, Vec2::new(-20.0, 0.0), Vec2::new(20.0, 0.0), 1.0).unwrap();
        assert!(p.y < 0.0, "{p:?}");
        // On the ring at its south point, bound east: on round, east and
        // north (counter-clockwise).
        let q = steer(&ring, Vec2::new(0.0, -4.0), Vec2::new(20.0, -6.0), 1.0);
        assert_eq!(q, None, "the way out is clear of the ring");
        let q = steer(&ring, Vec2::new(0.0, -4.0), Vec2::new(-20.0, 0.5), 1.0).unwrap();
        assert!(q.x > 0.0 && q.y > -4.0, "{q:?}");
        // A way that misses the ring goes straight.
        assert_eq!(
            steer(&ring, Vec2::new(-20.0, 6.0), Vec2::new(20.0, 6.0), 1.0),
            None
        );
    }
}
