"""Squads crossing (issue #16): families of worlds where 2-16 squads of 3-10
robots meet, and how much slower each squad is among the others than alone.

Families: `headon` (two squads from opposite sides), `right` (two at right
angles), `many` (3-16 from every side, meeting at one point), `gap` (two
through one gap in a wall, from both sides, 1.6-3 m wide: room for a lane
each way) and `narrow` (the same through a gap of 0.7-1.05 m: one lane). Each squad's target is a point
on the far side (a line target 0.4 m long), so its catch time is its arrival.
Every world is run once with all its squads and once per squad alone; a
world succeeds when every squad catches, nothing touches, and the slowest
squad (by its time together over its time alone) is within 1.5x.

    python3 examples/traffic/crossings.py --robots filter,reciprocal --worlds 10

writes the worlds and runs under --out (default runs/crossings) and prints
one line per family and mode. Needs only the standard library and the
`formica` binary (--formica; default this checkout's target/release/formica,
else formica on PATH).
"""
import argparse
import concurrent.futures
import json
import math
import os
import random
import subprocess
import sys


def squad(name, robots, bearing, distance, spread, speed):
    """A squad at `distance` on `bearing`, bound for the far side."""
    cx, cy = distance * math.cos(bearing), distance * math.sin(bearing)
    ux, uy = -math.cos(bearing), -math.sin(bearing)
    fx, fy = -cx - 0.5 * ux, -cy - 0.5 * uy
    return f"""
[[squads]]
name = "{name}"
robots = {robots}
formation = "triangle"
spawn = {{ kind = "random", min = [{cx - spread:.3f}, {cy - spread:.3f}], max = [{cx + spread:.3f}, {cy + spread:.3f}] }}
target = {{ path = "line", from = [{fx:.3f}, {fy:.3f}], to = [{-cx:.3f}, {-cy:.3f}], speed = {speed} }}
"""


def rect(x0, y0, x1, y1):
    return f"""
[[obstacles]]
kind = "polygon"
points = [[{x0:.3f}, {y0:.3f}], [{x1:.3f}, {y0:.3f}], [{x1:.3f}, {y1:.3f}], [{x0:.3f}, {y1:.3f}]]
"""


def header(name, seed, duration, mode, safety=""):
    return f"""name = "{name}"
seed = {seed}
[sim]
dt = 0.05
duration = {duration:.1f}
after_catch = 30.0
[safety]
robots = "{mode}"
{safety}"""


FAMILIES = ["headon", "right", "many", "gap", "narrow"]


def worlds(count, seed):
    """(name, seed, duration, obstacles, squads) of every world."""
    first = random.Random(seed)
    # `narrow` came later: its own stream keeps the others' worlds as they were.
    later = random.Random(seed + 1_000_003)
    out = []
    for i in range(count):
        for family in FAMILIES:
            rng = later if family == "narrow" else first
            world_seed = rng.randrange(1, 10**6)
            k = rng.choice([3, 4, 6, 8, 12, 16]) if family == "many" else 2
            m = rng.choice([3, 4, 6, 8, 10])
            if family == "many" and k >= 12:
                m = rng.choice([3, 4, 6])
            base = rng.uniform(0, 2 * math.pi)
            if family == "right":
                bearings = [base, base + math.pi / 2]
            elif family in ("gap", "narrow"):
                bearings = [math.pi, 0.0]
            else:
                bearings = [base + 2 * math.pi * j / k for j in range(k)]
            distance = max(8.0, 1.6 * k + 2.0 * math.sqrt(m))
            spread = 0.6 * math.sqrt(m)
            obstacles = ""
            if family in ("gap", "narrow"):
                w = rng.uniform(1.6, 3.0) if family == "gap" else rng.uniform(0.7, 1.05)
                obstacles = rect(-0.3, w / 2, 0.3, 12.0) + rect(-0.3, -12.0, 0.3, -w / 2)
            squads = [squad(f"s{j}", m, b, distance, spread, 0.3) for j, b in enumerate(bearings)]
            out.append((f"{family}-{i}-K{k}-M{m}", world_seed, 2 * distance / 0.3 + 150, obstacles, squads))
    return out


def run(formica, path):
    out = path[: -len(".toml")]
    try:
        r = subprocess.run([formica, "run", path, "--out", out, "-q"], capture_output=True, text=True)
    except FileNotFoundError:
        sys.exit(f"no formica binary at {formica!r}: build it (cargo build --release) or pass --formica")
    if r.returncode not in (0, 1):
        sys.exit(f"{path}: formica exited {r.returncode}: {r.stderr.strip()}")
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", default="filter,reciprocal", help="[safety] robots modes, comma separated")
    ap.add_argument("--worlds", type=int, default=10, help="worlds of each family")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", default="runs/crossings")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    built = os.path.join(root, "target", "release", "formica")
    ap.add_argument("--formica", default=built if os.path.exists(built) else "formica",
                    help="the formica binary (default: this checkout's release build, else formica on PATH)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--safety", default="", help='more [safety] keys, e.g. "passing_side_deg = 15"')
    ap.add_argument("--families", default=",".join(FAMILIES), help="which families, comma separated")
    a = ap.parse_args()
    unknown = set(a.families.split(",")) - set(FAMILIES)
    if unknown:
        sys.exit(f"--families {a.families}: expected some of {', '.join(FAMILIES)}, comma separated (not {', '.join(sorted(unknown))})")
    for mode in a.robots.split(","):
        folder = os.path.join(a.out, mode)
        os.makedirs(folder, exist_ok=True)
        jobs = []
        chosen = a.families.split(",")
        for name, seed, duration, obstacles, squads in worlds(a.worlds, a.seed):
            if name.split("-")[0] not in chosen:
                continue
            files = []
            for tag, members in [("all", squads)] + [(f"alone{j}", [s]) for j, s in enumerate(squads)]:
                path = os.path.join(folder, f"{name}.{tag}.toml")
                with open(path, "w") as f:
                    f.write(header(f"{name}-{tag}", seed, duration, mode, a.safety) + obstacles + "".join(members))
                files.append(path)
            jobs.append((name, files))
        with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
            done = {p: pool.submit(run, a.formica, p) for _, files in jobs for p in files}
            results = {p: f.result() for p, f in done.items()}
        families = {}
        for name, files in jobs:
            together = results[files[0]]
            ratios = []
            for j, alone in enumerate(files[1:]):
                t, t1 = together["squad_catch_times"][j], results[alone]["squad_catch_times"][0]
                ratios.append(t / t1 if t is not None and t1 else math.inf)
            ok = together["caught"] and together["collisions"] == 0 and max(ratios) <= 1.5
            families.setdefault(name.split("-")[0], []).append((ok, together["caught"], together["collisions"], max(ratios), name))
        for family, rows in families.items():
            worst = sorted(r[3] for r in rows)
            print(
                f"{mode:>10} {family:>6}: {sum(r[0] for r in rows)}/{len(rows)} within 1.5x, "
                f"{sum(r[1] for r in rows)} caught, {sum(r[2] > 0 for r in rows)} with contact, "
                f"slowest/alone median {worst[len(worst) // 2]:.2f}, worst {worst[-1]:.2f}"
            )
            for r in rows:
                if not r[0]:
                    print(f"{'':>19}{r[4]}: caught {r[1]}, contacts {r[2]}, slowest/alone {r[3]:.2f}")


if __name__ == "__main__":
    main()
