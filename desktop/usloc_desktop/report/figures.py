"""PNG figures in the paper's manner (matplotlib, Agg unless a display is asked for)."""
import math

import numpy as np


def pyplot(interactive=False):
    import matplotlib

    if not interactive:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def coverage_circles(camp, site_beacons, path):
    """Fig. 7: each beacon's -10 dB circle on the measuring plane and the grid points."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 5.5))
    z = camp["points"][0]["z_mm"]
    r = z * math.tan(math.radians(35.0))
    for (bid, x, y), c in zip(site_beacons, ("C0", "C1", "C2", "C3", "C4")):
        ax.add_patch(plt.Circle((x, y), r, fill=False, color=c))
        ax.plot(x, y, "^", color=c)
        ax.annotate("T%d" % bid, (x, y), textcoords="offset points", xytext=(5, 5))
    for p in camp["points"]:
        ax.plot(p["x_mm"], p["y_mm"], "o", color="green" if p["valid"] else "grey")
        ax.annotate(p["name"], (p["x_mm"], p["y_mm"]), textcoords="offset points",
                    xytext=(4, -10), fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title("Beam circles at %.0f mm (green: all beacons)" % z)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _grid(camp, value):
    pts = camp["points"]
    xs = sorted(set(p["x_mm"] for p in pts))
    ys = sorted(set(p["y_mm"] for p in pts))
    g = np.full((len(ys), len(xs)), np.nan)
    for p in pts:
        v = value(p)
        if v is not None:
            g[ys.index(p["y_mm"]), xs.index(p["x_mm"])] = v
    return xs, ys, g


def std_maps(camp, pipeline, what, labels, path, title):
    """Figs. 10-16: a bar-height map of a std over the grid (one panel per label), log colour."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(labels), figsize=(4.2 * len(labels), 3.8))
    axes = np.atleast_1d(axes)
    for k, (ax, lab) in enumerate(zip(axes, labels)):
        xs, ys, g = _grid(camp, lambda p: (p[pipeline][what] or [None] * len(labels))[k])
        # a cell of 600 x 500 mm around each point (the paper's grid spacing); colour 1-100 mm
        im = ax.imshow(np.log10(np.clip(g, 0.1, None)), origin="lower", cmap="viridis",
                       extent=(xs[0] - 300, xs[-1] + 300, ys[0] - 250, ys[-1] + 250),
                       vmin=0, vmax=2)
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                if not np.isnan(g[i, j]):
                    ax.text(x, y, "%.1f" % g[i, j], ha="center", va="center", fontsize=7,
                            color="w")
        ax.set_title(lab)
        ax.set_xlabel("x [mm]")
    axes[0].set_ylabel("y [mm]")
    cb = fig.colorbar(im, ax=list(axes), shrink=0.8)
    cb.set_label("log10 std [mm]")
    fig.suptitle(title)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def cloud(camp, path):
    """Fig. 17: the fixes at C1, both pipelines, with their means and the truth."""
    plt = pyplot()
    c1 = [p for p in camp["points"] if p["name"] == "C1"]
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for name, col in (("paper", "C1"), ("usloc", "C0")):
        pts = np.array(camp["cloud_C1"].get(name) or np.zeros((0, 2)))
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], ".", color=col, alpha=0.5,
                    label="%s (%d fixes)" % (name, len(pts)))
            ax.plot(*pts.mean(axis=0), "s", color=col, mec="k")
    if c1:
        ax.plot(c1[0]["x_mm"], c1[0]["y_mm"], "k+", ms=15, label="truth")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.legend(fontsize=8)
    ax.set_title("C1: cloud of fixes (top view)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def room_plan(plan, width_mm, length_mm, path):
    """Fig. 1: the room, the beacons on their triangular lattice and their reach."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 7 * length_mm / max(width_mm, 1)))
    ax.add_patch(plt.Rectangle((0, 0), width_mm, length_mm, fill=False, lw=2))
    for x, y in plan["beacons"]:
        ax.add_patch(plt.Circle((x, y), plan["reach_mm"], fill=True, alpha=0.05, color="C0"))
        ax.plot(x, y, "^", color="C3")
    ax.set_xlim(-plan["side_mm"], width_mm + plan["side_mm"])
    ax.set_ylim(-plan["side_mm"], length_mm + plan["side_mm"])
    ax.set_aspect("equal")
    ax.set_title("%d beacons, side %.0f mm, %.0f %% covered by 3+" % (
        plan["count"], plan["side_mm"], 100 * plan["covered3_frac"]))
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
