"""The paper run's trajectory figure as formica draws it beside the same
run drawn by matplotlib (`Result.plot()`), for docs/img (issue #20: "compare
side by side with the matplotlib rendering").

    python3 examples/figures/beside_matplotlib.py [--out docs/img/trajectories-beside-matplotlib.png]

Needs the wheel (`pip install ./crates/py[plot]`), matplotlib and numpy.
"""
import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

import formica  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img/trajectories-beside-matplotlib.png")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        result = formica.Simulation.paper().run(run)
        result.render(run, gif=False)
        # matplotlib at the same printed width (7.16 in) and resolution.
        fig, ax = plt.subplots(figsize=(7.16, 3.3), dpi=300)
        result.plot(ax)
        fig.tight_layout()
        mpl_png = Path(tmp) / "matplotlib.png"
        fig.savefig(mpl_png, dpi=300)
        plt.close(fig)
        ours = mpimg.imread(run / "trajectories.png")
        theirs = mpimg.imread(mpl_png)
    h = ours.shape[0] / ours.shape[1] + theirs.shape[0] / theirs.shape[1]
    fig, axes = plt.subplots(2, 1, figsize=(7.16, 7.16 * h + 0.5), dpi=150)
    for ax, img, title in zip(axes, [ours, theirs], ["formica render (trajectories.png)", "matplotlib (Result.plot())"]):
        ax.imshow(img)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(args.out)


if __name__ == "__main__":
    main()
