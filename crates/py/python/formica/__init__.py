"""formica: swarm robots in formation, simulated by a Rust core.

The paper's system (leader election, formation slots moved by the
gradient step of eqs 11-15, posture-error tracking, the gap-crossing rule)
behind a numpy API::

    import formica
    result = formica.run()                    # the paper's scenario, built in
    result.summary["caught"], result.trace["x"]

    sim = formica.Simulation.from_file("scenarios/paper-six-robots.toml")
    sim.step(100)
    state = sim.state()                       # positions, headings, roles, slots
    sim.set_commands([3], v=0.2, omega=0.5)   # drive robot 3 for the next step
    sim.step()

Scenarios are the TOML files of the command line (``docs/scenario.md``
lists every key); a Python dict with the same keys works too. A bad
scenario raises :class:`ScenarioError` with the message the command line
prints.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterable, List, Optional, Tuple, Union

import numpy as np

from . import _formica
from ._formica import CommandError, ScenarioError, SnapshotError, __version__

__all__ = [
    "CommandError",
    "Result",
    "ROLES",
    "ScenarioError",
    "Simulation",
    "SnapshotError",
    "VecEnv",
    "__version__",
    "render",
    "run",
]

#: The values of the ``role`` column.
ROLES: Tuple[str, str, str] = ("leader", "follower", "lost")

Columns = Dict[str, np.ndarray]
PathLike = Union[str, "os.PathLike[str]"]


def _columns(raw: Dict[str, Any], formations: List[str]) -> Dict[str, Any]:
    """numpy views of the native module's ``(dtype, bytearray)`` columns."""
    out: Dict[str, Any] = {}
    for key, value in raw.items():
        if isinstance(value, tuple):
            dtype, buf = value
            arr = np.frombuffer(buf, dtype=dtype)
            if key == "role":
                arr = np.asarray(ROLES, dtype=str)[arr]
            elif key == "formation":
                arr = np.asarray(formations, dtype=str)[arr]
            # A copy of the run's state: writing it would change nothing,
            # so it cannot be written (np.array(a) gives one that can).
            arr.flags.writeable = False
            out[key] = arr
        elif isinstance(value, dict):
            out[key] = _columns(value, formations)
        else:
            out[key] = np.asarray(value)
    return out


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as JSON can hold them."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (os.PathLike,)):
        return os.fspath(value)
    raise TypeError(f"{type(value).__name__} is not a scenario value")


class Result:
    """A finished run: the summary, the trace, the targets and the events.

    ``trace`` holds the columns of ``trace.csv`` as numpy arrays, one row
    per robot per recorded time (``t, squad, id, role, x, y, theta, v,
    omega, formation, scale, rotation, slot_x, slot_y, goal_x, goal_y, xe,
    ye, thetae, lyapunov, gap_x, gap_y``; NaN where the CSV is empty).
    ``targets`` holds ``target.csv`` (``t, squad, x, y, theta, v, omega``),
    ``events`` the rows of ``events.csv`` as tuples ``(t, squad, robot,
    event, detail)`` with robot -1 for a squad's event.
    """

    def __init__(
        self,
        summary: Dict[str, Any],
        trace: Columns,
        targets: Columns,
        events: List[Tuple[float, int, int, str, str]],
        world: Dict[str, Any],
        snapshot: Optional[bytes] = None,
        run_dir: Optional[str] = None,
    ) -> None:
        self.summary = summary
        self.trace = trace
        self.targets = targets
        self.events = events
        self.world = world
        #: The run folder, if it was written (``run(out=...)``).
        self.run_dir = run_dir
        self._snapshot = snapshot

    def viewer_html(self) -> str:
        """The replay viewer of this run, as one self-contained HTML page
        (what ``formica render`` writes as viewer.html). Without a run
        folder, the run is replayed into a temporary one first."""
        if self.run_dir is not None:
            return _formica.viewer_html(self.run_dir)
        if self._snapshot is None:
            raise ValueError("this Result has neither a run folder nor a snapshot to replay")
        import tempfile

        with tempfile.TemporaryDirectory(prefix="formica-") as tmp:
            _formica._Simulation.restore(self._snapshot).write_run(tmp)
            return _formica.viewer_html(tmp)

    def _repr_html_(self) -> str:
        """The replay viewer, inline in a notebook."""
        import html

        page = html.escape(self.viewer_html(), quote=True)
        return (
            f'<iframe srcdoc="{page}" style="width:100%;height:600px;border:0" '
            f'title="formica replay: {html.escape(str(self.summary.get("scenario", "")))}"></iframe>'
        )

    def render(self, out: Optional[PathLike] = None, *, gif: bool = True) -> List[str]:
        """The paper's figures, the GIF and the viewer of this run, as
        ``formica render`` draws them, into its run folder (or ``out``,
        written first when the run has none): the paths written."""
        if self.run_dir is None:
            if out is None:
                raise ValueError("render(out=...): this run has no folder yet; name one to write")
            if self._snapshot is None:
                raise ValueError("this Result has no snapshot to write a run folder from")
            _formica._Simulation.restore(self._snapshot).write_run(os.fspath(out))
            self.run_dir = os.fspath(out)
        return render(self.run_dir, gif=gif)

    def __repr__(self) -> str:
        s = self.summary
        caught = f"caught at t = {s['catch_time']:.2f} s" if s["caught"] else "not caught"
        return (
            f"<formica.Result {s['scenario']!r}: {caught}, {s['collisions']} collisions, "
            f"{s['steps']} steps, {len(self.trace.get('t', ()))} trace rows>"
        )

    def to_pandas(self) -> "Any":
        """The trace as a pandas DataFrame (pandas must be installed)."""
        return _frame(self.trace)

    def targets_to_pandas(self) -> "Any":
        """The targets' trace as a pandas DataFrame."""
        return _frame(self.targets)

    def robot(self, robot_id: int) -> Columns:
        """The trace rows of one robot, in time order."""
        keep = self.trace["id"] == robot_id
        return {k: v[keep] for k, v in self.trace.items()}

    def plot(self, ax: Any = None) -> Any:
        """Trajectories, targets and obstacles on a matplotlib Axes (as the
        paper's Fig. 7); matplotlib must be installed. Returns the Axes."""
        try:
            import matplotlib.pyplot as plt
        except ImportError as e:  # pragma: no cover - depends on the machine
            raise ImportError("Result.plot needs matplotlib: pip install matplotlib") from e
        if ax is None:
            _, ax = plt.subplots(figsize=(8, 5))
        for ob in self.world.get("obstacles", []):
            if ob["kind"] == "circle":
                ax.add_patch(plt.Circle(ob["center"], ob["radius"], color="0.6"))
            elif ob["kind"] == "polygon":
                ax.add_patch(plt.Polygon(ob["points"], closed=True, color="0.6"))
            else:
                (x0, y0), (x1, y1) = ob["from"], ob["to"]
                ax.plot([x0, x1], [y0, y1], color="0.4", lw=2)
        for sq in np.unique(self.targets["squad"]):
            k = self.targets["squad"] == sq
            ax.plot(self.targets["x"][k], self.targets["y"][k], "k--", lw=1,
                    label="target" if sq == 0 else None)
        for rid in np.unique(self.trace["id"]):
            r = self.robot(int(rid))
            lead = bool(np.any(r["role"] == "leader"))
            ax.plot(r["x"], r["y"], lw=2 if lead else 1,
                    label=f"robot {rid}" + (" (leader)" if lead else ""))
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(self.summary.get("scenario", ""))
        ax.legend(fontsize="small")
        return ax


def _frame(cols: Columns) -> "Any":
    try:
        import pandas as pd
    except ImportError as e:
        raise ImportError("to_pandas needs pandas: pip install pandas") from e
    return pd.DataFrame(cols)


class Simulation:
    """A simulation to step, look into and drive from Python.

    Make one with :meth:`from_file`, :meth:`from_toml`, :meth:`from_dict`
    or :meth:`paper`. ``record_every=k`` keeps every k-th step in the trace
    (0 keeps none, for long runs of many robots).
    """

    def __init__(self, native: Any) -> None:
        self._sim = native
        self._formations: List[str] = native.formation_names

    # -- making one ---------------------------------------------------------

    @classmethod
    def from_file(
        cls, path: PathLike, *, seed: Optional[int] = None, record_every: int = 1
    ) -> "Simulation":
        """The scenario file (TOML) at ``path``; ``seed`` overrides its seed."""
        return cls(_formica._Simulation.from_file(os.fspath(path), seed, record_every))

    @classmethod
    def from_toml(
        cls,
        text: str,
        *,
        name: str = "scenario",
        seed: Optional[int] = None,
        record_every: int = 1,
    ) -> "Simulation":
        """A scenario given as TOML text; ``name`` names it in messages."""
        return cls(_formica._Simulation.from_toml(text, name, seed, record_every))

    @classmethod
    def from_dict(
        cls,
        scenario: Dict[str, Any],
        *,
        name: str = "scenario",
        seed: Optional[int] = None,
        record_every: int = 1,
    ) -> "Simulation":
        """A scenario given as a dict with the keys of the TOML schema."""
        if not isinstance(scenario, dict):
            raise ScenarioError(f"<{name}>: a scenario is a dict, not {type(scenario).__name__}")
        try:
            text = json.dumps(scenario, default=_plain, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ScenarioError(f"<{name}>: {e}") from None
        return cls(_formica._Simulation.from_json(text, name, seed, record_every))

    @classmethod
    def paper(cls, *, seed: Optional[int] = None, record_every: int = 1) -> "Simulation":
        """The paper's six-robot scenario, built in."""
        text = _formica._Simulation.paper_toml()
        return cls(
            _formica._Simulation.from_toml(text, "paper-six-robots", seed, record_every)
        )

    # -- running ------------------------------------------------------------

    def step(self, n: int = 1) -> int:
        """Advances ``n`` steps (fewer if the run ends); returns how many."""
        if n < 0:
            raise ValueError(f"n = {n}: expected a number of steps >= 0")
        return self._sim.step(n)

    def run(self, out: Optional[PathLike] = None) -> Result:
        """Steps to the end and returns the :class:`Result`. With ``out``,
        also writes the run folder as ``formica run --no-render`` does
        (``formica.render(out)`` then draws it)."""
        self._sim.run(None if out is None else os.fspath(out))
        r = self.result()
        r.run_dir = None if out is None else os.fspath(out)
        return r

    def set_commands(
        self,
        ids: Union[int, Iterable[int]],
        v: Union[float, Iterable[float]],
        omega: Union[float, Iterable[float]],
        *,
        safety: bool = True,
    ) -> None:
        """Drives robots ``ids`` with speed ``v`` (m/s) and turn rate
        ``omega`` (rad/s) for the next step instead of their controllers.

        Scalars broadcast against ``ids``. The robots' speed and turn
        limits always apply; the safety layer filters the commands as it
        does the controllers' unless ``safety=False``. Raises
        :class:`CommandError` (and sets nothing) for an unknown or lost
        robot or a value that is not finite.
        """
        ids_a, v_a, w_a = np.broadcast_arrays(
            np.atleast_1d(np.asarray(ids)),
            np.atleast_1d(np.asarray(v, dtype=float)),
            np.atleast_1d(np.asarray(omega, dtype=float)),
        )
        if ids_a.size and not np.issubdtype(ids_a.dtype, np.integer):
            raise CommandError(f"ids = {ids!r}: expected integer robot ids")
        self._sim.set_commands(
            [int(i) for i in ids_a], [float(x) for x in v_a], [float(x) for x in w_a], safety
        )

    # -- looking ------------------------------------------------------------

    def state(self) -> Dict[str, Any]:
        """Every robot now, as read-only numpy arrays indexed by robot id:
        ``id, squad, role, x, y, theta`` (rad), ``v, omega`` (last
        command), ``formation, scale, rotation``, ``slot_x, slot_y`` (the
        desired point of eq 15; NaN for leaders), ``goal_x, goal_y`` (the
        commanded slot point), ``xe, ye, thetae`` (the posture error of eqs
        4-6), ``lyapunov``; ``leaders`` (each squad's leader id, -1 for
        none) and ``targets`` (each squad's target ``x, y, theta, v,
        omega``). The true state: what robots sense is :meth:`readings`."""
        return _columns(self._sim.state(), self._formations)

    def readings(self, robot_id: int) -> Dict[str, Any]:
        """What robot ``robot_id`` senses now, as its next decision will
        begin (where it believes things, with ``[localization]``):
        ``pose`` (its estimate x, y, theta), ``prev_cmd`` (v, omega),
        ``role``, ``squad``; ``scan`` (rows of bearing rad, distance m,
        obstacle index or -1, from its range sensor), ``near`` (obstacle
        surface points x, y, obstacle), ``neighbours`` (rows of id, x, y,
        vx, vy, active, squad, nearest first); ``msg`` (its leader's last
        broadcast heard, a leader's own: ``leader`` pose, ``leader_cmd``,
        ``formation``, ``scale``, ``rotation``, ``t``; None if none yet),
        ``target`` (x, y, theta, v, omega), ``goal`` (its slot point, or
        None) and ``error`` (its posture error x_e, y_e, theta_e)."""
        r = self._sim.readings(int(robot_id))
        for key, width in (("scan", 3), ("near", 3), ("neighbours", 7)):
            r[key] = np.asarray(r[key], dtype=float).reshape(-1, width)
        return r

    # -- snapshots -----------------------------------------------------------

    def snapshot(self) -> bytes:
        """The simulation as bytes: :meth:`restore` continues from them bit
        for bit as this one does. They hold the scenario, the seed and the
        commands given so far (a restore replays them, so it costs the
        steps taken)."""
        return self._sim.snapshot()

    @classmethod
    def restore(cls, snapshot: bytes) -> "Simulation":
        """The simulation :meth:`snapshot` saved, at the step it was taken;
        :class:`SnapshotError` for bytes that are not one (or were made by
        another version of formica)."""
        return cls(_formica._Simulation.restore(bytes(snapshot)))

    def __reduce__(self):
        return (Simulation.restore, (self.snapshot(),))

    def copy(self) -> "Simulation":
        """An independent simulation in the same state, its trace and
        events so far included: the state copied, not replayed, so it costs
        the state's size whatever the steps taken (a tree search may copy
        at every node); it goes on bit for bit as this one would.
        ``copy.copy`` and ``copy.deepcopy`` give the same."""
        return Simulation(self._sim.copy())

    def __copy__(self) -> "Simulation":
        return self.copy()

    def __deepcopy__(self, memo: Any) -> "Simulation":
        return self.copy()

    def trace(self) -> Columns:
        """The trace recorded so far, ending with the state now."""
        return _columns(self._sim.trace()[0], self._formations)

    def targets(self) -> Columns:
        """The targets' trace so far."""
        return _columns(self._sim.trace()[1], self._formations)

    def events(self) -> List[Tuple[float, int, int, str, str]]:
        """Events so far: ``(t, squad, robot or -1, event, detail)``."""
        return self._sim.events()

    def summary(self) -> Dict[str, Any]:
        """The outcome so far, with the keys of ``summary.json``."""
        return json.loads(self._sim.summary_json())

    def world(self) -> Dict[str, Any]:
        """Obstacles, formations, squads and limits, as ``world.json``."""
        return json.loads(self._sim.world_json())

    def result(self) -> Result:
        """Everything so far as a :class:`Result`."""
        trace, targets = self._sim.trace()
        return Result(
            self.summary(),
            _columns(trace, self._formations),
            _columns(targets, self._formations),
            self.events(),
            self.world(),
            snapshot=self.snapshot(),
        )

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self._sim.time

    @property
    def steps(self) -> int:
        return self._sim.steps

    @property
    def done(self) -> bool:
        """Whether the run is over (out of time, or caught and settled)."""
        return self._sim.done

    @property
    def dt(self) -> float:
        """The time step, s."""
        return self._sim.dt

    @property
    def name(self) -> str:
        return self._sim.name

    @property
    def seed(self) -> int:
        return self._sim.seed

    @property
    def robots(self) -> int:
        """How many robots, all squads together."""
        return self._sim.robots

    @property
    def warnings(self) -> List[str]:
        """What validation warned about (e.g. a target path through an obstacle)."""
        return self._sim.warnings

    def __repr__(self) -> str:
        return (
            f"<formica.Simulation {self.name!r}: {self.robots} robots, "
            f"t = {self.time:.2f} s, {'done' if self.done else 'running'}>"
        )


def run(
    scenario: Union[None, PathLike, Dict[str, Any]] = None,
    out: Optional[PathLike] = None,
    *,
    seed: Optional[int] = None,
    record_every: int = 1,
) -> Result:
    """Runs a scenario to the end and returns its :class:`Result`.

    ``scenario`` is a TOML file's path, a dict of the same schema, or None
    for the paper's scenario built in (as ``formica run`` with no file).
    With ``out``, the run folder of ``formica run --no-render`` is written
    too: the same ``trace.csv`` the command line writes for the same seed.
    """
    if scenario is None:
        sim = Simulation.paper(seed=seed, record_every=record_every)
    elif isinstance(scenario, dict):
        sim = Simulation.from_dict(scenario, seed=seed, record_every=record_every)
    else:
        sim = Simulation.from_file(scenario, seed=seed, record_every=record_every)
    return sim.run(out)


def render(run_dir: PathLike, *, gif: bool = True, gif_fps: int = 10,
           gif_seconds: float = 10.0, gif_width: int = 800) -> List[str]:
    """The pictures of the finished run in ``run_dir``, as ``formica
    render`` draws them: the paper's figures (PNG and SVG), the animated
    GIF (``gif=False`` skips it, the slowest) and the HTML replay viewer.
    Returns the paths written; ValueError for a folder that is not a
    finished run."""
    d = os.fspath(run_dir)
    names = _formica.render(d, gif, gif_fps, gif_seconds, gif_width)
    return [os.path.join(d, n) for n in names]


def __getattr__(name: str) -> Any:
    # The environments need gymnasium, which the simulation does not:
    # imported when first asked for.
    if name == "VecEnv":
        from .env import VecEnv

        return VecEnv
    raise AttributeError(f"module 'formica' has no attribute {name!r}")
