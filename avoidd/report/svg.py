"""Charts as inline SVG text: a line chart over time and a top-down plan, nothing else.

Hand-written rather than matplotlib's, so the drone (which installs no plotting library)
writes its own report, and the page stays a few hundred kilobytes that any browser opens
offline. Pure functions: numbers in, markup out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from html import escape

import numpy as np

__all__ = ["Band", "Marker", "Series", "line_chart", "nice_ticks", "plan_view", "timeline",
           "top_columns"]

_FONT = 'font-family="sans-serif" font-size="11"'
_PAD_L, _PAD_R, _PAD_T, _PAD_B = 52, 12, 10, 34
MAX_POINTS = 2000  # a polyline is thinned to about this many points: the page stays small


@dataclass(frozen=True)
class Series:
    """One line: x and y of equal length; NaN breaks it."""

    x: np.ndarray
    y: np.ndarray
    label: str
    colour: str
    dashed: bool = False


@dataclass(frozen=True)
class Band:
    """An x interval shaded behind the lines (a hold), with its tooltip."""

    x0: float
    x1: float
    colour: str
    title: str = ""


@dataclass(frozen=True)
class _Axes:
    x0: float
    x1: float
    y0: float
    y1: float
    width: int
    height: int
    ticks_x: list[float] = field(default_factory=list)
    ticks_y: list[float] = field(default_factory=list)

    def px(self, x: float) -> float:
        span = self.x1 - self.x0 or 1.0
        return _PAD_L + (x - self.x0) / span * (self.width - _PAD_L - _PAD_R)

    def py(self, y: float) -> float:
        span = self.y1 - self.y0 or 1.0
        return self.height - _PAD_B - (y - self.y0) / span * (self.height - _PAD_T - _PAD_B)


def nice_ticks(lo: float, hi: float, count: int = 6) -> list[float]:
    """Round tick values (1, 2, 2.5 or 5 times a power of ten apart) within [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return []
    if hi <= lo:
        hi = lo + 1.0
    raw = (hi - lo) / max(count - 1, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1, 2, 2.5, 5, 10) if m * power >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    value = first
    while value <= hi + step * 1e-9:
        ticks.append(round(value, 10) + 0.0)
        value += step
    return ticks


def _fmt(value: float) -> str:
    return f"{value:.0f}" if abs(value - round(value)) < 1e-9 else f"{value:g}"


def _thin(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if len(x) <= MAX_POINTS:
        return x, y
    keep = np.unique(np.linspace(0, len(x) - 1, MAX_POINTS).round().astype(int))
    return x[keep], y[keep]


def _polyline(axes: _Axes, x: np.ndarray, y: np.ndarray, colour: str, dashed: bool,
              title: str) -> str:
    """One <path>; NaN (or a gap) starts a new stroke."""
    x, y = _thin(np.asarray(x, float), np.asarray(y, float))
    parts, pen_down = [], False
    for xi, yi in zip(x, y):
        if not (math.isfinite(xi) and math.isfinite(yi)):
            pen_down = False
            continue
        parts.append(f"{'L' if pen_down else 'M'}{axes.px(xi):.1f},{axes.py(yi):.1f}")
        pen_down = True
    if not parts:
        return ""
    dash = ' stroke-dasharray="5,3"' if dashed else ""
    return (f'<path d="{" ".join(parts)}" fill="none" stroke="{colour}" stroke-width="1.5"'
            f'{dash}><title>{escape(title)}</title></path>')


def _frame(axes: _Axes, x_label: str, y_label: str) -> list[str]:
    out = [f'<rect x="{_PAD_L}" y="{_PAD_T}" width="{axes.width - _PAD_L - _PAD_R}" '
           f'height="{axes.height - _PAD_T - _PAD_B}" fill="none" stroke="#999"/>']
    for t in axes.ticks_x:
        px = axes.px(t)
        out.append(f'<line x1="{px:.1f}" y1="{_PAD_T}" x2="{px:.1f}" '
                   f'y2="{axes.height - _PAD_B}" stroke="#eee"/>')
        out.append(f'<text x="{px:.1f}" y="{axes.height - _PAD_B + 14}" text-anchor="middle" '
                   f'{_FONT}>{_fmt(t)}</text>')
    for t in axes.ticks_y:
        py = axes.py(t)
        out.append(f'<line x1="{_PAD_L}" y1="{py:.1f}" x2="{axes.width - _PAD_R}" '
                   f'y2="{py:.1f}" stroke="#eee"/>')
        out.append(f'<text x="{_PAD_L - 5}" y="{py + 4:.1f}" text-anchor="end" {_FONT}>'
                   f'{_fmt(t)}</text>')
    out.append(f'<text x="{(axes.width + _PAD_L) / 2:.0f}" y="{axes.height - 4}" '
               f'text-anchor="middle" {_FONT}>{escape(x_label)}</text>')
    out.append(f'<text x="12" y="{(axes.height - _PAD_B) / 2:.0f}" text-anchor="middle" '
               f'transform="rotate(-90 12 {(axes.height - _PAD_B) / 2:.0f})" {_FONT}>'
               f'{escape(y_label)}</text>')
    return out


def _legend(series: Sequence[Series], width: int) -> list[str]:
    out, x = [], width - _PAD_R - 8
    for s in reversed(series):
        text_w = 7.0 * len(s.label)  # 11 px sans-serif: about 6 to 7 px a character
        x -= text_w + 26
        dash = ' stroke-dasharray="5,3"' if s.dashed else ""
        out.append(f'<line x1="{x:.0f}" y1="{_PAD_T + 12}" x2="{x + 18:.0f}" '
                   f'y2="{_PAD_T + 12}" stroke="{s.colour}" stroke-width="2"{dash}/>')
        out.append(f'<text x="{x + 22:.0f}" y="{_PAD_T + 16}" {_FONT}>{escape(s.label)}</text>')
    if out:  # behind the entries, so a line under the legend does not cross its text
        out.insert(0, f'<rect x="{x - 4:.0f}" y="{_PAD_T + 3}" width="{width - _PAD_R - x:.0f}" '
                      f'height="18" fill="white" opacity="0.8"/>')
    return out


def _range(values: Sequence[np.ndarray]) -> tuple[float, float]:
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if len(v)]
    if not finite:
        return 0.0, 1.0
    return float(min(v.min() for v in finite)), float(max(v.max() for v in finite))


def line_chart(series: Sequence[Series], x_label: str, y_label: str,
               bands: Sequence[Band] = (), width: int = 760, height: int = 220,
               x_range: tuple[float, float] | None = None,
               y_floor: float | None = None) -> str:
    """Lines over a shared x axis, bands behind them; `y_floor` (e.g. 0 for a speed) keeps
    the y axis from starting above it."""
    x0, x1 = x_range or _range([s.x for s in series])
    y0, y1 = _range([s.y for s in series])
    if y_floor is not None:
        y0 = min(y0, y_floor)
    if y1 - y0 < 1e-6:
        y1 = y0 + 1.0
    ticks_y = nice_ticks(y0, y1, 5)
    y0, y1 = min(y0, ticks_y[0]), max(y1, ticks_y[-1])
    axes = _Axes(x0, x1, y0, y1, width, height, nice_ticks(x0, x1, 8), ticks_y)
    out = [f'<svg width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}">']
    for band in bands:
        left, right = axes.px(max(band.x0, x0)), axes.px(min(band.x1, x1))
        if right > left:
            out.append(f'<rect x="{left:.1f}" y="{_PAD_T}" width="{right - left:.1f}" '
                       f'height="{height - _PAD_T - _PAD_B}" fill="{band.colour}" '
                       f'opacity="0.35"><title>{escape(band.title)}</title></rect>')
    out += _frame(axes, x_label, y_label)
    out += [_polyline(axes, s.x, s.y, s.colour, s.dashed, s.label) for s in series]
    out += _legend(series, width)
    out.append("</svg>")
    return "\n".join(line for line in out if line)


@dataclass(frozen=True)
class Marker:
    """A labelled point on the plan (a mission item, the closest approach)."""

    north_m: float
    east_m: float
    label: str
    colour: str
    title: str = ""


def top_columns(voxels_ned: np.ndarray, resolution_m: float) -> np.ndarray:
    """(C, 3) north, east and the highest height of each occupied column: seen from above
    only the top of a column shows, and a wall costs one square, not one per voxel."""
    keys = np.floor(voxels_ned[:, :2] / resolution_m).astype(np.int64)
    heights = -voxels_ned[:, 2]
    order = np.lexsort((-heights, keys[:, 1], keys[:, 0]))  # each column's highest first
    keys, heights = keys[order], heights[order]
    first = np.ones(len(keys), bool)
    first[1:] = np.any(keys[1:] != keys[:-1], axis=1)
    return np.column_stack([(keys[first] + 0.5) * resolution_m, heights[first]])


def plan_view(track_ne: np.ndarray, voxels_ned: np.ndarray, resolution_m: float,
              markers: Sequence[Marker] = (), size: int = 620,
              extra_tracks: Sequence[tuple[np.ndarray, str, str]] = ()) -> str:
    """Top-down, north up, equal scale: occupied voxels as squares shaded by height (darker
    higher), the track as a line, markers as labelled circles. `track_ne` is (N, 2)
    north/east; `extra_tracks` are more (N, 2) lines with colour and label."""
    track_ne = np.asarray(track_ne, float).reshape(-1, 2)
    voxels = np.asarray(voxels_ned, float).reshape(-1, 3)
    pts = [track_ne, voxels[:, :2]] + [np.asarray(t, float).reshape(-1, 2)
                                       for t, _, _ in extra_tracks]
    pts.append(np.array([[m.north_m, m.east_m] for m in markers], float).reshape(-1, 2))
    allpts = np.vstack(pts)
    allpts = allpts[np.all(np.isfinite(allpts), axis=1)]
    if not len(allpts):
        allpts = np.zeros((1, 2))
    n0, e0 = allpts.min(axis=0) - 1.0
    n1, e1 = allpts.max(axis=0) + 1.0
    span = max(n1 - n0, e1 - e0)
    nc, ec = (n0 + n1) / 2, (e0 + e1) / 2
    axes = _Axes(ec - span / 2, ec + span / 2, nc - span / 2, nc + span / 2,
                 size, size - _PAD_L + _PAD_B + _PAD_T)
    ticks = nice_ticks(axes.x0, axes.x1, 7)
    axes = _Axes(axes.x0, axes.x1, axes.y0, axes.y1, axes.width, axes.height, ticks,
                 nice_ticks(axes.y0, axes.y1, 7))
    scale = (axes.width - _PAD_L - _PAD_R) / span
    out = [f'<svg width="{axes.width}" '
           f'height="{axes.height}" viewBox="0 0 {axes.width} {axes.height}">']
    out += _frame(axes, "east (m)", "north (m)")
    if len(voxels):
        side = max(resolution_m * scale, 1.0)
        columns = top_columns(voxels, resolution_m)
        heights = columns[:, 2]
        lo, hi = float(heights.min()), float(heights.max())
        cells = []
        for n, e, h in columns:
            shade = 200 - int(150 * (h - lo) / (hi - lo)) if hi > lo else 120
            cells.append(f'<rect x="{axes.px(e) - side / 2:.1f}" y="{axes.py(n) - side / 2:.1f}"'
                         f' width="{side:.1f}" height="{side:.1f}" '
                         f'fill="rgb({shade},{shade},{shade + 30})"/>')
        out.append('<g><title>occupied voxels (darker: higher)</title>' + "".join(cells) + "</g>")
    for line, colour, label in extra_tracks:
        line = np.asarray(line, float).reshape(-1, 2)
        out.append(_polyline(axes, line[:, 1], line[:, 0], colour, True, label))
    out.append(_polyline(axes, track_ne[:, 1], track_ne[:, 0], "#d62728", False, "track"))
    for m in markers:
        if not (math.isfinite(m.north_m) and math.isfinite(m.east_m)):
            continue
        x, y = axes.px(m.east_m), axes.py(m.north_m)
        out.append(f'<g><title>{escape(m.title or m.label)}</title>'
                   f'<circle cx="{x:.1f}" cy="{y:.1f}" r="5" fill="none" stroke="{m.colour}" '
                   f'stroke-width="2"/><text x="{x + 7:.1f}" y="{y - 6:.1f}" {_FONT} '
                   f'fill="{m.colour}">{escape(m.label)}</text></g>')
    out.append("</svg>")
    return "\n".join(line for line in out if line)


def timeline(bands: Sequence[Band], x_range: tuple[float, float], label: str,
             width: int = 760, height: int = 60) -> str:
    """A strip over time: each band a coloured stretch (the holds), the rest empty."""
    x0, x1 = x_range
    axes = _Axes(x0, x1, 0.0, 1.0, width, height, nice_ticks(x0, x1, 8), [])
    out = [f'<svg width="{width}" height="{height}" viewBox="0 0 {width} {height}">']
    for band in bands:
        left, right = axes.px(max(band.x0, x0)), axes.px(min(band.x1, x1))
        out.append(f'<rect x="{left:.1f}" y="{_PAD_T}" width="{max(right - left, 1.0):.1f}" '
                   f'height="{height - _PAD_T - _PAD_B}" fill="{band.colour}">'
                   f'<title>{escape(band.title)}</title></rect>')
    out += _frame(axes, label, "")
    out.append("</svg>")
    return "\n".join(out)
