"""Maps of an instance and its plan (``tcover plot``).

*The map* (2D).  A grey hillshade (matplotlib's ``LightSource``: grey so that no terrain colour
reads as an overlay), and over it:

- **coverage**: ground the plan sees tinted teal (the verifier's seen set, every view confirmed
  by the reference rule), coverable ground it does not see amber (what is missing), ground no
  hidden viewpoint can see darkened; without a plan, the coverable ground teal.  With
  ``coverage_by_uav`` the seen ground is tinted in the colour of the UAV that sees it (white
  where several do): who sees what.
- **no-fly**: the exposed ground (:func:`tcover.planner.nofly.nofly_mask`) hatched in red inside a red
  outline -- the boundary ``tcover export`` writes as the geofence for this plan, drawn
  unsimplified.
- **outposts** (red triangles), **each UAV's flight and viewpoints** in its own colour
  (:data:`UAV_COLOURS`: blues, purples, magentas, browns -- none of the overlay colours), a
  white outline under every line so it reads on any ground; the **take-off** (a square in the
  UAV's colour), a fleet's **launch sites** (gold stars) and where sorties **land** (a ring in
  the UAV's colour, concentric where several UAVs land at one point).  A fleet plan draws each
  sortie in its UAV's colour, one line style and shade per sortie (solid, dashed, dotted,
  dash-dot, darker from the second round of styles), with a legend entry per sortie (length,
  flight time).

The legend, the scale bar and the north arrow sit outside the data area, in the right margin,
so no marker or path is ever under them.  The axes (the 3D views' ground axes too) are
longitude and latitude for a geographic DEM (exact at the nodes: the frame is linear in both),
the CRS's own coordinates for a projected one, metres for a local frame.  The title states the
plan's length (and makespan),
then what it sees of what is coverable and what is coverable of the targets.

``view="3d"`` adds a perspective view: the terrain surface (grey, exposed ground red) with the
paths drawn above it (they are flown above the terrain; matplotlib's 3D axes do not sort depth
across artists, so the paths are drawn after the surface).  :func:`plot_html` gives an
interactive 3D view with plotly (the optional ``viz`` extra).
"""

from __future__ import annotations

import io
import math

import matplotlib as mpl
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import LightSource
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.patheffects import Normal, Stroke
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from tcover.errors import InputError
from tcover.formats.solution import Solution
from tcover.model.problem import Problem
from tcover.model.visibility import terrain_targets
from tcover.planner.nofly import LEVEL, _field, nofly_mask
from tcover.verify import reference_seen
from tcover.verify_photos import plan_views

#: Overlay colours (RGBA): read apart from one another, from the grey terrain and the UAVs'.
SEEN = (0.0, 0.62, 0.58, 0.42)  # teal
UNSEEN = (1.0, 0.70, 0.0, 0.6)  # amber
SEVERAL = (1.0, 1.0, 1.0, 0.6)  # seen by several UAVs (per-UAV coverage)
UNCOVERABLE = (0.12, 0.12, 0.12, 0.38)  # dark grey: no hidden viewpoint sees it
NOFLY = (0.80, 0.05, 0.05)  # red: hatching and outline
NODATA = (1.0, 1.0, 1.0, 0.9)
LAUNCH = "gold"
#: UAV colours, in turn (then again, darker): none is teal, amber, red or grey.
UAV_COLOURS = ((0.12, 0.31, 0.85), (0.56, 0.17, 0.74), (0.85, 0.18, 0.56), (0.45, 0.27, 0.13),
               (0.05, 0.12, 0.40), (0.40, 0.55, 1.00), (0.30, 0.00, 0.30), (0.15, 0.15, 0.15))
#: Line styles of a UAV's sorties, in turn (then again, in a darker shade).
SORTIE_STYLES = ("-", (0, (5, 2)), (0, (1.2, 1.4)), (0, (6, 2, 1.2, 2)))


def uav_colour(u: int) -> tuple[float, float, float]:
    """The colour of UAV ``u`` (from 0)."""
    base = UAV_COLOURS[u % len(UAV_COLOURS)]
    darker = 0.6 ** (u // len(UAV_COLOURS))
    return tuple(c * darker for c in base)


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
    if problem.rules.launch is None or problem.start_nodes is None:
        return np.zeros((0, 3))
    return problem.graph.xyz[np.unique(problem.start_nodes)]


def _nice_length(span: float) -> float:
    """A round scale-bar length near a fifth of ``span`` metres (1, 2 or 5 × 10^k)."""
    raw = span / 5
    base = 10 ** math.floor(math.log10(raw))
    return max(m * base for m in (1, 2, 5) if m * base <= raw)


def _plan_uavs(problem: Problem, solution: Solution | None) -> int:
    return len(solution.uavs) if solution is not None and solution.uavs else problem.uavs


def coverage_grid(problem: Problem, solution: Solution | None) -> np.ndarray:
    """``(ny, nx)`` codes: 0 nodata, 1 seen (or coverable without a plan), 2 coverable but
    unseen, 3 uncoverable."""
    terrain = problem.terrain
    coverable = problem.coverage_for(_plan_uavs(problem, solution)).coverable
    codes = np.where(coverable, 1, 3)
    if solution is not None:
        points, photos = plan_views(solution.uavs)
        seen = reference_seen(problem, points, coverable, photos)
        codes = np.where(coverable & ~seen, 2, codes)
    grid = np.zeros(terrain.shape, dtype=np.int8)
    grid.ravel()[terrain_targets(terrain).flat] = codes
    return grid


def uav_coverage_grid(problem: Problem, solution: Solution) -> np.ndarray:
    """``(ny, nx)`` who sees each coverable target: the UAV's index (from 0), ``-2`` where
    several UAVs do, ``-1`` where none does (or not a coverable target)."""
    terrain = problem.terrain
    coverable = problem.coverage_for(_plan_uavs(problem, solution)).coverable
    who = np.full(coverable.shape, -1, dtype=np.int64)
    for u, plan in enumerate(solution.uavs):
        if not len(plan.viewpoints):
            continue
        points, photos = plan_views([plan])
        seen = reference_seen(problem, points, coverable, photos)
        who = np.where(seen & (who == -1), u, np.where(seen & (who >= 0) & (who != u), -2, who))
    grid = np.full(terrain.shape, -1, dtype=np.int64)
    grid.ravel()[terrain_targets(terrain).flat] = who
    return grid


def _overlay(mask: np.ndarray, colour) -> np.ndarray:
    rgba = np.zeros(mask.shape + (4,))
    rgba[mask] = colour
    return rgba


def _hillshade(t, heights: np.ndarray) -> np.ndarray:
    """``(ny, nx, 3)`` grey hillshade, row 0 north (for ``imshow(origin="upper")``)."""
    relief = float(np.ptp(heights)) or 1.0
    light = LightSource(azdeg=315, altdeg=40)
    shade = light.hillshade(heights[::-1], vert_exag=max(
        1.0, 0.1 * max(t.x1 - t.x0, t.y1 - t.y0) / relief), dx=t.dx, dy=t.dy)
    # light greys, a little darker with height, so valleys and ridges read without colour
    height = (heights[::-1] - np.nanmin(heights)) / relief
    grey = 0.50 + 0.42 * shade - 0.10 * height
    return np.repeat(np.clip(grey, 0, 1)[..., None], 3, axis=2)


def _degrees(value: float, positive: str, negative: str, decimals: int) -> str:
    return f"{abs(value):.{decimals}f}°{positive if value >= 0 else negative}"


def axis_ticks(problem: Problem, axis: str, lo: float, hi: float):
    """``(positions in frame metres, labels, title)`` of the ``"x"`` or ``"y"`` axis between
    ``lo`` and ``hi`` metres, in the DEM's coordinates (module docstring; no positions for a
    local frame)."""
    ref = problem.terrain.georef
    if ref is None:
        return None, None, "x (m, east)" if axis == "x" else "y (m, north)"
    if ref.kind == "geographic":
        origin, frame0, cell_m, cell_deg, pos, neg = (
            (ref.lon0, ref.x0, ref.dx, ref.dlon, "E", "W") if axis == "x" else
            (ref.lat0, ref.y0, ref.dy, ref.dlat, "N", "S"))
        dlo, dhi = sorted((origin + (lo - frame0) / cell_m * cell_deg,
                           origin + (hi - frame0) / cell_m * cell_deg))
        ticks = [d for d in MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]).tick_values(dlo, dhi)
                 if dlo <= d <= dhi]
        step = ticks[1] - ticks[0] if len(ticks) > 1 else 1.0
        decimals = next((d for d in range(7)
                         if abs(step * 10 ** d - round(step * 10 ** d)) < 1e-6), 6)
        return ([frame0 + (d - origin) / cell_deg * cell_m for d in ticks],
                [_degrees(d, pos, neg, decimals) for d in ticks],
                f"{'longitude' if axis == 'x' else 'latitude'} ({ref.crs_name})")
    unit = ref.unit
    ticks = [v for v in MaxNLocator(nbins=6).tick_values(lo / unit, hi / unit)
             if lo / unit <= v <= hi / unit]
    return ([v * unit for v in ticks], [f"{v:,.0f}".replace(",", " ") for v in ticks],
            f"{'easting' if axis == 'x' else 'northing'} ({ref.crs_name})")


def _geo_ticks(ax, problem: Problem) -> None:
    """Axis ticks and labels of a map (or a 3D view's ground) in the DEM's coordinates."""
    for axis, (lo, hi) in (("x", ax.get_xlim()), ("y", ax.get_ylim())):
        positions, labels, title = axis_ticks(problem, axis, lo, hi)
        if positions is not None:
            getattr(ax, f"set_{axis}ticks")(positions)
            getattr(ax, f"set_{axis}ticklabels")(labels)
        getattr(ax, f"set_{axis}label")(title)


def _nofly_outline(ax, problem: Problem, solution: Solution | None, zorder: float = 3) -> bool:
    """Hatch and outline the no-fly area: the geofence's boundary for this plan's flights,
    unsimplified (:mod:`tcover.planner.nofly`)."""
    mask = nofly_mask(problem)
    if not mask.any():
        return False
    flights = [p.flight for p in solution.uavs if len(p.flight)] if solution is not None else []
    xs, ys, z = _field(problem.terrain, mask, flights)
    with mpl.rc_context({"hatch.color": NOFLY, "hatch.linewidth": 0.6}):
        ax.contourf(xs, ys, z, levels=[-2.0, LEVEL], colors="none", hatches=["///"],
                    zorder=zorder)
    ax.contour(xs, ys, z, levels=[LEVEL], colors=[NOFLY], linewidths=1.1, linestyles="solid",
               zorder=zorder)
    return True


def _map_axes(ax, problem: Problem, solution: Solution | None, grid: np.ndarray, *,
              by_uav: np.ndarray | None = None) -> list:
    """Draw the map on ``ax``; returns the legend handles (``by_uav``: the grid of
    :func:`uav_coverage_grid`, to colour the seen ground by UAV)."""
    t = problem.terrain
    extent = (t.x0 - t.dx / 2, t.x1 + t.dx / 2, t.y0 - t.dy / 2, t.y1 + t.dy / 2)
    heights = np.where(t.valid, t.heights, np.nanmin(t.heights))
    ax.imshow(_hillshade(t, heights), extent=extent, origin="upper", interpolation="nearest")
    handles = []
    layers = []
    if by_uav is not None:
        for u in range(len(solution.uavs)):
            if (by_uav == u).any():
                layers.append((by_uav == u, (*uav_colour(u), 0.45)))
                handles.append(Patch(color=(*uav_colour(u), 0.45), label=f"seen by UAV {u + 1}"))
        if (by_uav == -2).any():
            layers.append((by_uav == -2, SEVERAL))
            handles.append(Patch(facecolor=SEVERAL, edgecolor="0.5", label="seen by several UAVs"))
    else:
        layers.append((grid == 1, SEEN))
        handles.append(Patch(color=SEEN, label="seen" if solution is not None else "coverable"))
    if solution is not None:
        layers.append((grid == 2, UNSEEN))
        handles.append(Patch(color=UNSEEN, label="coverable, unseen"))
    layers.append((grid == 3, UNCOVERABLE))
    layers.append((~t.valid, NODATA))
    for mask, colour in layers:
        if mask.any():
            ax.imshow(_overlay(mask, colour), extent=extent, origin="lower",
                      interpolation="nearest", zorder=2)
    handles.append(Patch(color=UNCOVERABLE, label="uncoverable (no hidden view)"))
    if _nofly_outline(ax, problem, solution):
        handles.append(Patch(facecolor="none", edgecolor=NOFLY, hatch="////",
                             label="no-fly (exposed; the geofence)"))
    eyes = problem.exposure.eyes
    if len(eyes):
        ax.scatter(eyes[:, 0], eyes[:, 1], marker="^", s=90, c=[NOFLY], edgecolors="black",
                   zorder=5)
        handles.append(Line2D([], [], marker="^", ls="", color=NOFLY, mec="black",
                              label="outpost"))
    if solution is not None:
        landings = []
        fleet_plan = any(plan.sorties is not None for plan in solution.uavs)
        launched = len(_launch_points(problem)) > 0
        for u, plan in enumerate(solution.uavs):
            if not len(plan.viewpoints) and not (plan.sorties and len(plan.flight)):
                continue
            c = uav_colour(u)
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
                            path_effects=[Stroke(linewidth=3.6, foreground="white"), Normal()])
                else:  # a solid white outline under each line style
                    shade, style = sortie_style(c, k)
                    ax.plot(flight[:, 0], flight[:, 1], "-", color="white", lw=3.6, zorder=6)
                    ax.plot(flight[:, 0], flight[:, 1], color=shade, ls=style, lw=1.8,
                            zorder=6.5)
                    landings.append((tuple(np.round(flight[-1, :2], 3)), c))
                    if len(plan.sorties) > 1:
                        handles.append(Line2D([], [], color=shade, ls=style, lw=1.8,
                                              label=f"   sortie {k + 1}: {length:,.0f} m"
                                              + ("" if seconds is None else
                                                 f", {_clock(seconds)}")))
                if len(views):
                    ax.scatter(views[:, 0], views[:, 1], s=24,
                               color=c if k is None else sortie_style(c, k)[0],
                               edgecolors="white", linewidths=0.7, zorder=7)
            if not (launched and plan.sorties is not None):  # a launch site's star says it
                ax.scatter(plan.flight[:1, 0], plan.flight[:1, 1], marker="s", s=60, color=c,
                           edgecolors="black", zorder=8)
        if not (launched and fleet_plan):
            handles.append(Line2D([], [], marker="s", ls="", color="0.6", mec="black",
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
        ax.scatter(sites[:, 0], sites[:, 1], marker="*", s=300, color=LAUNCH,
                   edgecolors="black", linewidths=1.0, zorder=12)
        handles.append(Line2D([], [], marker="*", ls="", color=LAUNCH, mec="black",
                              markersize=13, label="launch site"))
    ax.set_xlim(extent[:2])
    ax.set_ylim(extent[2:])
    ax.set_aspect("equal")
    _geo_ticks(ax, problem)
    return handles


def _scale_and_north(ax, problem: Problem, anchor_y: float = 0.0) -> None:
    """A scale bar and a north arrow in the right margin, outside the data area."""
    t = problem.terrain
    width = (t.x1 - t.x0) + t.dx
    bar = _nice_length(width)
    text = f"{bar / 1000:g} km" if bar >= 1000 else f"{bar:g} m"
    scale = AnchoredSizeBar(ax.transData, bar, text, "lower left", pad=0.5, borderpad=0,
                            frameon=True, size_vertical=((t.y1 - t.y0) + t.dy) / 150,
                            bbox_to_anchor=(1.03, anchor_y), bbox_transform=ax.transAxes)
    scale.set_clip_on(False)
    ax.add_artist(scale)
    ax.annotate("N", xy=(1.06, anchor_y + 0.22), xytext=(1.06, anchor_y + 0.11),
                xycoords="axes fraction", ha="center", va="center", fontsize=12,
                fontweight="bold", annotation_clip=False,
                bbox={"boxstyle": "circle,pad=0.2", "fc": "white", "ec": "black"},
                arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 2})


def _title(problem: Problem, solution: Solution | None, grid: np.ndarray) -> str:
    name = problem.instance.name
    targets = int(np.isin(grid, (1, 2, 3)).sum())
    coverable = int(np.isin(grid, (1, 2)).sum())
    of_targets = f"coverable {coverable:,} of {targets:,} targets ({coverable / targets:.1%})" \
        if targets else "no targets"
    if solution is None:
        return f"{name}\n{of_targets}"
    seen = int((grid == 1).sum())  # the verified coverage, not the file's claim
    head = f"{name} — {solution.solver}: {solution.total_length / 1000:,.1f} km"
    if solution.makespan_s is not None:
        head += f", makespan {_clock(solution.makespan_s)}"
    share = f" ({seen / coverable:.1%})" if coverable else ""
    return f"{head}\nseen {seen:,} of {coverable:,} coverable{share}; {of_targets}"


def _pyplot():
    """matplotlib's pyplot on the Agg backend (files, no screen).  Imported here, not at the
    top: the backend must be chosen before pyplot loads, and choosing it at import would
    override the backend of any program that imports this module."""
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_map(problem: Problem, solution: Solution | None = None, *, view: str = "2d",
             dpi: int = 130, coverage_by_uav: bool = False, fmt: str = "png") -> bytes:
    """The map's bytes (module docstring) in the image format ``fmt``: any of matplotlib's
    (``png``, ``jpg``, ``pdf``, ``svg``, ``tif``, ``webp``, ...)."""
    plt = _pyplot()
    fig = map_figure(problem, solution, view=view, coverage_by_uav=coverage_by_uav)
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def map_figure(problem: Problem, solution: Solution | None = None, *, view: str = "2d",
               coverage_by_uav: bool = False):
    """The map's matplotlib figure (the caller closes it)."""
    plt = _pyplot()
    grid = coverage_grid(problem, solution)
    by_uav = uav_coverage_grid(problem, solution) \
        if coverage_by_uav and solution is not None else None
    three_d = view == "3d"
    t = problem.terrain
    aspect = ((t.y1 - t.y0) + t.dy) / ((t.x1 - t.x0) + t.dx)
    height = float(np.clip(8.5 * aspect, 6.0, 10.0))
    if three_d:  # map | scale and north | 3D view, the legend below both
        fig = plt.figure(figsize=(21, max(height, 7.5)))
        ax = fig.add_axes((0.03, 0.06, 0.42, 0.86))
    else:  # map | legend, scale and north
        fig = plt.figure(figsize=(13, height))
        ax = fig.add_axes((0.07, 0.07, 0.60, 0.83))
    handles = _map_axes(ax, problem, solution, grid, by_uav=by_uav)
    ax.set_title(_title(problem, solution, grid), fontsize=11)
    if three_d:
        fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), fontsize=8,
                   framealpha=0.95, ncols=4)
        _surface_axes(fig.add_axes((0.53, 0.04, 0.46, 0.90), projection="3d",
                                   computed_zorder=False), problem, solution)
    else:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8,
                  framealpha=0.95, borderaxespad=0, ncols=1 if len(handles) <= 18 else 2)
    _scale_and_north(ax, problem)
    return fig


def _surface_axes(ax, problem: Problem, solution: Solution | None) -> None:
    t = problem.terrain
    step = max(1, math.ceil(max(t.shape) / 120))  # at most ~120² facets
    ys = t.y0 + np.arange(0, t.ny, step) * t.dy
    xs = t.x0 + np.arange(0, t.nx, step) * t.dx
    z = np.where(t.valid, t.heights, np.nan)[::step, ::step]
    gx, gy = np.meshgrid(xs, ys)
    filled = np.where(np.isnan(z), np.nanmin(z), z)
    shade = LightSource(azdeg=315, altdeg=40).hillshade(filled, dx=t.dx * step, dy=t.dy * step)
    colours = np.repeat((0.45 + 0.45 * shade)[..., None], 4, axis=2)
    colours[..., 3] = 1.0
    exposed = nofly_mask(problem)[::step, ::step]
    colours[exposed] = (0.55 * colours[exposed] + 0.45 * np.array([*NOFLY, 1.0]))
    colours[..., 3] = 1.0
    ax.plot_surface(gx, gy, z, facecolors=colours, linewidth=0, antialiased=False, shade=False,
                    rstride=1, cstride=1, zorder=1)
    lift = 0.0  # the flights are drawn as flown: above the terrain by construction
    if solution is not None:
        for u, plan in enumerate(solution.uavs):
            for f, views, _, _, k in _flights(plan):
                if len(f):
                    shade_c, style = (uav_colour(u), "-") if k is None else \
                        sortie_style(uav_colour(u), k)
                    ax.plot(f[:, 0], f[:, 1], f[:, 2] + lift, color="white", lw=3.2, zorder=3)
                    ax.plot(f[:, 0], f[:, 1], f[:, 2] + lift, color=shade_c, ls=style, lw=1.6,
                            zorder=3.5)
                if len(views):
                    ax.scatter(views[:, 0], views[:, 1], views[:, 2], s=14,
                               color=uav_colour(u), edgecolors="white", linewidths=0.5,
                               zorder=4, depthshade=False)
    eyes = problem.exposure.eyes
    if len(eyes):
        ax.scatter(eyes[:, 0], eyes[:, 1], eyes[:, 2], marker="^", s=70, c=[NOFLY],
                   edgecolors="black", zorder=5, depthshade=False)
    sites = _launch_points(problem)
    if len(sites):
        ax.scatter(sites[:, 0], sites[:, 1], sites[:, 2], marker="*", s=220, color=LAUNCH,
                   edgecolors="black", zorder=6, depthshade=False)
    ax.set_xlim(t.x0, t.x1)
    ax.set_ylim(t.y0, t.y1)
    _geo_ticks(ax, problem)
    ax.set_zlabel("height (m, the DEM's)")
    span = max(t.x1 - t.x0, t.y1 - t.y0)
    ax.set_box_aspect((t.x1 - t.x0, t.y1 - t.y0, 0.3 * span))  # a flat box, not a cube
    ax.view_init(elev=35, azim=-60)
    ax.set_title("the flights above the terrain (red: exposed, no-fly)", fontsize=10)


def _plotly_colour(u: int) -> str:
    r, g, b = (int(round(255 * c)) for c in uav_colour(u))
    return f"rgb({r},{g},{b})"


def plot_html(problem: Problem, solution: Solution | None = None) -> str:
    """An interactive 3D view (plotly, self-contained HTML): the terrain surface with the
    exposed ground in red, the outposts, the launch sites, and each UAV's flight (each
    sortie) and viewpoints in the map's UAV colours."""
    try:
        import plotly.graph_objects as go  # the optional viz extra
    except ImportError:
        raise InputError("-o", "an .html view needs plotly (pip install 'tcover[viz]')") \
            from None

    t = problem.terrain
    step = max(1, math.ceil(max(t.shape) / 250))  # at most ~250² cells in the browser
    xs = t.x0 + np.arange(0, t.nx, step) * t.dx
    ys = t.y0 + np.arange(0, t.ny, step) * t.dy
    z = np.where(t.valid, t.heights, np.nan)[::step, ::step]
    exposed = nofly_mask(problem)[::step, ::step].astype(float)
    fig = go.Figure()
    fig.add_trace(go.Surface(x=xs, y=ys, z=z, surfacecolor=exposed, cmin=0, cmax=1,
                             colorscale=[[0, "rgb(175,175,170)"], [1, "rgb(215,40,40)"]],
                             showscale=False, name="terrain (red: exposed, no-fly)",
                             opacity=0.95))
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
            colour = _plotly_colour(u)
            for f, _, length, seconds, k in _flights(plan):
                if not len(f):
                    continue
                name = f"UAV {u + 1} ({length:,.0f} m)" if k is None else \
                    f"UAV {u + 1} sortie {k + 1} ({length:,.0f} m, {_clock(seconds)})"
                fig.add_trace(go.Scatter3d(
                    x=f[:, 0], y=f[:, 1], z=f[:, 2], mode="lines", name=name,
                    line={"width": 5, "color": colour,
                          "dash": "solid" if k is None else dashes[k % len(dashes)]},
                    legendgroup=f"uav{u}"))
            v = plan.viewpoints
            fig.add_trace(go.Scatter3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], mode="markers",
                                       marker={"size": 3, "color": colour},
                                       name=f"UAV {u + 1} viewpoints", legendgroup=f"uav{u}"))
    span = max(t.x1 - t.x0, t.y1 - t.y0)
    scene = {"zaxis_title": "height (m, the DEM's)", "aspectmode": "manual",
             "aspectratio": {"x": (t.x1 - t.x0) / span, "y": (t.y1 - t.y0) / span, "z": 0.3}}
    for axis, (lo, hi) in (("x", (t.x0, t.x1)), ("y", (t.y0, t.y1))):
        positions, labels, title = axis_ticks(problem, axis, lo, hi)
        scene[f"{axis}axis"] = {"title": {"text": title}} if positions is None else {
            "title": {"text": title}, "tickvals": positions, "ticktext": labels}
    fig.update_layout(title=problem.instance.name, scene=scene)
    # plotly.js inline: the file opens offline, as tcover runs without network
    return fig.to_html(include_plotlyjs=True, full_html=True)


def plot_risk(terrain, outposts, flights: list[np.ndarray], segment_seen: list[np.ndarray],
              title: str, *, dpi: int = 130, fmt: str = "png") -> bytes:
    """A map of how often each flight segment was seen (``tcover risk``): the hillshade, the
    outposts (red triangles), every segment coloured by the share of worlds in which it was
    seen (grey: never), as image bytes in ``fmt``."""
    plt = _pyplot()
    t = terrain
    fig, ax = plt.subplots(figsize=(11, 9))
    ax.imshow(_hillshade(t, t.los_heights), origin="upper",
              extent=(t.x0 - t.dx / 2, t.x1 + t.dx / 2, t.y0 - t.dy / 2, t.y1 + t.dy / 2))
    cmap = plt.get_cmap("inferno_r")
    lines = None
    for flight, share in zip(flights, segment_seen, strict=True):
        if len(flight) < 2:
            continue
        segments = np.stack([flight[:-1, :2], flight[1:, :2]], axis=1)
        ax.add_collection(LineCollection(segments[share == 0], colors="0.35", linewidths=1.2))
        hot = share > 0
        if hot.any():
            lines = LineCollection(segments[hot], cmap=cmap, linewidths=2.4, zorder=4)
            lines.set_array(share[hot])
            lines.set_clim(0.0, 1.0)
            ax.add_collection(lines)
    if outposts:
        ax.scatter([o.x for o in outposts], [o.y for o in outposts], marker="^", s=90,
                   c=[NOFLY], edgecolors="black", zorder=5, label="outpost")
        ax.legend(loc="upper right", fontsize=8)
    if lines is None:
        lines = plt.cm.ScalarMappable(cmap=cmap, norm=mpl.colors.Normalize(0.0, 1.0))
    fig.colorbar(lines, ax=ax, shrink=0.7, label="share of worlds in which the segment is seen")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()
