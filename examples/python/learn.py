"""A first hour with formica's learning environments: a random policy, a
scripted one and the paper's own controller on ``formica/Formation-v0``
(the leader is the agent; its followers keep the formation under the
paper's controllers), then a random policy on 64 worlds at once. Nothing
is trained: this is the environment a learner would see, and the
pictures of what each policy does.

    pip install "./crates/py[env,plot]"
    python examples/python/learn.py [--out runs/learn]

Writes ``learn.png`` (frames of each policy's episode, and the return
as it accumulates) into ``--out``.
"""
import argparse
import math
import os
import time

import gymnasium
import numpy as np

import formica
import formica.env  # noqa: F401  (registers formica/Formation-v0)


def random_policy(env, rng):
    return lambda obs: rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)


def scripted_policy(env):
    """Head for the target, slowing as it nears: reads only the
    observation's ``target`` field (x ahead, y to the left of the leader)."""
    target = env.unwrapped.layout["target"]
    v_max, w_max = env.action_space.high

    def act(obs):
        x, y = obs[target][:2]
        heading = math.atan2(y, x)
        v = v_max * 0.6 * max(0.0, math.cos(heading)) * min(1.0, math.hypot(x, y) / 2.0)
        return np.array([v, np.clip(2.0 * heading, -w_max, w_max)], dtype=np.float32)

    return act


def paper_policy(env):
    # NaN: the robot's own controller decides (the paper's leader).
    return lambda obs: np.array([np.nan, np.nan])


def episode(env, policy, seed, frames_at):
    obs, _ = env.reset(seed=seed)
    returns, frames, done, t = [0.0], [], False, 0
    while not done:
        obs, r, term, trunc, _ = env.step(policy(obs))
        returns.append(returns[-1] + r)
        done, t = term or trunc, t + 1
        if t in frames_at:
            frames.append((t, env.render()))
    return np.array(returns), frames, env.unwrapped.summary()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=os.path.join("runs", "learn"))
    p.add_argument("--seed", type=int, default=3)
    args = p.parse_args()
    os.makedirs(args.out, exist_ok=True)
    env = gymnasium.make("formica/Formation-v0", render_mode="rgb_array")
    print(f"observation {env.observation_space.shape}, action {env.action_space}")
    print("fields:", ", ".join(f"{k}[{s.start}:{s.stop}]"
                               for k, s in env.unwrapped.layout.items()))
    rng = np.random.default_rng(0)
    policies = [("random", random_policy(env, rng)), ("scripted", scripted_policy(env)),
                ("paper's controller", paper_policy(env))]
    frames_at = {200, 800, 1600}
    results = {}
    for name, policy in policies:
        t0 = time.perf_counter()
        ret, frames, summary = episode(env, policy, args.seed, frames_at)
        results[name] = (ret, frames)
        caught = f"caught at {summary['catch_time']:.1f} s" if summary["caught"] else "not caught"
        print(f"{name:>20}: return {ret[-1]:8.2f} over {len(ret) - 1} steps, {caught}, "
              f"{summary['collisions']} contacts ({time.perf_counter() - t0:.1f} s)")

    envs = formica.VecEnv(64)
    envs.reset(seed=0)
    steps, t0, total = 300, time.perf_counter(), np.zeros(64)
    for _ in range(steps):
        _, r, *_ = envs.step(envs.action_space.sample())
        total += r
    rate = 64 * steps / (time.perf_counter() - t0)
    print(f"VecEnv: 64 worlds x {steps} steps of random actions, mean return {total.mean():.2f}, "
          f"{rate:,.0f} environment-steps/s")

    try:
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed (pip install matplotlib): no picture")
        return
    fig, axes = plt.subplots(len(policies), len(frames_at) + 1, figsize=(15, 8),
                             gridspec_kw={"width_ratios": [1] * len(frames_at) + [1.2]})
    for row, (name, (ret, frames)) in zip(axes, results.items()):
        for ax, (t, img) in zip(row, frames):
            ax.imshow(img)
            ax.set_title(f"{name}, t = {t * 0.05:.0f} s", fontsize=9)
            ax.axis("off")
        for ax in row[len(frames):-1]:
            ax.axis("off")
        row[-1].plot(np.arange(len(ret)) * 0.05, ret)
        row[-1].set_xlabel("t (s)")
        row[-1].set_ylabel("return")
        row[-1].set_title(f"{name}: return", fontsize=9)
    fig.suptitle("formica/Formation-v0: the leader as the agent (red), the followers under "
                 "the paper's controllers (blue)")
    fig.tight_layout()
    path = os.path.join(args.out, "learn.png")
    fig.savefig(path, dpi=90)
    print("wrote", path)


if __name__ == "__main__":
    main()
