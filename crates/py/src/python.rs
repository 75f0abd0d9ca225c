//! The Python module `formica._formica` (feature `python`): the
//! simulation class, the batch of worlds, the exceptions.

use crate::{snapshot, worlds};
use std::path::PathBuf;
use std::time::Instant;

use formica_core::events::Event;
use formica_core::robot::{Command, RobotId};
use formica_core::simulation::{
    CommandError as CoreCommandError, Recorder, RobotSample, Simulation,
};
use formica_core::target::TargetState;
use formica_scenario::output::{self, RunRecorder};
use formica_scenario::Scenario;
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyList, PyTuple};

create_exception!(
    _formica,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be run: the message names the file, the key, the value and what was expected, as the command line prints it."
);
create_exception!(
    _formica,
    SnapshotError,
    PyValueError,
    "Bytes that are not a snapshot of this version of formica, or whose scenario does not match."
);
create_exception!(
    _formica,
    CommandError,
    PyValueError,
    "A command that cannot be given: no such robot, a lost robot, or a value that is not finite."
);

pub(crate) fn scenario_error(e: formica_scenario::ScenarioError) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

/// A column of the trace, as numpy will see it.
trait Column: Copy {
    const DTYPE: &'static str;
    fn write(self, out: &mut [u8]);
}

impl Column for f64 {
    const DTYPE: &'static str = "<f8";
    fn write(self, out: &mut [u8]) {
        out.copy_from_slice(&self.to_le_bytes());
    }
}

impl Column for u32 {
    const DTYPE: &'static str = "<u4";
    fn write(self, out: &mut [u8]) {
        out.copy_from_slice(&self.to_le_bytes());
    }
}

impl Column for u8 {
    const DTYPE: &'static str = "u1";
    fn write(self, out: &mut [u8]) {
        out[0] = self;
    }
}

/// `(dtype, bytearray)` for numpy.frombuffer: one copy, little-endian.
fn column<'py, T: Column>(py: Python<'py>, values: &[T]) -> PyResult<Bound<'py, PyTuple>> {
    let size = std::mem::size_of::<T>();
    let buf = PyByteArray::new_with(py, std::mem::size_of_val(values), |bytes| {
        for (chunk, v) in bytes.chunks_exact_mut(size).zip(values) {
            v.write(chunk);
        }
        Ok(())
    })?;
    PyTuple::new(py, [T::DTYPE.into_pyobject(py)?.into_any(), buf.into_any()])
}

fn or_nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

/// The trace, column by column, as `trace.csv` has it.
#[derive(Default)]
struct Trace {
    t: Vec<f64>,
    squad: Vec<u32>,
    id: Vec<u32>,
    role: Vec<u8>,
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
    v: Vec<f64>,
    omega: Vec<f64>,
    /// Index into [`Sim::formation_names`].
    formation: Vec<u32>,
    scale: Vec<f64>,
    rotation: Vec<f64>,
    slot_x: Vec<f64>,
    slot_y: Vec<f64>,
    goal_x: Vec<f64>,
    goal_y: Vec<f64>,
    xe: Vec<f64>,
    ye: Vec<f64>,
    thetae: Vec<f64>,
    lyapunov: Vec<f64>,
    gap_x: Vec<f64>,
    gap_y: Vec<f64>,
}

/// `a` then `b`, field by field.
macro_rules! joined {
    ($a:expr, $b:expr, $ty:ident { $($f:ident),* }) => {
        $ty { $($f: [$a.$f.as_slice(), $b.$f.as_slice()].concat()),* }
    };
}

impl Trace {
    fn then(&self, b: &Trace) -> Trace {
        joined!(
            self,
            b,
            Trace {
                t,
                squad,
                id,
                role,
                x,
                y,
                theta,
                v,
                omega,
                formation,
                scale,
                rotation,
                slot_x,
                slot_y,
                goal_x,
                goal_y,
                xe,
                ye,
                thetae,
                lyapunov,
                gap_x,
                gap_y
            }
        )
    }

    fn push(&mut self, s: &RobotSample, formation: u32, clock: &output::StepClock) {
        self.t.push(clock.time(s.t));
        self.squad.push(s.squad.0);
        self.id.push(s.id.0);
        self.role.push(output::role_code(s.role));
        self.x.push(s.pose.pos.x);
        self.y.push(s.pose.pos.y);
        self.theta.push(s.pose.theta);
        self.v.push(s.cmd.v);
        self.omega.push(s.cmd.omega);
        self.formation.push(formation);
        self.scale.push(s.scale);
        self.rotation.push(s.rotation);
        self.slot_x.push(or_nan(s.slot.map(|p| p.x)));
        self.slot_y.push(or_nan(s.slot.map(|p| p.y)));
        self.goal_x.push(or_nan(s.goal.map(|p| p.x)));
        self.goal_y.push(or_nan(s.goal.map(|p| p.y)));
        self.xe.push(s.error.x);
        self.ye.push(s.error.y);
        self.thetae.push(s.error.theta);
        self.lyapunov.push(s.lyapunov);
        self.gap_x.push(or_nan(s.gap.map(|p| p.x)));
        self.gap_y.push(or_nan(s.gap.map(|p| p.y)));
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("t", column(py, &self.t)?)?;
        d.set_item("squad", column(py, &self.squad)?)?;
        d.set_item("id", column(py, &self.id)?)?;
        d.set_item("role", column(py, &self.role)?)?;
        for (k, v) in [("x", &self.x), ("y", &self.y), ("theta", &self.theta)] {
            d.set_item(k, column(py, v)?)?;
        }
        d.set_item("v", column(py, &self.v)?)?;
        d.set_item("omega", column(py, &self.omega)?)?;
        d.set_item("formation", column(py, &self.formation)?)?;
        let rest = [
            ("scale", &self.scale),
            ("rotation", &self.rotation),
            ("slot_x", &self.slot_x),
            ("slot_y", &self.slot_y),
            ("goal_x", &self.goal_x),
            ("goal_y", &self.goal_y),
            ("xe", &self.xe),
            ("ye", &self.ye),
            ("thetae", &self.thetae),
            ("lyapunov", &self.lyapunov),
            ("gap_x", &self.gap_x),
            ("gap_y", &self.gap_y),
        ];
        for (k, v) in rest {
            d.set_item(k, column(py, v)?)?;
        }
        Ok(d)
    }
}

/// The targets' trace, as `target.csv` has it.
#[derive(Default)]
struct Targets {
    t: Vec<f64>,
    squad: Vec<u32>,
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
    v: Vec<f64>,
    omega: Vec<f64>,
}

impl Targets {
    fn then(&self, b: &Targets) -> Targets {
        joined!(
            self,
            b,
            Targets {
                t,
                squad,
                x,
                y,
                theta,
                v,
                omega
            }
        )
    }

    fn push(&mut self, t: f64, states: &[TargetState], clock: &output::StepClock) {
        let t = clock.time(t);
        for (k, s) in states.iter().enumerate() {
            self.t.push(t);
            self.squad.push(k as u32);
            self.x.push(s.pose.pos.x);
            self.y.push(s.pose.pos.y);
            self.theta.push(s.pose.theta);
            self.v.push(s.v);
            self.omega.push(s.omega);
        }
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("t", column(py, &self.t)?)?;
        d.set_item("squad", column(py, &self.squad)?)?;
        let cols = [
            ("x", &self.x),
            ("y", &self.y),
            ("theta", &self.theta),
            ("v", &self.v),
            ("omega", &self.omega),
        ];
        for (k, v) in cols {
            d.set_item(k, column(py, v)?)?;
        }
        Ok(d)
    }
}

/// What a run keeps in memory for Python: the trace (every `every`-th
/// step; none when `every` is 0), the targets and the events.
struct Memory {
    every: u64,
    /// Times as the files print them.
    clock: output::StepClock,
    /// Formation index of each squad's table -> index into `names`.
    codes: Vec<Vec<u32>>,
    trace: Trace,
    targets: Targets,
    events: Vec<Event>,
}

impl Memory {
    fn new(sim: &Simulation, every: u64) -> (Memory, Vec<String>) {
        let (names, codes) = output::formation_codes(sim);
        let memory = Memory {
            every,
            clock: output::StepClock::new(sim.config().dt),
            codes: codes
                .into_iter()
                .map(|c| c.into_iter().map(u32::from).collect())
                .collect(),
            trace: Trace::default(),
            targets: Targets::default(),
            events: Vec::new(),
        };
        (memory, names)
    }
}

impl Recorder for Memory {
    fn frame(&mut self, robots: &[RobotSample], targets: &[TargetState]) {
        if self.every == 0 {
            return;
        }
        for s in robots {
            let code = self.codes[s.squad.index()][s.formation];
            self.trace.push(s, code, &self.clock);
        }
        let t = robots.first().map_or(0.0, |s| s.t);
        self.targets.push(t, targets, &self.clock);
    }

    fn event(&mut self, e: &Event) {
        self.events.push(e.clone());
    }
}

/// Both at once: memory for Python, files for `out`.
struct Both<'a> {
    memory: &'a mut Memory,
    files: &'a mut RunRecorder,
}

impl Recorder for Both<'_> {
    fn frame(&mut self, robots: &[RobotSample], targets: &[TargetState]) {
        self.memory.frame(robots, targets);
        self.files.frame(robots, targets);
    }

    fn event(&mut self, e: &Event) {
        self.memory.event(e);
        self.files.event(e);
    }
}

/// A scenario given as JSON text of the TOML schema, as TOML text.
#[pyfunction]
pub(crate) fn toml_text(json: &str, name: &str) -> PyResult<String> {
    let file = format!("<{name}>");
    let value: toml::Table = serde_json::from_str(json).map_err(|e| {
        ScenarioError::new_err(format!(
            "{file}: not a scenario table ({e}); values must be numbers, strings, booleans, lists or dicts, never None"
        ))
    })?;
    toml::to_string(&value).map_err(|e| ScenarioError::new_err(format!("{file}: {e}")))
}

/// A simulation driven from Python.
#[pyclass(name = "_Simulation", module = "formica._formica")]
struct Sim {
    sim: Simulation,
    scenario: Scenario,
    /// What it was made from and the commands given since: a snapshot.
    source: snapshot::Source,
    log: Vec<snapshot::Logged>,
    hash: String,
    formation_names: Vec<String>,
    memory: Memory,
    started: Instant,
}

impl Sim {
    fn new(scenario: Scenario, source: snapshot::Source) -> Sim {
        let (record_every, hash) = (source.record_every, output::scenario_hash(&source.text));
        let mut sim = Simulation::new(scenario.config.clone());
        let (mut memory, formation_names) = Memory::new(&sim, record_every);
        // The set-up's events (election, assignment) belong to the run.
        for e in sim.drain_events() {
            memory.event(&e);
        }
        Sim {
            sim,
            scenario,
            source,
            log: Vec::new(),
            hash,
            formation_names,
            memory,
            started: Instant::now(),
        }
    }

    /// One step as `formica_core::simulation::run` takes it.
    fn step_into(sim: &mut Simulation, every: u64, rec: &mut dyn Recorder) {
        sim.step();
        if every > 0 && (sim.steps() - 1).is_multiple_of(every) {
            rec.frame(sim.samples(), sim.target_samples());
        }
        for e in sim.drain_events() {
            rec.event(&e);
        }
    }
}

pub(crate) fn load_text(
    text: &str,
    file: &str,
    name: &str,
    seed: Option<u64>,
) -> PyResult<Scenario> {
    match seed {
        None => formica_scenario::parse(text, file, name),
        Some(s) => formica_scenario::parse_with_seed(text, file, name, s),
    }
    .map_err(scenario_error)
}

#[pymethods]
impl Sim {
    /// Reads and validates the scenario file at `path`.
    #[staticmethod]
    #[pyo3(signature = (path, seed=None, record_every=1))]
    fn from_file(path: PathBuf, seed: Option<u64>, record_every: u64) -> PyResult<Sim> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(&path)
            .map_err(|e| ScenarioError::new_err(format!("{file}: cannot read: {e}")))?;
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario");
        let sc = load_text(&text, &file, stem, seed)?;
        let source = snapshot::Source::new(text, file, stem, seed, record_every);
        Ok(Sim::new(sc, source))
    }

    /// Validates scenario `text`; `name` names it in messages.
    #[staticmethod]
    #[pyo3(signature = (text, name="scenario", seed=None, record_every=1))]
    fn from_toml(text: &str, name: &str, seed: Option<u64>, record_every: u64) -> PyResult<Sim> {
        let file = format!("<{name}>");
        let sc = load_text(text, &file, name, seed)?;
        let source = snapshot::Source::new(text.to_string(), file, name, seed, record_every);
        Ok(Sim::new(sc, source))
    }

    /// A scenario given as JSON text of the TOML schema (what a Python
    /// dict becomes through `json.dumps`).
    #[staticmethod]
    #[pyo3(signature = (json, name="scenario", seed=None, record_every=1))]
    fn from_json(json: &str, name: &str, seed: Option<u64>, record_every: u64) -> PyResult<Sim> {
        let file = format!("<{name}>");
        let text = toml_text(json, name)?;
        let sc = load_text(&text, &file, name, seed)?;
        let source = snapshot::Source::new(text, file, name, seed, record_every);
        Ok(Sim::new(sc, source))
    }

    /// The built-in paper scenario's text.
    #[staticmethod]
    fn paper_toml() -> &'static str {
        formica_scenario::PAPER_SIX_ROBOTS
    }

    /// Advances `n` steps, or until the run is over; returns the steps
    /// taken. The GIL is released meanwhile.
    #[pyo3(signature = (n=1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> u64 {
        let Sim { sim, memory, .. } = self;
        let every = memory.every;
        py.detach(|| {
            formica_core::on_pool(|| {
                let mut k = 0;
                while k < n && !sim.done() {
                    Sim::step_into(sim, every, memory);
                    k += 1;
                }
                k
            })
        })
    }

    /// Runs to the end; with `out`, also writes the run folder as
    /// `formica run --no-render` does. Returns the summary as JSON text.
    #[pyo3(signature = (out=None))]
    fn run(&mut self, py: Python<'_>, out: Option<PathBuf>) -> PyResult<String> {
        let Some(dir) = out else {
            while !self.sim.done() {
                self.step(py, u64::MAX);
            }
            return self.summary_json();
        };
        if self.sim.steps() > 0 {
            return Err(PyValueError::new_err(
                "run(out=...) writes a whole run: call it on a simulation that has not stepped yet",
            ));
        }
        let files = (|| -> std::io::Result<RunRecorder> {
            output::begin(&dir, &self.sim, &self.scenario)?;
            RunRecorder::create(&dir, &self.sim)
        })()
        .map_err(|e| PyOSError::new_err(e.to_string()))?;
        let mut files = files;
        let Sim { sim, memory, .. } = self;
        for e in &memory.events {
            files.event(e);
        }
        let every = memory.every.max(1);
        py.detach(|| {
            formica_core::on_pool(|| {
                let mut both = Both {
                    memory,
                    files: &mut files,
                };
                while !sim.done() {
                    Sim::step_into(sim, every, &mut both);
                }
                both.files.frame(&sim.final_samples(), &sim.target_states());
            })
        });
        files
            .finish()
            .map_err(|e| PyOSError::new_err(e.to_string()))?;
        let summary = self.summary_value();
        output::write_json(&dir.join("summary.json"), &summary)
            .map_err(|e| PyOSError::new_err(e.to_string()))?;
        Ok(summary.to_string())
    }

    /// Drives robots `ids` with (v, omega) for the next step; the safety
    /// layer still filters the commands unless `safety` is false.
    #[pyo3(signature = (ids, v, omega, safety=true))]
    fn set_commands(
        &mut self,
        ids: Vec<i64>,
        v: Vec<f64>,
        omega: Vec<f64>,
        safety: bool,
    ) -> PyResult<()> {
        if ids.len() != v.len() || ids.len() != omega.len() {
            return Err(CommandError::new_err(format!(
                "ids, v and omega must have one entry per robot: got {}, {} and {}",
                ids.len(),
                v.len(),
                omega.len()
            )));
        }
        let n = self.sim.robot_count();
        let last = n.saturating_sub(1);
        let mut commands = Vec::with_capacity(ids.len());
        for (k, &id) in ids.iter().enumerate() {
            if id < 0 || id as usize >= n {
                return Err(CommandError::new_err(format!(
                    "ids[{k}] = {id}: no such robot (ids run from 0 to {last})"
                )));
            }
            commands.push((RobotId(id as u32), Command::new(v[k], omega[k])));
        }
        // All or none: a bad entry changes nothing.
        let at = self.sim.steps();
        self.sim.command_all(&commands, safety).map_err(|(k, e)| {
            let id = ids[k];
            CommandError::new_err(match e {
                CoreCommandError::NotFinite { what, value, .. } => {
                    format!("{what}[{k}] = {value}: expected a finite number")
                }
                CoreCommandError::Lost(_) => {
                    format!("ids[{k}] = {id}: robot {id} is lost and takes no commands")
                }
                CoreCommandError::NoRobot(..) => {
                    format!("ids[{k}] = {id}: no such robot (ids run from 0 to {last})")
                }
            })
        })?;
        let logged = commands.iter().map(|&(id, c)| snapshot::Logged {
            step: at,
            id: id.0,
            v: c.v,
            omega: c.omega,
            safety,
        });
        self.log.extend(logged);
        Ok(())
    }

    /// Every robot now: columns as `(dtype, bytearray)`, plus the squads'
    /// leaders and targets.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rows = self.sim.final_samples();
        let mut tr = Trace::default();
        for s in &rows {
            tr.push(
                s,
                self.memory.codes[s.squad.index()][s.formation],
                &self.memory.clock,
            );
        }
        let d = tr.to_dict(py)?;
        for k in ["t", "gap_x", "gap_y"] {
            d.del_item(k)?;
        }
        let leaders: Vec<i64> = self
            .sim
            .squads()
            .iter()
            .map(|s| s.leader.map_or(-1, |r| r.0 as i64))
            .collect();
        d.set_item("leaders", leaders)?;
        let mut tg = Targets::default();
        tg.push(
            self.sim.time(),
            &self.sim.target_states(),
            &self.memory.clock,
        );
        d.set_item("targets", tg.to_dict(py)?)?;
        Ok(d)
    }

    /// The trace recorded so far, with the state now as its last rows.
    fn trace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        if self.memory.every == 0 {
            let empty = PyDict::new(py);
            return PyTuple::new(py, [empty.clone(), empty]);
        }
        let mut tr = Trace::default();
        let mut tg = Targets::default();
        let rows = self.sim.final_samples();
        for s in &rows {
            tr.push(
                s,
                self.memory.codes[s.squad.index()][s.formation],
                &self.memory.clock,
            );
        }
        tg.push(
            self.sim.time(),
            &self.sim.target_states(),
            &self.memory.clock,
        );
        let all = self.memory.trace.then(&tr);
        let tgs = self.memory.targets.then(&tg);
        PyTuple::new(py, [all.to_dict(py)?, tgs.to_dict(py)?])
    }

    /// The events so far: (t, squad, robot or -1, event, detail).
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let rows: Vec<(f64, u32, i64, &str, &str)> = self
            .memory
            .events
            .iter()
            .map(|e| {
                (
                    self.memory.clock.time(e.t),
                    e.squad.0,
                    e.robot.map_or(-1, |r| r.0 as i64),
                    e.kind.name(),
                    e.detail.as_str(),
                )
            })
            .collect();
        PyList::new(py, rows)
    }

    /// Names of the formations, indexed by the trace's `formation` codes.
    #[getter]
    fn formation_names(&self) -> Vec<String> {
        self.formation_names.clone()
    }

    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }

    #[getter]
    fn steps(&self) -> u64 {
        self.sim.steps()
    }

    #[getter]
    fn done(&self) -> bool {
        self.sim.done()
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.sim.config().dt
    }

    #[getter]
    fn name(&self) -> String {
        self.scenario.name.clone()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.sim.config().seed
    }

    #[getter]
    fn robots(&self) -> usize {
        self.sim.robot_count()
    }

    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.scenario.warnings.clone()
    }

    /// Limits and sizes: radius, v_max, omega_max, catch_radius.
    fn body(&self) -> (f64, f64, f64, f64) {
        let c = self.sim.config();
        (
            c.robot.radius,
            c.robot.limits.v_max,
            c.robot.limits.omega_max,
            c.catch_radius,
        )
    }

    /// The world as `world.json` has it (JSON text): obstacles,
    /// formations, squads, limits.
    fn world_json(&self) -> String {
        output::world_json(&self.sim, &self.scenario).to_string()
    }

    /// The outcome so far, as `summary.json` has it (JSON text).
    fn summary_json(&self) -> PyResult<String> {
        Ok(self.summary_value().to_string())
    }

    /// The simulation as bytes ([`snapshot`]): its scenario, seed and the
    /// commands given so far, at this step.
    fn snapshot<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        let bytes = snapshot::encode(&self.source, &self.log, self.sim.steps());
        pyo3::types::PyBytes::new(py, &bytes)
    }

    /// The run so far written as a run folder in `dir` (as `formica run
    /// --no-render` writes it): the scenario set up afresh and replayed to
    /// this step with its commands, recorded as it goes.
    fn write_run(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        let sc = load_text(
            &self.source.text,
            &self.source.file,
            &self.source.name,
            self.source.seed,
        )?;
        let mut again = Sim::new(
            sc,
            snapshot::Source {
                record_every: 1,
                ..self.source.clone()
            },
        );
        let files = (|| -> std::io::Result<RunRecorder> {
            output::begin(&dir, &again.sim, &again.scenario)?;
            RunRecorder::create(&dir, &again.sim)
        })()
        .map_err(|e| PyOSError::new_err(format!("{}: {e}", dir.display())))?;
        let mut files = files;
        for e in &again.memory.events {
            files.event(e);
        }
        again.memory.every = 0;
        let (log, steps) = (self.log.clone(), self.sim.steps());
        py.detach(|| again.replay_into(&log, steps, &mut files))
            .map_err(SnapshotError::new_err)?;
        files.frame(&again.sim.final_samples(), &again.sim.target_states());
        files
            .finish()
            .map_err(|e| PyOSError::new_err(e.to_string()))?;
        let summary = again.summary_value();
        output::write_json(&dir.join("summary.json"), &summary)
            .map_err(|e| PyOSError::new_err(e.to_string()))
    }

    /// A simulation from [`Sim::snapshot`]'s bytes: set up afresh and
    /// replayed to the step the snapshot was taken at (the GIL released).
    #[staticmethod]
    fn restore(py: Python<'_>, bytes: &[u8]) -> PyResult<Sim> {
        let (source, log, steps) = snapshot::decode(bytes).map_err(SnapshotError::new_err)?;
        let sc = load_text(&source.text, &source.file, &source.name, source.seed)
            .map_err(|e| SnapshotError::new_err(format!("snapshot: its scenario: {e}")))?;
        let mut sim = Sim::new(sc, source);
        let replayed = py.detach(|| sim.replay(&log, steps));
        replayed.map_err(SnapshotError::new_err)?;
        sim.log = log;
        Ok(sim)
    }

    /// What robot `id` senses now, as its next decision will begin
    /// (`Simulation::observe`, with the robots' own range sensor).
    fn readings<'py>(&mut self, py: Python<'py>, id: i64) -> PyResult<Bound<'py, PyDict>> {
        let n = self.sim.robot_count();
        if id < 0 || id as usize >= n {
            return Err(CommandError::new_err(format!(
                "id = {id}: no such robot (ids run from 0 to {})",
                n.saturating_sub(1)
            )));
        }
        let sensor = self.sim.config().robot.sensor;
        let mut all = Vec::new();
        self.sim.observe(Some(&sensor), &mut all);
        readings_dict(py, &all[id as usize])
    }
}

impl Sim {
    /// Steps to `steps`, giving the commands of `log` at their steps.
    fn replay(&mut self, log: &[snapshot::Logged], steps: u64) -> Result<(), String> {
        self.replay_with(log, steps, None)
    }

    /// [`Sim::replay`], every step's rows and events to `files` as well.
    fn replay_into(
        &mut self,
        log: &[snapshot::Logged],
        steps: u64,
        files: &mut RunRecorder,
    ) -> Result<(), String> {
        self.replay_with(log, steps, Some(files))
    }

    fn replay_with(
        &mut self,
        log: &[snapshot::Logged],
        steps: u64,
        mut files: Option<&mut RunRecorder>,
    ) -> Result<(), String> {
        let every = self.memory.every;
        let mut next = 0;
        formica_core::on_pool(|| {
            while self.sim.steps() < steps {
                if self.sim.done() {
                    return Err(format!(
                        "snapshot: the run ends at step {} before step {steps}",
                        self.sim.steps()
                    ));
                }
                let at = self.sim.steps();
                let from = next;
                while next < log.len() && log[next].step == at {
                    next += 1;
                }
                let group = &log[from..next];
                let safety = group.first().is_some_and(|c| c.safety);
                let commands: Vec<(RobotId, Command)> = group
                    .iter()
                    .map(|c| (RobotId(c.id), Command::new(c.v, c.omega)))
                    .collect();
                if group.iter().any(|c| c.safety != safety) {
                    for c in group {
                        (self
                            .sim
                            .command(RobotId(c.id), Command::new(c.v, c.omega), c.safety))
                        .map_err(|e| format!("snapshot: step {at}: {e}"))?;
                    }
                } else if !commands.is_empty() {
                    (self.sim.command_all(&commands, safety))
                        .map_err(|(_, e)| format!("snapshot: step {at}: {e}"))?;
                }
                match files.as_deref_mut() {
                    Some(f) => {
                        let mut both = Both {
                            memory: &mut self.memory,
                            files: f,
                        };
                        Sim::step_into(&mut self.sim, every.max(1), &mut both);
                    }
                    None => Sim::step_into(&mut self.sim, every, &mut self.memory),
                }
            }
            Ok(())
        })
    }
}

/// An [`Observation`](formica_core::simulation::Observation) as a dict of
/// plain values (`formica.Simulation.readings` makes numpy arrays of them).
fn readings_dict<'py>(
    py: Python<'py>,
    o: &formica_core::simulation::Observation,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("id", o.id.0)?;
    d.set_item("squad", o.squad.0)?;
    d.set_item("role", o.role.name())?;
    d.set_item("pose", (o.pose.pos.x, o.pose.pos.y, o.pose.theta))?;
    d.set_item("prev_cmd", (o.prev_cmd.v, o.prev_cmd.omega))?;
    let beams: Vec<(f64, f64, i64)> = (o.scan.iter())
        .map(|b| (b.bearing, b.distance, b.obstacle.map_or(-1, |k| k.0 as i64)))
        .collect();
    d.set_item("scan", beams)?;
    let near: Vec<(f64, f64, i64)> = (o.near.iter())
        .map(|s| (s.point.x, s.point.y, s.obstacle.0 as i64))
        .collect();
    d.set_item("near", near)?;
    let nbs: Vec<(u32, f64, f64, f64, f64, bool, u32)> = (o.neighbours.iter())
        .map(|nb| {
            (
                nb.id.0, nb.pos.x, nb.pos.y, nb.vel.x, nb.vel.y, nb.active, nb.squad.0,
            )
        })
        .collect();
    d.set_item("neighbours", nbs)?;
    match o.msg {
        Some(m) => {
            let msg = PyDict::new(py);
            msg.set_item("leader", (m.leader.pos.x, m.leader.pos.y, m.leader.theta))?;
            msg.set_item("leader_cmd", (m.leader_cmd.v, m.leader_cmd.omega))?;
            msg.set_item("formation", m.formation)?;
            msg.set_item("scale", m.scale)?;
            msg.set_item("rotation", m.rotation)?;
            msg.set_item("t", m.t)?;
            d.set_item("msg", msg)?;
        }
        None => d.set_item("msg", py.None())?,
    }
    let t = o.target;
    d.set_item(
        "target",
        (t.pose.pos.x, t.pose.pos.y, t.pose.theta, t.v, t.omega),
    )?;
    d.set_item("goal", o.goal.map(|g| (g.x, g.y)))?;
    d.set_item("error", (o.error.x, o.error.y, o.error.theta))?;
    Ok(d)
}

impl Sim {
    fn summary_value(&self) -> serde_json::Value {
        output::summary_json(
            &self.sim.summary(),
            &self.scenario,
            &self.hash,
            self.started.elapsed().as_secs_f64(),
        )
    }
}

/// The command line with `argv` (the program's name first), the GIL
/// released: its exit code (what the wheel's `formica` command runs).
#[pyfunction]
fn cli(py: Python<'_>, argv: Vec<String>) -> u8 {
    py.detach(|| formica_cli::main_with(argv))
}

/// The pictures of the finished run in `dir` (as `formica render`): the
/// names of the files written. A folder that is not a finished run raises
/// ValueError; a failure to draw or write, OSError.
#[pyfunction]
#[pyo3(signature = (dir, gif=true, gif_fps=10, gif_seconds=10.0, gif_width=800))]
fn render(
    py: Python<'_>,
    dir: PathBuf,
    gif: bool,
    gif_fps: u32,
    gif_seconds: f64,
    gif_width: u32,
) -> PyResult<Vec<String>> {
    if !(1..=50).contains(&gif_fps) || !(200..=4000).contains(&gif_width) {
        return Err(PyValueError::new_err(format!(
            "gif_fps = {gif_fps}, gif_width = {gif_width}: expected 1 to 50 frames a second and 200 to 4000 pixels"
        )));
    }
    let o = formica_cli::render::RenderOptions {
        no_gif: !gif,
        gif_fps,
        gif_seconds,
        gif_width,
        slot_lines: false,
    };
    py.detach(|| formica_cli::render::render_files(&dir, &o, |_, _, _| {}))
        .map_err(|e| match e.downcast_ref::<formica_cli::BadInput>() {
            Some(b) => PyValueError::new_err(b.to_string()),
            None => PyOSError::new_err(format!("{e:#}")),
        })
}

/// The replay viewer of the finished run in `dir`, as one HTML page.
#[pyfunction]
fn viewer_html(py: Python<'_>, dir: PathBuf) -> PyResult<String> {
    py.detach(|| formica_viz::RunData::read(&dir).map(|d| formica_viz::html::viewer_page(&d)))
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", dir.display())))
}

/// The package's native half.
#[pymodule]
fn _formica(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sim>()?;
    m.add_class::<worlds::Worlds>()?;
    m.add_function(wrap_pyfunction!(worlds::next_seed, m)?)?;
    m.add_function(wrap_pyfunction!(toml_text, m)?)?;
    m.add_function(wrap_pyfunction!(cli, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(viewer_html, m)?)?;
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add("CommandError", m.py().get_type::<CommandError>())?;
    m.add("SnapshotError", m.py().get_type::<SnapshotError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
