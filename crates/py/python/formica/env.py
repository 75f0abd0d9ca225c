"""Learning environments on formica: PettingZoo, Gymnasium and a vector
environment stepped in Rust.

Three ways in, one native path (many worlds stepped in parallel by rayon,
the GIL released)::

    import formica.env                           # registers formica/Formation-v0
    env = formica.env.parallel_env()             # PettingZoo: one agent a robot
    env = gymnasium.make("formica/Formation-v0") # Gymnasium: the leader
    envs = formica.VecEnv(1024)                  # Gymnasium VectorEnv

**Observation.** What each robot senses (``Simulation.readings`` names
the readings), flattened into a float32 row; :data:`OBSERVATION` gives
each field's slice for the default options (``env.layout`` for yours).
Positions and velocities are in the robot's own frame (x ahead, y to its
left) from where it believes itself:

=================  =====  ================================================
field              size   what
=================  =====  ================================================
``role``           3      one-hot: leader, follower, lost
``pose``           4      its estimate x, y, cos θ, sin θ (world frame)
``velocity``       2      the command it carried out last step: v, ω
``target``         4      its squad's target: x, y, speed, heading (rel.)
``slot``           3      has a slot point (1/0), the point's x, y
``posture_error``  3      its last decision's x_e, y_e, θ_e (eqs 4-6)
``leader``         8      heard (1/0), the leader's x, y, heading (rel.),
                          v, ω, the formation's scale and rotation
``scan``           rays   range readings over ``fov``, / ``range`` (1: none)
``neighbours``     6 k    the k nearest robots: present, same squad, x, y,
                          vx, vy
=================  =====  ================================================

**Action.** ``(v, ω)`` a robot, in a ``Box`` bounded by its limits; the
limits (and, unless ``safety=False``, the safety layer) apply as to the
paper's controllers. In the native arrays a row of NaN leaves that robot
to its controller.

**Reward** (per robot, per step; weights are options):
``reward_progress`` × the metres its squad's centre came nearer the target
− ``reward_formation`` × its slot error (m) × the step's seconds
− ``reward_contact`` × the contacts begun this step
+ ``reward_catch`` once, when its squad catches the target.
``reward_fn(env, obs, reward) -> reward`` replaces it (``obs`` the robots'
rows, ``reward`` the default, one a robot).

**Episodes.** Terminated when every squad has caught its target,
truncated when the run ends otherwise (the scenario's duration, a stall).
``reset(seed=s)`` is reproducible: the same seed, the same episode.
"""

from __future__ import annotations

import math
import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from . import _formica

__all__ = [
    "DEFAULTS",
    "FormationEnv",
    "OBSERVATION",
    "ParallelEnv",
    "VecEnv",
    "frame_bounds",
    "parallel_env",
    "rgb_frame",
]

#: The options every environment takes, and their defaults.
DEFAULTS: Dict[str, Any] = {
    "rays": 16,  # range readings in the observation
    "fov": 2 * math.pi,  # over this angle, centred ahead (rad)
    "range": 0.0,  # reaching this far (m); 0: the robots' own sensor's range
    "neighbours": 4,  # nearest robots in the observation
    "safety": True,  # actions through the safety layer
    "action_repeat": 1,  # simulation steps an action is held for
    "reward_progress": 1.0,
    "reward_formation": 0.5,
    "reward_contact": 10.0,
    "reward_catch": 10.0,
    "threads": 0,  # rayon threads stepping the worlds; 0: every core
}

Scenario = Union[None, str, "os.PathLike[str]", Dict[str, Any]]
RewardFn = Callable[[Any, np.ndarray, np.ndarray], np.ndarray]


def _scenario_text(scenario: Scenario) -> Tuple[str, str]:
    """TOML text and name of a scenario given as None (the paper's), a
    file's path or a dict."""
    import json

    from . import _plain

    if scenario is None:
        return _formica._Simulation.paper_toml(), "paper-six-robots"
    if isinstance(scenario, dict):
        text = json.dumps(scenario, default=_plain, allow_nan=False)
        return _formica.toml_text(text, "scenario"), "scenario"
    path = os.fspath(scenario)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise _formica.ScenarioError(f"{path}: cannot read: {e}") from None
    return text, os.path.splitext(os.path.basename(path))[0]


def _native(scenario: Scenario, autoreset: bool, options: Dict[str, Any]) -> Any:
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise TypeError(
            f"unknown option(s) {', '.join(unknown)}: expected some of {', '.join(DEFAULTS)}"
        )
    o = {**DEFAULTS, **options}
    text, name = _scenario_text(scenario)
    return _formica._Worlds(
        text, name, int(o["rays"]), float(o["fov"]), float(o["range"]),
        int(o["neighbours"]), bool(o["safety"]), int(o["action_repeat"]), autoreset,
        float(o["reward_progress"]), float(o["reward_formation"]),
        float(o["reward_contact"]), float(o["reward_catch"]), int(o["threads"]),
    )


def _layout(native: Any) -> Dict[str, slice]:
    return {name: slice(at, at + n) for name, at, n in native.layout()}


def _action_box(native: Any, shape: Tuple[int, ...] = ()) -> spaces.Box:
    v_max, w_max, _, _ = native.limits()
    high = np.broadcast_to(np.array([v_max, w_max], dtype=np.float32), shape + (2,))
    return spaces.Box(-high, high, dtype=np.float32)


def _observation_box(native: Any, shape: Tuple[int, ...] = ()) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape=shape + (native.dim,), dtype=np.float32)


def _seeds(seed: Union[None, int, Sequence[int]], n: int, rng: np.random.Generator,
           first: Optional[int]) -> List[int]:
    """One seed a world: ``seed + k`` for an int, as given for a list; with
    none, the scenario's own (``first``) the first time, then drawn."""
    if seed is None:
        if first is not None:
            return [first + k for k in range(n)]
        return [int(s) for s in rng.integers(0, 2**62, size=n)]
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + k for k in range(n)]
    seeds = [int(s) for s in seed]
    if len(seeds) != n:
        raise ValueError(f"seed: {len(seeds)} seeds for {n} worlds")
    return seeds


def _scenario_seed(scenario: Scenario) -> int:
    sim = _simulation(scenario)
    return int(sim.seed)


def _simulation(scenario: Scenario) -> Any:
    from . import Simulation

    if scenario is None:
        return Simulation.paper(record_every=0)
    if isinstance(scenario, dict):
        return Simulation.from_dict(scenario, record_every=0)
    return Simulation.from_file(scenario, record_every=0)


# -- pictures --------------------------------------------------------------

_COLOURS = {
    "obstacle": (150, 150, 150),
    "leader": (214, 39, 40),
    "follower": (31, 119, 180),
    "lost": (90, 90, 90),
    "target": (0, 0, 0),
}


def frame_bounds(world: Dict[str, Any], poses: np.ndarray, targets: np.ndarray,
                 within: Optional[Tuple[np.ndarray, np.ndarray]] = None
                 ) -> Tuple[np.ndarray, np.ndarray]:
    """The corners of a picture that shows the obstacles, the robots and the
    targets (1 m round them), and all of ``within``."""
    pts = [poses[:, :2], targets[:, :2]]
    for ob in world.get("obstacles", []):
        if ob["kind"] == "circle":
            c, r = np.asarray(ob["center"]), ob["radius"]
            pts.append(np.array([c - r, c + r]))
        elif ob["kind"] == "polygon":
            pts.append(np.asarray(ob["points"], dtype=float))
        else:
            pts.append(np.array([ob["from"], ob["to"]], dtype=float))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0) - 1.0, allp.max(axis=0) + 1.0
    if within is not None:
        lo, hi = np.minimum(lo, within[0]), np.maximum(hi, within[1])
    return lo, hi


def rgb_frame(world: Dict[str, Any], poses: np.ndarray, roles: Sequence[int],
              targets: np.ndarray, width: int = 480,
              bounds: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> np.ndarray:
    """A picture of one world now, ``(height, width, 3)`` uint8: obstacles
    grey, the leader red, followers blue, the lost dark grey, each robot's
    heading a white tick, the targets black crosses; over ``bounds``
    (:func:`frame_bounds` by default)."""
    radius = float(world.get("robot_radius", 0.15))
    lo, hi = bounds if bounds is not None else frame_bounds(world, poses, targets)
    span = np.maximum(hi - lo, 1e-6)
    height = max(int(round(width * span[1] / span[0])), 16)
    px = span[0] / width
    xs = lo[0] + (np.arange(width) + 0.5) * px
    ys = hi[1] - (np.arange(height) + 0.5) * px
    X, Y = np.meshgrid(xs, ys)
    img = np.full((height, width, 3), 255, dtype=np.uint8)

    def paint(mask: np.ndarray, colour: Tuple[int, int, int]) -> None:
        img[mask] = colour

    for ob in world.get("obstacles", []):
        if ob["kind"] == "circle":
            (cx, cy), r = ob["center"], ob["radius"]
            paint((X - cx) ** 2 + (Y - cy) ** 2 <= r * r, _COLOURS["obstacle"])
        elif ob["kind"] == "polygon":
            poly = np.asarray(ob["points"], dtype=float)
            inside = np.zeros(X.shape, dtype=bool)
            for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0)):
                crosses = (y0 > Y) != (y1 > Y)
                with np.errstate(divide="ignore", invalid="ignore"):
                    xi = x0 + (Y - y0) * (x1 - x0) / (y1 - y0)
                inside ^= crosses & (X < xi)
            paint(inside, _COLOURS["obstacle"])
        else:
            a, b = np.asarray(ob["from"], float), np.asarray(ob["to"], float)
            d = b - a
            t = np.clip(((X - a[0]) * d[0] + (Y - a[1]) * d[1]) / max(d @ d, 1e-12), 0, 1)
            dist = np.hypot(X - a[0] - t * d[0], Y - a[1] - t * d[1])
            paint(dist <= max(2 * px, 0.03), _COLOURS["obstacle"])
    for tx, ty, _ in targets:
        near = (np.abs(X - tx) < 3 * px) | (np.abs(Y - ty) < 3 * px)
        paint(near & (np.abs(X - tx) < 0.25) & (np.abs(Y - ty) < 0.25), _COLOURS["target"])
    names = ("leader", "follower", "lost")
    r = max(radius, 2 * px)
    for (x, y, th), role in zip(poses, roles):
        paint((X - x) ** 2 + (Y - y) ** 2 <= r * r, _COLOURS[names[int(role)]])
        s = np.linspace(0, r, 8)
        for k in s:
            i = int((hi[1] - (y + k * math.sin(th))) / px)
            j = int((x + k * math.cos(th) - lo[0]) / px)
            if 0 <= i < height and 0 <= j < width:
                img[i, j] = (255, 255, 255)
    return img


class _Pictures:
    """One world's pictures over an episode: its world read once, one frame
    for them all (what leaves it is not drawn)."""

    def __init__(self) -> None:
        self.world: Optional[Dict[str, Any]] = None
        self.bounds: Optional[Tuple[np.ndarray, np.ndarray]] = None

    def reset(self) -> None:
        self.world, self.bounds = None, None

    def frame(self, native: Any, k: int) -> np.ndarray:
        poses = np.asarray(native.poses(k), dtype=float).reshape(-1, 3)
        targets = np.asarray(native.targets(k), dtype=float).reshape(-1, 3)
        if self.world is None:
            # One frame for the episode (pictures of one size): the
            # obstacles, the robots now and the targets' paths to the end.
            self.world = _world(native, k)
            paths = np.asarray(native.target_paths(k, 200), dtype=float).reshape(-1, 2)
            ahead = np.column_stack([paths, np.zeros(len(paths))])
            self.bounds = frame_bounds(self.world, poses, np.vstack([targets, ahead]))
        return rgb_frame(self.world, poses, native.roles(k), targets, bounds=self.bounds)


def _world(native: Any, k: int) -> Dict[str, Any]:
    import json

    return json.loads(native.world_json(k))


# -- PettingZoo --------------------------------------------------------------

try:
    from pettingzoo import ParallelEnv as _PZParallelEnv
except ImportError:  # pragma: no cover - depends on the machine
    _PZParallelEnv = object  # type: ignore[assignment,misc]


class ParallelEnv(_PZParallelEnv):  # type: ignore[misc,valid-type]
    """A PettingZoo ``ParallelEnv``: one agent a robot (``robot_0``, …),
    each observing what it senses and commanding its own ``(v, ω)``.

    Make one with :func:`parallel_env`. ``render_mode="rgb_array"`` makes
    :meth:`render` return a picture of the world.
    """

    metadata = {
        "name": "formica_formation_v0",
        "render_modes": ["rgb_array"],
        "is_parallelizable": True,
        "render_fps": 20,
    }

    def __init__(self, scenario: Scenario = None, *, render_mode: Optional[str] = None,
                 reward_fn: Optional[RewardFn] = None, **options: Any) -> None:
        if _PZParallelEnv is object:
            raise ImportError("formica.env.parallel_env needs pettingzoo: pip install pettingzoo")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        self._w = _native(scenario, False, options)
        self._first_seed: Optional[int] = _scenario_seed(scenario)
        self._rng = np.random.default_rng()
        self.render_mode = render_mode
        self.reward_fn = reward_fn
        n = self._w.robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: List[str] = []
        self.layout = _layout(self._w)
        self._obs_space = _observation_box(self._w)
        self._act_space = _action_box(self._w)
        self._pictures = _Pictures()
        self.seed_now: Optional[int] = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(self, seed: Optional[int] = None,
              options: Optional[Dict[str, Any]] = None) -> Tuple[Dict[str, np.ndarray], Dict[str, Dict]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        (s,) = _seeds(seed, 1, self._rng, self._first_seed)
        self._first_seed = None
        self.seed_now = s
        obs = self._w.reset([s])[0]
        self._pictures.reset()
        self.agents = list(self.possible_agents)
        return ({a: obs[i] for i, a in enumerate(self.agents)},
                {a: {} for a in self.agents})

    def step(self, actions: Dict[str, Any]):
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        n = self._w.robots
        arr = np.full((1, n, 2), np.nan)
        for agent, act in actions.items():
            arr[0, self.possible_agents.index(agent)] = np.asarray(act, dtype=float).reshape(2)
        obs, rew, term, trunc, _ = self._w.step(arr)
        obs, rew = obs[0], rew[0]
        if self.reward_fn is not None:
            rew = np.asarray(self.reward_fn(self, obs, rew), dtype=float).reshape(n)
        agents = self.agents
        out = (
            {a: obs[i] for i, a in enumerate(agents)},
            {a: float(rew[i]) for i, a in enumerate(agents)},
            {a: bool(term[0]) for a in agents},
            {a: bool(trunc[0]) for a in agents},
            {a: {} for a in agents},
        )
        if term[0] or trunc[0]:
            self.agents = []
        return out

    def render(self) -> Optional[np.ndarray]:
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: pass render_mode='rgb_array'")
            return None
        return self._pictures.frame(self._w, 0)

    def summary(self) -> Dict[str, Any]:
        """The run's outcome so far, as ``summary.json`` has it."""
        import json

        return json.loads(self._w.summary_json(0))

    def close(self) -> None:
        pass


def parallel_env(scenario: Scenario = None, **options: Any) -> ParallelEnv:
    """A PettingZoo ``ParallelEnv`` on ``scenario`` (None: the paper's);
    options as :data:`DEFAULTS`, ``render_mode``, ``reward_fn``."""
    return ParallelEnv(scenario, **options)


# -- Gymnasium ---------------------------------------------------------------


class FormationEnv(gymnasium.Env):
    """``formica/Formation-v0``: one agent, squad 0's leader, commanding its
    ``(v, ω)``; the followers keep the formation under the paper's
    controllers. With ``centralised=True`` one agent commands every robot
    (observation ``(robots, dim)``, action ``(robots, 2)``). The reward is
    the mean of the robots' (see the module)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, scenario: Scenario = None, *, centralised: bool = False,
                 render_mode: Optional[str] = None, reward_fn: Optional[RewardFn] = None,
                 **options: Any) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        self._w = _native(scenario, False, options)
        self._first_seed: Optional[int] = _scenario_seed(scenario)
        self.centralised = centralised
        self.render_mode = render_mode
        self.reward_fn = reward_fn
        self.layout = _layout(self._w)
        n = self._w.robots
        shape = (n,) if centralised else ()
        self.observation_space = _observation_box(self._w, shape)
        self.action_space = _action_box(self._w, shape)
        self._obs: Optional[np.ndarray] = None
        self._pictures = _Pictures()
        self.seed_now: Optional[int] = None

    def _leader(self) -> int:
        """Squad 0's leader now (a new one is elected if it is lost)."""
        roles = self._w.roles(0)
        mine = [i for i, q in enumerate(self._squads) if q == 0]
        for i in mine:
            if roles[i] == 0:
                return i
        return next((i for i in mine if roles[i] != 2), mine[0])

    def _pick(self, obs: np.ndarray) -> np.ndarray:
        return obs if self.centralised else obs[self._leader()]

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        super().reset(seed=seed)
        if seed is not None:
            s = int(seed)
        elif self._first_seed is not None:
            s = self._first_seed
        else:
            s = int(self.np_random.integers(0, 2**62))
        self._first_seed = None
        self.seed_now = s
        self._obs = self._w.reset([s])[0]
        self._pictures.reset()
        self._squads = [int(x) for x in self._w.squads_of(0)]
        return self._pick(self._obs), {"seed": s, "leader": self._leader()}

    def step(self, action: Any):
        if self._obs is None:
            raise RuntimeError("step() before reset()")
        n = self._w.robots
        arr = np.full((1, n, 2), np.nan)
        if self.centralised:
            arr[0] = np.asarray(action, dtype=float).reshape(n, 2)
        else:
            arr[0, self._leader()] = np.asarray(action, dtype=float).reshape(2)
        obs, rew, term, trunc, _ = self._w.step(arr)
        self._obs = obs[0]
        rew = rew[0]
        if self.reward_fn is not None:
            rew = np.asarray(self.reward_fn(self, self._obs, rew), dtype=float).reshape(n)
        info = {"leader": self._leader(), "robot_rewards": rew}
        return self._pick(self._obs), float(rew.mean()), bool(term[0]), bool(trunc[0]), info

    def render(self) -> Optional[np.ndarray]:
        if self.render_mode is None:
            return None
        return self._pictures.frame(self._w, 0)

    def summary(self) -> Dict[str, Any]:
        import json

        return json.loads(self._w.summary_json(0))


# -- many worlds ------------------------------------------------------------


class VecEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` worlds of one scenario stepped in parallel in Rust: a
    Gymnasium ``VectorEnv`` whose every robot is commanded.

    Observations ``(num_envs, robots, dim)`` float32, actions
    ``(num_envs, robots, 2)`` (a NaN row: that robot's controller decides),
    rewards ``(num_envs,)`` (the robots' mean; ``info["robot_rewards"]``
    has them all). A world that ends resets on the next step (Gymnasium's
    next-step autoreset: that step's observation is the new episode's, its
    reward 0), from the seed after its last (``info["seed"]``).
    ``reset(seed=s)`` seeds world k with ``s + k`` (or takes a list).
    """

    metadata = {
        "autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
    }

    def __init__(self, num_envs: int, scenario: Scenario = None, *,
                 render_mode: Optional[str] = None, **options: Any) -> None:
        if int(num_envs) < 1:
            raise ValueError(f"num_envs = {num_envs}: expected at least 1 world")
        self._w = _native(scenario, True, options)
        self._first_seed: Optional[int] = _scenario_seed(scenario)
        self._rng = np.random.default_rng()
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.layout = _layout(self._w)
        n = self._w.robots
        self.single_observation_space = _observation_box(self._w, (n,))
        self.single_action_space = _action_box(self._w, (n,))
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._pictures = _Pictures()

    def reset(self, *, seed: Union[None, int, Sequence[int]] = None,
              options: Optional[Dict[str, Any]] = None):
        if isinstance(seed, (int, np.integer)):
            self._rng = np.random.default_rng(int(seed))
        seeds = _seeds(seed, self.num_envs, self._rng, self._first_seed)
        self._first_seed = None
        obs = self._w.reset(seeds)
        self._pictures.reset()
        return obs, {"seed": np.asarray(seeds)}

    def step(self, actions: Any):
        a = np.asarray(actions, dtype=np.float64)
        n = self._w.robots
        if a.shape != (self.num_envs, n, 2):
            raise ValueError(
                f"actions of shape {a.shape}: expected ({self.num_envs}, {n}, 2), "
                "(v, omega) for every robot of every world"
            )
        obs, rew, term, trunc, reset = self._w.step(np.ascontiguousarray(a))
        info = {"robot_rewards": rew, "reset": np.asarray(reset)}
        return (obs, rew.mean(axis=1), np.asarray(term), np.asarray(trunc), info)

    def render(self) -> Optional[np.ndarray]:
        """World 0 now, as an RGB array."""
        if self.render_mode is None:
            return None
        return self._pictures.frame(self._w, 0)

    def summary(self, k: int = 0) -> Dict[str, Any]:
        """World ``k``'s outcome so far, as ``summary.json`` has it."""
        import json

        return json.loads(self._w.summary_json(k))

    def close_extras(self, **kwargs: Any) -> None:
        pass


OBSERVATION: Dict[str, slice] = {}


def _default_layout() -> Dict[str, slice]:
    o = DEFAULTS
    sizes = [("role", 3), ("pose", 4), ("velocity", 2), ("target", 4), ("slot", 3),
             ("posture_error", 3), ("leader", 8), ("scan", o["rays"]),
             ("neighbours", 6 * o["neighbours"])]
    out, at = {}, 0
    for name, n in sizes:
        out[name] = slice(at, at + n)
        at += n
    return out


OBSERVATION.update(_default_layout())

gymnasium.register(id="formica/Formation-v0", entry_point="formica.env:FormationEnv")
