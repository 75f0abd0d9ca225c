//! The Python module `formica._formica` (feature `python`): the
//! simulation class, the batch of worlds, the exceptions.

use crate::columns::{readings_dict, Both, Memory, Targets, Trace};
use crate::{pictures, snapshot, worlds};
use std::path::PathBuf;
use std::time::Instant;

use formica_core::robot::{Command, RobotId};
use formica_core::simulation::{CommandError as CoreCommandError, Recorder, Simulation};
use formica_scenario::output::{self, RunRecorder};
use formica_scenario::Scenario;
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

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
#[derive(Clone)]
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

    /// An independent simulation in this one's state, the trace and log
    /// so far included: a copy of the state, no replay (what
    /// [`Sim::restore`] does from bytes).
    fn copy(&self) -> Sim {
        self.clone()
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

/// The package's native half.
#[pymodule]
fn _formica(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sim>()?;
    m.add_class::<worlds::Worlds>()?;
    m.add_function(wrap_pyfunction!(worlds::next_seed, m)?)?;
    m.add_function(wrap_pyfunction!(toml_text, m)?)?;
    m.add_function(wrap_pyfunction!(pictures::cli, m)?)?;
    m.add_function(wrap_pyfunction!(pictures::render, m)?)?;
    m.add_function(wrap_pyfunction!(pictures::viewer_html, m)?)?;
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add("CommandError", m.py().get_type::<CommandError>())?;
    m.add("SnapshotError", m.py().get_type::<SnapshotError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
