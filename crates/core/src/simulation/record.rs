//! Record: the trace rows a step leaves (one per robot, for the time the
//! step began), the [`Recorder`] a run hands them to, and [`run`].
//!
//! Rows are written as the robots decide (a leader's in the decide phase,
//! a follower's in its control), so that a row is never read back from
//! memory; a lost robot's, and every robot's when a fault is about to
//! change who is what, before anything is decided. Recording to files
//! happens outside the core (`formica_scenario::output`).

use rayon::prelude::*;

use crate::controller::{FollowerDecision, LeaderDecision};
use crate::events::Event;
use crate::geometry::Vec2;
use crate::metrics::Summary;
use crate::robot::{Command, Pose, RobotId, SquadId};
use crate::target::TargetState;
use crate::tracking::PostureError;

use super::state::{Mind, Robot, Role, Squad};
use super::Simulation;

/// One robot at one sampled time: a row of the trace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotSample {
    /// s
    pub t: f64,
    pub id: RobotId,
    pub squad: SquadId,
    pub role: Role,
    pub pose: Pose,
    /// The command carried out from `t` to `t + dt`.
    pub cmd: Command,
    /// Index of the formation held, in the squad's table.
    pub formation: usize,
    /// Scale and rotation (rad) of the formation held.
    pub scale: f64,
    pub rotation: f64,
    /// The desired point of eq 15 (followers only).
    pub slot: Option<Vec2>,
    /// The commanded slot point (η*, θ*) (followers only).
    pub goal: Option<Vec2>,
    pub error: PostureError,
    pub lyapunov: f64,
    /// The gap point (eq 21) the leader is crossing by, if any (leaders only).
    pub gap: Option<Vec2>,
}

impl Default for RobotSample {
    fn default() -> Self {
        RobotSample {
            t: 0.0,
            id: RobotId(0),
            squad: SquadId(0),
            role: Role::Lost,
            pose: Pose::default(),
            cmd: Command::STOP,
            formation: 0,
            scale: 1.0,
            rotation: 0.0,
            slot: None,
            goal: None,
            error: PostureError::default(),
            lyapunov: 0.0,
            gap: None,
        }
    }
}

impl RobotSample {
    /// Robot `i`'s (`r`) row at time `t` before anything is decided: pose,
    /// role and last command.
    pub(super) fn bare(r: &Robot, i: usize, t: f64) -> RobotSample {
        RobotSample {
            t,
            id: RobotId(i as u32),
            squad: r.squad,
            role: r.role,
            pose: r.state.pose,
            cmd: r.state.cmd,
            ..RobotSample::default()
        }
    }

    /// The row of `leader` of `sq` at `pose`, at time `t`, having decided
    /// `d` (the formation in `sq` already the one it commands).
    pub(super) fn leader(
        t: f64,
        leader: RobotId,
        sq: &Squad,
        pose: Pose,
        d: &LeaderDecision,
    ) -> RobotSample {
        RobotSample {
            t,
            id: leader,
            squad: sq.id,
            role: Role::Leader,
            pose,
            cmd: d.cmd,
            formation: sq.active.formation,
            scale: sq.active.scale,
            rotation: sq.active.rotation,
            slot: None,
            goal: None,
            error: d.error,
            lyapunov: d.lyapunov,
            gap: d.gap.map(|g| g.mid),
        }
    }

    /// The row of follower `id` (`r`, `mind`) of `sq` at time `t`, having
    /// decided `d` and taken `cmd`: the formation as its last broadcast
    /// gave it (as the squad holds it if it has heard none).
    pub(super) fn follower(
        t: f64,
        id: RobotId,
        r: &Robot,
        sq: &Squad,
        mind: &Mind,
        cmd: Command,
        d: &FollowerDecision,
    ) -> RobotSample {
        let (formation, scale, rotation) = mind.inbox.map_or(
            (sq.active.formation, sq.active.scale, sq.active.rotation),
            |m| (m.formation, m.scale, m.rotation),
        );
        RobotSample {
            t,
            id,
            squad: r.squad,
            role: Role::Follower,
            pose: r.state.pose,
            cmd,
            formation,
            scale,
            rotation,
            slot: d.desired.map(|p| p.pos),
            goal: d.goal,
            error: d.error,
            lyapunov: d.lyapunov,
            gap: None,
        }
    }
}

/// What a leader read at a sampled time: its range scan, beam by beam
/// (bearing order), as its decision saw it.
#[derive(Clone, Debug, PartialEq)]
pub struct LeaderScan {
    /// s
    pub t: f64,
    pub id: RobotId,
    pub beams: Vec<crate::sensing::Beam>,
}

/// Receives what a run produces, at the edge of the core.
pub trait Recorder {
    /// One sampled time: a row per robot and a state per target.
    fn frame(&mut self, robots: &[RobotSample], targets: &[TargetState]);
    fn event(&mut self, event: &Event);
    /// With `[localization]` other than the truth, each robot's estimate
    /// at the frame just given (`robots`, the same rows), by id.
    fn estimates(&mut self, robots: &[RobotSample], estimates: &[crate::localization::Localizer]) {
        let _ = (robots, estimates);
    }
    /// Whether it records what the leaders read ([`Recorder::scans`]) at
    /// the frame about to be given (asked before each).
    fn wants_scans(&mut self) -> bool {
        false
    }
    /// Each leader's scan at the frame just given, by id.
    fn scans(&mut self, scans: &[LeaderScan]) {
        let _ = scans;
    }
}

/// Runs to the end, handing every `every`-th step (and the last state) to
/// `rec`; `progress` is called after each step with the simulated time.
pub fn run(
    sim: &mut Simulation,
    rec: &mut dyn Recorder,
    every: u64,
    mut progress: impl FnMut(f64),
) -> Summary {
    let go_on = |t| {
        progress(t);
        true
    };
    run_while(sim, rec, every, go_on).expect("a run that always goes on ends")
}

/// [`run`], stopped where `go_on` (called after each step with the
/// simulated time) says no: `None` then (the last state not recorded).
pub fn run_while(
    sim: &mut Simulation,
    rec: &mut dyn Recorder,
    every: u64,
    mut go_on: impl FnMut(f64) -> bool,
) -> Option<Summary> {
    let every = every.max(1);
    let mut scans = Vec::new();
    for e in sim.drain_events() {
        rec.event(&e);
    }
    while !sim.done() {
        sim.step();
        if (sim.steps() - 1).is_multiple_of(every) {
            rec.frame(sim.samples(), sim.target_samples());
            if !sim.localizers().is_empty() {
                rec.estimates(sim.samples(), sim.localizers());
            }
            if rec.wants_scans() {
                sim.leader_scans(&mut scans);
                rec.scans(&scans);
            }
        }
        for e in sim.drain_events() {
            rec.event(&e);
        }
        if !go_on(sim.time()) {
            return None;
        }
    }
    rec.frame(&sim.final_samples(), &sim.target_states());
    Some(sim.summary())
}

impl Simulation {
    /// What each leader read in the step just taken, into `out` (one a
    /// leader of the step's rows, buffers reused): its scan again, from
    /// the pose its row gives, of the world (which does not move), under
    /// the step's noise stream, so the very readings its decision had.
    pub fn leader_scans(&self, out: &mut Vec<LeaderScan>) {
        let step = self.steps.saturating_sub(1);
        let leaders = self.samples.iter().filter(|s| s.role == Role::Leader);
        let mut k = 0;
        for s in leaders {
            if out.len() == k {
                out.push(LeaderScan {
                    t: 0.0,
                    id: s.id,
                    beams: Vec::new(),
                });
            }
            let o = &mut out[k];
            (o.t, o.id) = (s.t, s.id);
            super::sense::scan(
                &self.cfg,
                &self.world,
                s.id.index(),
                s.pose,
                step,
                &mut o.beams,
            );
            k += 1;
        }
        out.truncate(k);
    }

    /// One row per robot, by id, before anything is decided: written here
    /// for the lost only, since the decide and control phases write every
    /// leader's and follower's; [`Simulation::bare_rows`] writes all of
    /// them when a fault is about to change who is what.
    pub(super) fn begin_rows(&mut self) {
        let t = self.t;
        self.bare_rows_written = false;
        if !self.rows {
            self.samples.clear();
            return;
        }
        self.samples
            .resize(self.robots.len(), RobotSample::default());
        self.samples
            .par_iter_mut()
            .zip(&self.robots)
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, (s, r))| {
                if r.role == Role::Lost {
                    *s = RobotSample::bare(r, i, t);
                }
            });
    }

    /// Every robot's row as the step found it (pose, role, last command),
    /// once a step, before the first fault changes a role: a robot lost
    /// now keeps the row of what it was when the step began.
    pub(super) fn bare_rows(&mut self) {
        if self.bare_rows_written || !self.rows {
            return;
        }
        self.bare_rows_written = true;
        let t = self.t;
        self.samples
            .par_iter_mut()
            .zip(&self.robots)
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, (s, r))| *s = RobotSample::bare(r, i, t));
    }

    /// The rows of the last step, one per robot (lost robots included),
    /// for the time the step started at; none if rows are off.
    pub fn samples(&self) -> &[RobotSample] {
        &self.samples
    }

    /// Each robot's localization, by id, as the step just made began (the
    /// time of [`Simulation::samples`]); empty with `kind = "truth"`.
    pub fn localizers(&self) -> &[crate::localization::Localizer] {
        &self.localizers
    }

    /// Whether the steps to come write their trace rows (on from the
    /// start). A caller that reads only the summary, the metrics or the
    /// poses (a sweep, a benchmark) turns them off: a row is some 200
    /// bytes a robot a step, which at 10⁵ robots is memory traffic the
    /// step pays for. Off, [`Simulation::samples`] is empty and
    /// [`Simulation::final_samples`] gives bare rows (pose, role, command).
    pub fn set_rows(&mut self, on: bool) {
        self.rows = on;
    }

    /// Every robot's state now, with the commands of the last step: the
    /// closing rows of a trace.
    pub fn final_samples(&self) -> Vec<RobotSample> {
        if self.samples.len() != self.robots.len() {
            // Before the first step (or with rows off): the poses and
            // commands, nothing decided.
            return (self.robots.iter().enumerate())
                .map(|(i, r)| RobotSample::bare(r, i, self.t))
                .collect();
        }
        let mut out: Vec<RobotSample> = self.samples.clone();
        for s in &mut out {
            let r = &self.robots[s.id.index()];
            s.t = self.t;
            s.pose = r.state.pose;
            s.role = r.role;
        }
        out
    }

    /// The targets' states at the time the last step started.
    pub fn target_samples(&self) -> &[TargetState] {
        &self.targets
    }

    /// The targets' states now.
    pub fn target_states(&self) -> Vec<TargetState> {
        self.squads.iter().map(|s| s.target_now).collect()
    }

    /// Takes the events logged since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }
}
