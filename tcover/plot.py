"""Maps of an instance and its plan (``tcover plot``).

A hillshaded terrain (matplotlib's ``LightSource``) in the instance's metre frame, the exposed
(no-fly) ground tinted red, the outposts, each UAV's flight and viewpoints in its own colour,
and the coverage of the plan: targets seen, coverable but unseen, and uncoverable (the seen set
is the verifier's, every view confirmed by the reference rule).  A fleet plan (DESIGN.md §9)
draws each sortie in its UAV's colour, one line style and shade per sortie (solid, dashed,
dotted, dash-dot, darker from the second round of styles), with a legend entry per sortie
(length, flight time), the launch sites (a star) and where the sorties land (a ring in the
UAV's colour, concentric where several UAVs land at one point; with ``return`` around the
launch site).  A legend, a scale bar and a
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
LAUNCH = "gold"
#: Line styles of a UAV's sorties, in turn (then again, in a darker shade).
SORTIE_STYLES = ("-", (0, (5, 2)), (0, (1.2, 1.4)), (0, (6, 2, 1.2, 2)))


def _clock(seconds: float) -> str:
    whole = int(round(seconds))
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def sortie_style(colour, k: int) -> tuple[tuple, object]:
    """Colour and line style of sortie ``k`` (from 0) of a UAV drawn in ``colour``."""
    darker = 0.55 ** (k // len(SORTIE_STYLES))
    return tuple(c * darker for c in colour[:3]), SORTIE_STYLES[k % len(SORTIE_STYLES)]


def _flights(plan):
    """``(flight, viewpoints, length, flight time or None, sortie index or None)`` of each
    sortie of a fleet plan, or the plan's one flight."""
    if plan.sorties is None:
        return [(plan.flight, plan.viewpoints, plan.length, None, None)]
    return [(s.flight, s.viewpoints, s.length, s.flight_time_s, k)
            for k, s in enumerate(plan.sorties)]


def _launch_points(problem: Problem) -> np.ndarray:
    """``(k, 3)`` the distinct launch sites' graph nodes of a fleet instance (none without)."""
    fleet = problem.instance.fleet
    if fleet is None or fleet.launch is None or problem.start_nodes is None:
        return np.zeros((0, 3))
    return problem.graph.xyz[np.unique(problem.start_nodes)]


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
        landings = []
        fleet_plan = any(plan.sorties is not None for plan in solution.uavs)
        launched = len(_launch_points(problem)) > 0
        for u, plan in enumerate(solution.uavs):
            if not len(plan.viewpoints) and not (plan.sorties and len(plan.flight)):
                continue
            c = colours[u % len(colours)]
            n = len(plan.viewpoints)
            label = (f"UAV {u + 1}: {plan.length:,.0f} m, {n} viewpoint{'s' if n != 1 else ''}")
            if plan.sorties is not None:
                count = len(plan.sorties)
                label += f", {count} sortie{'s' if count != 1 else ''}"
                if plan.flight_time_s is not None:
                    label += f", {_clock(plan.flight_time_s)}"
            handles.append(Line2D([], [], color=c, marker="o", mec="white", label=label))
            for flight, views, length, seconds, k in _flights(plan):
                if not len(flight):
                    continue
                if k is None:
                    ax.plot(flight[:, 0], flight[:, 1], "-", color=c, lw=1.8,
                            zorder=6,  # outlined: any ground
                            path_effects=[Stroke(linewidth=3.4, foreground="white"), Normal()])
                else:  # a solid white outline under each line style
                    shade, style = sortie_style(c, k)
                    ax.plot(flight[:, 0], flight[:, 1], "-", color="white", lw=3.4, zorder=6)
                    ax.plot(flight[:, 0], flight[:, 1], color=shade, ls=style, lw=1.8,
                            zorder=6.5)
                    landings.append((tuple(np.round(flight[-1, :2], 3)), c))
                    if len(plan.sorties) > 1:
                        handles.append(Line2D([], [], color=shade, ls=style, lw=1.8,
                                              label=f"   sortie {k + 1}: {length:,.0f} m"
                                              + ("" if seconds is None else
                                                 f", {_clock(seconds)}")))
                if len(views):
                    ax.scatter(views[:, 0], views[:, 1], s=22,
                               color=c if k is None else sortie_style(c, k)[0],
                               edgecolors="white", linewidths=0.6, zorder=7)
            if not (launched and plan.sorties is not None):  # a launch site's star says it
                ax.scatter(plan.flight[:1, 0], plan.flight[:1, 1], marker="s", s=50, color=c,
                           edgecolors="black", zorder=8)
        if not (launched and fleet_plan):
            handles.append(Line2D([], [], marker="s", ls="", color="grey", mec="black",
                                  label="take-off"))
        rings: dict = {}  # one ring per UAV landing there, concentric, in the UAV's colour
        for point, shade in landings:
            if shade in rings.setdefault(point, []):
                continue
            rings[point].append(shade)
            size = 380 + 300 * (len(rings[point]) - 1)
            ax.scatter([point[0]], [point[1]], marker="o", s=size, facecolors="none",
                       edgecolors="white", linewidths=3.6, zorder=11)
            ax.scatter([point[0]], [point[1]], marker="o", s=size, facecolors="none",
                       edgecolors=[shade], linewidths=1.8, zorder=11.5)
        if fleet_plan:
            handles.append(Line2D([], [], marker="o", ls="", mfc="none", mec="black",
                                  markersize=11, mew=1.8, label="landing"))
    sites = _launch_points(problem)
    if len(sites):
        ax.scatter(sites[:, 0], sites[:, 1], marker="*", s=260, color=LAUNCH,
                   edgecolors="black", linewidths=1.0, zorder=10)
        handles.append(Line2D([], [], marker="*", ls="", color=LAUNCH, mec="black",
                              markersize=13, label="launch site"))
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
            for f, _, _, _, k in _flights(plan):
                if len(f):
                    shade, style = (colours[u % 10], "-") if k is None else \
                        sortie_style(colours[u % 10], k)
                    ax.plot(f[:, 0], f[:, 1], f[:, 2], color=shade, ls=style, lw=1.5, zorder=3)
    eyes = problem.exposure.eyes
    if len(eyes):
        ax.scatter(eyes[:, 0], eyes[:, 1], eyes[:, 2], marker="^", s=60, c="red", zorder=4)
    sites = _launch_points(problem)
    if len(sites):
        ax.scatter(sites[:, 0], sites[:, 1], sites[:, 2], marker="*", s=160, color=LAUNCH,
                   edgecolors="black", zorder=5)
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
                     f"coverage {seen}/{total}" + ("" if solution.makespan_s is None else
                                                   f", makespan {_clock(solution.makespan_s)}"))
    else:
        ax.set_title(f"{name}: {int((grid == 1).sum())} coverable targets")
    if three_d:  # below the map, where the perspective view cannot hide it
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncols=3,
                  fontsize=8, framealpha=0.9)
    else:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8,
                  framealpha=0.9, borderaxespad=0)
    if three_d:
        _surface_axes(fig.add_subplot(1, 2, 2, projection="3d", computed_zorder=False), problem,
                      solution)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def _plotly_colour(u: int) -> str:
    import matplotlib.pyplot as plt

    r, g, b = (int(round(255 * c)) for c in plt.cm.tab10.colors[u % 10])
    return f"rgb({r},{g},{b})"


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
    sites = _launch_points(problem)
    if len(sites):
        fig.add_trace(go.Scatter3d(x=sites[:, 0], y=sites[:, 1], z=sites[:, 2], mode="markers",
                                   marker={"symbol": "square", "size": 7, "color": LAUNCH,
                                           "line": {"color": "black", "width": 1}},
                                   name="launch sites"))
    if solution is not None:
        dashes = ("solid", "dash", "dot", "dashdot")
        for u, plan in enumerate(solution.uavs):
            if not len(plan.viewpoints):
                continue
            if plan.sorties is not None:
                colour = _plotly_colour(u)
                for k, sortie in enumerate(plan.sorties):
                    f = sortie.flight
                    fig.add_trace(go.Scatter3d(
                        x=f[:, 0], y=f[:, 1], z=f[:, 2], mode="lines",
                        line={"width": 5, "color": colour, "dash": dashes[k % len(dashes)]},
                        name=f"UAV {u + 1} sortie {k + 1} ({sortie.length:,.0f} m, "
                        f"{_clock(sortie.flight_time_s)})", legendgroup=f"uav{u}"))
                v = plan.viewpoints
                fig.add_trace(go.Scatter3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], mode="markers",
                                           marker={"size": 3, "color": colour},
                                           name=f"UAV {u + 1} viewpoints",
                                           legendgroup=f"uav{u}"))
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
