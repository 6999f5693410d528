"""Per-episode figures: the marked camera image, CVaR and count layers with the planned path and
the driven trajectory, and the true terrain map; and the success-by-time-budget curve of a benchmark
(matplotlib, Agg backend; no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from zestnav.navigation.episode import EpisodeRecord, EpisodeResult

__all__ = ["episode_figure", "episode_animation", "budget_figure"]

_OUTCOME_COLOUR = {"success": "#1a9850", "collision": "#d73027", "hazard": "#f46d43", "timeout": "#fdae61"}


def _class_rgb(world: Any) -> np.ndarray:
    lut = np.zeros((256, 3))
    for cid, t in world.terrains.items():
        lut[int(cid)] = np.asarray(t.color, dtype=np.float64)[:3] / 255.0
    return lut[np.asarray(world.class_map)]


def _overlay(ax: Any, rec: EpisodeRecord, world: Any) -> None:
    traj = rec.trajectory
    for i, (_, p) in enumerate(rec.paths[:-1]):
        ax.plot(p[:, 0], p[:, 1], "-", color="white", lw=0.6, alpha=0.35, zorder=2)
    if rec.paths:
        p = rec.paths[-1][1]
        ax.plot(p[:, 0], p[:, 1], "-", color="#00e5ff", lw=1.8, label="last planned path", zorder=3)
    if len(traj):
        ax.plot(traj[:, 0], traj[:, 1], "-", color="#ff00aa", lw=1.8, label="driven", zorder=4)
        ax.plot(traj[0, 0], traj[0, 1], "o", color="white", mec="black", ms=6, zorder=5, label="start")
        ax.plot(traj[-1, 0], traj[-1, 1], "s", color="#ff00aa", mec="black", ms=5, zorder=5)
    g = world.goal
    ax.add_patch(_circle(g[0], g[1], g[2]))
    ax.plot(g[0], g[1], "*", color="gold", mec="black", ms=12, zorder=6, label="goal")


def _save(fig: Any, path: str | Path, dpi: int) -> Path:
    """Lay out ``fig``, write it as PNG to ``path`` (creating its parent directories), close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def _circle(x: float, y: float, r: float) -> Any:
    from matplotlib.patches import Circle

    return Circle((x, y), r, fill=False, ec="gold", lw=1.5, zorder=6)


def episode_figure(result: EpisodeResult, rec: EpisodeRecord, path: str | Path, *, dpi: int = 110) -> Path:
    """Write the episode's figure as PNG and return its path.

    Panels: (1) the last image sent to the oracle with its numbered regions (or the candidate
    paths for the CoNVOI-style baseline; the raw camera image when nothing was queried);
    (2) the CVaR layer of the last grid and (3) its count layer, each with the planned paths
    (faint: earlier ones; cyan: the last) and the driven trajectory; (4) the true terrain map
    with the trajectory.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    world = rec.world
    fig, axes = plt.subplots(1, 4, figsize=(19, 5.0), gridspec_kw={"width_ratios": [1.25, 1, 1, 1]})
    ax = axes[0]
    img = rec.marked_image if rec.marked_image is not None else rec.camera_rgb
    if img is not None:
        ax.imshow(img)
        ttl = "oracle image with marks" if rec.marked_image is not None else "camera (no oracle query)"
        if result.method == "convoi" and rec.marked_image is not None:
            ttl = "camera with candidate paths"
        ax.set_title(ttl)
    ax.axis("off")
    x0, x1, y0, y1 = world.extent_xy
    grid = rec.grid
    for ax, layer, cmap, vmin, vmax, label in (
        (axes[1], "cvar", "RdYlGn", 0.0, 1.0, "CVaR (traversability, lower tail)"),
        (axes[2], "count", "viridis", 0.0, None, "count (oracle observations)"),
    ):
        if grid is not None and layer in grid:
            data = np.asarray(grid[layer], dtype=np.float64)
            if layer == "count":
                data = np.minimum(data, 30.0)
            top = vmax if vmax is not None else max(1.0, float(np.nanmax(data)) if np.isfinite(data).any() else 1.0)
            norm = matplotlib.colors.Normalize(vmin=vmin, vmax=top)
            cm = plt.get_cmap(cmap)
            rgba = cm(norm(np.nan_to_num(data, nan=vmin)))
            if layer == "cvar" and "count" in grid:
                # never observed: light grey (its CVaR is the prior's), not a colour of the scale
                rgba[np.asarray(grid["count"]) <= 0] = (0.82, 0.82, 0.82, 1.0)
            if "occupancy" in grid:
                rgba[np.asarray(grid["occupancy"]) >= 0.5] = (0.12, 0.12, 0.12, 1.0)
            ax.imshow(rgba, origin="lower", extent=grid.extent_xy, interpolation="nearest")
            fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cm), ax=ax, fraction=0.046, pad=0.02)
            ax.set_title(label + ("\n(black: geometric obstacle" + (", grey: unobserved)" if layer == "cvar" else ")")),
                         fontsize=10)
        _overlay(ax, rec, world)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
    axes[1].set_ylabel("y [m]")
    ax = axes[3]
    ax.imshow(_class_rgb(world), origin="lower", extent=world.extent_xy, interpolation="nearest")
    _overlay(ax, rec, world)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_title("true terrain")
    ax.set_xlabel("x [m]")
    present = [int(c) for c in np.unique(world.class_map)]
    handles = [Patch(color=np.asarray(world.terrains[c].color)[:3] / 255.0, label=world.terrains[c].name)
               for c in present if c in world.terrains]
    leg1 = ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False,
                     title="terrain")
    ax.add_artist(leg1)
    h2, l2 = axes[1].get_legend_handles_labels()
    ax.legend(h2, l2, loc="lower left", bbox_to_anchor=(1.01, 0.0), fontsize=8, frameon=False)
    colour = _OUTCOME_COLOUR.get(result.outcome, "black")
    fig.suptitle(f"{result.scenario} / {result.method} / seed {result.seed} ep {result.episode}:  "
                 f"{result.outcome.upper()}   t = {result.time_s:.1f} s, driven {result.path_length_m:.1f} m, "
                 f"{result.n_queries} oracle queries" + (f"  ({result.message})" if result.message else ""),
                 color=colour, fontsize=12, fontweight="bold")
    return _save(fig, path, dpi)


def episode_animation(result: EpisodeResult, rec: EpisodeRecord, path: str | Path, *, fps: int = 5) -> Path:
    """Write a GIF of the recorded frames (CVaR layer, path and trajectory over time).

    Needs ``run_episode(..., record=True, frame_period_s=...)``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    world = rec.world
    x0, x1, y0, y1 = world.extent_xy
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.imshow(_class_rgb(world), origin="lower", extent=world.extent_xy, interpolation="nearest", alpha=0.35)
    im = ax.imshow(np.zeros((2, 2)), origin="lower", extent=(x0, x1, y0, y1), cmap="RdYlGn", vmin=0, vmax=1,
                   alpha=0.8)
    (ln_path,) = ax.plot([], [], "-", color="#00e5ff", lw=1.8)
    (ln_traj,) = ax.plot([], [], "-", color="#ff00aa", lw=1.8)
    g = world.goal
    ax.plot(g[0], g[1], "*", color="gold", mec="black", ms=12)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    title = ax.set_title("")

    def draw(i: int) -> list[Any]:
        fr = rec.frames[i]
        grid = fr["grid"]
        if grid is not None and "cvar" in grid:
            data = np.asarray(grid["cvar"])
            if "occupancy" in grid:
                data = np.where(np.asarray(grid["occupancy"]) >= 0.5, 0.0, data)
            im.set_data(data)
            im.set_extent(grid.extent_xy)
        p = fr["path"]
        ln_path.set_data(([], []) if p is None else (p[:, 0], p[:, 1]))
        tr = fr["trajectory"]
        ln_traj.set_data(tr[:, 0], tr[:, 1])
        title.set_text(f"{result.scenario}/{result.method}  t = {fr['t']:.1f} s")
        return [im, ln_path, ln_traj, title]

    anim = FuncAnimation(fig, draw, frames=len(rec.frames), blit=False)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    anim.save(out, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return out


def budget_figure(summary: dict[str, Any], path: str | Path, *, dpi: int = 110) -> Path:
    """Write the success rate against the time budget (one step curve per scenario and method) as PNG.

    Parameters
    ----------
    summary : dict
        :func:`~zestnav.navigation.compare.success_by_budget`'s result; the curves run from 0 to its
        ``timeout_s``, with its ``budgets_s`` marked.
    path : str or Path
        PNG to write (parent directories are created).

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    t_max = float(summary["timeout_s"])
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    for r in summary["rows"]:
        n = r["episodes"]
        ts = np.asarray(r["success_times_s"], dtype=np.float64)
        xs = np.concatenate([[0.0], ts, [t_max]])
        ys = np.concatenate([[0.0], np.arange(1, ts.size + 1), [ts.size]]) / n
        line, = ax.step(xs, 100 * ys, where="post", lw=1.6, label=f"{r['scenario']} / {r['method']} (n={n})")
        ax.plot(summary["budgets_s"], [100 * s / n for s in r["successes"]], "o", ms=4, color=line.get_color())
    ax.set_xlim(0, t_max)
    ax.set_ylim(0, 102)
    ax.set_xlabel("time budget [s]")
    ax.set_ylabel("episodes at the goal within the budget [%]")
    ax.set_title(f"Success by time budget (runs with a {t_max:g} s episode limit)", fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, path, dpi)
