//! The simulation loop. One step is the paper's loop as a list of phases:
//! apply the schedule, sense, decide (leaders), communicate, control
//! (followers), integrate, advance the targets, measure.
//!
//! Only this module sees the whole world; controllers get readings.
//! Recording happens outside: after each step, [`Simulation::samples`]
//! holds one row per robot for the time the step started at (unless the
//! caller wants none: [`Simulation::set_rows`]).

use crate::avoidance::crossing::{CrossingEvent, Gap};
use crate::config::{Fault, FaultKind, FaultWho, LossPolicy, MethodSpec, SimConfig, SquadSpec};
use crate::controller::{
    Body as CtlBody, FollowerMemory, FollowerView, FormationPlan, LeaderMemory, LeaderMsg,
    LeaderView, Limited, Method, Paper, Readings, Report, Safe,
};
use crate::events::{Event, EventKind};
use crate::formation::assignment::assign;
use crate::formation::gradient;
use crate::formation::Formation;
use crate::geometry::Vec2;
use crate::metrics::{Metrics, Summary};
use crate::rng::Rng;
use crate::robot::{integrate, Body, Command, Pose, RobotId, SquadId};
use crate::sensing::{Beam, Neighbour, RobotGrid};
use crate::target::{Target, TargetState};
use crate::tracking::PostureError;
use crate::world::{SurfacePoint, World};
use rayon::iter::Either;
use rayon::prelude::*;

/// The timed phases of a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Schedule,
    /// What each robot shows the others (positions, velocities, roles)
    /// and the neighbour grid.
    Sense,
    /// Leaders' sensing (range scan, surfaces, neighbours), their
    /// decisions and the broadcast.
    Decide,
    /// Followers' sensing and controllers, with the safety layer and
    /// limits.
    Control,
    /// Integration and the targets.
    Integrate,
    /// Metrics and contacts (what a recorder reads).
    Measure,
}

impl Phase {
    pub const ALL: [Phase; 6] = [
        Phase::Schedule,
        Phase::Sense,
        Phase::Decide,
        Phase::Control,
        Phase::Integrate,
        Phase::Measure,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Phase::Schedule => "schedule",
            Phase::Sense => "sense",
            Phase::Decide => "decide",
            Phase::Control => "control",
            Phase::Integrate => "integrate",
            Phase::Measure => "measure",
        }
    }
}

/// What a robot is in its squad.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Leader,
    Follower,
    /// Out of action: a static obstacle to the others.
    Lost,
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

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::Leader => "leader",
            Role::Follower => "follower",
            Role::Lost => "lost",
        }
    }
}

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

/// What every phase reads of a robot, by id (kept small, 48 bytes: a
/// pass over 10⁵ robots is a pass over memory).
struct Robot {
    squad: SquadId,
    role: Role,
    body: Body,
}

const _: () = assert!(std::mem::size_of::<Robot>() == 48);

/// What only its control reads and writes, beside [`Robot`]: its slot,
/// its controller's memory and the last broadcast it heard.
#[derive(Default)]
struct Mind {
    slot_index: usize,
    memory: FollowerMemory,
    inbox: Option<LeaderMsg>,
}

impl Robot {
    /// Whether its pose and command are finite (else it is quarantined).
    fn is_sane(&self) -> bool {
        self.body.pose.is_finite() && self.body.cmd.v.is_finite() && self.body.cmd.omega.is_finite()
    }

    /// Its row at time `t` before anything is decided (it is robot `i`):
    /// pose, role and last command.
    fn bare_sample(&self, i: usize, t: f64) -> RobotSample {
        RobotSample {
            t,
            id: RobotId(i as u32),
            squad: self.squad,
            role: self.role,
            pose: self.body.pose,
            cmd: self.body.cmd,
            ..RobotSample::default()
        }
    }
}

/// Communicate: squad `sq`'s broadcast goes out, to arrive `delay` steps
/// late; each follower takes it in as its control begins (see
/// [`receive`]). Run for each squad in the decide pass, after its leader.
fn communicate(sq: &mut Squad, delay: usize) {
    sq.outbox.push_back(sq.broadcast);
    while sq.outbox.len() > delay + 1 {
        sq.outbox.pop_front();
    }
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

/// Follower `i` receives its leader's broadcast, `delay` steps late,
/// unless it is out of range or the packet is lost (each robot has its
/// own random stream: the same whatever the thread count); one that
/// misses it keeps the last it had.
fn receive(
    r: &Robot,
    mind: &mut Mind,
    i: usize,
    sq: &Squad,
    noise: &crate::config::Noise,
    seed: u64,
    step: u64,
) {
    let Some(Some(m)) = (if sq.outbox.len() > noise.comm_delay_steps as usize {
        sq.outbox.front().copied()
    } else {
        None
    }) else {
        return;
    };
    if noise
        .comm_range_m
        .is_some_and(|range| r.body.pose.pos.distance(m.leader.pos) > range)
    {
        return;
    }
    if noise.packet_loss > 0.0
        && Rng::stream(seed ^ 0xC0AA, (i as u64) << 32 | step).unit() < noise.packet_loss
    {
        return;
    }
    mind.inbox = Some(m);
}

/// The command a robot carries out: its controller's `cmd`, unless one
/// was set from outside (`manual`), which then goes through the robot's
/// limits and (unless turned off) the safety layer.
fn manual_command(
    manual: Option<Manual>,
    cmd: Command,
    r: &Readings,
    cfg: &SimConfig,
    safety: &crate::avoidance::safety::SafetyParams,
) -> Command {
    let Some(m) = manual else {
        return cmd;
    };
    let limits = cfg.robot.limits;
    let asked = limits.clamp(m.cmd, r.prev_cmd, cfg.dt);
    if !m.safety {
        return asked;
    }
    let at = crate::avoidance::safety::Situation {
        pose: r.pose,
        radius: cfg.robot.radius,
        prev: r.prev_cmd,
        limits: &limits,
        dt: cfg.dt,
        near: r.near,
        neighbours: r.neighbours,
    };
    crate::avoidance::safety::filter(safety, &at, asked).cmd
}

/// A command given from outside the controller, for one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Manual {
    pub cmd: Command,
    /// Whether it still goes through the safety layer.
    pub safety: bool,
}

/// Why [`Simulation::command`] refused a command.
#[derive(Clone, Debug, PartialEq)]
pub enum CommandError {
    /// No robot has this id; the second field is the highest id.
    NoRobot(u32, usize),
    /// The robot is out of action.
    Lost(u32),
    NotFinite {
        id: u32,
        what: &'static str,
        value: f64,
    },
}

impl std::fmt::Display for CommandError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CommandError::NoRobot(id, last) => {
                write!(f, "no robot {id} (ids run from 0 to {last})")
            }
            CommandError::Lost(id) => write!(f, "robot {id} is lost and takes no commands"),
            CommandError::NotFinite { id, what, value } => {
                write!(f, "robot {id}: {what} = {value} is not a finite number")
            }
        }
    }
}

impl std::error::Error for CommandError {}

/// A squad's state.
pub struct Squad {
    pub id: SquadId,
    pub name: String,
    pub members: Vec<RobotId>,
    pub leader: Option<RobotId>,
    pub target: Target,
    /// `target.state()` now, computed once a step.
    target_now: TargetState,
    /// Its formations, shared with the squads that have the same table
    /// (a swarm's thousands of squads read one table, kept in cache).
    pub formations: std::sync::Arc<[Formation]>,
    pub cruise: usize,
    pub crossing: usize,
    /// The formation commanded now.
    pub active: usize,
    pub scale: f64,
    pub rotation: f64,
    pub caught_at: Option<f64>,
    /// The gap the leader is crossing, if any.
    pub gap: Option<Gap>,
    /// The largest distance of a follower from its commanded slot, m.
    pub max_slot_error: f64,
    /// When the squad was found stalled, s.
    pub stalled_at: Option<f64>,
    /// When its leader was lost, while no new one is elected, s.
    pub leader_lost_at: Option<f64>,
    /// The leader's position and range to the target, sampled every
    /// quarter second over the stall window.
    history: std::collections::VecDeque<(f64, Vec2, f64)>,
    schedule: Vec<crate::config::Keyframe>,
    next_keyframe: usize,
    memory: LeaderMemory,
    broadcast: Option<LeaderMsg>,
    /// Broadcasts on their way (the communication delay).
    outbox: std::collections::VecDeque<Option<LeaderMsg>>,
    reports: Vec<Report>,
    last_change_t: f64,
    /// Its leader's command and trace row this step, from the decide
    /// phase to the control phase.
    lead: Option<(Command, RobotSample)>,
    /// Its leader's neighbours' ids this step, likewise.
    lead_ids: Vec<u32>,
}

/// Robots a chunk of [`Chunked`] lists.
const CHUNK: usize = 64;

/// A list per robot, kept in chunks of [`CHUNK`] robots, one buffer a
/// chunk: a phase that goes through the robots in order reads memory in
/// order, and a chunk is filled by one thread, in robot order.
struct Chunked<T> {
    robots: usize,
    chunks: Vec<Chunk<T>>,
}

struct Chunk<T> {
    items: Vec<T>,
    /// Where each of the chunk's robots' lists ends in `items`.
    ends: Vec<u32>,
}

impl<T> Default for Chunked<T> {
    fn default() -> Self {
        Chunked {
            robots: 0,
            chunks: Vec::new(),
        }
    }
}

impl<T> Chunked<T> {
    /// Room for `robots` lists (their contents are the filler's).
    fn resize(&mut self, robots: usize) {
        self.robots = robots;
        self.chunks.resize_with(robots.div_ceil(CHUNK), || Chunk {
            items: Vec::new(),
            ends: Vec::new(),
        });
    }

    /// Robot `i`'s list.
    fn get(&self, i: usize) -> &[T] {
        let c = &self.chunks[i / CHUNK];
        let j = i % CHUNK;
        let start = if j == 0 { 0 } else { c.ends[j - 1] as usize };
        &c.items[start..c.ends[j] as usize]
    }
}

impl<T> Chunk<T> {
    fn clear(&mut self) {
        self.items.clear();
        self.ends.clear();
    }

    /// Ends the list of the chunk's next robot at what `items` holds now.
    fn close(&mut self) {
        self.ends.push(self.items.len() as u32);
    }
}

/// Per-robot sensor buffers, reused every step.
#[derive(Default)]
struct SenseBuffers {
    positions: Vec<Vec2>,
    grid: RobotGrid,
    /// Whether `grid` indexes `positions` as they are, in cells of the
    /// neighbour range (the measure phase builds it for the next step).
    grid_fresh: bool,
    /// Each robot's estimate of its own pose (the truth without noise).
    estimates: Vec<Pose>,
    /// Each robot's velocity (last command along its heading), as its
    /// neighbours sense it.
    velocities: Vec<Vec2>,
    /// Each robot's role as the step began (whether it keeps clear on its
    /// own), so that sensing need not read the robots.
    roles: Vec<Role>,
    /// What each squad's leader left for the log (crossing events, the
    /// formation it switched from), reused.
    lead_decisions: Vec<Option<(Vec<CrossingEvent>, Option<usize>)>>,
    /// The control phase's reports, by robot, reused from step to step.
    decisions: Vec<Option<Report>>,
    /// Each squad's sum of squared slot errors and count this step, and
    /// whether its formation has had time to settle.
    slot_errors: Vec<(f64, u32, bool)>,
    /// The integrate phase's (effort, state finite) per robot.
    moved: Vec<(f64, bool)>,
    /// Whether every robot's state was finite after the last integrate.
    all_sane: bool,
    /// The measure phase's catches and stalls per squad, reused.
    squad_marks: Vec<SquadMarks>,
    /// The measure phase's (clearance, separation) per robot, and the
    /// robots each touches.
    contacts: Vec<(f64, f64, Vec<usize>)>,
    /// Each robot's neighbours this step (the robots within the neighbour
    /// range as the step began), by index, for the contact count.
    near_ids: Chunked<u32>,
}

/// What a squad's leader did this step, as the measure phase finds it.
#[derive(Clone, Copy, Default)]
struct SquadMarks {
    /// It caught the target, this far from it (m).
    caught: Option<f64>,
    /// It stalled: no progress since (s), this far from the target (m).
    stalled: Option<(f64, f64)>,
}

/// What one robot senses, as its decision is taken: a buffer a thread,
/// kept from robot to robot (see [`SCRATCH`]).
#[derive(Default)]
struct Senses {
    scan: Vec<Beam>,
    near: Vec<SurfacePoint>,
    neighbours: Vec<Neighbour>,
}

thread_local! {
    /// The thread's [`Senses`], each robot's in turn.
    static SCRATCH: std::cell::RefCell<Senses> = const {
        std::cell::RefCell::new(Senses {
            scan: Vec::new(),
            near: Vec::new(),
            neighbours: Vec::new(),
        })
    };
}

impl SenseBuffers {
    /// Robot `i` senses round it, from where the step found every robot:
    /// the obstacle surfaces within the proximity range, and the robots
    /// within the neighbour range (not itself), into `out`.
    fn sense_round(
        &self,
        world: &World,
        spec: &crate::config::RobotSpec,
        i: usize,
        out: &mut Senses,
    ) {
        let at = self.positions[i];
        out.near.clear();
        world.append_surface_near(at, spec.proximity_range_m, &mut out.near);
        out.neighbours.clear();
        let blank = Neighbour {
            id: RobotId(0),
            pos: Vec2::ZERO,
            active: false,
            vel: Vec2::ZERO,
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
            },
        );
    }

    /// The ids of the robots within the neighbour range of robot `i` (not
    /// itself), appended to `ids`, in the order [`Self::sense_round`]
    /// gives them.
    fn neighbour_ids(&self, spec: &crate::config::RobotSpec, i: usize, ids: &mut Vec<u32>) {
        let at = self.positions[i];
        (self.grid).gather_near(at, spec.neighbour_range_m, i, ids, 0, |k, _| k as u32);
    }

    /// What robot `i`, whose body is `body`, reads this step: its pose
    /// estimate, its last command, and what it sensed (`senses`).
    fn readings<'a>(&self, i: usize, body: &Body, senses: &'a Senses) -> Readings<'a> {
        Readings {
            pose: self.estimates.get(i).copied().unwrap_or(body.pose),
            prev_cmd: body.cmd,
            scan: &senses.scan,
            near: &senses.near,
            neighbours: &senses.neighbours,
        }
    }
}

/// A running simulation.
pub struct Simulation {
    cfg: SimConfig,
    world: World,
    method: Box<dyn Method>,
    /// The safety layer's parameters, as the method's filter uses them.
    safety: crate::avoidance::safety::SafetyParams,
    t: f64,
    steps: u64,
    robots: Vec<Robot>,
    /// Each robot's [`Mind`], by id.
    minds: Vec<Mind>,
    /// A command set from outside for the next step, by id (see
    /// [`Simulation::command`]), and whether any is.
    manual: Vec<Option<Manual>>,
    manual_pending: bool,
    /// A lost robot's uncontrolled command (a drifting fault), by id.
    drift: Vec<Option<Command>>,
    squads: Vec<Squad>,
    sense: SenseBuffers,
    samples: Vec<RobotSample>,
    targets: Vec<TargetState>,
    events: Vec<Event>,
    metrics: Metrics,
    crossings: u64,
    switches: u64,
    phase_ns: [u64; 6],
    /// Whether [`Simulation::bare_rows`] ran this step.
    bare_rows_written: bool,
    /// Whether steps write their trace rows (see [`Simulation::set_rows`]).
    rows: bool,
}

fn make_method(
    spec: &MethodSpec,
    safety: crate::avoidance::safety::SafetyParams,
) -> Box<dyn Method> {
    match spec {
        MethodSpec::Paper(p) => Box::new(Safe {
            inner: Limited(Paper { params: *p }),
            params: safety,
        }),
        MethodSpec::PotentialField(p) => Box::new(Safe {
            inner: Limited(crate::baseline::potential_field::PotentialField { params: *p }),
            params: safety,
        }),
        MethodSpec::Behaviour(p) => Box::new(Safe {
            inner: Limited(crate::baseline::behaviour::Behaviour { params: *p }),
            params: safety,
        }),
    }
}

impl Simulation {
    /// Sets up the run: robots at their starting poses, leaders elected
    /// (step B), followers assigned to slots (step C).
    pub fn new(cfg: SimConfig) -> Simulation {
        let world = World::new(cfg.obstacles.clone());
        // A robot unsure of its own position by σ keeps 3σ more margin.
        let mut safety = cfg.safety;
        safety.margin_m += 3.0 * cfg.noise.pose_sigma_m;
        let method = make_method(&cfg.method, safety);
        let mut sim = Simulation {
            world,
            method,
            safety,
            t: 0.0,
            steps: 0,
            robots: Vec::new(),
            minds: Vec::new(),
            manual: Vec::new(),
            manual_pending: false,
            drift: Vec::new(),
            squads: Vec::new(),
            sense: SenseBuffers::default(),
            samples: Vec::new(),
            targets: Vec::new(),
            events: Vec::new(),
            metrics: Metrics::new(0),
            crossings: 0,
            switches: 0,
            phase_ns: [0; 6],
            bare_rows_written: false,
            rows: true,
            cfg,
        };
        let specs = sim.cfg.squads.clone();
        for spec in &specs {
            sim.add_squad(spec);
        }
        sim.metrics = Metrics::new(sim.robots.len());
        for s in 0..sim.squads.len() {
            sim.elect_and_assign(s);
        }
        sim
    }

    /// The table `formations` as the squads already made hold it, if one
    /// of them has the same (the last squad's is looked at: a swarm's
    /// squads come one after another), else a new one.
    fn shared_formations(&self, formations: &[Formation]) -> std::sync::Arc<[Formation]> {
        match self.squads.last() {
            Some(sq) if *sq.formations == *formations => sq.formations.clone(),
            _ => formations.into(),
        }
    }

    fn add_squad(&mut self, spec: &SquadSpec) {
        let id = SquadId(self.squads.len() as u32);
        let mut members = Vec::new();
        for pose in &spec.start {
            let rid = RobotId(self.robots.len() as u32);
            members.push(rid);
            self.robots.push(Robot {
                squad: id,
                role: Role::Follower,
                body: Body {
                    pose: *pose,
                    cmd: Command::STOP,
                },
            });
            self.minds.push(Mind::default());
            self.manual.push(None);
            self.drift.push(None);
        }
        let mut schedule = spec.schedule.clone();
        schedule.sort_by(|a, b| a.t.total_cmp(&b.t));
        self.squads.push(Squad {
            id,
            name: spec.name.clone(),
            members,
            leader: None,
            target: spec.target.clone(),
            target_now: spec.target.state(),
            formations: self.shared_formations(&spec.formations),
            cruise: spec.cruise,
            crossing: spec.crossing,
            active: spec.cruise,
            scale: 1.0,
            rotation: 0.0,
            caught_at: None,
            gap: None,
            max_slot_error: 0.0,
            stalled_at: None,
            leader_lost_at: None,
            history: std::collections::VecDeque::new(),
            schedule,
            next_keyframe: 0,
            memory: LeaderMemory::default(),
            broadcast: None,
            outbox: std::collections::VecDeque::new(),
            reports: Vec::new(),
            last_change_t: 0.0,
            lead: None,
            lead_ids: Vec::new(),
        });
        let _ = spec.assignment;
    }

    fn event(&mut self, squad: SquadId, robot: Option<RobotId>, kind: EventKind, detail: String) {
        self.events.push(Event {
            t: self.t,
            squad,
            robot,
            kind,
            detail,
        });
    }

    /// Step B: the leader is the living robot nearest the target (the
    /// lowest id among equals). Step C: the others take the slots of the
    /// cruise formation by the squad's assignment rule.
    fn elect_and_assign(&mut self, s: usize) {
        let target = self.squads[s].target.state().pose.pos;
        let alive: Vec<RobotId> = self.squads[s]
            .members
            .iter()
            .copied()
            .filter(|r| self.robots[r.index()].role != Role::Lost)
            .collect();
        let Some(leader) = alive.iter().copied().min_by(|a, b| {
            let da = self.robots[a.index()].body.pose.pos.distance(target);
            let db = self.robots[b.index()].body.pose.pos.distance(target);
            da.total_cmp(&db).then(a.cmp(b))
        }) else {
            return;
        };
        self.robots[leader.index()].role = Role::Leader;
        self.squads[s].leader = Some(leader);
        let sid = self.squads[s].id;
        let d = self.robots[leader.index()].body.pose.pos.distance(target);
        self.event(
            sid,
            Some(leader),
            EventKind::LeaderElected,
            format!("distance to target {d:.3} m"),
        );
        let followers: Vec<RobotId> = alive.into_iter().filter(|&r| r != leader).collect();
        let lp = self.robots[leader.index()].body.pose;
        let squad = &self.squads[s];
        let (scale, rotation) = (squad.scale, squad.rotation);
        let mut slots = squad.formations[squad.cruise].slots.clone();
        if self.cfg.on_loss == LossPolicy::Shrink {
            slots.truncate(followers.len());
        }
        let cost = self.slot_costs(&followers, lp, &slots, scale, rotation);
        let rule = self.cfg.squads[s].assignment;
        let chosen = assign(rule, &cost);
        for (f, k) in followers.iter().zip(chosen) {
            self.robots[f.index()].role = Role::Follower;
            let mind = &mut self.minds[f.index()];
            mind.slot_index = k;
            mind.memory = FollowerMemory::default();
            let sl = slots[k];
            let detail = format!(
                "slot {k} (range {:.3} m, bearing {:.1} deg)",
                sl.range,
                sl.bearing.to_degrees()
            );
            self.event(sid, Some(*f), EventKind::SlotAssigned, detail);
        }
    }

    /// Advances the run by one step of `dt`.
    pub fn step(&mut self) {
        let mut clock = std::time::Instant::now();
        self.reset_samples();
        self.apply_schedule();
        self.apply_faults();
        self.lap(Phase::Schedule, &mut clock);
        self.sense();
        self.lap(Phase::Sense, &mut clock);
        // (with each squad's communicate)
        self.decide();
        self.lap(Phase::Decide, &mut clock);
        self.control();
        self.lap(Phase::Control, &mut clock);
        self.integrate();
        self.advance_targets();
        self.lap(Phase::Integrate, &mut clock);
        self.steps += 1;
        // From the step count, so that time does not drift by rounding.
        self.t = self.steps as f64 * self.cfg.dt;
        self.measure();
        self.lap(Phase::Measure, &mut clock);
    }

    fn lap(&mut self, phase: Phase, clock: &mut std::time::Instant) {
        let now = std::time::Instant::now();
        self.phase_ns[phase as usize] += (now - *clock).as_nanos() as u64;
        *clock = now;
    }

    /// Wall time spent in each phase so far, ns, in [`Phase::ALL`] order.
    /// The control phase includes the safety filter and the limits,
    /// which wrap the controller.
    pub fn phase_times(&self) -> [u64; 6] {
        self.phase_ns
    }

    /// Faults: robots fail at their times (or at random with a rate); a
    /// squad that lost its leader elects a new one once its followers have
    /// heard nothing for `leader_timeout_s`.
    fn apply_faults(&mut self) {
        let dt = self.cfg.dt;
        for k in 0..self.cfg.faults.len() {
            match self.cfg.faults[k] {
                Fault::At { t, who, kind } if t <= self.t + 1e-9 && t > self.t - dt + 1e-9 => {
                    let victim = match who {
                        FaultWho::Robot(r) => Some(r),
                        FaultWho::Leader(s) => self.squads.get(s.index()).and_then(|q| q.leader),
                    };
                    if let Some(r) = victim {
                        self.bare_rows();
                        self.lose(r, kind);
                    }
                }
                Fault::Rate { per_s, start, kind } if self.t >= start => {
                    for i in 0..self.robots.len() {
                        if self.robots[i].role == Role::Lost {
                            continue;
                        }
                        let mut rng =
                            Rng::stream(self.cfg.seed ^ 0xFA17, (i as u64) << 32 | self.steps);
                        if rng.unit() < per_s * dt {
                            self.bare_rows();
                            self.lose(RobotId(i as u32), kind);
                        }
                    }
                }
                _ => {}
            }
        }
        for s in 0..self.squads.len() {
            if let Some(at) = self.squads[s].leader_lost_at {
                if self.t - at >= self.cfg.leader_timeout_s - 1e-9 {
                    self.squads[s].leader_lost_at = None;
                    self.bare_rows();
                    self.elect_and_assign(s);
                }
            }
        }
    }

    /// Distance of each follower to each slot's point (slots at `scale`
    /// and `rotation`, leader at `lp`): the cost matrix of step C.
    fn slot_costs(
        &self,
        followers: &[RobotId],
        lp: Pose,
        slots: &[crate::formation::Slot],
        scale: f64,
        rotation: f64,
    ) -> Vec<Vec<f64>> {
        followers
            .iter()
            .map(|f| {
                let p = self.robots[f.index()].body.pose.pos;
                slots
                    .iter()
                    .map(|sl| {
                        p.distance(gradient::desired_point(
                            lp,
                            gradient::commanded(*sl, scale, rotation),
                        ))
                    })
                    .collect()
            })
            .collect()
    }

    /// Robot `r` fails: it becomes `lost` (an obstacle to the others), and
    /// its squad reacts.
    fn lose(&mut self, r: RobotId, kind: FaultKind) {
        let Some(robot) = self.robots.get_mut(r.index()) else {
            return;
        };
        if robot.role == Role::Lost {
            return;
        }
        let was = robot.role;
        robot.role = Role::Lost;
        // A lost robot takes no command, nor the one it was given.
        self.manual[r.index()] = None;
        self.drift[r.index()] = match kind {
            FaultKind::Drift { v, omega } => Some(Command::new(v, omega)),
            _ => None,
        };
        let s = robot.squad.index();
        let sid = robot.squad;
        let what = match kind {
            FaultKind::Stop => "stopped".to_string(),
            FaultKind::Die => "died".to_string(),
            FaultKind::Drift { v, omega } => format!("drifting at {v} m/s, {omega} rad/s"),
        };
        self.event(
            sid,
            Some(r),
            EventKind::RobotLost,
            format!("{} {what}", was.name()),
        );
        if was == Role::Leader {
            let sq = &mut self.squads[s];
            sq.leader = None;
            sq.broadcast = None;
            sq.leader_lost_at = Some(self.t);
            self.event(
                sid,
                Some(r),
                EventKind::LeaderLost,
                format!("a new leader within {} s", self.cfg.leader_timeout_s),
            );
        } else if self.cfg.on_loss == LossPolicy::Shrink {
            self.reassign(s);
        }
    }

    /// The living followers of squad `s` take the first slots of its
    /// formations, by the squad's rule: the formation shrinks.
    fn reassign(&mut self, s: usize) {
        let Some(leader) = self.squads[s].leader else {
            return;
        };
        let followers: Vec<RobotId> = self.squads[s]
            .members
            .iter()
            .copied()
            .filter(|r| self.robots[r.index()].role == Role::Follower)
            .collect();
        let lp = self.robots[leader.index()].body.pose;
        let sq = &self.squads[s];
        let slots: Vec<_> = sq.formations[sq.active]
            .slots
            .iter()
            .take(followers.len())
            .copied()
            .collect();
        let cost = self.slot_costs(&followers, lp, &slots, sq.scale, sq.rotation);
        let chosen = assign(self.cfg.squads[s].assignment, &cost);
        for (f, k) in followers.iter().zip(&chosen) {
            self.minds[f.index()].slot_index = *k;
        }
        let sid = self.squads[s].id;
        self.event(
            sid,
            None,
            EventKind::SlotsReassigned,
            format!(
                "{} followers on the first {} slots",
                followers.len(),
                followers.len()
            ),
        );
    }

    /// One row per robot, by id, before anything is decided: written here
    /// for the lost only, since the decide and control phases write every
    /// leader's and follower's; [`Simulation::bare_rows`] writes all of
    /// them when a fault is about to change who is what.
    fn reset_samples(&mut self) {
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
                    *s = r.bare_sample(i, t);
                }
            });
    }

    /// Every robot's row as the step found it (pose, role, last command),
    /// once a step, before the first fault changes a role: a robot lost
    /// now keeps the row of what it was when the step began.
    fn bare_rows(&mut self) {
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
            .for_each(|(i, (s, r))| *s = r.bare_sample(i, t));
    }

    fn apply_schedule(&mut self) {
        for s in 0..self.squads.len() {
            loop {
                let sq = &mut self.squads[s];
                let Some(kf) = sq.schedule.get(sq.next_keyframe).copied() else {
                    break;
                };
                if kf.t > self.t + 1e-9 {
                    break;
                }
                sq.next_keyframe += 1;
                sq.scale = kf.scale.unwrap_or(sq.scale);
                sq.rotation = kf.rotation.unwrap_or(sq.rotation);
                sq.cruise = kf.formation.unwrap_or(sq.cruise);
                sq.last_change_t = self.t;
                let detail = format!(
                    "scale {:.3}, rotation {:.1} deg, cruise {}",
                    sq.scale,
                    sq.rotation.to_degrees(),
                    sq.formations[sq.cruise].name
                );
                let id = sq.id;
                self.event(id, None, EventKind::ScheduleApplied, detail);
            }
        }
    }

    /// Sense: what each robot knows of itself and shows the others (its
    /// pose estimate, position, velocity and role), robots in parallel,
    /// and the grid of their positions. What each senses round it is read
    /// as its decision begins, from these: leaders in the decide phase,
    /// followers in the control phase (see [`SenseBuffers::sense_round`]),
    /// so that the lists pass through a buffer of the thread's, not memory.
    fn sense(&mut self) {
        let n = self.robots.len();
        let SenseBuffers {
            positions,
            grid,
            grid_fresh,
            estimates,
            velocities,
            roles,
            ..
        } = &mut self.sense;
        let noise = self.cfg.noise;
        let (seed, step) = (self.cfg.seed, self.steps);
        let exact = noise.pose_sigma_m == 0.0 && noise.heading_sigma_rad == 0.0;
        estimates.resize(n, Pose::default());
        positions.resize(n, Vec2::ZERO);
        velocities.resize(n, Vec2::ZERO);
        roles.resize(n, Role::Lost);
        estimates
            .par_iter_mut()
            .zip(positions.par_iter_mut())
            .zip(velocities.par_iter_mut())
            .zip(roles.par_iter_mut())
            .zip(self.robots.par_iter())
            .enumerate()
            .with_min_len(512)
            .for_each(|(i, ((((est, pos), vel), role), r))| {
                let p = r.body.pose;
                *est = if exact {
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
                *vel = p.heading() * r.body.cmd.v;
                *role = r.role;
            });
        // The measure phase leaves the grid of these positions, unless
        // a pose was set from outside since (or this is the first step).
        if !*grid_fresh {
            grid.rebuild(positions, self.cfg.robot.neighbour_range_m);
        }
        *grid_fresh = false;
    }

    /// Robot `i`'s range scan from `pose` into `out` (cleared first), with
    /// the sensor's noise: rays that drop out read nothing, the others
    /// read their distance give or take `range_sigma` (each robot its own
    /// random stream, whatever the thread count).
    fn scan(cfg: &SimConfig, world: &World, i: usize, pose: Pose, step: u64, out: &mut Vec<Beam>) {
        let (sensor, noise) = (&cfg.robot.sensor, &cfg.noise);
        sensor.scan(world, pose, out);
        if noise.range_sigma_m > 0.0 || noise.ray_dropout > 0.0 {
            let mut g = Rng::stream(cfg.seed ^ 0x5CA4, (i as u64) << 32 | step);
            for b in out.iter_mut() {
                if g.unit() < noise.ray_dropout {
                    b.distance = sensor.max_range;
                    b.obstacle = None;
                } else if b.obstacle.is_some() {
                    b.distance = (b.distance + noise.range_sigma_m * g.normal())
                        .clamp(0.0, sensor.max_range);
                }
            }
        }
    }

    fn ctl_body(&self) -> CtlBody {
        CtlBody {
            radius: self.cfg.robot.radius,
            limits: self.cfg.robot.limits,
            dt: self.cfg.dt,
        }
    }

    /// Decide, then communicate: each leader plans (gap rule, formation
    /// switch) and chooses its own command (a command set from outside
    /// goes through its limits and safety here), and its squad's broadcast
    /// goes out; squads in parallel, their events and tallies applied in
    /// order. What is the leader's own (its command, its row) waits in its
    /// squad for the control phase, which goes through the robots in order.
    fn decide(&mut self) {
        let mut decisions = std::mem::take(&mut self.sense.lead_decisions);
        let body = self.ctl_body();
        let (t, sense, robots, method) = (self.t, &self.sense, &self.robots, &*self.method);
        // The commands from outside, if there are any.
        let manual = self.manual_pending.then_some(&self.manual[..]);
        let (cfg, safety, world, step) = (&self.cfg, &self.safety, &self.world, self.steps);
        let delay = cfg.noise.comm_delay_steps as usize;
        let spec = &cfg.robot;
        self.squads
            .par_iter_mut()
            .with_min_len(4)
            .map(|sq| {
                sq.lead = None;
                let effects = sq.leader.and_then(|leader| {
                    let leader = leader.index();
                    let pose = robots[leader].body.pose;
                    // It senses as it plans, into the thread's buffers: its
                    // scan (2 KB) and lists never leave the cache.
                    SCRATCH.with_borrow_mut(|senses| {
                        Self::scan(cfg, world, leader, pose, step, &mut senses.scan);
                        sense.sense_round(world, spec, leader, senses);
                        sq.lead_ids.clear();
                        (sq.lead_ids).extend(senses.neighbours.iter().map(|nb| nb.id.0));
                        let view = LeaderView {
                            t,
                            body,
                            readings: sense.readings(leader, &robots[leader].body, senses),
                            target: sq.target_now,
                            reports: &sq.reports,
                            plan: FormationPlan {
                                table: &sq.formations,
                                cruise: sq.cruise,
                                crossing: sq.crossing,
                                scale: sq.scale,
                                rotation: sq.rotation,
                            },
                        };
                        let mut d = method.lead(&mut sq.memory, &view);
                        d.cmd = manual_command(
                            manual.and_then(|m| m[leader]),
                            d.cmd,
                            &view.readings,
                            cfg,
                            safety,
                        );
                        Self::apply_lead(sq, RobotId(leader as u32), &mut d, pose, t)
                    })
                });
                // Communicate, while the squad is at hand.
                communicate(sq, delay);
                effects
            })
            .collect_into_vec(&mut decisions);
        // What is not the squad's own, in squad order: events, tallies.
        for (s, effects) in decisions.drain(..).enumerate() {
            let (Some((events, left)), Some(leader)) = (effects, self.squads[s].leader) else {
                continue;
            };
            self.log_crossing(s, leader, &events);
            if let Some(left) = left {
                let sq = &self.squads[s];
                let detail = format!(
                    "{} -> {}",
                    sq.formations[left].name, sq.formations[sq.active].name
                );
                let id = sq.id;
                self.switches += 1;
                self.event(id, Some(leader), EventKind::FormationSwitched, detail);
            }
        }
        self.sense.lead_decisions = decisions;
    }

    /// A leader's decision `d` takes effect in its squad `sq`, at time
    /// `t`: the formation it commands, the gap, the broadcast, and the
    /// command and trace row the control phase gives the leader (`pose`:
    /// where it is). What it leaves for the log, if anything: its crossing
    /// events and the formation it switched from.
    fn apply_lead(
        sq: &mut Squad,
        leader: RobotId,
        d: &mut crate::controller::LeaderDecision,
        pose: Pose,
        t: f64,
    ) -> Option<(Vec<CrossingEvent>, Option<usize>)> {
        let left = (d.formation != sq.active).then_some(sq.active);
        if left.is_some() {
            sq.active = d.formation;
            sq.last_change_t = t;
        }
        sq.gap = d.gap;
        sq.broadcast = Some(LeaderMsg {
            leader: pose,
            leader_cmd: d.cmd,
            formation: sq.active,
            scale: sq.scale,
            rotation: sq.rotation,
            t,
        });
        let row = RobotSample {
            t,
            id: leader,
            squad: sq.id,
            role: Role::Leader,
            pose,
            cmd: d.cmd,
            formation: sq.active,
            scale: sq.scale,
            rotation: sq.rotation,
            slot: None,
            goal: None,
            error: d.error,
            lyapunov: d.lyapunov,
            gap: d.gap.map(|g| g.mid),
        };
        sq.lead = Some((d.cmd, row));
        (left.is_some() || !d.events.is_empty()).then(|| (std::mem::take(&mut d.events), left))
    }

    fn log_crossing(&mut self, s: usize, leader: RobotId, events: &[CrossingEvent]) {
        let sid = self.squads[s].id;
        for e in events {
            let (kind, detail) = match e {
                CrossingEvent::Started { width, mid, line } => {
                    self.crossings += 1;
                    (
                        EventKind::CrossingStarted,
                        format!(
                            "gap {width:.3} m at ({:.3}, {:.3}), line {line}",
                            mid.x, mid.y
                        ),
                    )
                }
                CrossingEvent::Ended => (EventKind::CrossingEnded, String::new()),
                CrossingEvent::Refused { width, mid } => (
                    EventKind::GapRefused,
                    format!(
                        "gap {width:.3} m at ({:.3}, {:.3}) too narrow",
                        mid.x, mid.y
                    ),
                ),
                CrossingEvent::Detour { bearing } => (
                    EventKind::Detour,
                    format!("bearing {:.1} deg", bearing.to_degrees()),
                ),
            };
            self.event(sid, Some(leader), kind, detail);
        }
    }

    /// Control: every follower runs its method on its readings and inbox
    /// and takes the command (with its trace row), and every leader the
    /// command its decide phase chose, in parallel; then each follower
    /// reports its position and slot error to its leader, each squad's in
    /// robot order.
    fn control(&mut self) {
        let body = self.ctl_body();
        let mut outs = std::mem::take(&mut self.sense.decisions);
        let mut near_ids = std::mem::take(&mut self.sense.near_ids);
        let (t, cfg, safety) = (self.t, &self.cfg, &self.safety);
        let (seed, step) = (cfg.seed, self.steps);
        let (method, squads, sense) = (&*self.method, &self.squads, &self.sense);
        let (world, spec) = (&self.world, &self.cfg.robot);
        let n = self.robots.len();
        near_ids.resize(n);
        outs.resize(n, None);
        // A command from outside is taken (once) if there is any.
        let pending = self.manual_pending;
        // Robot `i` takes its command (a follower decides it), writes its
        // row, if any, and notes the ids of its neighbours in `ids`.
        let one = |i: usize,
                   r: &mut Robot,
                   mind: &mut Mind,
                   manual: &mut Option<Manual>,
                   sample: Option<&mut RobotSample>,
                   ids: &mut Vec<u32>|
         -> Option<Report> {
            let manual = if pending { manual.take() } else { None };
            let sq = &squads[r.squad.index()];
            match r.role {
                Role::Follower => {}
                Role::Lost => {
                    sense.neighbour_ids(spec, i, ids);
                    return None;
                }
                Role::Leader => {
                    // The command, row and neighbours of its decide phase.
                    if let Some((cmd, row)) =
                        sq.lead.filter(|_| sq.leader == Some(RobotId(i as u32)))
                    {
                        ids.extend_from_slice(&sq.lead_ids);
                        r.body.cmd = cmd;
                        if let Some(sample) = sample {
                            *sample = row;
                        }
                    } else {
                        sense.neighbour_ids(spec, i, ids);
                    }
                    return None;
                }
            }
            receive(r, mind, i, sq, &cfg.noise, seed, step);
            // It senses round it (no scan: followers have none) into the
            // thread's buffers, and decides.
            let (d, cmd) = SCRATCH.with_borrow_mut(|senses| {
                senses.scan.clear();
                sense.sense_round(world, spec, i, senses);
                ids.extend(senses.neighbours.iter().map(|nb| nb.id.0));
                let readings = sense.readings(i, &r.body, senses);
                let view = FollowerView {
                    t,
                    body,
                    readings,
                    msg: mind.inbox.as_ref(),
                    formations: &sq.formations,
                    slot_index: mind.slot_index,
                };
                let d = method.follow(&mut mind.memory, &view);
                let cmd = manual_command(manual, d.cmd, &readings, cfg, safety);
                (d, cmd)
            });
            let pos = r.body.pose.pos;
            // A follower that has never heard its leader is nowhere near
            // its slot as far as the leader is concerned.
            let slot_error = d.goal.map_or(f64::INFINITY, |g| g.distance(pos));
            r.body.cmd = cmd;
            if let Some(sample) = sample {
                let (formation, scale, rotation) =
                    mind.inbox.map_or((sq.active, sq.scale, sq.rotation), |m| {
                        (m.formation, m.scale, m.rotation)
                    });
                *sample = RobotSample {
                    t,
                    id: RobotId(i as u32),
                    squad: r.squad,
                    role: Role::Follower,
                    pose: r.body.pose,
                    cmd,
                    formation,
                    scale,
                    rotation,
                    slot: d.desired.map(|p| p.pos),
                    goal: d.goal,
                    error: d.error,
                    lyapunov: d.lyapunov,
                    gap: None,
                };
            }
            Some(Report { pos, slot_error })
        };
        // Chunks of robots in parallel, each chunk's robots in order (a
        // chunk of neighbour ids is filled by one thread); rows, or none.
        let rows = if self.rows {
            Either::Left(self.samples.par_chunks_mut(CHUNK).map(Some))
        } else {
            Either::Right((0..n.div_ceil(CHUNK)).into_par_iter().map(|_| None))
        };
        self.robots
            .par_chunks_mut(CHUNK)
            .zip(self.minds.par_chunks_mut(CHUNK))
            .zip(self.manual.par_chunks_mut(CHUNK))
            .zip(outs.par_chunks_mut(CHUNK))
            .zip(near_ids.chunks.par_iter_mut())
            .zip(rows)
            .enumerate()
            .for_each(
                |(c, (((((robots, minds), manual), outs), ids), mut rows))| {
                    ids.clear();
                    let members = robots.iter_mut().zip(minds).zip(manual).zip(outs);
                    for (j, (((r, mind), manual), out)) in members.enumerate() {
                        let sample = rows.as_deref_mut().map(|s| &mut s[j]);
                        *out = one(c * CHUNK + j, r, mind, manual, sample, &mut ids.items);
                        ids.close();
                    }
                },
            );
        self.sense.near_ids = near_ids;
        // Every command from outside was taken (a lost robot's was dropped
        // when it was lost).
        self.manual_pending = false;
        // Each squad gathers its followers' reports, in robot order (its
        // members are in id order): squads in parallel.
        let mut sq_err = std::mem::take(&mut self.sense.slot_errors);
        sq_err.resize(self.squads.len(), (0.0, 0, false));
        let reports = &outs;
        let settled_after = (self.t, self.cfg.settle_s);
        self.squads
            .par_iter_mut()
            .zip(sq_err.par_iter_mut())
            .with_min_len(64)
            .for_each(|(sq, err)| {
                sq.reports.clear();
                sq.max_slot_error = 0.0;
                let (t, settle) = settled_after;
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
        self.sense.decisions = outs;
        for &(sum, n, settled) in &sq_err {
            if n > 0 {
                self.metrics
                    .formation_sample((sum / n as f64).sqrt(), settled);
            }
        }
        self.sense.slot_errors = sq_err;
    }

    /// Integrate: exact arcs, within the physical limits whatever was asked;
    /// robots in parallel (each its own path length and new position, for
    /// the measure phase), the effort summed in order. A robot whose state
    /// turned non-finite is put back where it was (at the origin if that
    /// was not finite either), stopped, and noted for the quarantine.
    fn integrate(&mut self) {
        let dt = self.cfg.dt;
        let limits = self.cfg.robot.limits;
        let mut moved = std::mem::take(&mut self.sense.moved);
        self.sense.positions.resize(self.robots.len(), Vec2::ZERO);
        self.robots
            .par_iter_mut()
            .zip(self.drift.par_iter())
            .zip(self.metrics.path_length.par_iter_mut())
            .zip(self.sense.positions.par_iter_mut())
            .with_min_len(256)
            .map(|(((r, drift), path), at)| {
                if r.role == Role::Lost {
                    r.body.cmd = drift.unwrap_or(Command::STOP);
                    if drift.is_none() {
                        let sane = r.is_sane();
                        if !sane {
                            r.body.pose = Pose::default();
                        }
                        *at = r.body.pose.pos;
                        return (0.0, sane);
                    }
                }
                let cmd = Command::new(
                    r.body.cmd.v.clamp(-limits.v_max, limits.v_max),
                    r.body.cmd.omega.clamp(-limits.omega_max, limits.omega_max),
                );
                let before = r.body.pose;
                r.body.pose = integrate(r.body.pose, cmd, dt);
                r.body.cmd = cmd;
                *path += r.body.pose.pos.distance(before.pos);
                let sane = r.is_sane();
                if !sane {
                    // Stopped where it last was sane, for the quarantine.
                    r.body = Body {
                        pose: Some(before).filter(Pose::is_finite).unwrap_or_default(),
                        cmd: Command::STOP,
                    };
                }
                *at = r.body.pose.pos;
                ((cmd.v * cmd.v + cmd.omega * cmd.omega) * dt, sane)
            })
            .collect_into_vec(&mut moved);
        self.sense.all_sane = true;
        for &(e, ok) in &moved {
            self.metrics.control_effort += e;
            self.sense.all_sane &= ok;
        }
        self.sense.moved = moved;
    }

    /// Drives robot `id` with `cmd` for the next step instead of its
    /// controller (which still runs, so its memory stays current). The
    /// robot's speed and turn limits always apply; with `safety` the
    /// command also goes through the safety layer, as the controller's
    /// would. A robot that is lost by the time the step runs ignores it.
    pub fn command(&mut self, id: RobotId, cmd: Command, safety: bool) -> Result<(), CommandError> {
        self.command_all(&[(id, cmd)], safety).map_err(|(_, e)| e)
    }

    /// [`Simulation::command`] for several robots at once, all or none:
    /// every command is checked first, and the first refused (its index
    /// in `commands`, and why) leaves every robot as it was.
    pub fn command_all(
        &mut self,
        commands: &[(RobotId, Command)],
        safety: bool,
    ) -> Result<(), (usize, CommandError)> {
        for (k, &(id, cmd)) in commands.iter().enumerate() {
            self.check_command(id, cmd).map_err(|e| (k, e))?;
        }
        for &(id, cmd) in commands {
            self.manual[id.index()] = Some(Manual { cmd, safety });
            self.manual_pending = true;
        }
        Ok(())
    }

    fn check_command(&self, id: RobotId, cmd: Command) -> Result<(), CommandError> {
        let Some(r) = self.robots.get(id.index()) else {
            return Err(CommandError::NoRobot(
                id.0,
                self.robots.len().saturating_sub(1),
            ));
        };
        for (what, value) in [("v", cmd.v), ("omega", cmd.omega)] {
            if !value.is_finite() {
                return Err(CommandError::NotFinite {
                    id: id.0,
                    what,
                    value,
                });
            }
        }
        if r.role == Role::Lost {
            return Err(CommandError::Lost(id.0));
        }
        Ok(())
    }

    /// How many robots, all squads together (lost ones included).
    pub fn robot_count(&self) -> usize {
        self.robots.len()
    }

    /// Each squad's target moves on (squads in parallel); `targets` keeps
    /// where they were as the step began.
    fn advance_targets(&mut self) {
        let dt = self.cfg.dt;
        self.squads
            .par_iter_mut()
            .with_min_len(64)
            .map(|sq| {
                let was = sq.target_now;
                sq.target.advance(dt);
                sq.target_now = sq.target.state();
                was
            })
            .collect_into_vec(&mut self.targets);
    }

    /// Measure: quarantine, catches and stalls, contacts, clearances.
    fn measure(&mut self) {
        self.quarantine();
        self.measure_squads();
        self.measure_contacts();
    }

    /// A robot whose state turned non-finite is stopped where it last was
    /// sane and taken out of action (`lost`), and the trace says so: it
    /// must not poison its neighbours' readings.
    fn quarantine(&mut self) {
        if self.sense.all_sane {
            return;
        }
        // Integrate has put each back where it was (see there).
        let bad: Vec<usize> = (self.sense.moved.iter().enumerate())
            .filter_map(|(i, &(_, sane))| (!sane).then_some(i))
            .collect();
        for i in bad {
            self.drift[i] = None;
            let sq = self.robots[i].squad;
            self.event(
                sq,
                Some(RobotId(i as u32)),
                EventKind::Quarantined,
                "state turned non-finite; stopped and taken out".into(),
            );
            self.lose(RobotId(i as u32), FaultKind::Stop);
        }
    }

    /// Catches and stalls: squads in parallel, then their events in order
    /// (every catch, then every stall).
    fn measure_squads(&mut self) {
        let (t, robots, cfg) = (self.t, &self.robots, &self.cfg);
        let mut found = std::mem::take(&mut self.sense.squad_marks);
        self.squads
            .par_iter_mut()
            .with_min_len(64)
            .map(|sq| {
                let Some(l) = sq.leader else {
                    return SquadMarks::default();
                };
                let p = robots[l.index()].body.pose.pos;
                let d = p.distance(sq.target_now.pose.pos);
                let mut caught = None;
                if sq.caught_at.is_none() && d <= cfg.catch_radius {
                    sq.caught_at = Some(t);
                    caught = Some(d);
                }
                let stalled = Self::stall(sq, p, d, t, cfg);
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
                self.event(
                    id,
                    Some(l),
                    EventKind::Stalled,
                    format!("no progress toward the target since t = {t0:.2} s, {d:.3} m away"),
                );
            }
        }
        self.sense.squad_marks = found;
    }

    /// A squad stalls when, over the last `stall_window_s`, its leader has
    /// neither come `stall_progress_m` nearer the target nor moved that far
    /// from where it was: stuck, or rocking on the spot (a deadlock or a
    /// local minimum). A leader that waits for its formation creeps on, and
    /// one that chases a target as fast as itself moves: neither stalls.
    /// Its leader at `p`, `d` from the target, at `t`; since when there was
    /// no progress (and how far it is) if it stalled now.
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
        if t - t0 >= window - 1e-9 && d0 - d < progress && p0.distance(p) < progress {
            sq.stalled_at = Some(t);
            return Some((t0, d));
        }
        None
    }

    /// Contacts, least clearance and separation: robots in parallel (each
    /// looking at the robots after it), the tallies in order. The grid of
    /// the positions integrate left is built here, for the next step's
    /// sensing.
    fn measure_contacts(&mut self) {
        let r = self.cfg.robot.radius;
        let range = self.cfg.robot.neighbour_range_m;
        let reach = (2.0 * r).max(range);
        let n = self.robots.len();
        // Two robots within 2r now were within 2r + 2·v_max·dt when the
        // step sensed them: if the neighbour range covers that, this
        // step's neighbour lists hold every pair that can touch.
        let slack = 2.0 * self.cfg.robot.limits.v_max * self.cfg.dt;
        let lists = range >= 2.0 * r + slack && self.sense.near_ids.robots == n;
        let SenseBuffers {
            positions,
            grid,
            grid_fresh,
            contacts,
            near_ids,
            ..
        } = &mut self.sense;
        let mut per = std::mem::take(contacts);
        per.resize_with(n, || (0.0, 0.0, Vec::new()));
        let (positions, near_ids, world) = (&*positions, &*near_ids, &self.world);
        let clearance = |p: Vec2| world.clearance_within(p, reach) - r;
        if lists {
            // The grid (serial) beside the contacts from the lists.
            rayon::join(
                || grid.rebuild(positions, range),
                || {
                    per.par_iter_mut().enumerate().with_min_len(64).for_each(
                        |(i, (c, sep, touching))| {
                            let p = positions[i];
                            *c = clearance(p);
                            *sep = f64::INFINITY;
                            touching.clear();
                            for k in near_ids.get(i).iter().map(|&k| k as usize) {
                                pair_after(i, p, k, positions[k], r, sep, touching);
                            }
                            touching.sort_unstable();
                        },
                    )
                },
            );
            *grid_fresh = true;
        } else {
            grid.rebuild(positions, reach);
            let grid = &*grid;
            per.par_iter_mut()
                .enumerate()
                .with_min_len(64)
                .for_each(|(i, (c, sep, touching))| {
                    let p = positions[i];
                    *c = clearance(p);
                    *sep = f64::INFINITY;
                    touching.clear();
                    grid.for_each_near(p, reach, |k, q| pair_after(i, p, k, q, r, sep, touching));
                    touching.sort_unstable();
                });
            // In cells of the neighbour range it is the grid the next
            // step's sensing would build from these positions.
            *grid_fresh = reach == range;
        }
        let mut new_contacts = Vec::new();
        for (i, (clearance, sep, touching)) in per.iter().enumerate() {
            let (clearance, sep) = (*clearance, *sep);
            let m = &mut self.metrics;
            m.min_obstacle_clearance = m.min_obstacle_clearance.min(clearance);
            m.min_separation = m.min_separation.min(sep);
            if m.obstacle_contact(i, clearance < 0.0) {
                new_contacts.push((i, None));
            }
            for &k in touching {
                if m.contact((i as u32, k as u32), true) {
                    new_contacts.push((i, Some(k)));
                }
            }
        }
        self.sense.contacts = per;
        self.metrics.release_contacts(&self.sense.positions, r);
        for (i, other) in new_contacts {
            let sq = self.robots[i].squad;
            let detail = match other {
                Some(k) => format!("with robot {k}"),
                None => "with an obstacle".to_string(),
            };
            self.event(sq, Some(RobotId(i as u32)), EventKind::Collision, detail);
        }
    }

    /// Whether the run is over: out of time, or (with `stop_on_catch`)
    /// every target caught and every formation settled, or `after_catch_s`
    /// since the last catch.
    pub fn done(&self) -> bool {
        if self.t >= self.cfg.duration - 1e-9 {
            return true;
        }
        if self.cfg.stop_on_stall
            && self
                .squads
                .iter()
                .all(|s| s.caught_at.is_some() || s.stalled_at.is_some())
        {
            return true;
        }
        if !self.cfg.stop_on_catch || self.squads.iter().any(|s| s.caught_at.is_none()) {
            return false;
        }
        let last = self
            .squads
            .iter()
            .filter_map(|s| s.caught_at)
            .fold(0.0, f64::max);
        let settled = self
            .squads
            .iter()
            .all(|s| s.active == s.cruise && s.max_slot_error <= self.cfg.settle_tolerance_m);
        settled || self.t - last >= self.cfg.after_catch_s - 1e-9
    }

    /// The rows of the last step, one per robot (lost robots included),
    /// for the time the step started at; none if rows are off.
    pub fn samples(&self) -> &[RobotSample] {
        &self.samples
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
                .map(|(i, r)| r.bare_sample(i, self.t))
                .collect();
        }
        let mut out: Vec<RobotSample> = self.samples.clone();
        for s in &mut out {
            let r = &self.robots[s.id.index()];
            s.t = self.t;
            s.pose = r.body.pose;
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

    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn squads(&self) -> &[Squad] {
        &self.squads
    }

    pub fn method_name(&self) -> &str {
        self.method.name()
    }

    /// Overwrites robot `id`'s pose, as a disturbance from outside (tests,
    /// and front ends that drive robots by hand).
    pub fn set_pose(&mut self, id: RobotId, pose: Pose) {
        if let Some(r) = self.robots.get_mut(id.index()) {
            r.body.pose = pose;
            // The grid the measure phase left no longer holds.
            self.sense.grid_fresh = false;
        }
    }

    /// The robots' poses now, by id.
    pub fn poses(&self) -> Vec<Pose> {
        self.robots.iter().map(|r| r.body.pose).collect()
    }

    /// Each robot's role now, by id.
    pub fn roles(&self) -> Vec<Role> {
        self.robots.iter().map(|r| r.role).collect()
    }

    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }

    /// The outcome so far.
    pub fn summary(&self) -> Summary {
        let m = &self.metrics;
        let times: Vec<Option<f64>> = self.squads.iter().map(|s| s.caught_at).collect();
        let caught = times.iter().all(Option::is_some);
        Summary {
            caught,
            catch_time: if caught {
                times.iter().flatten().copied().reduce(f64::max)
            } else {
                None
            },
            squad_catch_times: times,
            collisions: m.collisions,
            min_obstacle_clearance: m.min_obstacle_clearance,
            min_separation: m.min_separation,
            formation_rms: m.formation_rms(),
            formation_rms_settled: m.formation_rms_settled(),
            max_settled_rms: m.max_settled_rms,
            path_length_total: m.path_length.iter().sum(),
            path_length: m.path_length.clone(),
            control_effort: m.control_effort,
            steps: self.steps,
            sim_time: self.t,
            crossings: self.crossings,
            formation_switches: self.switches,
            stalled: self
                .squads
                .iter()
                .any(|s| s.stalled_at.is_some() && s.caught_at.is_none()),
            stall_events: self
                .squads
                .iter()
                .filter(|s| s.stalled_at.is_some())
                .count() as u64,
        }
    }
}

/// Receives what a run produces, at the edge of the core.
pub trait Recorder {
    /// One sampled time: a row per robot and a state per target.
    fn frame(&mut self, robots: &[RobotSample], targets: &[TargetState]);
    fn event(&mut self, event: &Event);
}

/// Runs to the end, handing every `every`-th step (and the last state) to
/// `rec`; `progress` is called after each step with the simulated time.
pub fn run(
    sim: &mut Simulation,
    rec: &mut dyn Recorder,
    every: u64,
    mut progress: impl FnMut(f64),
) -> Summary {
    let every = every.max(1);
    for e in sim.drain_events() {
        rec.event(&e);
    }
    while !sim.done() {
        sim.step();
        if (sim.steps() - 1).is_multiple_of(every) {
            rec.frame(sim.samples(), sim.target_samples());
        }
        for e in sim.drain_events() {
            rec.event(&e);
        }
        progress(sim.time());
    }
    rec.frame(&sim.final_samples(), &sim.target_states());
    sim.summary()
}
