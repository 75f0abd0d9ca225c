"""Worlds drawn fresh from docs/scenario.md, unlike the battery's families
(issue #15: "generate many worlds of your own"): the success rate of the
paper's method with its navigation layer on them.

Families: `rooms` (1-3 walls of thin segments, tilted, each with a door
0.65-3.5 m wide; walls may cross), `clutter` (8-30 discs and concave star
polygons), `stars` (only star polygons), `multi` (2-3 squads from around
the clutter to the far side, every goal and spawn box kept clear of it),
`params` (a gap between two discs with robots, sensors and steps varied:
dt 0.02-0.1 s, speeds, turn rates, rays, field of view, range),
`corridors` (a walled corridor 0.55-3.5 m wide with 1-3 bends of 25-80
degrees, wings across its mouth, the target at or walking along it) and
`funnels` (two polygons converging to a throat 0.55-3 m wide, tilted,
with or without wings). 3-30 robots, radius 0.1-0.25 m, spacing 0.7-1.5
m (more for big robots), any built-in formation, passage lists,
schedules that scale and turn the formation, fixed, line and polyline
targets, known or sensed maps. Each world claims `caught = true` and its
formation restored at the end (`final_formation`), judged by `formica run
--check`; a run succeeds when every claim holds (no contact is checked
always).

    python3 examples/worlds/fresh.py --worlds 20 --seed 1

writes the worlds and the failed runs under --out (default runs/fresh;
--keep-all keeps every run) and prints the
rate per family and the failures. Needs only the standard library and the
`formica` binary (--formica; default this checkout's target/release/formica,
else formica on PATH).
"""
import argparse
import concurrent.futures
import json
import math
import os
import random
import shutil
import subprocess
import sys

FAMILIES = ["rooms", "clutter", "stars", "multi", "params", "corridors", "funnels"]
FAMILY_SALT = {f: 101 * (k + 1) for k, f in enumerate(FAMILIES)}


def fmt(x): return f"{x:.3f}"
def pt(p): return f"[{fmt(p[0])}, {fmt(p[1])}]"

def star(rng, c, r):
    n = rng.randint(5, 9)
    pts = []
    for k in range(n):
        a = 2*math.pi*k/n + rng.uniform(-0.2, 0.2)
        rr = r*(1.0 if k % 2 == 0 else rng.uniform(0.35, 0.7))
        pts.append((c[0]+rr*math.cos(a), c[1]+rr*math.sin(a)))
    return pts

def far(p, q, d): return math.hypot(p[0]-q[0], p[1]-q[1]) > d

def segment(a, b):
    return f'kind = "segment"\nfrom = {pt(a)}\nto = {pt(b)}'

def offset(line, d):
    """The polyline `line` offset by d to its left, mitred at its bends."""
    out = []
    for k, p in enumerate(line):
        ns = []
        segs = [(line[j], line[j+1]) for j in (k-1, k) if 0 <= j < len(line)-1]
        for a, b in segs:
            l = math.hypot(b[0]-a[0], b[1]-a[1])
            ns.append((-(b[1]-a[1])/l, (b[0]-a[0])/l))
        m = (sum(n[0] for n in ns), sum(n[1] for n in ns))
        ml = math.hypot(*m)
        m = (m[0]/ml, m[1]/ml)
        c = m[0]*ns[0][0] + m[1]*ns[0][1]
        out.append((p[0] + m[0]*d/c, p[1] + m[1]*d/c))
    return out

def corridor(rng, radius, obstacles):
    """A bent corridor with wings across its mouth: appends its walls, returns the goal."""
    w = rng.uniform(2*radius+0.35, 3.5)
    line = [(rng.uniform(3, 6), rng.uniform(-1, 1))]
    h = 0.0
    for _ in range(rng.randint(1, 3)):
        l = rng.uniform(4, 9)
        line.append((line[-1][0] + l*math.cos(h), line[-1][1] + l*math.sin(h)))
        turn = math.radians(rng.uniform(25, 80)) * rng.choice([-1, 1])
        h = max(-math.radians(80), min(math.radians(80), h + turn))
    l = rng.uniform(3, 7)
    line.append((line[-1][0] + l*math.cos(h), line[-1][1] + l*math.sin(h)))
    for side in (1, -1):
        wall = offset(line, side*w/2)
        obstacles.extend(segment(a, b) for a, b in zip(wall, wall[1:]))
        obstacles.append(segment(wall[0], (wall[0][0], side*25.0)))
    end = line[-1]
    goal = (end[0] + 4*math.cos(h), end[1] + 4*math.sin(h))
    return goal, line[1:] + [goal]

def funnel(rng, radius, L, obstacles):
    """Two polygons converging to a throat, tilted: appends them, returns the goal."""
    w = rng.uniform(2*radius+0.35, 3.0)
    xt, yt = L/2, rng.uniform(-3, 3)
    depth, mouth, throat = rng.uniform(2, 6), rng.uniform(3, 8), rng.uniform(0.3, 3)
    tilt = rng.uniform(-0.5, 0.5)
    def at(x, y):  # funnel frame (throat's entry at the origin, axis +x) to world
        return (xt + x*math.cos(tilt) - y*math.sin(tilt), yt + x*math.sin(tilt) + y*math.cos(tilt))
    for side in (1, -1):
        pts = [(-depth, side*mouth), (0, side*w/2), (throat, side*w/2),
               (throat, side*(w/2 + 1.5)), (-depth + 1.0, side*(mouth + 1.5))]
        obstacles.append("kind = \"polygon\"\npoints = [" + ", ".join(pt(at(*q)) for q in pts) + "]")
        if rng.random() < 0.7:
            obstacles.append(segment(at(-depth, side*mouth), at(-depth, side*25.0)))
    return at(throat + rng.uniform(4, 10), rng.uniform(-3, 3))

def ends(L, ang):
    """A squad of `multi` at angle `ang`: its spawn box's centre and its goal,
    across the clutter from each other."""
    c, s = math.cos(ang), math.sin(ang)
    return (L/2 - (L/2+2)*c, -(L/2+2)*s), (L/2 + (L/2+2)*c, (L/2+2)*s)

def world(rng, family):
    """One world of `family`, drawn with `rng`: the scenario text."""
    radius = rng.choice([0.1, 0.15, 0.15, 0.2, 0.25])
    robots = rng.choice([3, 4, 6, 8, 10, 15, 20, 25, 30])
    spacing = rng.choice([0.7, 1.0, 1.0, 1.2, 1.5]) * max(1.0, radius/0.15)
    obstacles = []
    squads = []
    L = rng.uniform(20, 35)
    spawn_box = ((-4.0, -3.0), (0.0, 3.0))
    goal = (L, rng.uniform(-6, 6))
    keep = [((-3.0, 0.0), 5.0 + 0.25*robots), (goal, 2.5)]
    # Several squads: from around the clutter to the far side, each goal
    # kept as clear as the single squad's, and each spawn box.
    nsq = rng.randint(2, 3) if family == "multi" else 1
    angles = [2*math.pi*s/nsq + rng.uniform(-0.3, 0.3) for s in range(nsq)] if nsq > 1 else []
    for ang in angles:
        start, end = ends(L, ang)
        keep += [(end, 2.5), (start, 4.3)]
    def clear(p, r):
        return all(far(p, c, r + rr) for c, rr in keep)
    along = None  # corridors: the target's way down it
    if family == "rooms":
        walls = rng.randint(1, 3)
        for k in range(walls):
            x = (k+1)*L/(walls+1) + rng.uniform(-1, 1)
            door = rng.uniform(2*radius+0.35, 3.5)
            y0 = rng.uniform(-5, 5)
            tilt = rng.uniform(-0.4, 0.4)
            dx, dy = math.sin(tilt), math.cos(tilt)
            a = (x + dx*(y0+door/2), dy*(y0+door/2))
            b = (x + dx*(y0-door/2), dy*(y0-door/2))
            obstacles.append(segment(a, (a[0]+dx*(30-a[1]), 30)))
            obstacles.append(segment(b, (b[0]+dx*(-30-b[1]), -30)))
    elif family in ("clutter", "stars", "multi"):
        n = rng.randint(8, 30)
        for _ in range(n):
            for _try in range(30):
                c = (rng.uniform(1, L), rng.uniform(-10, 10))
                r = rng.uniform(0.3, 2.2)
                if clear(c, r):
                    break
            else:
                continue
            keep.append((c, r + 2*radius + 0.4))
            if family == "stars" or rng.random() < 0.3:
                p = star(rng, c, r)
                obstacles.append("kind = \"polygon\"\npoints = [" + ", ".join(pt(q) for q in p) + "]")
            else:
                obstacles.append(f'kind = "circle"\ncenter = {pt(c)}\nradius = {fmt(r)}')
    elif family == "params":
        w = rng.uniform(2*radius+0.4, 2.5)
        x = L/2
        r1, r2 = rng.uniform(0.5, 2), rng.uniform(0.5, 2)
        y = rng.uniform(-2, 2)
        obstacles.append(f'kind = "circle"\ncenter = {pt((x, y+w/2+r1))}\nradius = {fmt(r1)}')
        obstacles.append(f'kind = "circle"\ncenter = {pt((x, y-w/2-r2))}\nradius = {fmt(r2)}')
    elif family == "corridors":
        goal, along = corridor(rng, radius, obstacles)
    elif family == "funnels":
        goal = funnel(rng, radius, L, obstacles)
    forms = ["triangle", "triangle", "wedge", "columns", "grid", "ring", "line"]
    rb_all = robots
    f = rng.choice(forms)
    for s in range(nsq):
        if nsq == 1:
            lo, hi = (-6.0 - 0.15*rb_all, -3.0 - 0.05*rb_all), (0.0, 3.0 + 0.05*rb_all)
            g = goal
        else:
            (cx, cy), g = ends(L, angles[s])
            lo, hi = (cx-3, cy-3), (cx+3, cy+3)
        rb = robots if nsq == 1 else rng.choice([3, 6, 10])
        tgt = rng.choice(["fixed", "line", "polyline"])
        if tgt != "fixed" and along:  # down the corridor, from its mouth
            target = f'{{ path = "polyline", points = [{", ".join(pt(q) for q in along)}], speed = {fmt(rng.uniform(0.15, 0.5))} }}'
        elif tgt == "fixed":
            target = f'{{ path = "fixed", point = {pt(g)} }}'
        elif tgt == "line":
            target = f'{{ path = "line", from = {pt(((lo[0]+hi[0])/2+4, (lo[1]+hi[1])/2))}, to = {pt(g)}, speed = {fmt(rng.uniform(0.15, 0.5))} }}'
        else:
            mid = ((lo[0]+g[0])/2 + rng.uniform(-3, 3), (lo[1]+g[1])/2 + rng.uniform(-5, 5))
            target = f'{{ path = "polyline", points = [{pt(((lo[0]+hi[0])/2+4, (lo[1]+hi[1])/2))}, {pt(mid)}, {pt(g)}], speed = {fmt(rng.uniform(0.15, 0.5))} }}'
        # None: the key left out, as most users would (the default list).
        pf = rng.choice(['[]', '["columns"]', '["wedge", "columns"]', None])
        sq = f'[[squads]]\nrobots = {rb}\nformation = "{f}"\nspacing = {fmt(spacing)}\n'
        if pf is not None:
            sq += f'passage_formations = {pf}\n'
        sq += f'spawn = {{ kind = "random", min = {pt(lo)}, max = {pt(hi)}, gap = {fmt(max(0.3, radius*2+0.05))} }}\ntarget = {target}\n'
        if rng.random() < 0.3:
            t = rng.uniform(5, 40)
            sq += f'schedule = [{{ t = {fmt(t)}, scale = {fmt(rng.uniform(0.7, 1.4))}, rotation_deg = {fmt(rng.uniform(-60, 60))} }}, {{ t = {fmt(t+rng.uniform(5, 30))}, scale = 1.0, rotation_deg = 0.0 }}]\n'
        squads.append((sq, f))
    dt = rng.choice([0.05, 0.05, 0.02, 0.1]) if family == "params" else 0.05
    ms = rng.choice([0.6, 1.0, 1.0, 1.5]) if family == "params" else 1.0
    tr = rng.choice([1.0, 2.0, 2.0, 3.0]) if family == "params" else 2.0
    out = f'name = "fresh"\nseed = {rng.randint(1, 10**6)}\n[sim]\ndt = {dt}\nduration = 400.0\nafter_catch = 150.0\n'
    out += f'[robot]\nradius = {radius}\nmax_speed = {ms}\nmax_turn_rate = {tr}\n'
    if family == "params":
        out += f'[robot.sensor]\nrays = {rng.choice([31, 91, 181])}\nfov_deg = {rng.choice([120, 180, 270, 360])}\nrange = {rng.choice([3.0, 5.0, 8.0])}\n'
    out += f'[navigation]\nmap = "{rng.choice(["known", "known", "sensed"])}"\n'
    for o in obstacles:
        out += "[[obstacles]]\n" + o + "\n"
    for sq, f in squads:
        out += sq
    out += f'[expect]\ncaught = true\nfinal_formation = "{f}"\n'
    return out, squads



def default_formica():
    here = os.path.dirname(os.path.abspath(__file__))
    built = os.path.join(here, "..", "..", "target", "release", "formica")
    return built if os.path.exists(built) else "formica"


def run(formica, path, out):
    """Runs one world with its claims checked: (ok, summary, failed claims)."""
    p = subprocess.run([formica, "run", path, "--out", out, "--no-render", "-q", "--check"],
                       capture_output=True, text=True)
    try:
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
    except (OSError, ValueError):
        summary = {}
    fails = [l for l in (p.stdout + p.stderr).splitlines() if l.startswith("FAIL")]
    if p.returncode == 2:
        fails.append(p.stderr.strip())
    return p.returncode == 0, summary, fails


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", type=int, default=20, help="worlds per family")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--out", default=os.path.join("runs", "fresh"))
    ap.add_argument("--formica", default=default_formica())
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--keep-all", action="store_true",
                    help="keep every run's folder (by default only the failures' are kept)")
    a = ap.parse_args()
    families = [f for f in a.families.split(",") if f]
    bad = [f for f in families if f not in FAMILIES]
    if bad or a.worlds < 1:
        sys.exit(f"error: --families {','.join(bad)}: expected some of {','.join(FAMILIES)}; --worlds at least 1")
    worlds = os.path.join(a.out, "worlds")
    os.makedirs(worlds, exist_ok=True)
    jobs = []
    for fam in families:
        for k in range(a.worlds):
            rng = random.Random(a.seed * 100003 + k * 7 + FAMILY_SALT[fam])
            text, _ = world(rng, fam)
            path = os.path.join(worlds, f"{fam}-{k}.toml")
            with open(path, "w") as f:
                f.write(text)
            jobs.append((fam, k, path, os.path.join(a.out, "runs", f"{fam}-{k}")))
    results = {}
    with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
        futs = {pool.submit(run, a.formica, p, o): (fam, k) for fam, k, p, o in jobs}
        for n, fut in enumerate(concurrent.futures.as_completed(futs), 1):
            results[futs[fut]] = fut.result()
            fam, k = futs[fut]
            if results[(fam, k)][0] and not a.keep_all:
                shutil.rmtree(os.path.join(a.out, "runs", f"{fam}-{k}"), ignore_errors=True)
            print(f"\r{n}/{len(jobs)} worlds run", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    total = 0
    for fam in families:
        ok = sum(results[(fam, k)][0] for k in range(a.worlds))
        total += ok
        print(f"{fam:8s} {ok}/{a.worlds}")
    print(f"{'all':8s} {total}/{len(jobs)}")
    for fam, k, _, out in jobs:
        good, s, fails = results[(fam, k)]
        if not good:
            why = "; ".join(fails) or "exit non-zero"
            print(f"  {fam}-{k}: caught {s.get('caught')}, stalled {s.get('stalled')}: {why}")


if __name__ == "__main__":
    main()
