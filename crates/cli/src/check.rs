//! `formica check RUN`: judges a finished run from its files alone
//! (`trace.csv`, `target.csv`, `events.csv`, `world.json`), never from
//! `summary.json` nor from the simulation's own bookkeeping.
//!
//! Always checked, at every sample: speed and turn limits, no sideways
//! slip between consecutive steps, no robot overlapping another or an
//! obstacle. Then what the scenario claims in its `[expect]` table (copied
//! into `world.json`): caught (and by when), the formation and its shape at
//! the end and at given times, the line formation while squeezed between
//! two obstacles, a least number of crossings.

use formica_core::simulation::Role;
use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{anyhow, bail, Result};
use formica_core::formation::assignment::optimal;
use serde_json::Value;

pub use formica_viz::data::Row;

/// A run read back from its files.
pub struct Run {
    pub world: Value,
    /// Rows grouped by sample time, in file order.
    pub frames: Vec<Vec<Row>>,
    /// Target positions: (squad, t, x, y).
    pub targets: Vec<(u32, f64, f64, f64)>,
    pub events: Vec<(f64, String)>,
    /// The trace's own rounding (0 for CSV; f32 for `trace.bin`), added
    /// to every exactness tolerance below.
    pub resolution: f64,
}

impl Run {
    /// Reads the run in `dir` (with the viewer's reader of the output
    /// contract).
    pub fn read(dir: &Path) -> Result<Run> {
        let data = formica_viz::data::RunData::read(dir).map_err(|e| anyhow!("{e}"))?;
        Ok(Run {
            targets: data
                .targets
                .iter()
                .map(|t| (t.squad, t.t, t.x, t.y))
                .collect(),
            events: data.events.iter().map(|e| (e.t, e.kind.clone())).collect(),
            frames: data.frames.into_iter().map(|f| f.robots).collect(),
            world: data.world,
            resolution: data.resolution,
        })
    }

    fn f(&self, key: &str) -> Result<f64> {
        self.world[key]
            .as_f64()
            .ok_or_else(|| anyhow!("world.json has no number {key}"))
    }
}

fn wrap(a: f64) -> f64 {
    let w =
        (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + 2.0 * std::f64::consts::PI
    } else {
        w
    }
}

fn seg_dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> (f64, (f64, f64)) {
    let (ex, ey) = (b.0 - a.0, b.1 - a.1);
    let l2 = ex * ex + ey * ey;
    let t = if l2 > 0.0 {
        (((p.0 - a.0) * ex + (p.1 - a.1) * ey) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = (a.0 + t * ex, a.1 + t * ey);
    ((p.0 - q.0).hypot(p.1 - q.1), q)
}

fn pt(v: &Value) -> (f64, f64) {
    (
        v[0].as_f64().unwrap_or(f64::NAN),
        v[1].as_f64().unwrap_or(f64::NAN),
    )
}

/// Signed distance to an obstacle of world.json and its nearest point.
fn obstacle_distance(o: &Value, p: (f64, f64)) -> (f64, (f64, f64)) {
    match o["kind"].as_str() {
        Some("circle") => {
            let c = pt(&o["center"]);
            let r = o["radius"].as_f64().unwrap_or(0.0);
            let d = (p.0 - c.0).hypot(p.1 - c.1);
            let q = if d > 0.0 {
                (c.0 + (p.0 - c.0) * r / d, c.1 + (p.1 - c.1) * r / d)
            } else {
                c
            };
            (d - r, q)
        }
        Some("polygon") => {
            let pts: Vec<(f64, f64)> = o["points"]
                .as_array()
                .map(|a| a.iter().map(pt).collect())
                .unwrap_or_default();
            let n = pts.len();
            let mut best = (f64::INFINITY, p);
            let mut inside = false;
            for i in 0..n {
                let (a, b) = (pts[i], pts[(i + 1) % n]);
                let d = seg_dist(p, a, b);
                if d.0 < best.0 {
                    best = d;
                }
                if (a.1 > p.1) != (b.1 > p.1) && p.0 < a.0 + (p.1 - a.1) * (b.0 - a.0) / (b.1 - a.1)
                {
                    inside = !inside;
                }
            }
            if inside {
                (-best.0, best.1)
            } else {
                best
            }
        }
        _ => seg_dist(p, pt(&o["from"]), pt(&o["to"])),
    }
}

/// One judged claim.
pub struct Verdict {
    pub ok: bool,
    pub what: String,
}

fn verdict(ok: bool, what: String) -> Verdict {
    Verdict { ok, what }
}

/// What [`check_motion`] found, worst first.
#[derive(Default)]
struct Motion {
    samples: usize,
    /// Samples with a number that is not finite, and the first.
    not_numbers: usize,
    first_not_number: Option<(f64, u32)>,
    /// A robot missing from a frame between its first and last, or a
    /// frame out of time order or unevenly spaced: the first such.
    holes: usize,
    first_hole: Option<String>,
    /// Beyond the limits: recorded speed or turn rate, or the motion
    /// between two samples of a robot, at any spacing (m or rad/s·s).
    worst_limit: f64,
    worst_slip: f64,
    /// The motion from one step to the next against the command the
    /// trace says was carried out over it, m or rad.
    worst_command: f64,
    steps: usize,
}

/// Every sample a number; every robot in every frame from its first to
/// its last, frames evenly spaced; speed and turn limits, both as
/// recorded and as the motion between consecutive samples of a robot at
/// whatever spacing; and from each step to the next, no sideways slip and
/// the motion that the recorded command makes (`v`, `omega` are carried
/// out from `t` to `t + dt`). A trace edited in any of these ways fails.
fn check_motion(run: &Run) -> Result<Vec<Verdict>> {
    let (vmax, wmax, dt) = (run.f("v_max")?, run.f("omega_max")?, run.f("dt")?);
    let mut m = Motion::default();
    let mut last: BTreeMap<u32, (usize, &Row)> = BTreeMap::new();
    let hole = |m: &mut Motion, what: String| {
        m.holes += 1;
        m.first_hole.get_or_insert(what);
    };
    let frame_t = |k: usize| run.frames[k].first().map_or(f64::NAN, |r| r.t);
    let spacing = (run.frames.len() > 1).then(|| frame_t(1) - frame_t(0));
    for (k, frame) in run.frames.iter().enumerate() {
        if let (Some(h), true) = (spacing, k > 0) {
            let gap = frame_t(k) - frame_t(k - 1);
            let last_frame = k + 1 == run.frames.len();
            let even = (gap - h).abs() <= 1e-6 * dt || (last_frame && gap > 0.0 && gap <= h);
            if !(even && h > 0.0) {
                hole(
                    &mut m,
                    format!(
                        "frame at t = {} s after {} s (frames {h} s apart)",
                        frame_t(k),
                        frame_t(k - 1)
                    ),
                );
            }
        }
        for r in frame {
            m.samples += 1;
            if ![r.t, r.x, r.y, r.theta, r.v, r.omega]
                .iter()
                .all(|x| x.is_finite())
            {
                m.not_numbers += 1;
                m.first_not_number.get_or_insert((r.t, r.id));
                continue;
            }
            m.worst_limit = m
                .worst_limit
                .max(r.v.abs() - vmax)
                .max(r.omega.abs() - wmax);
            if let Some(&(j, p)) = last.get(&r.id) {
                if j + 1 != k {
                    hole(
                        &mut m,
                        format!("robot {} missing between t = {} s and {} s", r.id, p.t, r.t),
                    );
                }
                motion_between(&mut m, p, r, (vmax, wmax, dt));
            }
            last.insert(r.id, (k, r));
        }
    }
    let tol = 1e-9 + run.resolution;
    let Motion { samples: n, .. } = m;
    let numbers = match m.first_not_number {
        None => format!("every one of the {n} samples is a number"),
        Some((t, id)) => format!("{} of {n} samples hold a number that is not finite (the first: robot {id} at t = {t} s)", m.not_numbers),
    };
    let complete = match &m.first_hole {
        None => "every robot in every frame from its first to its last, frames evenly spaced"
            .to_string(),
        Some(w) => format!("{} holes in the trace (the first: {w})", m.holes),
    };
    Ok(vec![
        verdict(m.not_numbers == 0, numbers),
        verdict(m.holes == 0, complete),
        verdict(
            m.worst_limit <= tol,
            format!("speed <= {vmax} m/s and turn rate <= {wmax} rad/s at all {n} samples and between them (worst excess {:.2e})", m.worst_limit),
        ),
        verdict(m.worst_slip <= tol, format!("no sideways slip between steps (worst {:.2e} m)", m.worst_slip)),
        verdict(
            m.worst_command <= 1e-6 + tol,
            format!("each step's motion is the recorded command's, over {} steps (worst {:.2e})", m.steps, m.worst_command),
        ),
    ])
}

/// The motion of one robot from sample `p` to the next, `r`, into `m`.
fn motion_between(m: &mut Motion, p: &Row, r: &Row, (vmax, wmax, dt): (f64, f64, f64)) {
    let h = r.t - p.t;
    let (cx, cy) = (r.x - p.x, r.y - p.y);
    let turn = wrap(r.theta - p.theta);
    // Any spacing: no farther than the top speed goes, no more turned
    // than the top turn rate turns (while that is under half a turn).
    m.worst_limit = m.worst_limit.max(cx.hypot(cy) - vmax * h);
    if wmax * h < std::f64::consts::PI {
        m.worst_limit = m.worst_limit.max((turn.abs() - wmax * h) / wmax.max(1e-9));
    }
    // A robot that failed during the step did not carry its command out.
    let failed = r.role == Role::Lost && p.role != Role::Lost;
    if (h - dt).abs() < 1e-6 * dt && !failed {
        // One step: along the mean heading, the arc of the command.
        m.steps += 1;
        let mid = p.theta + turn / 2.0;
        m.worst_slip = m.worst_slip.max((cx * mid.sin() - cy * mid.cos()).abs());
        let chord = p.v.abs() * dt * formica_core::geometry::sinc(p.omega * dt / 2.0).abs();
        let off = (cx.hypot(cy) - chord)
            .abs()
            .max(wrap(turn - p.omega * dt).abs());
        m.worst_command = m.worst_command.max(off);
    }
}

/// Contacts begun, robot-robot and robot-obstacle, and the closest calls.
fn check_contacts(run: &Run, allowed: u64) -> Result<Vec<Verdict>> {
    let r = run.f("robot_radius")?;
    let obstacles = run.world["obstacles"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let mut contacts = 0u64;
    let mut touching: std::collections::BTreeSet<(u32, u32)> = Default::default();
    let mut min_sep = f64::INFINITY;
    let mut min_clear = f64::INFINITY;
    for frame in &run.frames {
        let mut now: std::collections::BTreeSet<(u32, u32)> = Default::default();
        for (i, a) in frame.iter().enumerate() {
            for (k, o) in obstacles.iter().enumerate() {
                let c = obstacle_distance(o, (a.x, a.y)).0 - r;
                min_clear = min_clear.min(c);
                if c < -1e-9 - run.resolution {
                    now.insert((a.id, u32::MAX - k as u32));
                }
            }
            for b in &frame[i + 1..] {
                let d = (a.x - b.x).hypot(a.y - b.y);
                min_sep = min_sep.min(d);
                if d < 2.0 * r - 1e-9 - run.resolution {
                    now.insert((a.id.min(b.id), a.id.max(b.id)));
                }
            }
        }
        contacts += now.difference(&touching).count() as u64;
        touching = now;
    }
    let obstacles = if min_clear.is_finite() {
        format!("least obstacle clearance {min_clear:.3} m")
    } else {
        "no obstacle".to_string()
    };
    let robots = if min_sep.is_finite() {
        format!("closest robots {min_sep:.3} m apart (centres)")
    } else {
        "no two robots".to_string()
    };
    Ok(vec![verdict(
        contacts <= allowed,
        format!("{contacts} contacts (allowed {allowed}); {robots}, {obstacles}"),
    )])
}

fn leader_of(frame: &[Row]) -> Option<&Row> {
    frame.iter().find(|r| r.role == Role::Leader)
}

/// Largest distance of a follower from its slot of `formation`, matched
/// optimally within its squad, in its leader's frame, at the scale and
/// rotation (rad) claimed, or (`None`) at each squad's own as its
/// followers record them; the worst squad's.
pub fn shape_error(
    run: &Run,
    frame: &[Row],
    formation: &str,
    scaled: Option<(f64, f64)>,
) -> Result<f64> {
    let mut squads: Vec<u32> = frame.iter().map(|r| r.squad).collect();
    squads.sort_unstable();
    squads.dedup();
    let mut worst = 0.0f64;
    for sq in squads {
        let rows: Vec<Row> = frame.iter().filter(|r| r.squad == sq).cloned().collect();
        let followers: Vec<&Row> = rows.iter().filter(|r| r.role == Role::Follower).collect();
        if followers.is_empty() {
            continue;
        }
        let leader = leader_of(&rows)
            .ok_or_else(|| anyhow!("squad {sq}: no leader at t = {}", frame[0].t))?;
        let slots = run.world["squads"][sq as usize]["formations"][formation]
            .as_array()
            .ok_or_else(|| anyhow!("world.json: squad {sq} has no formation {formation:?}"))?;
        // As claimed, or as each squad's own followers were commanded (a
        // schedule scales and turns one squad, not the others).
        let (scale, rotation) = scaled.unwrap_or((followers[0].scale, followers[0].rotation));
        let (s, c) = leader.theta.sin_cos();
        let cost: Vec<Vec<f64>> = followers
            .iter()
            .map(|f| {
                let (dx, dy) = (f.x - leader.x, f.y - leader.y);
                let rel = (c * dx + s * dy, -s * dx + c * dy);
                slots
                    .iter()
                    .map(|sl| {
                        let (range, bearing) = (
                            sl[0].as_f64().unwrap_or(0.0) * scale,
                            sl[1].as_f64().unwrap_or(0.0) + rotation,
                        );
                        (rel.0 - range * bearing.cos()).hypot(rel.1 - range * bearing.sin())
                    })
                    .collect()
            })
            .collect();
        if slots.len() < followers.len() {
            bail!("squad {sq}: formation {formation:?} has fewer slots than followers");
        }
        let pick = optimal(&cost);
        worst = pick
            .iter()
            .enumerate()
            .map(|(i, &j)| cost[i][j])
            .fold(worst, f64::max);
    }
    Ok(worst)
}

/// When each squad's leader first came within the catch radius of its
/// target; `None` for a squad that never did.
fn catch_times(run: &Run, cr: f64) -> Vec<Option<f64>> {
    let squads = run
        .targets
        .iter()
        .map(|t| t.0)
        .max()
        .map_or(0, |m| m as usize + 1);
    let mut first = vec![None; squads];
    let mut targets: BTreeMap<(u32, u64), (f64, f64)> = BTreeMap::new();
    for &(s, t, x, y) in &run.targets {
        targets.insert((s, t.to_bits()), (x, y));
    }
    for frame in &run.frames {
        for l in frame.iter().filter(|r| r.role == Role::Leader) {
            let s = l.squad as usize;
            if s >= squads || first[s].is_some() {
                continue;
            }
            if let Some(&(tx, ty)) = targets.get(&(l.squad, l.t.to_bits())) {
                if (l.x - tx).hypot(l.y - ty) <= cr + 1e-9 {
                    first[s] = Some(l.t);
                }
            }
        }
    }
    first
}

/// Every squad caught its target (by `before`, if given), or, with
/// `want = false`, some squad did not.
fn check_catch(run: &Run, want: bool, before: Option<f64>) -> Result<Verdict> {
    let cr = run.f("catch_radius")?;
    let times = catch_times(run, cr);
    let all = times.iter().all(Option::is_some);
    let last = times
        .iter()
        .flatten()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let ok = all == want && (!all || before.is_none_or(|b| last <= b));
    let what = if all {
        format!(
            "every leader within {cr} m of its target, the last at t = {last:.2} s (expected caught = {want}{})",
            before.map_or(String::new(), |b| format!(" by {b} s"))
        )
    } else {
        let missed: Vec<String> = times
            .iter()
            .enumerate()
            .filter(|(_, t)| t.is_none())
            .map(|(s, _)| s.to_string())
            .collect();
        format!(
            "squads {} never within {cr} m of their targets (expected caught = {want})",
            missed.join(", ")
        )
    };
    Ok(verdict(ok, what))
}

/// The width, m, formation `name` of squad `sq` (as `world.json` lists
/// its slots) sweeps at `scale` and `rotation` (rad): its widest slot
/// across the leader's heading and a robot radius `r` on each side.
fn footprint(sq: &Value, name: &str, scale: f64, rotation: f64, r: f64) -> f64 {
    let slots = sq["formations"][name]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let half = (slots.iter())
        .filter_map(|s| Some(s[0].as_f64()? * (s[1].as_f64()? + rotation).sin().abs()))
        .fold(0.0, f64::max);
    2.0 * (half * scale.max(0.0) + r)
}

/// The widths squad `sq`'s travel formation needs over the run, m, from
/// each time on: the formation, scale and rotation its schedule (in
/// `world.json`) gives it from then, in time order.
fn travel_needs(sq: &Value, r: f64) -> Vec<(f64, f64)> {
    let (mut name, mut scale, mut rotation) = (sq["formation"].as_str().unwrap_or(""), 1.0, 0.0);
    let mut keys: Vec<&Value> = (sq["schedule"].as_array())
        .map(|a| a.iter().collect())
        .unwrap_or_default();
    keys.sort_by(|a, b| {
        (a["t"].as_f64().unwrap_or(0.0)).total_cmp(&b["t"].as_f64().unwrap_or(0.0))
    });
    let mut out = vec![(f64::NEG_INFINITY, footprint(sq, name, scale, rotation, r))];
    for k in keys {
        name = k["formation"].as_str().unwrap_or(name);
        scale = k["scale"].as_f64().unwrap_or(scale);
        rotation = k["rotation"].as_f64().unwrap_or(rotation);
        let t = k["t"].as_f64().unwrap_or(0.0);
        out.push((t, footprint(sq, name, scale, rotation, r)));
    }
    out
}

/// The width needed at time `t` of `needs` ([`travel_needs`]).
fn need_at(needs: &[(f64, f64)], t: f64) -> f64 {
    (needs.iter().rev())
        .find(|(kt, _)| *kt <= t + 1e-9)
        .map_or(f64::INFINITY, |n| n.1)
}

/// The width of the passage a robot at `p` is in, if it is in one
/// narrower than `need` m: the nearest points of two obstacles lie on
/// opposite sides of it, each within `need`, less than `need` apart (the
/// passage's width there).
fn passage_width(obstacles: &[Value], p: (f64, f64), need: f64) -> Option<f64> {
    let mut near: Vec<(f64, (f64, f64))> = (obstacles.iter())
        .map(|o| obstacle_distance(o, p))
        .filter(|d| d.0 < need)
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    if near.len() < 2 {
        return None;
    }
    let (a, b) = (near[0].1, near[1].1);
    let (ua, ub) = ((a.0 - p.0, a.1 - p.1), (b.0 - p.0, b.1 - p.1));
    let cos = (ua.0 * ub.0 + ua.1 * ub.1) / (ua.0.hypot(ua.1) * ub.0.hypot(ub.1));
    let width = (a.0 - b.0).hypot(a.1 - b.1);
    (cos < -0.5 && width < need).then_some(width)
}

#[cfg(test)]
fn in_passage(obstacles: &[Value], p: (f64, f64), need: f64) -> bool {
    passage_width(obstacles, p, need).is_some()
}

/// Every follower sample in a passage narrower than its squad's travel
/// formation needs there and then (of any width), with the passage's
/// width.
fn squeezed(run: &Run) -> Vec<(&Row, f64)> {
    let obstacles = run.world["obstacles"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let r = run.world["robot_radius"].as_f64().unwrap_or(0.15);
    let squads = run.world["squads"].as_array().cloned().unwrap_or_default();
    // Each squad's schedule read once, not at every sample.
    let needs: Vec<Vec<(f64, f64)>> = squads.iter().map(|sq| travel_needs(sq, r)).collect();
    let mut out = Vec::new();
    for frame in &run.frames {
        for row in frame.iter().filter(|x| x.role == Role::Follower) {
            let Some(needs) = needs.get(row.squad as usize) else {
                continue;
            };
            let need = need_at(needs, row.t);
            if let Some(w) = passage_width(&obstacles, (row.x, row.y), need) {
                out.push((row, w));
            }
        }
    }
    out
}

/// Followers in a passage narrower than their squad's travel formation
/// needs (of any width) hold `formation`.
fn check_in_gap(run: &Run, formation: &str) -> Result<Verdict> {
    let squeezed = squeezed(run);
    let wrong: Vec<String> = (squeezed.iter())
        .filter(|(r, _)| r.formation != formation)
        .map(|(r, _)| format!("robot {} at t = {:.2} in {}", r.id, r.t, r.formation))
        .collect();
    Ok(verdict(
        !squeezed.is_empty() && wrong.is_empty(),
        format!(
            "{} follower samples in passages narrower than the travel formation, all in {formation:?}{}",
            squeezed.len(),
            wrong.first().map_or(String::new(), |w| format!(
                " (not so: {w}, {} more)",
                wrong.len() - 1
            ))
        ),
    ))
}

/// Followers in a passage narrower than their squad's travel formation
/// needs hold a formation (at the scale and rotation their rows give)
/// that fits the passage's width where they are.
fn check_passage_fit(run: &Run) -> Result<Verdict> {
    let squeezed = squeezed(run);
    let r = run.world["robot_radius"].as_f64().unwrap_or(0.15);
    let squads = run.world["squads"].as_array().cloned().unwrap_or_default();
    let wrong: Vec<String> = (squeezed.iter())
        .filter_map(|(row, w)| {
            let sq = &squads[row.squad as usize];
            let f = footprint(sq, &row.formation, row.scale, row.rotation, r);
            (f > *w).then(|| {
                format!(
                    "robot {} at t = {:.2} in {} at scale {:.2}, {f:.2} m wide in {w:.2} m",
                    row.id, row.t, row.formation, row.scale
                )
            })
        })
        .collect();
    Ok(verdict(
        !squeezed.is_empty() && wrong.is_empty(),
        format!(
            "{} follower samples in passages narrower than the travel formation, each in a formation that fits{}",
            squeezed.len(),
            wrong.first().map_or(String::new(), |w| format!(
                " (not so: {w}, {} more)",
                wrong.len() - 1
            ))
        ),
    ))
}

fn frame_at(run: &Run, t: f64) -> Result<&Vec<Row>> {
    run.frames
        .iter()
        .min_by(|a, b| (a[0].t - t).abs().total_cmp(&(b[0].t - t).abs()))
        .ok_or_else(|| anyhow!("empty trace"))
}

/// Every judgement on the run in `dir`.
pub fn judge(dir: &Path) -> Result<Vec<Verdict>> {
    let run = Run::read(dir)?;
    let e = run.world["expect"].clone();
    let mut out = check_motion(&run)?;
    out.extend(check_contacts(
        &run,
        e["max_collisions"].as_u64().unwrap_or(0),
    )?);
    if let Some(want) = e["caught"].as_bool() {
        out.push(check_catch(&run, want, e["catch_before"].as_f64())?);
    }
    if let Some(f) = e["final_formation"].as_str() {
        let last = run.frames.last().ok_or_else(|| anyhow!("empty trace"))?;
        let held = last
            .iter()
            .filter(|r| r.role == Role::Follower)
            .all(|r| r.formation == f);
        let tol = e["final_shape_error"].as_f64().unwrap_or(0.15);
        let err = shape_error(&run, last, f, None)?;
        out.push(verdict(held && err <= tol, format!("at the end the followers hold {f:?} within {err:.3} m of its slots (tolerance {tol} m)")));
    }
    if let Some(f) = e["in_gap_formation"].as_str() {
        out.push(check_in_gap(&run, f)?);
    }
    if e["passage_fit"].as_bool() == Some(true) {
        out.push(check_passage_fit(&run)?);
    }
    if let Some(n) = e["min_crossings"].as_u64() {
        let c = run
            .events
            .iter()
            .filter(|(_, k)| k == "crossing_started")
            .count() as u64;
        out.push(verdict(
            c >= n,
            format!("{c} crossings started (expected at least {n})"),
        ));
    }
    let count = |kind: &str| run.events.iter().filter(|(_, k)| k == kind).count() as u64;
    for (kind, n) in e["min_events"].as_object().cloned().unwrap_or_default() {
        let (c, n) = (count(&kind), n.as_u64().unwrap_or(0));
        out.push(verdict(
            c >= n,
            format!("{c} {kind} events (expected at least {n})"),
        ));
    }
    for (kind, n) in e["max_events"].as_object().cloned().unwrap_or_default() {
        let (c, n) = (count(&kind), n.as_u64().unwrap_or(0));
        out.push(verdict(
            c <= n,
            format!("{c} {kind} events (expected at most {n})"),
        ));
    }
    for s in e["shape"].as_array().cloned().unwrap_or_default() {
        let t = s["t"].as_f64().unwrap_or(0.0);
        let f = s["formation"].as_str().unwrap_or("");
        let scale = s["scale"].as_f64().unwrap_or(1.0);
        let rot = s["rotation_deg"].as_f64().unwrap_or(0.0).to_radians();
        let tol = s["tolerance"].as_f64().unwrap_or(0.15);
        let frame = frame_at(&run, t)?;
        let err = shape_error(&run, frame, f, Some((scale, rot)))?;
        out.push(verdict(
            err <= tol,
            format!("at t = {:.2} s the followers hold {f:?} at scale {scale}, rotation {:.0} deg within {err:.3} m (tolerance {tol} m)", frame[0].t, rot.to_degrees()),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod passage_tests {
    use super::*;

    fn disc(x: f64, y: f64, r: f64) -> Value {
        serde_json::json!({"kind": "circle", "center": [x, y], "radius": r})
    }

    #[test]
    fn a_passage_is_judged_against_the_formation_it_is_narrower_than() {
        // Two discs of radius 1 with a 3 m gap between them at x = 0.
        let obs = [disc(0.0, 2.5, 1.0), disc(0.0, -2.5, 1.0)];
        // Narrower than a big triangle needs (7 m): a passage, for any width.
        assert!(in_passage(&obs, (0.0, 0.3), 7.0));
        // Wider than a small one needs (2 m): no passage.
        assert!(!in_passage(&obs, (0.0, 0.3), 2.0));
        // Beside one disc only, or before the pair: none.
        assert!(!in_passage(&obs, (0.0, 4.0), 7.0));
        assert!(!in_passage(&obs, (-5.0, 0.0), 7.0));
    }
}
