//! Control: each follower takes in its leader's broadcast, senses round
//! it, runs its method on its readings and inbox (the gradient step of
//! eqs 11-15, the posture error of eqs 4-6 and the drive law, inside the
//! limits and the safety layer) and takes its command; each leader takes
//! the command its decide phase chose. Then each follower reports its
//! position and slot error to its leader.

use rayon::iter::Either;
use rayon::prelude::*;

use crate::avoidance::safety::SafetyParams;
use crate::config::SimConfig;
use crate::controller::{Body, FollowerView, Method, Report, RouteAhead};
use crate::robot::RobotId;
use crate::world::World;

use super::chunked::{Chunked, CHUNK};
use super::communicate::receive;
use super::manual::{manual_command, Manual};
use super::record::RobotSample;
use super::sense::{self, Perception};
use super::state::{Mind, Robot, Role, Squad};
use super::Simulation;

/// The control phase's buffers, kept from step to step.
#[derive(Clone, Default)]
pub(super) struct ControlScratch {
    /// Each robot's report to its leader (followers only).
    reports: Vec<Option<Report>>,
    /// Each squad's sum of squared slot errors and count this step, and
    /// whether its formation has had time to settle.
    slot_errors: Vec<(f64, u32, bool)>,
    /// Each robot's neighbours this step (the robots within the neighbour
    /// range as the step began), by index, for the measure phase's
    /// contact count.
    pub(super) near_ids: Chunked<u32>,
}

/// What every robot's control reads, the same for all.
struct Context<'a> {
    t: f64,
    step: u64,
    body: Body,
    cfg: &'a SimConfig,
    safety: &'a SafetyParams,
    world: &'a World,
    method: &'a dyn Method,
    perception: &'a Perception,
    squads: &'a [Squad],
    /// Whether any command from outside is waiting.
    pending: bool,
}

/// What one robot's control writes: its mind, the command from outside
/// waiting for it, its row (if rows are kept), its neighbours' ids.
struct Out<'a> {
    mind: &'a mut Mind,
    manual: &'a mut Option<Manual>,
    row: Option<&'a mut RobotSample>,
    ids: &'a mut Vec<u32>,
}

impl Simulation {
    /// The control phase: chunks of robots in parallel, each chunk's
    /// robots in order (a chunk of neighbour ids is filled by one thread);
    /// then the reports.
    pub(super) fn control(&mut self) {
        let mut reports = std::mem::take(&mut self.control_scratch.reports);
        let mut near_ids = std::mem::take(&mut self.control_scratch.near_ids);
        let n = self.robots.len();
        near_ids.resize(n);
        reports.resize(n, None);
        let cx = Context {
            t: self.t,
            step: self.steps,
            body: self.ctl_body(),
            cfg: &self.cfg,
            safety: &self.safety,
            world: &self.world,
            method: &*self.method,
            perception: &self.perception,
            squads: &self.squads,
            pending: self.manual_pending,
        };
        let rows = if self.rows {
            Either::Left(self.samples.par_chunks_mut(CHUNK).map(Some))
        } else {
            Either::Right((0..n.div_ceil(CHUNK)).into_par_iter().map(|_| None))
        };
        self.robots
            .par_chunks_mut(CHUNK)
            .zip(self.minds.par_chunks_mut(CHUNK))
            .zip(self.manual.par_chunks_mut(CHUNK))
            .zip(reports.par_chunks_mut(CHUNK))
            .zip(near_ids.chunks.par_iter_mut())
            .zip(rows)
            .enumerate()
            .for_each(
                |(c, (((((robots, minds), manual), reports), ids), mut rows))| {
                    ids.clear();
                    let members = robots.iter_mut().zip(minds).zip(manual).zip(reports);
                    for (j, (((r, mind), manual), report)) in members.enumerate() {
                        let row = rows.as_deref_mut().map(|s| &mut s[j]);
                        let out = Out {
                            mind,
                            manual,
                            row,
                            ids: &mut ids.items,
                        };
                        *report = control_one(&cx, c * CHUNK + j, r, out);
                        ids.close();
                    }
                },
            );
        self.control_scratch.near_ids = near_ids;
        // Every command from outside was taken (a lost robot's was dropped
        // when it was lost).
        self.manual_pending = false;
        self.gather_reports(&reports);
        self.control_scratch.reports = reports;
    }

    /// Each squad gathers its followers' reports, in robot order (its
    /// members are in id order), squads in parallel; the formation error
    /// goes to the metrics in squad order.
    fn gather_reports(&mut self, reports: &[Option<Report>]) {
        let mut sq_err = std::mem::take(&mut self.control_scratch.slot_errors);
        sq_err.resize(self.squads.len(), (0.0, 0, false));
        let (t, settle) = (self.t, self.cfg.settle_s);
        self.squads
            .par_iter_mut()
            .zip(sq_err.par_iter_mut())
            .with_min_len(64)
            .for_each(|(sq, err)| {
                sq.reports.clear();
                sq.max_slot_error = 0.0;
                *err = (0.0, 0, t - sq.last_change_t >= settle);
                for m in &sq.members {
                    let Some(report) = reports[m.index()] else {
                        continue;
                    };
                    let e = report.slot_error;
                    if e.is_finite() {
                        err.0 += e * e;
                        err.1 += 1;
                    }
                    sq.reports.push(report);
                    sq.max_slot_error = sq.max_slot_error.max(e);
                }
            });
        for &(sum, n, settled) in &sq_err {
            if n > 0 {
                (self.metrics).formation_sample((sum / n as f64).sqrt(), settled);
            }
        }
        self.control_scratch.slot_errors = sq_err;
    }
}

/// Robot `i` (`r`) takes its command (a follower decides it), writes its
/// row, if any, and notes the ids of its neighbours; a follower's report.
#[inline]
fn control_one(cx: &Context, i: usize, r: &mut Robot, out: Out) -> Option<Report> {
    let manual = if cx.pending { out.manual.take() } else { None };
    let sq = &cx.squads[r.squad.index()];
    match r.role {
        Role::Follower => Some(follow(cx, i, r, sq, manual, out)),
        Role::Lost => {
            cx.perception.neighbour_ids(&cx.cfg.robot, i, out.ids);
            None
        }
        Role::Leader => {
            take_lead(cx, i, r, sq, out);
            None
        }
    }
}

/// Leader `i` (`r`) of `sq` takes the command, row and neighbours of its
/// decide phase (one that was not its squad's leader then senses its
/// neighbours now).
fn take_lead(cx: &Context, i: usize, r: &mut Robot, sq: &Squad, out: Out) {
    match sq.lead.filter(|_| sq.leader == Some(RobotId(i as u32))) {
        Some((cmd, row)) => {
            out.ids.extend_from_slice(&sq.lead_ids);
            r.state.cmd = cmd;
            if let Some(sample) = out.row {
                *sample = row;
            }
        }
        None => cx.perception.neighbour_ids(&cx.cfg.robot, i, out.ids),
    }
}

/// Follower `i` (`r`) of `sq` takes in the broadcast, senses round it (no
/// scan: followers have none) into the thread's buffers, and decides; its
/// command (`manual`, if one was set from outside) and row, and its report.
fn follow(
    cx: &Context,
    i: usize,
    r: &mut Robot,
    sq: &Squad,
    manual: Option<Manual>,
    out: Out,
) -> Report {
    let Out { mind, row, ids, .. } = out;
    receive(r, mind, i, sq, &cx.cfg.noise, cx.cfg.seed, cx.step);
    let (d, cmd) = sense::with_senses(|senses| {
        senses.scan.clear();
        cx.perception
            .sense_round(cx.world, &cx.cfg.robot, i, senses);
        ids.extend(senses.neighbours.iter().map(|nb| nb.id.0));
        let readings = cx.perception.readings(i, &r.state, senses);
        // A localized follower that sees its leader takes the leader's
        // place from what it senses (relative to itself, so exact in its
        // own frame) rather than from the leader's estimate: the
        // formation is the leader's relative slots, and two robots'
        // estimates disagree by more than a narrow passage allows.
        let msg = mind.inbox.map(|mut m| {
            if cx.perception.localized() {
                let seen = senses.neighbours.iter().find(|nb| Some(nb.id) == sq.leader);
                if let Some(nb) = seen {
                    m.leader.pos = nb.pos;
                }
            }
            m
        });
        let view = FollowerView {
            t: cx.t,
            body: Body {
                id: RobotId(i as u32),
                squad: r.squad,
                ..cx.body
            },
            readings,
            msg: msg.as_ref(),
            formations: &sq.formations,
            slot_index: mind.slot_index,
            route: mind.rejoin.route.as_ref().map(|r| RouteAhead {
                points: &r.points,
                lookahead_m: cx.cfg.navigation.lookahead_m,
            }),
        };
        let d = cx.method.follow(&mut mind.memory, &view);
        let cmd = manual_command(manual, d.cmd, &readings, cx.cfg, cx.safety);
        (d, cmd)
    });
    // Where it believes itself (its estimate, with `[localization]`).
    let pos = cx.perception.believed(i, r.state.pose).pos;
    // A follower that has never heard its leader is nowhere near its slot
    // as far as the leader is concerned.
    let slot_error = d.goal.map_or(f64::INFINITY, |g| g.distance(pos));
    mind.rejoin.goal = d.goal;
    r.state.cmd = cmd;
    if let Some(sample) = row {
        *sample = RobotSample::follower(cx.t, RobotId(i as u32), r, sq, mind, cmd, &d);
    }
    let rejoining = mind.rejoin.route.is_some();
    Report {
        pos,
        slot_error,
        rejoining,
    }
}
