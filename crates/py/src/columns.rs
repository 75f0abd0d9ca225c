//! The trace a simulation keeps for Python, column by column as
//! `trace.csv` has it (columns cross as `(dtype, bytearray)` pairs that
//! numpy views without a further copy), the recorders that fill it, and
//! a robot's readings as plain values.

use formica_core::events::Event;
use formica_core::simulation::{Recorder, RobotSample, Simulation};
use formica_core::target::TargetState;
use formica_scenario::output::{self, RunRecorder};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyTuple};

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
#[derive(Clone, Default)]
pub(crate) struct Trace {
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
    pub(crate) fn then(&self, b: &Trace) -> Trace {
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

    pub(crate) fn push(&mut self, s: &RobotSample, formation: u32, clock: &output::StepClock) {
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

    pub(crate) fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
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
#[derive(Clone, Default)]
pub(crate) struct Targets {
    t: Vec<f64>,
    squad: Vec<u32>,
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
    v: Vec<f64>,
    omega: Vec<f64>,
}

impl Targets {
    pub(crate) fn then(&self, b: &Targets) -> Targets {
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

    pub(crate) fn push(&mut self, t: f64, states: &[TargetState], clock: &output::StepClock) {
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

    pub(crate) fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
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
#[derive(Clone)]
pub(crate) struct Memory {
    pub(crate) every: u64,
    /// Times as the files print them.
    pub(crate) clock: output::StepClock,
    /// Formation index of each squad's table -> index into `names`.
    pub(crate) codes: Vec<Vec<u32>>,
    pub(crate) trace: Trace,
    pub(crate) targets: Targets,
    pub(crate) events: Vec<Event>,
}

impl Memory {
    pub(crate) fn new(sim: &Simulation, every: u64) -> (Memory, Vec<String>) {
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
pub(crate) struct Both<'a> {
    pub(crate) memory: &'a mut Memory,
    pub(crate) files: &'a mut RunRecorder,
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

/// An [`Observation`](formica_core::simulation::Observation) as a dict of
/// plain values (`formica.Simulation.readings` makes numpy arrays of them).
pub(crate) fn readings_dict<'py>(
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
