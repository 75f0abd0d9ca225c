"""The learning environments (formica.env): the peers' own conformance
tests (PettingZoo's parallel_api_test, Gymnasium's check_env), what an
observation holds, the default reward, episodes and seeds, the vector
environment's batch and autoreset, snapshots and read-only state.

Needs gymnasium and pettingzoo (.ci/run installs them).
"""
import math
import pickle

import numpy as np
import pytest

import formica

gymnasium = pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")
import formica.env as fe  # noqa: E402  (registers formica/Formation-v0)
from gymnasium.utils.env_checker import check_env  # noqa: E402
from pettingzoo.test import parallel_api_test  # noqa: E402

# A small world of its own: two robots, a wall to pass, a target close by
# (so that an episode ends within a test).
SHORT = {
    "name": "short",
    "seed": 4,
    "sim": {"dt": 0.05, "duration": 20.0},
    "obstacles": [{"kind": "circle", "center": [2.5, 1.5], "radius": 0.4}],
    "squads": [{
        "name": "pair",
        "robots": 2,
        "formation": "line",
        "spawn": {"kind": "poses", "poses": [[0.0, 0.0, 0.0], [-0.8, 0.0, 0.0]]},
        "target": {"path": "fixed", "point": [4.0, 0.0]},
    }],
}


def test_pettingzoo_parallel_api_test_passes():
    parallel_api_test(fe.parallel_env(), num_cycles=300)
    parallel_api_test(fe.parallel_env(SHORT, rays=8, neighbours=1), num_cycles=500)


def test_pettingzoo_seed_and_aec_tests_pass():
    from pettingzoo.test import api_test, parallel_seed_test
    from pettingzoo.utils.conversions import parallel_to_aec

    parallel_seed_test(lambda: fe.parallel_env({**SHORT, "noise": {"pose_sigma": 0.02}}))
    api_test(parallel_to_aec(fe.parallel_env()), num_cycles=50)


def test_gymnasiums_own_vectorisation_runs_the_registered_environment():
    v = gymnasium.make_vec("formica/Formation-v0", num_envs=3, vectorization_mode="sync")
    obs, _ = v.reset(seed=1)
    assert obs.shape == (3, fe.OBSERVATION["neighbours"].stop)
    for _ in range(5):
        obs, reward, *_ = v.step(v.action_space.sample())
    assert reward.shape == (3,) and np.all(np.isfinite(reward))
    v.close()


def test_gymnasium_check_env_passes_for_the_leader_and_the_centralised_agent():
    check_env(gymnasium.make("formica/Formation-v0", render_mode="rgb_array").unwrapped)
    check_env(fe.FormationEnv(centralised=True))
    check_env(fe.FormationEnv(SHORT, safety=False))


def test_spaces_are_the_robots_limits_and_the_documented_layout():
    env = fe.parallel_env()
    sim = formica.Simulation.paper()
    _, v_max, w_max, _ = sim._sim.body()
    a = env.action_space("robot_0")
    assert np.allclose(a.high, [v_max, w_max]) and np.allclose(a.low, [-v_max, -w_max])
    assert env.layout == fe.OBSERVATION
    assert env.observation_space("robot_3").shape == (fe.OBSERVATION["neighbours"].stop,)
    custom = fe.parallel_env(rays=5, neighbours=2)
    assert custom.layout["scan"] == slice(27, 32)
    assert custom.layout["neighbours"] == slice(32, 44)


def test_an_observation_is_what_the_robot_reads():
    """The environment's rows against Simulation.readings of the same run
    (the paper's scenario, its controllers driving: NaN actions)."""
    env = fe.parallel_env()
    obs, _ = env.reset()
    sim = formica.Simulation.paper()
    idle = {a: np.array([np.nan, np.nan]) for a in env.agents}
    for _ in range(60):
        obs, *_ = env.step(idle)
        sim.step()
    L = fe.OBSERVATION
    for i, agent in enumerate(env.possible_agents):
        row, r = obs[agent], sim.readings(i)
        x, y, th = r["pose"]
        assert np.allclose(row[L["pose"]], [x, y, math.cos(th), math.sin(th)], atol=1e-5)
        assert row[L["role"]][formica.ROLES.index(r["role"])] == 1.0
        # The target, in the robot's frame.
        tx, ty = r["target"][0] - x, r["target"][1] - y
        ahead = math.cos(th) * tx + math.sin(th) * ty
        left = -math.sin(th) * tx + math.cos(th) * ty
        assert np.allclose(row[L["target"]][:2], [ahead, left], atol=1e-4)
        # Its nearest neighbour, likewise; present flags for the others.
        nb = r["neighbours"]
        k = min(len(nb), 4)
        assert np.all(row[L["neighbours"]].reshape(4, 6)[:k, 0] == 1.0)
        if k:
            dx, dy = nb[0][1] - x, nb[0][2] - y
            first = row[L["neighbours"]][2:4]
            assert np.allclose(first, [math.cos(th) * dx + math.sin(th) * dy,
                                       -math.sin(th) * dx + math.cos(th) * dy], atol=1e-4)
        if r["role"] == "follower":
            assert row[L["slot"]][0] == 1.0 and row[L["leader"]][0] == 1.0
            assert np.allclose(row[L["posture_error"]], r["error"], atol=1e-5)
        assert np.all((row[L["scan"]] >= 0) & (row[L["scan"]] <= 1))


def test_the_default_reward_pays_progress_and_charges_slot_error():
    env = fe.FormationEnv(SHORT, reward_formation=0.0, reward_contact=0.0, reward_catch=0.0)
    env.reset(seed=1)
    v_max = env.action_space.high[0]
    _, toward, *_ = env.step(np.array([v_max, 0.0]))  # the leader drives at the target
    env.reset(seed=1)
    _, away, *_ = env.step(np.array([-v_max, 0.0]))
    assert toward > 0 > away
    # With only the formation term, a follower far from its slot costs.
    env = fe.FormationEnv(SHORT, reward_progress=0.0, reward_contact=0.0, reward_catch=0.0,
                          centralised=True)
    env.reset(seed=1)
    total = 0.0
    for _ in range(40):
        _, r, *_ , info = env.step(np.array([[0.0, 0.0], [0.0, 1.5]]))  # the follower spins
        total += r
    assert total < 0
    # A reward of one's own replaces it.
    env = fe.FormationEnv(SHORT, reward_fn=lambda env, obs, rew: np.full(len(rew), 7.0))
    env.reset(seed=1)
    assert env.step(env.action_space.sample())[1] == 7.0


def test_an_episode_terminates_at_the_catch_and_truncates_at_the_duration():
    env = fe.FormationEnv(SHORT)
    env.reset(seed=0)
    nan = np.array([np.nan, np.nan])  # the paper's leader controller
    steps, done = 0, (False, False)
    while not any(done):
        _, _, term, trunc, _ = env.step(nan)
        done, steps = (term, trunc), steps + 1
    assert done == (True, False), "the pair catches its fixed target"
    assert env.summary()["caught"]
    assert steps * 0.05 < 20.0
    with pytest.raises(ValueError, match="has ended"):
        env.step(nan)
    # Standing still, it never catches: truncated at 20 s.
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, _ = env.step(np.array([0.0, 0.0]))
        n += 1
        if term or trunc:
            break
    assert (term, trunc) == (False, True) and n == round(20.0 / 0.05)


def test_reset_with_a_seed_is_reproducible():
    env = fe.parallel_env(SHORT)
    rng = np.random.default_rng(0)
    acts = [{a: rng.uniform(-0.3, 0.3, 2) for a in env.possible_agents} for _ in range(30)]

    def episode(seed):
        obs, _ = env.reset(seed=seed)
        rows = [np.stack(list(obs.values()))]
        for a in acts:
            obs, *_ = env.step(a)
            rows.append(np.stack(list(obs.values())))
        return np.stack(rows)

    assert np.array_equal(episode(9), episode(9))
    # With noisy sensing, another seed is another episode.
    env = fe.parallel_env({**SHORT, "noise": {"pose_sigma": 0.02}})
    assert np.array_equal(episode(9), episode(9))
    assert not np.array_equal(episode(9), episode(10))


def test_vecenv_batches_worlds_with_next_step_autoreset():
    envs = formica.VecEnv(4, SHORT)
    obs, info = envs.reset(seed=5)
    assert obs.shape == (4, 2, envs.single_observation_space.shape[1]) and obs.dtype == np.float32
    assert list(info["seed"]) == [5, 6, 7, 8]
    assert envs.observation_space.shape == obs.shape
    assert envs.action_space.shape == (4, 2, 2)
    nan = np.full((4, 2, 2), np.nan)
    ended = None
    for step in range(2000):
        obs, rew, term, trunc, info = envs.step(nan)
        assert rew.shape == (4,) and info["robot_rewards"].shape == (4, 2)
        if ended is not None:
            # The step after an end is the new episode's first: reward 0.
            assert info["reset"][ended] and rew[ended] == 0.0
            assert not term[ended] and not trunc[ended]
            break
        if term.any():
            ended = int(np.argmax(term))
    assert ended is not None, "a world caught its target and reset"
    with pytest.raises(ValueError, match="expected \\(4, 2, 2\\)"):
        envs.step(np.zeros((3, 2, 2)))


def test_vecenv_is_the_same_on_one_thread_and_two():
    def run(threads):
        envs = formica.VecEnv(6, threads=threads)
        rng = np.random.default_rng(3)
        obs, _ = envs.reset(seed=11)
        out = [obs]
        for _ in range(100):
            a = rng.uniform(-0.4, 0.4, size=envs.action_space.shape)
            a[:, 1:] = np.nan  # followers under the paper's controllers
            obs, rew, *_ = envs.step(a)
            out += [obs, rew[:, None, None]]
        return out

    for x, y in zip(run(1), run(2)):
        assert np.array_equal(x, y)


def test_vecenv_world_k_is_the_single_environment_with_seed_s_plus_k():
    envs = formica.VecEnv(3, SHORT)
    envs.reset(seed=20)
    single = fe.parallel_env(SHORT)
    obs1, _ = single.reset(seed=22)
    rng = np.random.default_rng(1)
    for _ in range(25):
        a = rng.uniform(-0.3, 0.3, size=(3, 2, 2))
        batch, *_ = envs.step(a)
        obs1, *_ = single.step({f"robot_{i}": a[2, i] for i in range(2)})
    assert np.array_equal(batch[2], np.stack([obs1["robot_0"], obs1["robot_1"]]))


def test_render_gives_an_rgb_picture():
    env = fe.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    # Obstacles grey, robots red and blue, on white.
    colours = {tuple(c) for c in img.reshape(-1, 3)[::7]}
    assert (255, 255, 255) in colours and (150, 150, 150) in colours
    assert any(c[2] > 150 and c[0] < 60 for c in colours)  # a follower
    # One frame for the episode: every picture the same size.
    for _ in range(100):
        env.step({a: np.array([0.5, 0.0]) for a in env.agents})
    assert env.render().shape == img.shape
    with pytest.raises(ValueError, match="render_mode"):
        fe.parallel_env(render_mode="human")


def test_bad_options_are_refused_with_the_option_named():
    with pytest.raises(TypeError, match="unknown option"):
        fe.parallel_env(rayz=3)
    with pytest.raises(ValueError, match="fov"):
        fe.parallel_env(fov=0.0)
    with pytest.raises(ValueError, match="action_repeat"):
        fe.FormationEnv(action_repeat=0)
    with pytest.raises(ValueError, match="num_envs"):
        formica.VecEnv(0)
    with pytest.raises(formica.ScenarioError, match="cannot read"):
        fe.parallel_env("no/such/file.toml")


# -- snapshots and state -----------------------------------------------------


def _driven(sim, steps):
    rng = np.random.default_rng(2)
    for _ in range(steps):
        sim.set_commands([1, 4], v=rng.uniform(-0.3, 0.3, 2), omega=rng.uniform(-1, 1, 2))
        sim.step()


def _go_on_alike(a, *others):
    """Drives `a` and each of `others` on alike, then asserts they agree to
    the bit: state, events, and the trace recorded so far."""
    for sim in (a, *others):
        _driven(sim, 40)
        sim.step(200)
    for other in others:
        for key in ("x", "y", "theta", "v", "omega", "xe", "lyapunov"):
            assert np.array_equal(a.state()[key], other.state()[key], equal_nan=True), key
        assert a.events() == other.events()
        assert np.array_equal(a.trace()["x"], other.trace()["x"])


def test_a_restored_simulation_continues_bit_for_bit():
    a = formica.Simulation.paper()
    _driven(a, 80)
    snap = a.snapshot()
    b = formica.Simulation.restore(snap)
    c = pickle.loads(pickle.dumps(a))
    assert b.steps == c.steps == a.steps == 80
    _go_on_alike(a, b, c)


def test_a_copy_goes_on_bit_for_bit_and_apart_from_the_original():
    import copy

    a = formica.Simulation.paper()
    _driven(a, 80)
    b, c, d = a.copy(), copy.copy(a), copy.deepcopy(a)
    assert b.steps == c.steps == d.steps == 80
    assert np.array_equal(a.trace()["x"], b.trace()["x"])
    # Apart: stepping the copies or commanding them leaves the original be.
    before = a.state()["x"].copy()
    _driven(b, 5)
    assert a.steps == 80 and np.array_equal(a.state()["x"], before)
    _go_on_alike(a, c, d)
    assert not np.array_equal(a.state()["x"], b.state()["x"])


def test_bytes_that_are_not_a_snapshot_raise_snapshot_error():
    with pytest.raises(formica.SnapshotError, match="not a formica snapshot"):
        formica.Simulation.restore(b"{}")
    snap = formica.Simulation.paper().snapshot().replace(b'"formica":"', b'"formica":"9.')
    with pytest.raises(formica.SnapshotError, match="this is formica"):
        formica.Simulation.restore(snap)


def test_state_arrays_are_read_only_and_carry_the_posture_error():
    sim = formica.Simulation.paper()
    sim.step(30)
    st = sim.state()
    for key in ("x", "theta", "role", "xe", "ye", "thetae"):
        assert not st[key].flags.writeable, key
    with pytest.raises(ValueError):
        st["x"][0] = 1e9
    followers = st["role"] == "follower"
    assert np.all(np.isfinite(st["xe"][followers]))
    assert np.array(st["x"]).flags.writeable  # a copy is the user's


def test_a_robot_lost_during_a_held_action_leaves_the_others_commanded():
    faulty = {**SHORT, "faults": [{"t": 1.2, "robot": 1, "kind": "stop"}]}
    env = fe.FormationEnv(faulty, centralised=True, action_repeat=10, safety=False)
    obs, _ = env.reset(seed=0)
    vel = env.layout["velocity"]
    for _ in range(3):  # 1.5 s: the fault falls inside the third action
        obs, *_ = env.step(np.array([[0.2, 0.5], [0.1, 0.0]]))
    assert obs[1][env.layout["role"]][2] == 1.0, "robot 1 is lost"
    assert np.allclose(obs[0][vel], [0.2, 0.5], atol=1e-6), obs[0][vel]
