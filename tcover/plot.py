"""Maps of an instance and its plan (``tcover plot``).

A hillshaded terrain (matplotlib's ``LightSource``) in the instance's metre frame, the exposed
(no-fly) ground tinted red, the outposts, each UAV's flight and viewpoints in its own colour,
and the coverage of the plan: targets seen, coverable but unseen, and uncoverable (the seen set
is the verifier's, every view confirmed by the reference rule).  A legend, a scale bar and a
north arrow (the frame's y axis points north).  ``view="3d"`` adds a perspective view;
:func:`plot_html` gives an interactive 3D view with plotly (the optional ``viz`` extra).
"""

from __future__ import annotations

import io
import math

import numpy as np

from tcover.problem import Problem
from tcover.solution import Solution
from tcover.verify import reference_seen
from tcover.visibility import terrain_targets

EXPOSED = (0.85, 0.1, 0.1, 0.38)
UNSEEN = (1.0, 0.55, 0.0, 0.75)
UNCOVERABLE = (0.35, 0.35, 0.35, 0.55)


def _nice_length(span: float) -> float:
    """A round scale-bar length near a fifth of ``span`` metres (1, 2 or 5 × 10^k)."""
    raw = span / 5
    base = 10 ** math.floor(math.log10(raw))
    return max(m * base for m in (1, 2, 5) if m * base <= raw)


def coverage_grid(problem: Problem, solution: Solution | None) -> np.ndarray:
    """``(ny, nx)`` codes: 0 nodata, 1 seen (or coverable without a plan), 2 coverable but
    unseen, 3 uncoverable."""
    terrain = problem.terrain
    uavs = len(solution.uavs) if solution is not None and solution.uavs else problem.uavs
    coverable = problem.coverage_for(uavs).coverable
    codes = np.where(coverable, 1, 3)
    if solution is not None:
        views = [p.viewpoints for p in solution.uavs if len(p.viewpoints)]
        points = np.unique(np.concatenate(views), axis=0) if views else np.zeros((0, 3))
        seen = reference_seen(problem, points, coverable)
        codes = np.where(coverable & ~seen, 2, codes)
    grid = np.zeros(terrain.shape, dtype=np.int8)
    grid.ravel()[terrain_targets(terrain).flat] = codes
    return grid


def _overlay(mask: np.ndarray, colour) -> np.ndarray:
    rgba = np.zeros(mask.shape + (4,))
    rgba[mask] = colour
    return rgba


def _map_axes(ax, problem: Problem, solution: Solution | None, grid: np.ndarray) -> list:
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.patheffects import Normal, Stroke
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    t = problem.terrain
    extent = (t.x0 - t.dx / 2, t.x1 + t.dx / 2, t.y0 - t.dy / 2, t.y1 + t.dy / 2)
    heights = np.where(t.valid, t.heights, np.nanmin(t.heights))
    relief = float(np.ptp(heights)) or 1.0
    low = float(np.nanmin(heights))
    # the colour map's dark low end is kept off the lowest ground, so flat water stays blue
    shade = LightSource(azdeg=315, altdeg=40).shade(
        heights[::-1], cmap=plt.cm.gist_earth, blend_mode="soft", vmin=low - 0.2 * relief,
        vmax=low + relief,
        vert_exag=max(1.0, 0.1 * max(t.x1 - t.x0, t.y1 - t.y0) / relief),
        dx=t.dx, dy=t.dy)
    ax.imshow(shade, extent=extent, origin="upper", interpolation="nearest")
    exposed = t.valid & ~problem.exposure.flyable
    for mask, colour in ((exposed, EXPOSED), (grid == 2, UNSEEN), (grid == 3, UNCOVERABLE),
                         (~t.valid, (1, 1, 1, 0.9))):
        if mask.any():
            ax.imshow(_overlay(mask, colour), extent=extent, origin="lower",
                      interpolation="nearest")
    handles = [Patch(color=EXPOSED, label="exposed (no-fly)"),
               Patch(color=UNCOVERABLE, label="uncoverable")]
    if solution is not None:
        handles.insert(1, Patch(color=UNSEEN, label="coverable, unseen"))
    eyes = problem.exposure.eyes
    if len(eyes):
        ax.scatter(eyes[:, 0], eyes[:, 1], marker="^", s=90, c="red", edgecolors="black",
                   zorder=5)
        handles.append(Line2D([], [], marker="^", ls="", color="red", mec="black",
                              label="outpost"))
    if solution is not None:
        colours = plt.cm.tab10.colors
        for u, plan in enumerate(solution.uavs):
            if not len(plan.viewpoints):
                continue
            c = colours[u % len(colours)]
            f = plan.flight
            ax.plot(f[:, 0], f[:, 1], "-", color=c, lw=1.8, zorder=6,  # outlined: any ground
                    path_effects=[Stroke(linewidth=3.4, foreground="white"), Normal()])
            ax.scatter(plan.viewpoints[:, 0], plan.viewpoints[:, 1], s=22, color=c,
                       edgecolors="white", linewidths=0.6, zorder=7)
            ax.scatter(f[:1, 0], f[:1, 1], marker="s", s=50, color=c, edgecolors="black",
                       zorder=8)
            n = len(plan.viewpoints)
            handles.append(Line2D([], [], color=c, marker="o", mec="white",
                                  label=f"UAV {u + 1}: {plan.length:,.0f} m, "
                                  f"{n} viewpoint{'s' if n != 1 else ''}"))
        handles.append(Line2D([], [], marker="s", ls="", color="grey", mec="black",
                              label="take-off"))
    width = extent[1] - extent[0]
    bar = _nice_length(width)
    scale = AnchoredSizeBar(ax.transData, bar, f"{bar:g} m", "lower left", pad=0.6,
                            frameon=True, size_vertical=(extent[3] - extent[2]) / 150)
    scale.set_zorder(20)
    ax.add_artist(scale)
    ax.annotate("N", xy=(0.94, 0.97), xytext=(0.94, 0.86), xycoords="axes fraction",
                ha="center", va="center", fontsize=12, fontweight="bold",
                bbox={"boxstyle": "circle,pad=0.2", "fc": "white", "ec": "black"},
                arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 2}, zorder=20)
    ax.set_xlim(extent[:2])
    ax.set_ylim(extent[2:])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    return handles


def _surface_axes(ax, problem: Problem, solution: Solution | None) -> None:
    import matplotlib.pyplot as plt

    t = problem.terrain
    step = max(1, math.ceil(max(t.shape) / 120))  # at most ~120² facets
    ys = t.y0 + np.arange(0, t.ny, step) * t.dy
    xs = t.x0 + np.arange(0, t.nx, step) * t.dx
    z = np.where(t.valid, t.heights, np.nan)[::step, ::step]
    gx, gy = np.meshgrid(xs, ys)
    ax.plot_surface(gx, gy, z, cmap=plt.cm.gist_earth, linewidth=0, antialiased=False,
                    alpha=0.85)
    if solution is not None:
        colours = plt.cm.tab10.colors
        for u, plan in enumerate(solution.uavs):
            if len(plan.flight):
                f = plan.flight
                ax.plot(f[:, 0], f[:, 1], f[:, 2], color=colours[u % 10], lw=1.5)
    eyes = problem.exposure.eyes
    if len(eyes):
        ax.scatter(eyes[:, 0], eyes[:, 1], eyes[:, 2], marker="^", s=60, c="red")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("height (m)")
    span = max(t.x1 - t.x0, t.y1 - t.y0)
    ax.set_box_aspect((t.x1 - t.x0, t.y1 - t.y0, 0.3 * span))  # a flat box, not a cube
    ax.view_init(elev=35, azim=-60)


def plot_map(problem: Problem, solution: Solution | None = None, *, view: str = "2d",
             dpi: int = 130) -> bytes:
    """The map as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = coverage_grid(problem, solution)
    three_d = view == "3d"
    fig = plt.figure(figsize=(17, 7) if three_d else (11, 8))
    ax = fig.add_subplot(1, 2 if three_d else 1, 1)
    handles = _map_axes(ax, problem, solution, grid)
    name = problem.instance.name
    if solution is not None:  # the verified coverage, not the file's claim
        seen, total = int((grid == 1).sum()), int(np.isin(grid, (1, 2)).sum())
        ax.set_title(f"{name} — {solution.solver}: {solution.total_length:,.0f} m, "
                     f"coverage {seen}/{total}")
    else:
        ax.set_title(f"{name}: {int((grid == 1).sum())} coverable targets")
    if three_d:  # below the map, where the perspective view cannot hide it
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncols=3,
                  fontsize=8, framealpha=0.9)
    else:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8,
                  framealpha=0.9, borderaxespad=0)
    if three_d:
        _surface_axes(fig.add_subplot(1, 2, 2, projection="3d"), problem, solution)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def plot_html(problem: Problem, solution: Solution | None = None) -> str:
    """An interactive 3D view (plotly, self-contained HTML): the terrain surface with the
    exposed ground in red, the outposts, and each UAV's flight and viewpoints."""
    try:
        import plotly.graph_objects as go
    except ImportError:
        from tcover.errors import InputError

        raise InputError("-o", "an .html view needs plotly (pip install 'tcover[viz]')") \
            from None
    t = problem.terrain
    step = max(1, math.ceil(max(t.shape) / 250))  # at most ~250² cells in the browser
    xs = t.x0 + np.arange(0, t.nx, step) * t.dx
    ys = t.y0 + np.arange(0, t.ny, step) * t.dy
    z = np.where(t.valid, t.heights, np.nan)[::step, ::step]
    exposed = (t.valid & ~problem.exposure.flyable)[::step, ::step].astype(float)
    fig = go.Figure()
    fig.add_trace(go.Surface(x=xs, y=ys, z=z, surfacecolor=exposed, cmin=0, cmax=1,
                             colorscale=[[0, "rgb(120,160,90)"], [1, "rgb(215,40,40)"]],
                             showscale=False, name="terrain (red: exposed)", opacity=0.95))
    eyes = problem.exposure.eyes
    if len(eyes):
        fig.add_trace(go.Scatter3d(x=eyes[:, 0], y=eyes[:, 1], z=eyes[:, 2], mode="markers",
                                   marker={"symbol": "diamond", "size": 6, "color": "red"},
                                   name="outposts"))
    if solution is not None:
        for u, plan in enumerate(solution.uavs):
            if not len(plan.viewpoints):
                continue
            f, v = plan.flight, plan.viewpoints
            fig.add_trace(go.Scatter3d(x=f[:, 0], y=f[:, 1], z=f[:, 2], mode="lines",
                                       line={"width": 5}, name=f"UAV {u + 1} ({plan.length:,.0f} m)",
                                       legendgroup=f"uav{u}"))
            fig.add_trace(go.Scatter3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], mode="markers",
                                       marker={"size": 3}, name=f"UAV {u + 1} viewpoints",
                                       legendgroup=f"uav{u}"))
    span = max(t.x1 - t.x0, t.y1 - t.y0)
    fig.update_layout(title=problem.instance.name, scene={
        "xaxis_title": "x (m, east)", "yaxis_title": "y (m, north)", "zaxis_title": "height (m)",
        "aspectmode": "manual",
        "aspectratio": {"x": (t.x1 - t.x0) / span, "y": (t.y1 - t.y0) / span, "z": 0.3}})
    # plotly.js inline: the file opens offline, as tcover runs without network
    return fig.to_html(include_plotlyjs=True, full_html=True)
