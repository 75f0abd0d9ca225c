//! A squad as the file gives it: its formations and their slots, where
//! its robots start, its schedule.

use std::collections::BTreeMap;

use formica_core::config::{Keyframe, RobotSpec, SquadSpec};
use formica_core::formation::assignment::Assignment;
use formica_core::formation::{Formation, Shape, Slot};
use formica_core::geometry::Vec2;
use formica_core::rng::Rng;
use formica_core::robot::Pose;
use formica_core::spawn::{random_poses, Region};
use formica_core::world::World;

use super::target::target;
use super::{finite, point};
use crate::invalid::{ensure, invalid, non_negative, point_text, positive, Check};
use crate::schema;

#[allow(clippy::too_many_arguments)]
pub(super) fn squad(
    key: &str,
    index: usize,
    sq: &schema::Squad,
    robot: &RobotSpec,
    world: &World,
    taken: &[Vec2],
    seed: u64,
) -> Check<SquadSpec> {
    let n = sq.robots as usize;
    ensure(n >= 1, &format!("{key}.robots"), n, "at least 1 robot")?;
    // Slot assignment costs n² memory (greedy) or n³ time (optimal): one
    // squad stays within what a run can afford; many squads scale.
    let most = crate::limits::SQUAD_ROBOTS;
    ensure(
        sq.robots as u64 <= most,
        &format!("{key}.robots"),
        n,
        &format!(
            "at most {most} robots in one squad (use more squads, or [swarm], for more robots)"
        ),
    )?;
    let spacing = positive(&format!("{key}.spacing"), sq.spacing)?;
    let assignment = match sq.assignment.as_str() {
        "greedy" => Assignment::Greedy,
        "optimal" => Assignment::Optimal,
        other => {
            return invalid(
                format!("{key}.assignment"),
                format!("{other:?}"),
                "\"greedy\" or \"optimal\"",
            )
        }
    };
    ensure(
        assignment == Assignment::Greedy || n <= 1_500,
        &format!("{key}.assignment"),
        "\"optimal\"",
        &format!("\"greedy\" for a squad of {n} robots (the optimal assignment is O(n³): at most 1500 robots)"),
    )?;
    let table = formations(key, sq, n.saturating_sub(1), spacing)?;
    let find = |k: &str, name: &str| -> Check<usize> {
        match table.iter().position(|f| f.name == name) {
            Some(i) => Ok(i),
            None => invalid(
                k,
                format!("{name:?}"),
                format!("a formation name: {}", names(&table)),
            ),
        }
    };
    let cruise = find(&format!("{key}.formation"), &sq.formation)?;
    let crossing = find(&format!("{key}.crossing_formation"), &sq.crossing_formation)?;
    let mut passage = vec![crossing];
    for (k, name) in sq.passage_formations.iter().enumerate() {
        let i = find(&format!("{key}.passage_formations[{k}]"), name)?;
        if !passage.contains(&i) {
            passage.push(i);
        }
    }
    let mut schedule = Vec::new();
    for (k, kf) in sq.schedule.iter().enumerate() {
        let kk = format!("{key}.schedule[{k}]");
        schedule.push(Keyframe {
            t: non_negative(&format!("{kk}.t"), kf.t)?,
            scale: kf
                .scale
                .map(|s| positive(&format!("{kk}.scale"), s))
                .transpose()?,
            rotation: kf
                .rotation_deg
                .map(|r| finite(&format!("{kk}.rotation_deg"), r).map(f64::to_radians))
                .transpose()?,
            formation: kf
                .formation
                .as_deref()
                .map(|f| find(&format!("{kk}.formation"), f))
                .transpose()?,
        });
    }
    let start = spawn(
        &format!("{key}.spawn"),
        &sq.spawn,
        n,
        robot,
        world,
        taken,
        Rng::stream(seed, index as u64),
    )?;
    Ok(SquadSpec {
        name: sq.name.clone().unwrap_or_else(|| format!("squad{index}")),
        start,
        target: target(&format!("{key}.target"), &sq.target)?,
        formations: table,
        cruise,
        crossing,
        passage,
        schedule,
        assignment,
    })
}

fn names(table: &[Formation]) -> String {
    table
        .iter()
        .map(|f| format!("{:?}", f.name))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The built-in formations, then the squad's own (which may replace them).
fn formations(key: &str, sq: &schema::Squad, followers: usize, d: f64) -> Check<Vec<Formation>> {
    let mut table: BTreeMap<String, Formation> = BTreeMap::new();
    let builtin = [
        ("triangle", Shape::Triangle),
        ("line", Shape::Line),
        (
            "wedge",
            Shape::Wedge {
                half_angle: 30f64.to_radians(),
            },
        ),
        ("columns", Shape::Columns),
        ("ring", Shape::Ring),
        (
            "grid",
            Shape::Grid {
                columns: (followers as f64).sqrt().ceil().max(1.0) as usize,
            },
        ),
    ];
    for (name, shape) in builtin {
        table.insert(name.into(), Formation::build(name, &shape, followers, d));
    }
    for (k, def) in sq.formations.iter().enumerate() {
        let kk = format!("{key}.formations[{k}]");
        ensure(
            !def.name.is_empty(),
            &format!("{kk}.name"),
            "\"\"",
            "a non-empty name",
        )?;
        let shape = shape(&kk, def, followers)?;
        table.insert(
            def.name.clone(),
            Formation::build(&def.name, &shape, followers, d),
        );
    }
    // Built-ins first in a fixed order, then the squad's own by name.
    let mut out: Vec<Formation> = Vec::new();
    for name in ["triangle", "line", "wedge", "columns", "ring", "grid"] {
        out.push(table.remove(name).expect("built-in"));
    }
    out.extend(table.into_values());
    Ok(out)
}

fn shape(key: &str, def: &schema::FormationDef, followers: usize) -> Check<Shape> {
    Ok(match def.shape.as_str() {
        "triangle" => Shape::Triangle,
        "line" => Shape::Line,
        "columns" => Shape::Columns,
        "ring" => Shape::Ring,
        "wedge" => {
            let a = def.half_angle_deg.unwrap_or(30.0);
            ensure(
                a > 0.0 && a < 90.0,
                &format!("{key}.half_angle_deg"),
                a,
                "an angle in (0, 90) degrees",
            )?;
            Shape::Wedge {
                half_angle: a.to_radians(),
            }
        }
        "grid" => {
            let c = def.columns.unwrap_or(3);
            ensure(c >= 1, &format!("{key}.columns"), c, "at least 1 column")?;
            Shape::Grid {
                columns: c as usize,
            }
        }
        "custom" => {
            let Some(slots) = &def.slots else {
                return invalid(
                    format!("{key}.slots"),
                    "(missing)",
                    "a list of [range, bearing_deg] slots for shape = \"custom\"",
                );
            };
            ensure(
                slots.len() >= followers,
                &format!("{key}.slots"),
                format!("{} slots", slots.len()),
                &format!("at least one slot per follower ({followers})"),
            )?;
            let mut out = Vec::new();
            for (i, s) in slots.iter().enumerate() {
                let r = positive(&format!("{key}.slots[{i}][0]"), s[0])?;
                let b = finite(&format!("{key}.slots[{i}][1]"), s[1])?;
                out.push(Slot::new(r, b.to_radians()));
            }
            out.truncate(followers);
            Shape::Custom(out)
        }
        other => return invalid(
            format!("{key}.shape"),
            format!("{other:?}"),
            "one of \"triangle\", \"line\", \"wedge\", \"columns\", \"ring\", \"grid\", \"custom\"",
        ),
    })
}

#[allow(clippy::too_many_arguments)]
fn spawn(
    key: &str,
    s: &schema::Spawn,
    n: usize,
    robot: &RobotSpec,
    world: &World,
    taken: &[Vec2],
    mut rng: Rng,
) -> Check<Vec<Pose>> {
    match s {
        schema::Spawn::Random { min, max, gap } => {
            let lo = point(&format!("{key}.min"), *min)?;
            let hi = point(&format!("{key}.max"), *max)?;
            ensure(
                hi.x > lo.x && hi.y > lo.y,
                &format!("{key}.max"),
                point_text(&max[..]),
                "a corner above and right of `min`",
            )?;
            let gap = non_negative(&format!("{key}.gap"), *gap)?;
            let area = (hi.x - lo.x) * (hi.y - lo.y);
            let need = n as f64 * (2.0 * robot.radius + gap).powi(2);
            ensure(
                need <= area,
                &format!("{key}.max"),
                point_text(&max[..]),
                &format!("a region of at least {need:.1} m² for {n} robots (it has {area:.1} m²)"),
            )?;
            let region = Region {
                min: lo,
                max: hi,
                radius: robot.radius,
                gap,
            };
            random_poses(&mut rng, n, &region, world, taken).or_else(|e| {
                invalid(
                    key,
                    format!("{} to {}", point_text(&min[..]), point_text(&max[..])),
                    format!(
                        "room for {} robots clear of obstacles (placed {})",
                        e.wanted, e.placed
                    ),
                )
            })
        }
        schema::Spawn::Poses { poses } => {
            ensure(
                poses.len() == n,
                &format!("{key}.poses"),
                format!("{} poses", poses.len()),
                &format!("one pose per robot ({n})"),
            )?;
            let mut out: Vec<Pose> = Vec::new();
            for (i, p) in poses.iter().enumerate() {
                let kk = format!("{key}.poses[{i}]");
                ensure(
                    p.iter().all(|v| v.is_finite()),
                    &kk,
                    point_text(&p[..]),
                    "[x, y, heading_deg] of finite numbers",
                )?;
                let pos = Vec2::new(p[0], p[1]);
                ensure(
                    world.clearance(pos) >= robot.radius,
                    &kk,
                    point_text(&p[..]),
                    "a position clear of every obstacle by the robot radius",
                )?;
                let clash = out
                    .iter()
                    .map(|q| q.pos)
                    .chain(taken.iter().copied())
                    .any(|q| q.distance(pos) < 2.0 * robot.radius);
                ensure(
                    !clash,
                    &kk,
                    point_text(&p[..]),
                    "a position not overlapping another robot",
                )?;
                out.push(Pose::new(p[0], p[1], p[2].to_radians()));
            }
            Ok(out)
        }
    }
}
