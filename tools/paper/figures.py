"""The report's figures (matplotlib, the optional `paper` extra). Every function takes the
results dict of its part and an output folder, and returns the file names it wrote."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def available() -> str | None:
    """None if matplotlib can be used, else the reason it cannot."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401
    except Exception as exc:  # noqa: BLE001
        return f"matplotlib is not available ({exc}); install the extra: pip install 'gbe-warp[paper]'"
    return None


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def sqrt_timing(result: dict, out: Path) -> list[str]:
    plt = _plt()
    series = result["timing"]["series"]
    fits = result["timing"]["fits"]
    style = {
        "gbe_warp": ("GBE, gbe-warp (Warp %s)" % result["timing"]["device"], "tab:green", "o", "-"),
        "gbe_numpy": ("GBE, NumPy/Python float64", "tab:olive", ".", ":"),
        "augmentation": ("state augmentation + Bellman", "tab:red", "s", "-"),
        "rollout_naive": ("rollout, naive (re-simulates base policy)", "tab:blue", "^", "-"),
        "rollout_cached": ("rollout, base-policy values cached", "tab:cyan", "v", "--"),
    }
    fig, ax = plt.subplots(figsize=(8.5, 5.5))
    for key, (label, color, marker, line) in style.items():
        s = series[key]
        f = fits[key]
        rate = f"slope {f['slope']:.2f}" if key != "augmentation" else f"×{f['base']:.2f} per step of T"
        ax.loglog(s["T"], s["seconds"], marker=marker, linestyle=line, color=color, label=f"{label} ({rate})")
    ax.set_xlabel("horizon T")
    ax.set_ylabel("wall time to value function + input sequence [s]")
    ax.set_title("Paper §5 sqrt problem: computation time against T")
    ax.grid(True, which="both", alpha=0.3)
    # Below the axes: the timings differ from machine to machine, so no spot inside is reliably free.
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    fig.tight_layout()
    fig.savefig(out / "sqrt_timing.png", dpi=110, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    rows = result["checks"] + [r for r in result["long"] if r["T"] > result["checks"][-1]["T"]]
    T = [r["T"] for r in rows]
    ax.semilogx(T, [r.get("brute_force", r.get("gbe_numpy")) for r in rows], "k-", label="optimum (brute force / GBE float64)")
    ax.semilogx(T, [r["gbe_warp"] for r in rows], "go", label="GBE, gbe-warp (float32)")
    ax.semilogx(T, [r["rollout"] for r in rows], "b^", label="rollout")
    ax.semilogx(T, [r["base_policy"] for r in rows], "r--", label="base policy")
    ax.set_xlabel("horizon T")
    ax.set_ylabel("J")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Paper §5 sqrt problem: optimal and heuristic values")
    fig.tight_layout()
    fig.savefig(out / "sqrt_values.png", dpi=110)
    plt.close(fig)
    return ["sqrt_timing.png", "sqrt_values.png"]


def _trajectory_colors():
    return ["goldenrod", "black", "tab:green", "tab:purple", "tab:orange"]


def dubins(result: dict, out: Path) -> list[str]:
    plt = _plt()
    from matplotlib.patches import Circle, Rectangle

    fig, ax = plt.subplots(figsize=(6, 7))
    for o in result["obstacles"]:
        ax.add_patch(Circle(o["center"][:2], o["radius"], color="tab:red", alpha=0.6, lw=0))
    for b in result["target"]:
        lo, hi = b["lower"], b["upper"]
        ax.add_patch(Rectangle(lo[:2], hi[0] - lo[0], hi[1] - lo[1], color="tab:blue", alpha=0.5, lw=0))
    for tr, color in zip(result["trajectories"], _trajectory_colors()):
        s = np.asarray(tr["states"])
        ax.plot(s[:, 0], s[:, 1], "-o", color=color, ms=2.5, lw=1.5, label=f"start {np.round(tr['start'], 2).tolist()}: {tr['steps']} steps")
        ax.arrow(s[0, 0], s[0, 1], 0.08 * math.cos(s[0, 2]), 0.08 * math.sin(s[0, 2]), color=color, width=0.008)
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_title(f"Dubins car, grid {'×'.join(map(str, result['grid']))}, {result['inputs']} inputs")
    ax.add_patch(Rectangle((0, 0), 0, 0, color="tab:red", alpha=0.6, lw=0, label="obstacles"))
    ax.add_patch(Rectangle((0, 0), 0, 0, color="tab:blue", alpha=0.5, lw=0, label="target"))
    # Below the axes, where it cannot cover obstacles or paths.
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=1)
    fig.tight_layout()
    fig.savefig(out / "dubins.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return ["dubins.png"]


def _sphere(ax, center, radius, color="tab:red", alpha=0.2, res=10):
    u, v = np.mgrid[0 : 2 * np.pi : complex(res * 2), 0 : np.pi : complex(res)]
    ax.plot_surface(center[0] + radius * np.cos(u) * np.sin(v), center[1] + radius * np.sin(u) * np.sin(v),
                    center[2] + radius * np.cos(v), color=color, alpha=alpha, linewidth=0, shade=True, zorder=1)


def _box(ax, lo, hi, color="tab:blue", alpha=0.25):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    lo = list(lo) + [-1.0] * (3 - len(lo))
    hi = list(hi) + [1.0] * (3 - len(hi))
    c = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                  [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
    faces = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    ax.add_collection3d(Poly3DCollection([c[f] for f in faces], facecolor=color, alpha=alpha, edgecolor=color, zorder=1))


_PATH_COLORS = ["black", "tab:green", "tab:purple", "darkorange", "tab:brown", "tab:pink"]


def _ticks_3d(ax, z=(-1.0, 1.0), fontsize=8):
    """Five ticks per axis with short labels, so the labels of neighbouring axes do not overlap."""
    ticks = np.linspace(-1.0, 1.0, 5)
    ax.set_xticks(ticks)
    ax.set_yticks(ticks)
    if z == (-1.0, 1.0):
        ax.set_zticks(ticks)
    ax.tick_params(labelsize=fontsize, pad=0)
    from matplotlib.ticker import FuncFormatter

    def fmt(v, _pos):
        return f"{v:g}".replace("-", "\u2212")

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_formatter(FuncFormatter(fmt))


def _path_label(tr) -> str:
    start = ", ".join(f"{v:g}" for v in np.round(tr["start"], 2))
    return f"start ({start}): {tr['steps']} steps"


def _point_mass_axes(ax, case, t, trajectories_upto=None):
    # Draw in the order given (paths last, on top) instead of mplot3d's depth sort, which puts
    # a path behind every sphere whose centre is nearer the viewer.
    ax.computed_zorder = False
    for o in case["obstacles"]:
        center = np.asarray(o["center"]) + t * np.asarray(o["velocity"])
        _sphere(ax, center, o["radius"])
    for b in case["target"]:
        shift = t * np.asarray(b["velocity"])
        _box(ax, np.asarray(b["lower"]) + shift[: len(b["lower"])], np.asarray(b["upper"]) + shift[: len(b["upper"])])
    handles = []
    for tr, color in zip(case["trajectories"], _PATH_COLORS * 4):
        s = np.asarray(tr["states"])
        if trajectories_upto is not None:
            s = s[: min(len(s), trajectories_upto + 1)]
        (line,) = ax.plot(s[:, 0], s[:, 1], s[:, 2], "-", color=color, lw=2.2, zorder=10, label=_path_label(tr))
        ax.scatter(*s[0], color=color, marker="o", facecolors="white", s=28, linewidths=1.5, zorder=11,
                   depthshade=False)
        ax.scatter(*s[-1], color=color, marker="o", s=28, zorder=11, depthshade=False)
        handles.append(line)
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_zlim(-1, 1)
    _ticks_3d(ax)
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_zlabel("x3")
    return handles


def _point_mass_legend_extras(end: str = "end"):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [Line2D([], [], ls="", marker="o", color="gray", markerfacecolor="white", label="start"),
            Line2D([], [], ls="", marker="o", color="gray", label=end),
            Patch(color="tab:red", alpha=0.35, label="obstacles"), Patch(color="tab:blue", alpha=0.35, label="target")]


def point_mass(result: dict, out: Path) -> list[str]:
    plt = _plt()
    case = result["static"]
    fig = plt.figure(figsize=(7, 7.3))
    # Explicit placement: tight_layout does not account for 3-D axes' labels and clipped the title.
    ax = fig.add_axes((0.02, 0.14, 0.94, 0.8), projection="3d")
    handles = _point_mass_axes(ax, case, 0)
    fig.suptitle(f"3-D point mass, grid {'×'.join(map(str, case['grid']))}: {len(handles)} trajectories", y=0.97)
    fig.legend(handles=handles + _point_mass_legend_extras(), loc="lower center", ncol=2, fontsize=8)
    fig.savefig(out / "point_mass.png", dpi=110)
    plt.close(fig)
    return ["point_mass.png"]


def point_mass_moving(result: dict, out: Path, max_frames: int = 40) -> list[str]:
    """An animated GIF (Pillow) of the moving-obstacle case; a PNG strip if Pillow is missing."""
    plt = _plt()
    case = result["moving"]
    length = max(len(tr["states"]) for tr in case["trajectories"])
    frames = list(range(length))
    if len(frames) > max_frames:
        frames = sorted(set(np.linspace(0, length - 1, max_frames).round().astype(int).tolist()))
    # 7 × 6.6 in at 100 dpi: a 700-pixel-wide GIF.
    fig = plt.figure(figsize=(7, 6.6))
    ax = fig.add_axes((0.0, 0.17, 1.0, 0.78), projection="3d")
    legend = []

    def draw(t):
        ax.cla()
        handles = _point_mass_axes(ax, case, t, trajectories_upto=t)
        ax.set_title(f"moving obstacles, t = {t}")
        if not legend:
            legend.append(fig.legend(handles=handles + _point_mass_legend_extras("end (so far)"), loc="lower center",
                                     ncol=2, fontsize=8))

    try:
        from matplotlib.animation import FuncAnimation, PillowWriter
        import PIL  # noqa: F401

        anim = FuncAnimation(fig, draw, frames=frames)
        anim.save(out / "point_mass_moving.gif", writer=PillowWriter(fps=5), dpi=100)
        names = ["point_mass_moving.gif"]
    except ImportError:
        names = []
    plt.close(fig)
    # A still of three moments for readers of the Markdown report that do not animate GIFs.
    fig = plt.figure(figsize=(14, 5.6))
    for i, t in enumerate([frames[0], frames[len(frames) // 2], frames[-1]]):
        ax = fig.add_axes((i / 3, 0.13, 0.31, 0.82), projection="3d")
        handles = _point_mass_axes(ax, case, t, trajectories_upto=t)
        ax.set_box_aspect(None, zoom=0.88)  # room for the x3 label inside the panel
        ax.patch.set_alpha(0)
        ax.set_title(f"t = {t}")
    fig.legend(handles=handles + _point_mass_legend_extras("end (so far)"), loc="lower center", ncol=4, fontsize=9)
    fig.savefig(out / "point_mass_moving.png", dpi=90)
    plt.close(fig)
    return names + ["point_mass_moving.png"]


def invariant_set(result: dict, out: Path) -> list[str]:
    plt = _plt()
    from matplotlib.patches import Circle

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 6.8))
    ref = np.asarray(result["reference_value"])
    n = ref.shape[0]
    axis = np.linspace(-1, 1, n)
    ax.contourf(axis, axis, (ref < 0).T.astype(float), levels=[0.5, 1.5], colors=["orange"], alpha=0.45)
    colors = {5: "tab:gray", 17: "tab:purple", 65: "tab:blue", 257: "black"}
    for points, field in result["fields"].items():
        points = int(points)
        if points not in colors:
            continue
        v = np.asarray(field)
        a = np.linspace(-1, 1, points)
        finite = np.where(np.isfinite(v), v, 10.0)
        if np.any(finite < 0):
            ax.contour(a, a, finite.T, levels=[0.0], colors=[colors[points]], linewidths=1.2)
        ax.plot([], [], color=colors[points], label=f"V(·,0) = 0, gbe-warp {points}×{points}")
    g5 = next(r for r in result["grids"] if r["points"] == 5)
    a5 = np.linspace(-1, 1, 5)
    X, Y = np.meshgrid(a5, a5, indexing="ij")
    inside5 = np.asarray(g5["engine_signs"]) == "in"
    ax.scatter(X[~inside5], Y[~inside5], marker="x", color="tab:gray", label="5×5 nodes (none inside)" if not inside5.any() else "5×5 nodes outside")
    if inside5.any():
        ax.scatter(X[inside5], Y[inside5], marker="o", color="tab:red", label="5×5 nodes inside")
    for t in range(5):
        c = (-0.25 + 0.25 * t, 0.25 + 0.25 * t)
        ax.add_patch(Circle(c, math.sqrt(1.5), fill=False, ls="--", color=plt.cm.viridis(t / 4), lw=1))
        ax.plot([], [], ls="--", color=plt.cm.viridis(t / 4), label=f"∂A_{t}")
    for tr in result["trajectories"]:
        s = np.asarray(tr["exact_states"])
        ax.plot(s[:, 0], s[:, 1], "-o", color="tab:red", ms=3)
    ax.plot([], [], "-o", color="tab:red", ms=3, label="sample trajectories")
    ax.fill([], [], color="orange", alpha=0.45, label=f"brute force, {n}×{n} starts")
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_title("FTHMIS {V(·,0) < 0}, T = 4")
    # Below the panel: inside, it covered the 5×5 nodes and the ∂A_t circles.
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3)

    pts = [r["points"] for r in result["grids"]]
    ax2.semilogx(pts, [r["area"] for r in result["grids"]], "o-", base=2, label="gbe-warp (node fraction × 4)")
    ax2.axhline(result["reference_area"], color="orange", ls="--",
                label=f"brute force, exact dynamics ({n}×{n} starts)")
    ax2.set_xlabel("grid points per axis")
    ax2.set_ylabel("area of the FTHMIS")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=8)
    ax2.set_title("area against grid resolution")
    fig.tight_layout()
    fig.savefig(out / "invariant_set.png", dpi=110, bbox_inches="tight")
    plt.close(fig)

    fig = plt.figure(figsize=(6.5, 6))
    ax = fig.add_subplot(projection="3d")
    inside = ref < 0
    Xr, Yr = np.meshgrid(axis, axis, indexing="ij")
    ax.scatter(Xr[inside], Yr[inside], np.zeros(inside.sum()), color="orange", s=2, alpha=0.5)
    theta = np.linspace(0, 2 * np.pi, 200)
    for t in range(5):
        c = (-0.25 + 0.25 * t, 0.25 + 0.25 * t)
        x = c[0] + math.sqrt(1.5) * np.cos(theta)
        y = c[1] + math.sqrt(1.5) * np.sin(theta)
        keep = (np.abs(x) <= 1) & (np.abs(y) <= 1)
        ax.plot(np.where(keep, x, np.nan), np.where(keep, y, np.nan), t, color="black", lw=1)
    for tr in result["trajectories"]:
        s = np.asarray(tr["exact_states"])
        ax.plot(s[:, 0], s[:, 1], np.arange(len(s)), "-o", color="tab:blue", ms=3)
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_zlim(0, 4)
    _ticks_3d(ax, z=(0, 4))
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_zlabel("t")
    ax.set_title("FTHMIS (orange, t = 0), ∂A_t (black), trajectories (blue)")
    fig.tight_layout()
    fig.savefig(out / "invariant_set_3d.png", dpi=110)
    plt.close(fig)
    return ["invariant_set.png", "invariant_set_3d.png"]


def lemma(result: dict, out: Path) -> list[str]:
    plt = _plt()
    rows = result["table"]
    labels = ["(" + ",".join(f"{u:+g}" if u else "0" for u in r["inputs"]) + ")" for r in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.axhline(0, color="black", lw=0.5, zorder=0.5)
    for dx, key, color, label in ((-0.2, "cost", "tab:blue", "true J = Σ c_s(u_s) + max_s x_s"),
                                  (0.2, "forced", "tab:orange", "forced GBE composition c_t(u) + max(x, z)")):
        values = [r[key] for r in rows]
        # The edge keeps a bar of height 0 visible as a thick line at 0; the label gives every value.
        bars = ax.bar(x + dx, values, 0.4, color=color, edgecolor=color, linewidth=2, label=label)
        ax.bar_label(bars, labels=[f"{v:g}".replace("-", "\u2212") for v in values], fontsize=7, padding=2)
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo - 0.15, hi + 0.25)
    ax.set_xticks(x, labels, rotation=30, fontsize=8)
    ax.set_ylabel("cost / h")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("Lemma 4.1: the 8 feasible input sequences (units of h)")
    fig.tight_layout()
    fig.savefig(out / "lemma.png", dpi=110)
    plt.close(fig)
    return ["lemma.png"]
