//! The simulation loop: the paper's loop (§4) as a list of phases, one
//! file a phase, each owning its buffers.
//!
//! Only this module sees the whole world; controllers get readings. A
//! step, in order ([`Simulation::step`]):
//!
//! | phase | file | what |
//! | --- | --- | --- |
//! | rows | `record.rs` | the lost robots' trace rows begun |
//! | schedule | `schedule.rs` | scale, rotation, cruise formation at their times |
//! | faults | `faults.rs` | robots fail; their squads react |
//! | elect | `elect.rs` | a silent leader replaced (steps B and C) |
//! | sense | `sense.rs` | what each robot shows the others, the neighbour grid |
//! | decide | `decide.rs` | leaders sense, plan (gap rule) and command |
//! | communicate | `communicate.rs` | the leaders' broadcasts go out |
//! | control | `control.rs` | followers sense, hear and command; reports |
//! | integrate | `integrate.rs` | exact arcs within the limits; targets move |
//! | measure | `measure.rs` | quarantine, catches, stalls, contacts |
//!
//! Recording happens outside: after each step, [`Simulation::samples`]
//! holds one row per robot for the time the step started at (unless the
//! caller wants none: [`Simulation::set_rows`]). Commands from outside are
//! in `manual.rs`, the end of a run and its summary in `outcome.rs`.

mod chunked;
mod communicate;
mod control;
mod decide;
mod elect;
mod faults;
mod integrate;
mod localize;
mod manual;
mod measure;
mod navigate;
mod observe;
mod outcome;
mod record;
mod rejoin;
mod schedule;
mod sense;
mod state;

use std::sync::Arc;

use crate::avoidance::safety::SafetyParams;
use crate::config::{MethodSpec, SimConfig, SquadSpec};
use crate::controller::{Body, Limited, Method, Paper, Safe};
use crate::events::{Event, EventKind};
use crate::formation::Formation;
use crate::metrics::Metrics;
use crate::robot::{Command, Pose, RobotId, SquadId, State};
use crate::target::TargetState;
use crate::world::World;

pub use manual::{CommandError, Manual};
pub use observe::Observation;
pub use record::{run, run_while, LeaderScan, Recorder, RobotSample};
pub use state::{Role, Squad};

use state::{Mind, Robot};

/// The timed phases of a step, in the order they run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The lost robots' rows begun.
    Rows,
    Schedule,
    Faults,
    /// A new leader for a squad whose leader fell silent.
    Elect,
    /// Each robot's estimate of its pose (`[localization]`).
    Localize,
    /// What each robot shows the others, and the neighbour grid.
    Sense,
    /// Leaders' sensing (range scan, surfaces, neighbours) and decisions.
    Decide,
    /// The broadcasts.
    Communicate,
    /// Followers' sensing and controllers, with the safety layer and
    /// limits; the reports.
    Control,
    /// Integration and the targets.
    Integrate,
    /// Metrics and contacts (what a recorder reads).
    Measure,
}

impl Phase {
    pub const ALL: [Phase; 11] = [
        Phase::Rows,
        Phase::Schedule,
        Phase::Faults,
        Phase::Elect,
        Phase::Localize,
        Phase::Sense,
        Phase::Decide,
        Phase::Communicate,
        Phase::Control,
        Phase::Integrate,
        Phase::Measure,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Phase::Rows => "rows",
            Phase::Schedule => "schedule",
            Phase::Faults => "faults",
            Phase::Elect => "elect",
            Phase::Localize => "localize",
            Phase::Sense => "sense",
            Phase::Decide => "decide",
            Phase::Communicate => "communicate",
            Phase::Control => "control",
            Phase::Integrate => "integrate",
            Phase::Measure => "measure",
        }
    }
}

/// A running simulation.
#[derive(Clone)]
pub struct Simulation {
    cfg: SimConfig,
    world: Arc<World>,
    /// Shared by copies of the simulation: a method is read only (the
    /// robots' memories are the simulation's).
    method: Arc<dyn Method>,
    /// The safety layer's parameters, as the method's filter uses them.
    safety: SafetyParams,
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
    /// Each robot's localization, by id (empty with `kind = "truth"`).
    localizers: Vec<crate::localization::Localizer>,
    /// The estimates' errors so far.
    loc_tally: localize::Tally,
    squads: Vec<Squad>,
    /// The leaders' map, if they navigate (`[navigation]`).
    navigator: Option<navigate::Navigator>,
    perception: sense::Perception,
    decide_scratch: decide::DecideScratch,
    control_scratch: control::ControlScratch,
    motion: integrate::Motion,
    measure_scratch: measure::MeasureScratch,
    samples: Vec<RobotSample>,
    targets: Vec<TargetState>,
    events: Vec<Event>,
    metrics: Metrics,
    crossings: u64,
    switches: u64,
    phase_ns: [u64; Phase::ALL.len()],
    /// When the last timed phase ended, if phases are timed
    /// ([`Simulation::time_phases`]: a dozen clock reads a step, 2 % of a
    /// small world's step, so only when asked).
    lap: Option<std::time::Instant>,
    /// Whether [`Simulation::bare_rows`] ran this step.
    bare_rows_written: bool,
    /// Whether steps write their trace rows (see [`Simulation::set_rows`]).
    rows: bool,
}

/// The method a scenario names, inside its limits and the safety layer.
fn make_method(spec: &MethodSpec, safety: SafetyParams) -> Box<dyn Method> {
    fn wrap<M: Method + 'static>(m: M, params: SafetyParams) -> Box<dyn Method> {
        Box::new(Safe {
            inner: Limited(m),
            params,
        })
    }
    use crate::baseline::{behaviour::Behaviour, potential_field::PotentialField};
    match spec {
        MethodSpec::Paper(p) => wrap(Paper { params: *p }, safety),
        MethodSpec::PotentialField(p) => wrap(PotentialField { params: *p }, safety),
        MethodSpec::Behaviour(p) => wrap(Behaviour { params: *p }, safety),
    }
}

impl Simulation {
    /// Sets up the run: robots at their starting poses, leaders elected
    /// (step B), followers assigned to slots (step C).
    pub fn new(cfg: SimConfig) -> Simulation {
        let method = make_method(&cfg.method, cfg.safety_params());
        Simulation::with_method(cfg, method)
    }

    /// [`Simulation::new`] with a method of the caller's instead of the one
    /// the configuration names (a controller of one's own, or one wrapped
    /// for measurement); it is run as given, so wrap it in [`Limited`] and
    /// [`Safe`] to keep the limits and the safety layer.
    pub fn with_method(cfg: SimConfig, method: Box<dyn Method>) -> Simulation {
        let world = Arc::new(World::new(cfg.obstacles.clone()));
        let safety = cfg.safety_params();
        let mut sim = Simulation {
            world,
            method: Arc::from(method),
            safety,
            t: 0.0,
            steps: 0,
            robots: Vec::new(),
            minds: Vec::new(),
            manual: Vec::new(),
            manual_pending: false,
            drift: Vec::new(),
            localizers: Vec::new(),
            loc_tally: Default::default(),
            squads: Vec::new(),
            navigator: None,
            perception: Default::default(),
            decide_scratch: Default::default(),
            control_scratch: Default::default(),
            motion: Default::default(),
            measure_scratch: Default::default(),
            samples: Vec::new(),
            targets: Vec::new(),
            events: Vec::new(),
            metrics: Metrics::new(0),
            crossings: 0,
            switches: 0,
            phase_ns: [0; Phase::ALL.len()],
            lap: None,
            bare_rows_written: false,
            rows: true,
            cfg,
        };
        let margin = match &sim.cfg.method {
            MethodSpec::Paper(p) => p.crossing.margin_m,
            _ => crate::avoidance::crossing::CrossingParams::default().margin_m,
        };
        sim.navigator = navigate::Navigator::new(&sim.cfg, &sim.world, margin);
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

    /// Runs `method` from the next step on instead of the one it ran (the
    /// robots' memories stay: they are the simulation's), and gives that
    /// one back: how a benchmark times a method from outside.
    pub fn replace_method(&mut self, method: Arc<dyn Method>) -> Arc<dyn Method> {
        std::mem::replace(&mut self.method, method)
    }

    /// Advances the run by one step of `dt`: the paper's loop.
    pub fn step(&mut self) {
        if self.lap.is_some() {
            self.lap = Some(std::time::Instant::now());
        }
        self.timed(Phase::Rows, Self::begin_rows);
        self.timed(Phase::Schedule, Self::apply_schedule);
        self.timed(Phase::Faults, Self::apply_faults);
        self.timed(Phase::Elect, Self::elect);
        self.timed(Phase::Localize, Self::localize);
        self.timed(Phase::Sense, Self::sense);
        self.timed(Phase::Decide, Self::decide);
        self.timed(Phase::Communicate, Self::communicate);
        self.timed(Phase::Control, Self::control);
        self.timed(Phase::Control, Self::keep_rejoins);
        self.timed(Phase::Integrate, Self::integrate);
        self.timed(Phase::Integrate, Self::advance_targets);
        self.tick();
        self.timed(Phase::Measure, Self::measure);
    }

    /// Runs `phase` and adds its wall time to its tally: the time since
    /// the last phase ended (one clock read a phase).
    #[inline]
    fn timed(&mut self, phase: Phase, run: fn(&mut Self)) {
        run(self);
        if let Some(lap) = self.lap {
            let now = std::time::Instant::now();
            self.phase_ns[phase as usize] += (now - lap).as_nanos() as u64;
            self.lap = Some(now);
        }
    }

    /// The clock moves on one step, from the step count, so that time does
    /// not drift by rounding.
    fn tick(&mut self) {
        self.steps += 1;
        self.t = self.steps as f64 * self.cfg.dt;
    }

    /// Times each phase of the steps from now on ([`Simulation::phase_times`]).
    pub fn time_phases(&mut self) {
        self.lap.get_or_insert_with(std::time::Instant::now);
    }

    /// Wall time spent in each phase so far, ns, in [`Phase::ALL`] order
    /// (zeros unless [`Simulation::time_phases`] was called).
    /// The control phase includes the safety filter and the limits,
    /// which wrap the controller.
    pub fn phase_times(&self) -> [u64; Phase::ALL.len()] {
        self.phase_ns
    }

    /// The table `formations` as the squads already made hold it, if one
    /// of them has the same (the last squad's is looked at: a swarm's
    /// squads come one after another), else a new one.
    fn shared_formations(&self, formations: &[Formation]) -> Arc<[Formation]> {
        match self.squads.last() {
            Some(sq) if *sq.formations == *formations => sq.formations.clone(),
            _ => formations.into(),
        }
    }

    fn add_squad(&mut self, spec: &SquadSpec) {
        let id = SquadId(self.squads.len() as u32);
        let mut members = Vec::new();
        for pose in &spec.start {
            members.push(RobotId(self.robots.len() as u32));
            self.robots.push(Robot {
                squad: id,
                role: Role::Follower,
                state: State {
                    pose: *pose,
                    cmd: Command::STOP,
                },
            });
            self.minds.push(Mind::default());
            self.manual.push(None);
            self.drift.push(None);
        }
        let formations = self.shared_formations(&spec.formations);
        self.squads.push(Squad::new(id, spec, members, formations));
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

    /// The body every controller knows itself by (robot 0's id: each
    /// robot's view sets its own).
    fn ctl_body(&self) -> Body {
        Body {
            id: RobotId(0),
            squad: SquadId(0),
            radius: self.cfg.robot.radius,
            limits: self.cfg.robot.limits,
            dt: self.cfg.dt,
        }
    }

    /// How many robots, all squads together (lost ones included).
    pub fn robot_count(&self) -> usize {
        self.robots.len()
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
            r.state.pose = pose;
            // The grid the measure phase left no longer holds.
            self.perception.grid_fresh = false;
        }
    }

    /// The robots' poses now, by id.
    pub fn poses(&self) -> Vec<Pose> {
        self.robots.iter().map(|r| r.state.pose).collect()
    }

    /// Each robot's role now, by id.
    pub fn roles(&self) -> Vec<Role> {
        self.robots.iter().map(|r| r.role).collect()
    }

    /// Robot `id`'s true pose and role now (`None`: no such robot), for a
    /// caller that reads a few robots a step without allocating.
    pub fn robot(&self, id: RobotId) -> Option<(Pose, Role)> {
        (self.robots.get(id.index())).map(|r| (r.state.pose, r.role))
    }

    /// Squad `s`'s target's state now.
    pub fn target_state(&self, s: SquadId) -> Option<TargetState> {
        self.squads.get(s.index()).map(|sq| sq.target_now)
    }

    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }
}
