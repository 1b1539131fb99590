"""One scenario run as a figure (as the thesis's figures 5.5-5.11) and runs as a text table.

The figure puts what was flown beside what was planned and what was possible: the true
obstacles at the flight altitude, the track, the first plans and every replan coloured by
when it happened, and the optimum route; then altitude, horizontal speed and yaw over time,
with the replans marked, so stop-and-go flight and yaw swings show. matplotlib is imported
only inside `write_run_png`, as in `avoidd.sim.report`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from os import PathLike

import numpy as np

from avoidd.sim.optimum import HALF_HEIGHT_M, obstacles_in_band
from avoidd.sim.report import label_groups, summarize, track_positions
from avoidd.sim.track import TrackSample
from avoidd.sim.world import World

PathRecord = tuple[float, Sequence[Sequence[float]], str]  # (t_s, NED points, kind)
Column = tuple[str, str, str | Callable[[object], str]]  # (key, header, format spec or fn)
_MOVING_SNAPSHOTS = 40
_VIEW_MARGIN_M = 3.0


def write_run_png(path: str | PathLike[str], *, world: World, track: Sequence[TrackSample],
                  waypoints_ned: Sequence[Sequence[float]], paths: Sequence[PathRecord],
                  title: str, optimum_points: Sequence[Sequence[float]] | None = None) -> None:
    """Save the run's figure; `paths` kinds are "planned" (a leg's first plan) or
    "replanned"."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pos = track_positions(track)
    wps = np.asarray(waypoints_ned, dtype=float).reshape(-1, 3)
    t = np.array([s.t_s for s in track], dtype=float)
    span = (float(t[0]), float(t[-1])) if len(t) else (0.0, 1.0)
    optimum = None if optimum_points is None else np.asarray(optimum_points, float).reshape(-1, 3)

    fig = Figure(figsize=(14.0, 8.5), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.3, 1.0))
    top = fig.add_subplot(grid[:, 0])
    alt = fig.add_subplot(grid[0, 1])
    speed = fig.add_subplot(grid[1, 1], sharex=alt)
    yaw = fig.add_subplot(grid[2, 1], sharex=alt)
    fig.suptitle(_headline(title, track, wps, paths, optimum), fontsize=13)

    down = _flight_down(track, pos, wps)
    _draw_world(top, world, down, span)
    _draw_paths(fig, top, paths, span, optimum)
    _draw_flight(top, pos, wps, track)
    _frame_top(top, [pos, wps, optimum] + [np.asarray(p, float).reshape(-1, 3)
                                           for _, p, _ in paths], down)
    _draw_series(alt, speed, yaw, track, t, pos)
    for ax in (alt, speed, yaw):
        _mark_replans(ax, paths, span)
    fig.savefig(path, format="png")


def format_table(rows: Sequence[dict], columns: Sequence[Column]) -> str:
    """A fixed-width table: a header, a rule and one line per row. Each column is (key,
    header, fmt), fmt a format spec (".2f") or a function; missing or None values print "-".
    Columns of numbers are right-aligned, others left-aligned."""
    cells = [[_cell(row.get(key), fmt) for key, _, fmt in columns] for row in rows]
    lines = []
    aligned = []
    for i, (key, header, _) in enumerate(columns):
        values = [row.get(key) for row in rows if row.get(key) is not None]
        numeric = bool(values) and all(_is_number(v) for v in values)
        width = max([len(header)] + [len(r[i]) for r in cells])
        aligned.append((width, numeric))
    lines.append(_line([h for _, h, _ in columns], aligned))
    lines.append("  ".join("-" * w for w, _ in aligned))
    lines.extend(_line(r, aligned) for r in cells)
    return "\n".join(lines)


# --- table helpers -------------------------------------------------------------------------
def _cell(value: object, fmt: str | Callable[[object], str]) -> str:
    if value is None:
        return "-"
    if callable(fmt):
        return fmt(value)
    try:
        return format(value, fmt)
    except (TypeError, ValueError):
        return str(value)


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


def _line(texts: Sequence[str], aligned: Sequence[tuple[int, bool]]) -> str:
    parts = [s.rjust(w) if numeric else s.ljust(w) for s, (w, numeric) in zip(texts, aligned)]
    return "  ".join(parts).rstrip()


# --- figure helpers ------------------------------------------------------------------------
def _headline(title: str, track: Sequence[TrackSample], wps: np.ndarray,
              paths: Sequence[PathRecord], optimum: np.ndarray | None) -> str:
    s = summarize(track, [tuple(p) for p in wps])
    parts = [f"flight {s.duration_s:.1f} s", f"flown {s.distance_m:.1f} m"]
    if optimum is not None and len(optimum) > 1:
        parts.append(f"optimum {_length(optimum):.1f} m")
    parts.append(f"{sum(kind == 'replanned' for _, _, kind in paths)} replans")
    return f"{title}\n" + ", ".join(parts)


def _length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _flight_down(track: Sequence[TrackSample], pos: np.ndarray, wps: np.ndarray) -> float:
    """The down the flight mostly kept: the median of airborne samples, else of waypoints."""
    airborne = np.array([not s.landed for s in track], dtype=bool)
    if airborne.any():
        return float(np.median(pos[airborne, 2]))
    aloft = wps[wps[:, 2] < -0.5, 2] if len(wps) else np.zeros(0)
    return float(np.median(aloft)) if len(aloft) else -2.0


def _draw_world(ax, world: World, down: float, span: tuple[float, float]) -> None:
    """Obstacles at the flight altitude filled, the ones below or above it dotted; moving
    ones as faded snapshots over the flight and the track of their centres."""
    outlines = world.outlines_at(span[0])
    n_static = len(world.spec.obstacles)
    in_band = obstacles_in_band(world, down - HALF_HEIGHT_M, down + HALF_HEIGHT_M)
    labelled: set[bool] = set()
    for outline, counts in zip(outlines[:n_static], in_band):
        ring = np.vstack([outline, outline[:1]])
        if counts:
            ax.fill(ring[:, 1], ring[:, 0], color="0.55", ec="0.15", lw=1.0, zorder=1,
                    label=None if counts in labelled else "obstacles at flight altitude")
        else:
            ax.plot(ring[:, 1], ring[:, 0], ":", color="0.45", lw=1.0, zorder=1,
                    label=None if counts in labelled else "obstacles below/above it")
        labelled.add(counts)
    if not world.spec.moving:
        return
    times = np.linspace(span[0], span[1], _MOVING_SNAPSHOTS)
    snapshots = [world.outlines_at(float(ti))[n_static:] for ti in times]
    centres = [world.moving_positions(float(ti)) for ti in times]
    for j, spec in enumerate(world.spec.moving):
        for k, shapes in enumerate(snapshots):
            ring = np.vstack([shapes[j], shapes[j][:1]])
            ax.fill(ring[:, 1], ring[:, 0], color="tab:red", alpha=0.06, lw=0, zorder=1,
                    label="moving obstacles over the flight" if j == 0 and k == 0 else None)
        centre = np.array([c[spec.name] for c in centres])
        ax.plot(centre[:, 1], centre[:, 0], "-", color="tab:red", lw=0.8, alpha=0.4, zorder=1)


def _draw_paths(fig, ax, paths: Sequence[PathRecord], span: tuple[float, float],
                optimum: np.ndarray | None) -> None:
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    norm = Normalize(*span) if span[1] > span[0] else Normalize(span[0], span[0] + 1.0)
    cmap = colormaps["plasma"]
    labelled = set()
    for t_s, points, kind in paths:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if not len(p):
            continue
        label = None if kind in labelled else kind
        labelled.add(kind)
        if kind == "replanned":
            ax.plot(p[:, 1], p[:, 0], "-", color=cmap(norm(t_s)), lw=0.8, alpha=0.85,
                    zorder=2, label=label)
        else:
            ax.plot(p[:, 1], p[:, 0], "-", color="0.1", lw=1.3, alpha=0.8, zorder=2,
                    label=label)
    if "replanned" in labelled:
        bar = fig.colorbar(ScalarMappable(norm, cmap), ax=ax, shrink=0.5, pad=0.01)
        bar.set_label("replan time (s)")
    if optimum is not None and len(optimum):
        ax.plot(optimum[:, 1], optimum[:, 0], "--", color="tab:green", lw=1.6, zorder=3,
                label="optimum")


def _draw_flight(ax, pos: np.ndarray, wps: np.ndarray, track: Sequence[TrackSample]) -> None:
    if len(wps):
        ax.plot(wps[:, 1], wps[:, 0], "o", color="tab:orange", ms=7, zorder=5,
                label="waypoints")
        for (n, e), numbers in label_groups(wps):
            ax.annotate(",".join(map(str, numbers)), (e, n), xytext=(6, 6),
                        textcoords="offset points", fontsize=10, fontweight="bold",
                        color="tab:orange")
    if len(pos):
        ax.plot(pos[:, 1], pos[:, 0], "-", color="tab:blue", lw=2.0, zorder=4, label="flown")
        ax.plot(pos[0, 1], pos[0, 0], "^", color="tab:green", ms=10, zorder=6, label="start")
        if track[-1].landed:
            ax.plot(pos[-1, 1], pos[-1, 0], "X", color="tab:red", ms=10, zorder=6,
                    label="end")


def _frame_top(ax, parts: list[np.ndarray | None], down: float) -> None:
    """A square view of what flew and was planned, so far walls do not shrink it and a
    straight flight still shows what stood beside it."""
    points = np.concatenate([p[:, :2] for p in parts if p is not None and len(p)]
                            or [np.zeros((1, 2))])
    centre = (points.min(axis=0) + points.max(axis=0)) / 2.0
    half = float(np.ptp(points, axis=0).max()) / 2.0 + _VIEW_MARGIN_M
    ax.set_xlim(centre[1] - half, centre[1] + half)
    ax.set_ylim(centre[0] - half, centre[0] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"top-down, obstacles at {-down:.1f} m up")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.8)


def _draw_series(alt, speed, yaw, track: Sequence[TrackSample], t: np.ndarray,
                 pos: np.ndarray) -> None:
    if len(track):
        alt.plot(t, -pos[:, 2], color="tab:blue", lw=1.8)
        vel = np.array([(s.vn_m_s, s.ve_m_s) for s in track], dtype=float)
        speed.plot(t, np.hypot(vel[:, 0], vel[:, 1]), color="tab:green", lw=1.5)
        heading = np.degrees(np.unwrap([s.yaw_rad for s in track]))
        yaw.plot(t, heading, color="tab:purple", lw=1.5)
    for ax, label, name in ((alt, "altitude (m, up)", "altitude"),
                            (speed, "speed (m/s)", "horizontal speed"),
                            (yaw, "yaw (deg, unwrapped)", "yaw")):
        ax.set_ylabel(label)
        ax.set_title(name)
        ax.grid(True, alpha=0.3)
    alt.tick_params(labelbottom=False)
    speed.tick_params(labelbottom=False)
    yaw.set_xlabel("time (s)")


def _mark_replans(ax, paths: Sequence[PathRecord], span: tuple[float, float]) -> None:
    from matplotlib import colormaps

    cmap = colormaps["plasma"]
    width = span[1] - span[0] or 1.0
    for t_s, _, kind in paths:
        if kind == "replanned":
            ax.axvline(t_s, color=cmap((t_s - span[0]) / width), lw=0.6, alpha=0.6)
        else:
            ax.axvline(t_s, color="0.3", lw=0.8, ls="--", alpha=0.6)
