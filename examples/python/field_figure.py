"""The governing field of a map as a matplotlib figure: φ, isocurves, directions.

    python examples/python/field_figure.py [MAP X Y] [--out field.png]
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import swarmsteer as ss  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
DATA = HERE.parents[1] / "crates" / "python" / "tests" / "data"

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("map", nargs="?", default=str(DATA / "obstacles.png"))
p.add_argument("x", nargs="?", type=float, default=290.0)
p.add_argument("y", nargs="?", type=float, default=160.0)
p.add_argument("--radius", type=float, default=10.0)
p.add_argument("--out", default="field.png")
a = p.parse_args()

f = ss.Field(a.map, target=(a.x, a.y), target_radius=a.radius)
phi, d = f.phi, f.direction
h, w = phi.shape
fig, ax = plt.subplots(figsize=(6, 6 * h / w))
ax.imshow(np.where(f.free, phi, np.nan), cmap="viridis")
ax.contour(phi, levels=24, colors="white", linewidths=0.4)
step = max(w, h) // 24
ys, xs = np.mgrid[step // 2:h:step, step // 2:w:step]
ax.quiver(xs, ys, d[ys, xs, 0], -d[ys, xs, 1], color="white", scale=40)
ax.add_patch(plt.Circle((a.x, a.y), max(a.radius, 1.0), color="red", fill=False, lw=2))
ax.set_title(f"{f.stats['pde']} field, {f.stats['iterations']} iterations")
ax.set_axis_off()
fig.savefig(a.out, dpi=100, bbox_inches="tight")
print(f"wrote {a.out}: residual {f.stats['residual']:.1e}, max distance {f.stats['max_distance_px']:.0f} px")
