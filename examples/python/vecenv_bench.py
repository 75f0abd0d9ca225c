"""Throughput of formica.VecEnv, side by side with VMAS on the CPU.

Environment-steps per second (worlds x steps / s) at 1, 64 and 1,024
worlds of six robots, on 1 and 2 threads: formica's paper scenario (six
unicycles with range scans, neighbours and the safety layer, every robot
commanded by random actions), and VMAS's ``navigation`` scenario with six
agents (``pip install vmas``; CPU). Runs are interleaved, formica then
VMAS, ``--repeats`` times; the table gives medians.

    python examples/python/vecenv_bench.py [--worlds 1,64,1024] [--threads 1,2]
"""
import argparse
import statistics
import sys
import time

import numpy as np

import formica


def timed(step, actions, worlds, seconds):
    """Environment-steps per second of `step` over `worlds` worlds, cycling
    through `actions` for `seconds` after two warm steps."""
    for a in actions[:2]:
        step(a)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        step(actions[n % len(actions)])
        n += 1
    return worlds * n / (time.perf_counter() - t0)


def formica_rate(worlds, threads, seconds):
    envs = formica.VecEnv(worlds, threads=threads)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    high = envs.single_action_space.high
    actions = [rng.uniform(-high, high, size=envs.action_space.shape) for _ in range(8)]
    return timed(envs.step, actions, worlds, seconds)


def vmas_rate(worlds, threads, seconds):
    import torch
    import vmas

    torch.set_num_threads(threads)
    env = vmas.make_env("navigation", num_envs=worlds, device="cpu", continuous_actions=True,
                        n_agents=6, seed=0)
    env.reset()
    acts = [[env.get_random_action(a) for a in env.agents] for _ in range(8)]
    return timed(env.step, acts, worlds, seconds)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", default="1,64,1024")
    p.add_argument("--threads", default="1,2")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seconds", type=float, default=1.0, help="per measurement")
    p.add_argument("--no-vmas", action="store_true")
    args = p.parse_args()
    worlds = [int(w) for w in args.worlds.split(",")]
    threads = [int(t) for t in args.threads.split(",")]
    peers = [("formica", formica_rate)]
    if not args.no_vmas:
        try:
            import vmas  # noqa: F401
            peers.append(("vmas", vmas_rate))
        except ImportError:
            print("vmas is not installed (pip install vmas): formica alone", file=sys.stderr)
    rates = {}
    total = args.repeats * len(worlds) * len(threads) * len(peers)
    done = 0
    for _ in range(args.repeats):
        for w in worlds:
            for t in threads:
                for name, f in peers:
                    rates.setdefault((name, w, t), []).append(f(w, t, args.seconds))
                    done += 1
                    print(f"\r{done}/{total} measurements", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print("| worlds | threads | formica env-steps/s | " +
          ("VMAS env-steps/s | ratio |" if len(peers) > 1 else ""))
    print("| ---: | ---: | ---: |" + (" ---: | ---: |" if len(peers) > 1 else ""))
    for w in worlds:
        for t in threads:
            f = statistics.median(rates[("formica", w, t)])
            row = f"| {w:,} | {t} | {f:,.0f} |"
            if len(peers) > 1:
                v = statistics.median(rates[("vmas", w, t)])
                row += f" {v:,.0f} | {f / v:.1f}x |"
            print(row)


if __name__ == "__main__":
    main()
