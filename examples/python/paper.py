# %% [markdown]
# # formica from Python: the paper's scenario, a robot driven by hand
#
# Runs as a script (`python examples/python/paper.py`) or cell by cell in
# Jupyter / VS Code (the `# %%` markers). Needs `pip install ./crates/py`;
# matplotlib for the pictures.

# %%
import os

import numpy as np

import formica

result = formica.run()  # the paper's six-robot scenario, built in
s = result.summary
print(f"{s['scenario']}: caught={s['caught']} at t = {s['catch_time']:.2f} s, "
      f"{s['collisions']} collisions, formation error {s['formation_rms_error_settled']:.3f} m RMS")

# %% The trace is a dict of numpy columns, one row per robot per step.
tr = result.trace
leader = tr["role"] == "leader"
print("leader ids over the run:", np.unique(tr["id"][leader]))
print("largest Lyapunov V of a follower:", tr["lyapunov"][~leader].max())

# %% Step by hand, and drive robot 3 for two seconds.
sim = formica.Simulation.paper()  # the same scenario: runs from any folder
sim.step(100)  # 5 s under the paper's controllers
for _ in range(40):
    sim.set_commands([3], v=0.3, omega=0.8)  # a left turn, through the safety layer
    sim.step()
st = sim.state()
print(f"t = {sim.time:.2f} s, robot 3 at ({st['x'][3]:.2f}, {st['y'][3]:.2f}), "
      f"slot ({st['slot_x'][3]:.2f}, {st['slot_y'][3]:.2f})")
while not sim.done:  # then let the controller bring it back
    sim.step(100)
driven = sim.result()
print(f"after the detour: caught={driven.summary['caught']}, "
      f"collisions {driven.summary['collisions']}")

# %% Pictures, if matplotlib is there.
try:
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no pictures (pip install matplotlib)")
else:
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 4.5))
    result.plot(a)
    a.set_title("the paper's run (Fig. 7)")
    driven.plot(b)
    b.set_title("robot 3 driven by hand from t = 5 s to 7 s")
    fig.tight_layout()
    out = os.environ.get("FORMICA_EXAMPLE_OUT", ".")
    fig.savefig(os.path.join(out, "paper.png"), dpi=110)
    print("wrote", os.path.join(out, "paper.png"))
