//! Measure: what the step did, as the metrics and the log count it:
//! quarantine, catches and stalls, contacts, clearances. Beside the
//! contacts it builds the grid of the new positions, which the next
//! step's sensing reads.

use rayon::prelude::*;

use crate::config::SimConfig;
use crate::events::EventKind;
use crate::geometry::Vec2;
use crate::robot::RobotId;

use super::state::Squad;
use super::Simulation;

/// The measure phase's buffers, kept from step to step.
#[derive(Clone, Default)]
pub(super) struct MeasureScratch {
    /// Catches and stalls, per squad.
    marks: Vec<SquadMarks>,
    /// (clearance, separation) per robot, and the robots each touches.
    contacts: Vec<(f64, f64, Vec<usize>)>,
}

/// What a squad's leader did this step, as the measure phase finds it.
#[derive(Clone, Copy, Default)]
struct SquadMarks {
    /// It caught the target, this far from it (m).
    caught: Option<f64>,
    /// It stalled: no progress since (s), this far from the target (m).
    stalled: Option<(f64, f64)>,
}

/// The contact rule for robot `i` at `p` and robot `k` at `q` (radius `r`
/// each), each pair counted once, by the lower index: the least distance
/// to a robot after it so far, `sep`, and those it touches.
#[inline]
fn pair_after(
    i: usize,
    p: Vec2,
    k: usize,
    q: Vec2,
    r: f64,
    sep: &mut f64,
    touching: &mut Vec<usize>,
) {
    if k > i {
        let d = p.distance(q);
        *sep = sep.min(d);
        if d < 2.0 * r {
            touching.push(k);
        }
    }
}

impl Simulation {
    /// The measure phase.
    pub(super) fn measure(&mut self) {
        self.quarantine();
        self.measure_squads();
        self.measure_contacts();
    }

    /// Catches and stalls: squads in parallel, then their events in order
    /// (every catch, then every stall).
    fn measure_squads(&mut self) {
        let (t, robots, cfg) = (self.t, &self.robots, &self.cfg);
        let mut found = std::mem::take(&mut self.measure_scratch.marks);
        self.squads
            .par_iter_mut()
            .with_min_len(64)
            .map(|sq| {
                let Some(l) = sq.leader else {
                    return SquadMarks::default();
                };
                let p = robots[l.index()].state.pose.pos;
                let d = p.distance(sq.target_now.pose.pos);
                let mut caught = None;
                if sq.caught_at.is_none() && d <= cfg.catch_radius {
                    sq.caught_at = Some(t);
                    caught = Some(d);
                }
                if sq.caught_at.is_some() && d <= crate::navigation::recovery::ARRIVED_M {
                    sq.held_since.get_or_insert(t);
                } else {
                    sq.held_since = None;
                }
                let stalled = stall(sq, p, d, t, cfg);
                SquadMarks { caught, stalled }
            })
            .collect_into_vec(&mut found);
        for (s, m) in found.iter().enumerate() {
            if let (Some(d), Some(l)) = (m.caught, self.squads[s].leader) {
                let id = self.squads[s].id;
                self.event(id, Some(l), EventKind::Caught, format!("distance {d:.3} m"));
            }
        }
        for (s, m) in found.iter().enumerate() {
            if let (Some((t0, d)), Some(l)) = (m.stalled, self.squads[s].leader) {
                let id = self.squads[s].id;
                let detail =
                    format!("no progress toward the target since t = {t0:.2} s, {d:.3} m away");
                self.event(id, Some(l), EventKind::Stalled, detail);
            }
        }
        self.measure_scratch.marks = found;
    }

    /// Contacts, least clearance and separation: robots in parallel (each
    /// looking at the robots after it), the tallies in order. The grid of
    /// the positions integrate left is built here, for the next step's
    /// sensing.
    fn measure_contacts(&mut self) {
        let r = self.cfg.robot.radius;
        let range = self.cfg.robot.neighbour_range_m;
        let n = self.robots.len();
        // Two robots within 2r now were within 2r + 2·v_max·dt when the
        // step sensed them: if the neighbour range covers that, this
        // step's neighbour lists hold every pair that can touch.
        let slack = 2.0 * self.cfg.robot.limits.v_max * self.cfg.dt;
        let lists = range >= 2.0 * r + slack && self.control_scratch.near_ids.robots == n;
        let mut per = std::mem::take(&mut self.measure_scratch.contacts);
        per.resize_with(n, || (0.0, 0.0, Vec::new()));
        if lists {
            self.contacts_from_lists(&mut per);
        } else {
            self.contacts_from_grid(&mut per);
        }
        self.tally_contacts(&per);
        self.measure_scratch.contacts = per;
    }

    /// Contacts from this step's neighbour lists, beside the grid (serial)
    /// of the new positions.
    fn contacts_from_lists(&mut self, per: &mut [(f64, f64, Vec<usize>)]) {
        let (r, range) = (self.cfg.robot.radius, self.cfg.robot.neighbour_range_m);
        let reach = (2.0 * r).max(range);
        let (world, near_ids) = (&self.world, &self.control_scratch.near_ids);
        let p = &mut self.perception;
        let (positions, grid) = (&p.positions, &mut p.grid);
        rayon::join(
            || grid.rebuild(positions, range),
            || {
                per.par_iter_mut().enumerate().with_min_len(64).for_each(
                    |(i, (c, sep, touching))| {
                        let at = positions[i];
                        *c = world.clearance_within(at, reach) - r;
                        *sep = f64::INFINITY;
                        touching.clear();
                        for k in near_ids.get(i).iter().map(|&k| k as usize) {
                            pair_after(i, at, k, positions[k], r, sep, touching);
                        }
                        touching.sort_unstable();
                    },
                )
            },
        );
        p.grid_fresh = true;
    }

    /// Contacts from a grid of the new positions (a neighbour range too
    /// short for the lists: only the library allows one).
    fn contacts_from_grid(&mut self, per: &mut [(f64, f64, Vec<usize>)]) {
        let (r, range) = (self.cfg.robot.radius, self.cfg.robot.neighbour_range_m);
        let reach = (2.0 * r).max(range);
        let world = &self.world;
        let p = &mut self.perception;
        p.grid.rebuild(&p.positions, reach);
        let (positions, grid) = (&p.positions, &p.grid);
        per.par_iter_mut()
            .enumerate()
            .with_min_len(64)
            .for_each(|(i, (c, sep, touching))| {
                let at = positions[i];
                *c = world.clearance_within(at, reach) - r;
                *sep = f64::INFINITY;
                touching.clear();
                grid.for_each_near(at, reach, |k, q| pair_after(i, at, k, q, r, sep, touching));
                touching.sort_unstable();
            });
        // In cells of the neighbour range it is the grid the next step's
        // sensing would build from these positions.
        p.grid_fresh = reach == range;
    }

    /// The contacts found (`per`) into the metrics, in robot order, and
    /// every contact begun into the log.
    fn tally_contacts(&mut self, per: &[(f64, f64, Vec<usize>)]) {
        let mut begun = Vec::new();
        let m = &mut self.metrics;
        for (i, (clearance, sep, touching)) in per.iter().enumerate() {
            let (clearance, sep) = (*clearance, *sep);
            m.min_obstacle_clearance = m.min_obstacle_clearance.min(clearance);
            m.min_separation = m.min_separation.min(sep);
            if m.obstacle_contact(i, clearance < 0.0) {
                begun.push((i, None));
            }
            for &k in touching {
                if m.contact((i as u32, k as u32), true) {
                    begun.push((i, Some(k)));
                }
            }
        }
        m.release_contacts(&self.perception.positions, self.cfg.robot.radius);
        for (i, other) in begun {
            let sq = self.robots[i].squad;
            let detail = match other {
                Some(k) => format!("with robot {k}"),
                None => "with an obstacle".to_string(),
            };
            self.event(sq, Some(RobotId(i as u32)), EventKind::Collision, detail);
        }
    }
}

/// A squad stalls when, over the last `stall_window_s`, its leader has
/// neither come `stall_progress_m` nearer the target nor been that far
/// from where it was: stuck, or rocking on the spot (a deadlock or a local
/// minimum). A leader that waits for its formation creeps on, one that
/// chases a target as fast as itself moves, and one that drives back out
/// of a dead end the way it came (back where it was, but it went): none
/// stalls. Its leader at
/// `p`, `d` from the target, at `t`; since when there was no progress (and
/// how far it is) if it stalled now.
fn stall(sq: &mut Squad, p: Vec2, d: f64, t: f64, cfg: &SimConfig) -> Option<(f64, f64)> {
    const SAMPLE_S: f64 = 0.25;
    let (window, progress) = (cfg.stall_window_s, cfg.stall_progress_m);
    if sq.caught_at.is_some() || sq.stalled_at.is_some() {
        return None;
    }
    if sq.history.back().is_some_and(|h| t - h.0 < SAMPLE_S - 1e-9) {
        return None;
    }
    sq.history.push_back((t, p, d));
    while sq.history.len() > 2 && t - sq.history[1].0 >= window - 1e-9 {
        sq.history.pop_front();
    }
    let (t0, p0, d0) = sq.history[0];
    let stayed = || (sq.history.iter()).all(|h| d0 - h.2 < progress && p0.distance(h.1) < progress);
    if t - t0 >= window - 1e-9 && stayed() {
        sq.stalled_at = Some(t);
        return Some((t0, d));
    }
    None
}
