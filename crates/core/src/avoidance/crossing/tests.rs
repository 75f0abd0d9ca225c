use super::*;
use crate::sensing::RangeSensor;
use crate::world::{Obstacle, World};

/// Two discs of 1 m at x = 5, `gap` apart across y = 0.
pub(super) fn two_circles(gap: f64) -> World {
    let r = 1.0;
    World::new(vec![
        Obstacle::Circle {
            center: Vec2::new(5.0, r + gap / 2.0),
            radius: r,
        },
        Obstacle::Circle {
            center: Vec2::new(5.0, -r - gap / 2.0),
            radius: r,
        },
    ])
}

/// The leader's scan of the crossing tests: 181 rays over a half turn.
pub(super) fn scan(world: &World, pose: Pose) -> Vec<Beam> {
    let mut out = Vec::new();
    RangeSensor {
        rays: 181,
        fov: std::f64::consts::PI,
        max_range: 6.0,
    }
    .scan(world, pose, &mut out);
    out
}

#[test]
fn bottleneck_of_two_circles_is_found() {
    let w = two_circles(0.8);
    let pose = Pose::new(1.5, 0.3, 0.1);
    let gaps = gaps_in_scan(pose, &scan(&w, pose));
    assert_eq!(gaps.len(), 1);
    let g = gaps[0];
    // The true bottleneck is 0.8 m wide at (5, 0); rays sample it.
    assert!((g.width - 0.8).abs() < 0.1, "{g:?}");
    assert!(g.mid.distance(Vec2::new(5.0, 0.0)) < 0.1, "{g:?}");
    assert!(g.normal.dot(Vec2::new(1.0, 0.0)) > 0.99);
    assert!((g.mid - (g.c + g.b) * 0.5).length() < 1e-9);
}

/// What the crossing tests' squad may cross in: a travel formation whose
/// corridor is `corridor_half` m either side (robots of 0.15 m, the
/// default margin), and the line. The table lives for the test run.
pub(super) fn fit(corridor_half: f64) -> PassageFit<'static> {
    use crate::formation::{Formation, Shape, Slot};
    let w = corridor_half - 0.25;
    let wide = Shape::Custom(vec![
        Slot::new(w.hypot(1.0), std::f64::consts::PI - (w.atan2(1.0))),
        Slot::new(w.hypot(1.0), -(std::f64::consts::PI - w.atan2(1.0))),
    ]);
    let table: &'static [Formation] = Box::leak(Box::new([
        Formation::build("wide", &wide, 2, 1.0),
        Formation::build("line", &Shape::Line, 2, 1.0),
    ]));
    PassageFit {
        table,
        travel: Commanded {
            formation: 0,
            scale: 1.0,
            rotation: 0.0,
        },
        list: &[1],
        crossing: 1,
        radius: 0.15,
        margin: 0.1,
        shrink_to: 1.0,
    }
}

/// The crossing tests' leader: target at (12, 0), a 1.3 m half-corridor.
pub(super) fn input<'a>(
    pose: Pose,
    scan: &'a [Beam],
    t: f64,
    followers: &'a [Vec2],
) -> PilotInput<'a> {
    PilotInput {
        t,
        pose,
        radius: 0.15,
        scan,
        target: Vec2::new(12.0, 0.0),
        corridor_half: 1.3,
        fit: fit(1.3),
        followers,
        neighbours: &[],
        route: None,
        map: None,
        squad: crate::robot::SquadId(0),
        claims: &[],
        target_still: true,
    }
}

#[test]
fn a_gap_passable_only_as_read_from_afar_starts_no_crossing() {
    // 0.45 m between two discs reads wider from off the gap's axis,
    // but not wider by more than the sensor's resolution there allows.
    let w = two_circles(0.45);
    let p = CrossingParams::default();
    let mut c = Crossing::default();
    let far = Pose::new(1.3, -0.8, 0.2);
    let s = scan(&w, far);
    let read = gaps_in_scan(far, &s)[0];
    assert!(read.width >= 0.5, "it reads passable: {read:?}");
    assert!(read.least_width(far.pos, ray_spacing(&s)) < 0.5);
    for k in 0..5 {
        let plan = c.plan(&input(far, &s, k as f64 * 0.05, &[]), &p);
        assert!(
            plan.formation.is_none() && plan.events.is_empty(),
            "{plan:?}"
        );
    }
    assert_eq!(c.stage, Stage::Free);
}

#[test]
fn a_line_refused_on_approach_is_held_for_the_hold_time() {
    // A gap passable for certain from afar (0.7 m) that turns out
    // too narrow on approach (the same pair, 0.45 m: a surface the
    // rays had missed): refused, with the line held.
    let p = CrossingParams::default();
    let mut c = Crossing::default();
    let far = Pose::new(2.0, 0.0, 0.0);
    let s = scan(&two_circles(0.7), far);
    let mut started = None;
    for k in 0..3 {
        let t = k as f64 * 0.05;
        let plan = c.plan(&input(far, &s, t, &[]), &p);
        if plan.events.iter().any(|e| {
            matches!(
                e,
                CrossingEvent::Started {
                    formation: Some(_),
                    ..
                }
            )
        }) {
            started = Some(t);
        }
    }
    let t0 = started.expect("passable for certain: a line crossing starts");
    let near = Pose::new(3.6, 0.0, 0.0);
    let s = scan(&two_circles(0.45), near);
    let plan = c.plan(&input(near, &s, t0 + 0.05, &[]), &p);
    assert!(plan
        .events
        .iter()
        .any(|e| matches!(e, CrossingEvent::Refused { .. })));
    assert!(
        plan.formation.is_some(),
        "the line is held past the refusal"
    );
    let later = |t: f64, c: &mut Crossing| c.plan(&input(near, &s, t, &[]), &p).formation.is_some();
    assert!(later(t0 + p.hold_s - 0.05, &mut c), "still within the hold");
    assert!(
        !later(t0 + p.hold_s, &mut c),
        "back to cruise once the hold is over"
    );
}

#[test]
fn narrow_gap_toward_target_starts_a_line_crossing_after_confirmation() {
    let w = two_circles(0.8);
    let pose = Pose::new(2.0, 0.0, 0.0);
    let s = scan(&w, pose);
    let mut c = Crossing::default();
    let p = CrossingParams::default();
    for k in 0..2 {
        let plan = c.plan(&input(pose, &s, k as f64 * 0.05, &[]), &p);
        assert!(plan.formation.is_none());
    }
    let plan = c.plan(&input(pose, &s, 0.1, &[]), &p);
    assert!(plan.formation.is_some());
    assert!(matches!(
        plan.events[..],
        [CrossingEvent::Started {
            formation: Some(_),
            ..
        }]
    ));
    assert_eq!(c.stage, Stage::Approach);
}

#[test]
fn gap_narrower_than_a_robot_is_refused() {
    let w = two_circles(0.3);
    let pose = Pose::new(2.0, 0.0, 0.0);
    let s = scan(&w, pose);
    let mut c = Crossing::default();
    let plan = c.plan(&input(pose, &s, 0.0, &[]), &CrossingParams::default());
    assert!(matches!(plan.events[0], CrossingEvent::Refused { .. }));
    assert!(
        matches!(plan.goal, Goal::Waypoint(_)),
        "must look for another way"
    );
    assert_eq!(c.stage, Stage::Free);
}

#[test]
fn gap_off_to_the_side_is_ignored() {
    let w = World::new(vec![
        Obstacle::Circle {
            center: Vec2::new(4.0, 4.0),
            radius: 1.0,
        },
        Obstacle::Circle {
            center: Vec2::new(4.0, 6.8),
            radius: 1.0,
        },
    ]);
    let pose = Pose::new(2.0, 0.0, 0.0);
    let s = scan(&w, pose);
    let mut c = Crossing::default();
    for k in 0..5 {
        let plan = c.plan(&input(pose, &s, k as f64, &[]), &CrossingParams::default());
        assert_eq!(plan.goal, Goal::Target);
        assert!(plan.events.is_empty());
    }
}

#[test]
fn lone_obstacle_in_the_way_gives_a_detour() {
    let w = World::new(vec![Obstacle::Circle {
        center: Vec2::new(5.0, 0.0),
        radius: 1.0,
    }]);
    let pose = Pose::new(2.0, 0.0, 0.0);
    let s = scan(&w, pose);
    let b = detour_bearing(pose, &s, &[], Vec2::new(12.0, 0.0), 1.3, 6.0, None).unwrap();
    // Clear of the circle: the corridor's edge passes outside it.
    let d = Vec2::from_angle(b);
    let centre = Vec2::new(3.0, 0.0);
    assert!(centre.cross(d).abs() >= 1.3 + 1.0 - 0.05, "bearing {b}");
}

#[test]
fn crossing_ends_only_when_followers_are_through() {
    let w = two_circles(0.8);
    let mut c = Crossing::default();
    let p = CrossingParams::default();
    let pose = Pose::new(2.0, 0.0, 0.0);
    let s = scan(&w, pose);
    for k in 0..3 {
        c.plan(&input(pose, &s, k as f64 * 0.05, &[]), &p);
    }
    assert_eq!(c.stage, Stage::Approach);
    let ahead = Pose::new(8.0, 0.0, 0.0);
    let s2 = scan(&w, ahead);
    let behind = [Vec2::new(4.0, 0.0)];
    c.plan(&input(ahead, &s2, 5.0, &behind), &p);
    assert_eq!(c.stage, Stage::Through);
    let through = [Vec2::new(7.0, 0.0)];
    let plan = c.plan(&input(ahead, &s2, 5.1, &through), &p);
    assert_eq!(c.stage, Stage::Free);
    assert!(plan
        .events
        .contains(&CrossingEvent::Ended { left_behind: 0 }));
}

#[test]
fn a_disc_turned_away_from_still_blocks_the_way_behind() {
    // The target lies past a disc; the leader faces away from both, so
    // its scan is empty. Counted as free, the way straight back through
    // the disc would be taken (and the disc seen again, and turned from:
    // the battery's field-47 dithered so); recalled, it is gone round.
    let w = World::new(vec![Obstacle::Circle {
        center: Vec2::new(2.0, 0.0),
        radius: 0.5,
    }]);
    let p = CrossingParams::default();
    let mut c = Crossing::default();
    let facing = Pose::new(0.0, 0.0, 0.0);
    let s = scan(&w, facing);
    c.plan(&input(facing, &s, 0.0, &[]), &p);
    let away = Pose::new(0.0, 0.0, std::f64::consts::PI);
    let s = scan(&w, away);
    assert!(s.iter().all(|b| b.obstacle.is_none()));
    let plan = c.plan(&input(away, &s, 0.05, &[]), &p);
    assert_ne!(plan.goal, Goal::Target, "{plan:?}");
    // Once forgotten, nothing is in the way.
    let plan = c.plan(
        &input(away, &s, 0.1 + crate::avoidance::recall::RECALL_S, &[]),
        &p,
    );
    assert_eq!(plan.goal, Goal::Target, "{plan:?}");
}

#[test]
fn a_crossing_in_the_travel_formation_is_left_once_the_target_stays_behind() {
    // field-47 of the battery: a 3.8 m gap crossed in the triangle, the
    // squad driving on along its axis while the target turned back.
    let w = two_circles(2.8);
    let p = CrossingParams::default();
    let mut c = Crossing::default();
    let at = |c: &mut Crossing, pose: Pose, target: Vec2, t: f64, followers: &[Vec2]| {
        let s = scan(&w, pose);
        let input = PilotInput {
            t,
            pose,
            radius: 0.15,
            scan: &s,
            target,
            corridor_half: 1.3,
            fit: fit(1.3),
            followers,
            neighbours: &[],
            route: None,
            map: None,
            squad: crate::robot::SquadId(0),
            claims: &[],
            target_still: true,
        };
        c.plan(&input, &p)
    };
    let start = Pose::new(2.0, 0.0, 0.0);
    let mut started = None;
    for k in 0..3 {
        let plan = at(&mut c, start, Vec2::new(12.0, 3.0), k as f64 * 0.05, &[]);
        started = started.or(plan.events.iter().find_map(|e| match e {
            CrossingEvent::Started { formation, .. } => Some(formation.is_some()),
            _ => None,
        }));
    }
    assert_eq!(started, Some(false), "crossed in the travel formation");
    let through = Pose::new(6.5, 0.0, 0.0);
    let behind = [Vec2::new(4.0, 0.0)];
    at(&mut c, through, Vec2::new(12.0, 3.0), 5.0, &behind);
    assert_eq!(c.stage, Stage::Through);
    // The target turns back behind the gap: not left at once ...
    let back = Vec2::new(1.0, 0.5);
    let plan = at(&mut c, through, back, 5.5, &behind);
    assert_eq!(c.stage, Stage::Through, "{plan:?}");
    let plan = at(&mut c, through, back, 5.5 + p.hold_s - 0.1, &behind);
    assert_eq!(c.stage, Stage::Through, "{plan:?}");
    // ... but once it has stayed behind for the hold time.
    let plan = at(&mut c, through, back, 5.5 + p.hold_s, &behind);
    assert!(
        plan.events
            .contains(&CrossingEvent::Ended { left_behind: 0 }),
        "{plan:?}"
    );
    assert_eq!(c.stage, Stage::Free);
}

#[test]
fn no_switch_of_a_passage_comes_within_the_hold_of_the_last() {
    // A chain's narrower gap asks for a narrower formation 1.5 s after
    // the first switch: it is commanded once the hold (2 s) is over.
    let p = CrossingParams::default();
    let f = fit(1.3);
    let shrunk = Commanded {
        scale: 0.8,
        ..f.travel
    };
    let line = f.choose(0.0);
    let mut c = Crossing {
        stage: Stage::Through,
        passage: Some(shrunk),
        want: Some(line),
        last_switch_t: 10.0,
        ..Crossing::default()
    };
    c.apply_want(11.5, &p);
    assert_eq!(c.passage, Some(shrunk), "within the hold");
    c.apply_want(12.0, &p);
    assert_eq!(c.passage, Some(line), "the hold is over");
    assert_eq!(c.last_switch_t, 12.0);
    // Nothing more wanted: nothing switches, and the clock stays.
    c.apply_want(20.0, &p);
    assert_eq!((c.passage, c.last_switch_t), (Some(line), 12.0));
}

#[test]
fn a_gap_the_travel_formation_fits_shrunk_is_crossed_shrunk() {
    // 2 m between the discs, the travel formation 2.6 m wide with its
    // margins: with shrinking allowed, the crossing starts in it shrunk,
    // for the width the gap has for certain from where it starts.
    let w = two_circles(2.0);
    let p = CrossingParams::default();
    let pose = Pose::new(2.5, 0.0, 0.0);
    let s = scan(&w, pose);
    let mut c = Crossing::default();
    let shrinking = PassageFit {
        shrink_to: 0.6,
        ..fit(1.3)
    };
    let mut started = None;
    for k in 0..3 {
        let mut i = input(pose, &s, k as f64 * 0.05, &[]);
        i.fit = shrinking;
        let plan = c.plan(&i, &p);
        started = started.or(plan.events.iter().find_map(|e| match e {
            CrossingEvent::Started { formation, .. } => Some(*formation),
            _ => None,
        }));
    }
    let held = started
        .expect("a crossing starts")
        .expect("not as it travels");
    assert_eq!(held.formation, 0, "the travel formation, not the line");
    let gap = gaps_in_scan(pose, &s)[0];
    let certain = gap.least_width(pose.pos, ray_spacing(&s));
    let want = (0.5 * certain - 0.25) / 1.05;
    assert!((held.scale - want).abs() < 1e-9, "{held:?}, {want}");
    assert!(held.scale < 0.75 && held.scale >= 0.6, "{held:?}");
}

#[test]
fn a_leader_on_its_target_takes_no_detour_whatever_its_heading() {
    // A disc 0.3 m beside a leader that waits on its target (7 mm off): a
    // corridor that short is blocked by a hit just beside it for one
    // heading and not for the next, and a leader turning to its rest
    // heading took a detour every other step.
    let target = Vec2::new(0.004, 0.006);
    // The disc square to the way to the target: its hits lie about
    // nothing ahead along that way.
    let across = Vec2::new(-target.y, target.x).normalized_or_zero();
    let w = World::new(vec![Obstacle::Circle {
        center: across * 1.0,
        radius: 0.55,
    }]);
    let p = CrossingParams::default();
    for k in 0..126 {
        let pose = Pose::new(0.0, 0.0, -std::f64::consts::PI + 0.05 * k as f64);
        let s = scan(&w, pose);
        let mut c = Crossing::default();
        let plan = c.plan(
            &PilotInput {
                target,
                ..input(pose, &s, 0.0, &[])
            },
            &p,
        );
        assert!(
            matches!(plan.goal, Goal::Target),
            "heading {}: {:?}",
            pose.theta,
            plan.goal
        );
        assert!(
            plan.events.is_empty(),
            "heading {}: {:?}",
            pose.theta,
            plan.events
        );
    }
}
