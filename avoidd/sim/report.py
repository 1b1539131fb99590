"""How a simulated flight went: numbers for `avoidd demo` and tests, and a PNG to look at.

Everything is in the simulator's local NED frame (metres, seconds). matplotlib is imported
only inside `write_flight_png`, so importing this module never loads it into the daemon.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike

import numpy as np

from avoidd.geometry import NED
from avoidd.sim.track import TrackSample


@dataclass(frozen=True)
class FlightSummary:
    """Flight figures; distances in metres, times in seconds, NED positions."""

    distance_m: float
    duration_s: float
    max_deviation_m: float
    waypoint_miss_m: list[float]
    max_speed_m_s: float
    landed_at: NED | None


def summarize(track: Sequence[TrackSample], waypoints_ned: Sequence[NED]) -> FlightSummary:
    """Summarize a ground-truth track against the planned waypoints (NED, metres).

    - distance: 3D path length of the whole track.
    - duration: first airborne sample to touchdown (the first landed sample after the last
      airborne one); to the last sample if the vehicle never landed again.
    - max deviation: largest 3D distance of an airborne sample from the polyline through the
      waypoints. Put the take-off point first if the climb should not count as deviation.
    - waypoint misses: closest approach to each waypoint, in mission order (see
      `_ordered_misses`); infinite for an empty track.
    """
    pos = track_positions(track)
    wps = np.asarray(waypoints_ned, dtype=float).reshape(-1, 3)
    landed = np.array([s.landed for s in track], dtype=bool)

    distance = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()) if len(pos) else 0.0
    vel = np.array([(s.vn_m_s, s.ve_m_s, s.vd_m_s) for s in track], dtype=float).reshape(-1, 3)
    max_speed = float(np.linalg.norm(vel, axis=1).max()) if len(vel) else 0.0

    airborne = np.flatnonzero(~landed)
    duration, landed_at = 0.0, None
    if len(airborne):
        takeoff, end = track[airborne[0]], track[airborne[-1]]
        if airborne[-1] + 1 < len(track):
            end = track[airborne[-1] + 1]
            landed_at = (end.north_m, end.east_m, end.down_m)
        duration = end.t_s - takeoff.t_s

    max_dev = 0.0
    if len(wps) and len(airborne):
        max_dev = float(_polyline_distance(pos[airborne], wps).max())

    return FlightSummary(
        distance_m=distance, duration_s=float(duration), max_deviation_m=max_dev,
        waypoint_miss_m=_ordered_misses(pos, wps), max_speed_m_s=max_speed,
        landed_at=landed_at,
    )


def format_summary(s: FlightSummary) -> str:
    """A few lines for a terminal."""
    misses = ", ".join(f"#{i} {m:.2f}" for i, m in enumerate(s.waypoint_miss_m)) or "none"
    landed = (
        f"landed at N {s.landed_at[0]:.2f} E {s.landed_at[1]:.2f} D {s.landed_at[2]:.2f} m"
        if s.landed_at is not None else "did not land"
    )
    return "\n".join([
        f"flight time {s.duration_s:.1f} s, distance {s.distance_m:.1f} m, "
        f"max speed {s.max_speed_m_s:.1f} m/s",
        f"max deviation from the planned segments {s.max_deviation_m:.2f} m",
        f"waypoint misses (m): {misses}",
        landed,
    ])


@dataclass(frozen=True)
class MapView:
    """What the daemon mapped, beside what is really there, for the top-down map panel."""

    occupied_ned: np.ndarray  # (N, 3) occupied voxel centres
    resolution_m: float
    outlines_ne: list[np.ndarray]  # true obstacle outlines, (K, 2) north/east polygons
    slice_down_m: tuple[float, float] | None = None  # only voxels in this band of down


def write_flight_png(path: str | PathLike[str], track: Sequence[TrackSample],
                     waypoints_ned: Sequence[NED], title: str = "avoidd demo",
                     map_view: MapView | None = None) -> None:
    """Plot the track top-down, altitude and speed over time (and, with `map_view`, a
    top-down slice of the map against the true obstacles), and save a PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pos = track_positions(track)
    wps = np.asarray(waypoints_ned, dtype=float).reshape(-1, 3)
    t = np.array([s.t_s for s in track], dtype=float)
    vel = np.array([(s.vn_m_s, s.ve_m_s, s.vd_m_s) for s in track], dtype=float).reshape(-1, 3)
    summary = summarize(track, waypoints_ned)

    columns = 3 if map_view is not None else 2
    fig = Figure(figsize=(6.5 * columns, 7.5), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, columns, width_ratios=(1.25,) * (columns - 1) + (1,))
    top = fig.add_subplot(grid[:, 0])
    alt = fig.add_subplot(grid[0, columns - 1])
    speed = fig.add_subplot(grid[1, columns - 1], sharex=alt)
    if map_view is not None:
        _plot_map(fig.add_subplot(grid[:, 1]), map_view, pos)
    fig.suptitle(
        f"{title}\nflight {summary.duration_s:.1f} s, {summary.distance_m:.0f} m, "
        f"max deviation {summary.max_deviation_m:.2f} m",
        fontsize=13,
    )

    if len(wps):
        top.plot(wps[:, 1], wps[:, 0], "--", color="0.45", lw=1.5, label="planned")
        top.plot(wps[:, 1], wps[:, 0], "o", color="tab:orange", ms=7, zorder=3, label="waypoints")
        for (n, e), numbers in label_groups(wps):
            top.annotate(",".join(map(str, numbers)), (e, n), xytext=(6, 6),
                         textcoords="offset points", fontsize=11, fontweight="bold",
                         color="tab:orange")
    if len(pos):
        top.plot(pos[:, 1], pos[:, 0], "-", color="tab:blue", lw=2, label="flown")
        top.plot(pos[0, 1], pos[0, 0], "^", color="tab:green", ms=10, label="start")
        if summary.landed_at is not None:
            top.plot(summary.landed_at[1], summary.landed_at[0], "X", color="tab:red",
                     ms=10, label="landed")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("east (m)")
    top.set_ylabel("north (m)")
    top.set_title("track, top-down")
    top.grid(True, alpha=0.3)
    if top.get_legend_handles_labels()[0]:
        top.legend(loc="best", fontsize=9)

    if len(pos):
        alt.plot(t, -pos[:, 2], color="tab:blue", lw=1.8)
    alt.set_ylabel("altitude (m, up)")
    alt.set_title("altitude")
    alt.grid(True, alpha=0.3)
    alt.tick_params(labelbottom=False)

    if len(vel):
        speed.plot(t, np.linalg.norm(vel[:, :2], axis=1), color="tab:green", lw=1.5,
                   label="horizontal")
        speed.plot(t, np.linalg.norm(vel, axis=1), color="tab:purple", lw=1.2, ls="--",
                   label="3D")
        speed.legend(loc="best", fontsize=9)
    speed.set_xlabel("time (s)")
    speed.set_ylabel("speed (m/s)")
    speed.set_title("speed")
    speed.grid(True, alpha=0.3)

    fig.savefig(path, format="png")


def _plot_map(ax, view: MapView, pos: np.ndarray) -> None:
    """Columns holding an occupied voxel, seen from above, in black, and the true obstacle
    outlines in red: where the two disagree, the map is wrong."""
    pts = view.occupied_ned
    if view.slice_down_m is not None and len(pts):
        lo, hi = view.slice_down_m
        pts = pts[(pts[:, 2] >= lo) & (pts[:, 2] <= hi)]
    if len(pts):
        r = view.resolution_m
        n0, e0 = pts[:, 0].min() - r, pts[:, 1].min() - r
        n_bins = int(np.ceil((pts[:, 0].max() + r - n0) / r))
        e_bins = int(np.ceil((pts[:, 1].max() + r - e0) / r))
        hist, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=(n_bins, e_bins),
                                    range=((n0, n0 + n_bins * r), (e0, e0 + e_bins * r)))
        masked = np.ma.masked_equal((hist > 0).astype(float), 0)
        ax.imshow(masked, origin="lower", cmap="Greys", vmin=0, vmax=1,
                  extent=(e0, e0 + e_bins * r, n0, n0 + n_bins * r), interpolation="nearest",
                  aspect="equal")
    for i, outline in enumerate(view.outlines_ne):
        ring = np.vstack([outline, outline[:1]])
        ax.plot(ring[:, 1], ring[:, 0], "-", color="tab:red", lw=1.2,
                label="true obstacles" if i == 0 else None)
    if len(pos):
        ax.plot(pos[:, 1], pos[:, 0], "-", color="tab:blue", lw=1, alpha=0.5, label="flown")
    band = ""
    if view.slice_down_m is not None:
        lo, hi = -view.slice_down_m[1], -view.slice_down_m[0]
        band = f", {lo:.1f} m up and higher" if hi > 50 else f", {lo:.1f}-{hi:.1f} m up"
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"map: {len(pts)} occupied voxels{band}")
    ax.set_xlabel("east (m)")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=9)


_LabelGroup = tuple[tuple[float, float], list[int]]


def label_groups(wps: np.ndarray, radius_m: float = 0.5) -> list[_LabelGroup]:
    """Waypoint numbers grouped by horizontal position, so stacked ones get one label "0,1,5"."""
    groups: list[_LabelGroup] = []
    for i, (n, e, _) in enumerate(wps):
        for (gn, ge), numbers in groups:
            if np.hypot(n - gn, e - ge) < radius_m:
                numbers.append(i)
                break
        else:
            groups.append(((float(n), float(e)), [i]))
    return groups


def track_positions(track: Sequence[TrackSample]) -> np.ndarray:
    """(N, 3) NED positions of a track, for the plots and summaries that share them."""
    return np.array([(s.north_m, s.east_m, s.down_m) for s in track], dtype=float).reshape(-1, 3)


def _polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """3D distance of each point (N, 3) to the nearest straight segment between vertices."""
    if len(vertices) == 1:
        return np.linalg.norm(points - vertices[0], axis=1)
    a, b = vertices[:-1], vertices[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    rel = points[:, None, :] - a[None, :, :]
    dot = np.einsum("nsk,sk->ns", rel, ab)
    frac = np.clip(np.divide(dot, length2, out=np.zeros_like(dot), where=length2 > 0), 0.0, 1.0)
    nearest = a[None, :, :] + frac[:, :, None] * ab[None, :, :]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


def _ordered_misses(pos: np.ndarray, wps: np.ndarray) -> list[float]:
    """Closest approach to each waypoint, each one at or after the previous one's.

    The sample indices are chosen together (minimum total miss over non-decreasing indices)
    rather than greedily: a greedy pick would let the home waypoint match the touchdown, if
    that happens to be nearer than the start, and then miss every later waypoint.
    """
    if not len(wps):
        return []
    if not len(pos):
        return [float("inf")] * len(wps)
    dist = np.linalg.norm(pos[None, :, :] - wps[:, None, :], axis=2)  # (waypoints, samples)
    index = np.arange(dist.shape[1])
    cost = dist[0]
    came_from = []
    for k in range(1, len(wps)):
        best, arg = _prefix_argmin(cost, index)
        came_from.append(arg)
        cost = dist[k] + best
    chosen = [int(np.argmin(cost))]
    for arg in reversed(came_from):
        chosen.append(int(arg[chosen[-1]]))
    chosen.reverse()
    return [float(dist[k, i]) for k, i in enumerate(chosen)]


def _prefix_argmin(values: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Running minimum of `values` and the first index where each running minimum occurs."""
    best = np.minimum.accumulate(values)
    previous = np.concatenate(([np.inf], best[:-1]))
    arg = np.maximum.accumulate(np.where(values < previous, index, 0))
    return best, arg
