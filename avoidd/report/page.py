"""The report page: one HTML document with its charts inline (SVG) and no script, style
sheet, font or image fetched from anywhere, so it opens offline and can be mailed as it is.
Pure: a FlightRecord and its figures in, text out.

Times on the page are seconds since the recording began; the header gives that moment in
UTC. The key figures are also in a JSON block (`<script type="application/json"
id="report-data">`, data, not code) for tools that compare flights.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Collection, Sequence
from html import escape

import numpy as np

from avoidd.report.figures import ReportFigures
from avoidd.report.flight import FlightRecord
from avoidd.report.svg import Band, Marker, Series, line_chart, plan_view, timeline

__all__ = ["render_page"]

MAX_PATHS = 200  # planned paths drawn on the plan, the latest
_HOLD_COLOUR = {"hold": "#f0a020", "stop": "#d62728"}
_SEVERITY = ("EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO", "DEBUG")
_STYLE = """
body { font-family: sans-serif; margin: 1.5em; max-width: 80em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; }
td.n { text-align: right; font-variant-numeric: tabular-nums; }
.note { color: #666; font-size: 0.9em; }
"""


def _f(value: float | None, digits: int = 2, unit: str = "") -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.{digits}f}{unit}"


def _table(head: list[str], rows: list[list[str]], numeric: Collection[int] = ()) -> str:
    """Cells are already escaped."""
    cells = "".join(f"<th>{escape(h)}</th>" for h in head)
    body = "".join(
        "<tr>" + "".join(f'<td class="n">{c}</td>' if i in numeric else f"<td>{c}</td>"
                         for i, c in enumerate(row)) + "</tr>" for row in rows)
    return f"<table><tr>{cells}</tr>{body}</table>"


def _section(ident: str, title: str, body: str) -> str:
    return f'<section id="{ident}"><h2>{escape(title)}</h2>\n{body}\n</section>'


def _bands(fig: ReportFigures, t0: float) -> list[Band]:
    return [Band(h.start_s - t0, (h.end_s if h.end_s is not None else fig.last_s) - t0,
                 _HOLD_COLOUR.get(h.action, "#f0a020"), f"{h.action}: {', '.join(h.reasons)}")
            for h in fig.holds]


def _summary(rec: FlightRecord, fig: ReportFigures, t0: float) -> str:
    replan_ms = [r.latency_s * 1000 for r in fig.replans if r.latency_s is not None]
    hold_s = sum(h.duration_s(fig.last_s) for h in fig.holds)
    rows = [
        ["flights (armed to disarmed)", str(len(fig.flights))],
        ["flight time", _f(fig.flight_time_s, 1, " s")],
        ["distance flown", _f(fig.distance_m, 1, " m")],
        ["top speed", _f(fig.max_speed_m_s, 2, " m/s")],
        ["highest, above the EKF origin", _f(fig.max_altitude_m, 2, " m")],
        ["paths flown / replans", f"{fig.paths} / {len(fig.replans)}"],
        ["replan latency, median / max",
         f"{_f(float(np.median(replan_ms)), 0)} / {_f(max(replan_ms), 0)} ms"
         if replan_ms else "-"],
        ["brakes / planning failures", f"{len(fig.brakes)} / {len(fig.failures)}"],
        ["holds (total time)", f"{len(fig.holds)} ({_f(hold_s, 1, ' s')})"],
        ["closest approach to mapped obstacles",
         _f(fig.map_closest[0], 2, " m") if fig.map_closest else "no map"],
    ]
    if fig.true_closest is not None:
        rows.append(["closest approach to the true world (simulator)",
                     _f(fig.true_closest[0], 2, " m")])
    rows.append(["STATUSTEXT lines", str(len(fig.texts))])
    flights = "".join(f"<li>armed {_f(a - t0, 1)} s, disarmed {_f(b - t0, 1)} s</li>"
                      for a, b in fig.flights)
    return _table(["", ""], rows, {1}) + (f"<ul>{flights}</ul>" if flights else "")


def _plan(rec: FlightRecord, fig: ReportFigures, true_track: bool) -> str:
    track_ne = rec.track[:, 1:3]
    voxels = rec.map.occupied_ned if rec.map is not None else np.zeros((0, 3))
    resolution = rec.map.resolution_m if rec.map is not None else 0.1
    markers = [Marker(p.target_ned[0], p.target_ned[1], f"#{p.seq}", "#1f77b4",
                      f"item {p.seq} ({p.kind}): passed {_f(p.closest_m)} m from it")
               for p in fig.items if p.target_ned is not None]
    if fig.map_closest is not None:
        d, _, where = fig.map_closest
        markers.append(Marker(where[0], where[1], f"{d:.2f} m", "#9467bd",
                              "closest approach to the mapped obstacles"))
    paths = [e for e in rec.events if e.get("kind") == "path" and e.get("points")]
    extra = [(np.asarray(e["points"], float)[:, :2], "#ff7f0e" if e.get("replan") else "#8fb8de",
              f"{'replan' if e.get('replan') else 'path'} at {e['t_s'] - rec.first_s:.1f} s: "
              f"{e.get('reason', '')}") for e in paths[-MAX_PATHS:]]
    if true_track:
        extra.append((rec.true_track[:, 1:3], "#2ca02c", "true track"))
    note = ("Grey squares: every voxel the map held occupied at some time (darker: higher; "
            "the ground at take-off height left out). Red: the track (LOCAL_POSITION_NED)"
            + ("; green dashes: the simulator's true track" if true_track else "")
            + ". Dashes: the paths planned (light blue), the replans (orange)"
            + (f", the last {MAX_PATHS} of {len(paths)}" if len(paths) > MAX_PATHS else "")
            + ". Blue circles: mission items.")
    if rec.map is None:
        note += " No map: the recording holds no depth frames."
    return plan_view(track_ne, voxels, resolution, markers, extra_tracks=extra) + \
        f'<p class="note">{escape(note)}</p>'


def _over_time(rec: FlightRecord, fig: ReportFigures, t0: float) -> str:
    t = rec.track[:, 0] - t0
    x_range = (0.0, max(fig.last_s - t0, 1.0))
    bands = _bands(fig, t0)
    alt = [Series(t, -rec.track[:, 3], "altitude", "#1f77b4")]
    if len(rec.true_track):
        alt.append(Series(rec.true_track[:, 0] - t0, -rec.true_track[:, 3], "true", "#2ca02c",
                          dashed=True))
    horizontal = np.hypot(rec.track[:, 4], rec.track[:, 5])
    speed = [Series(t, horizontal, "horizontal", "#d62728"),
             Series(t, -rec.track[:, 6], "climb", "#7f7f7f", dashed=True)]
    return (line_chart(alt, "time (s)", "altitude (m)", bands, x_range=x_range, y_floor=0.0)
            + line_chart(speed, "time (s)", "speed (m/s)", bands, x_range=x_range)
            + '<p class="note">Shaded: holds (amber) and streaming stopped (red).</p>')


def _health(fig: ReportFigures, t0: float) -> str:
    x_range = (0.0, max(fig.last_s - t0, 1.0))
    rows = [[_f(h.start_s - t0, 1), _f(h.duration_s(fig.last_s), 1)
             + ("" if h.end_s is not None else " (still on)"), escape(h.action),
             escape(", ".join(h.reasons))] for h in fig.holds]
    armed = [Band(a - t0, b - t0, "#cfe8cf", "armed") for a, b in fig.flights]
    body = timeline(armed + _bands(fig, t0), x_range, "time (s)") + (
        '<p class="note">Green: armed; amber: holding; red: streaming stopped.</p>')
    if rows:
        body += _table(["start (s)", "lasted (s)", "action", "reasons"], rows, {0, 1})
    else:
        body += "<p>No hold: every input stayed fresh.</p>"
    return body


def _planning(fig: ReportFigures, t0: float) -> str:
    rows = [[_f(r.t_s - t0, 2), escape(r.reason),
             _f(r.latency_s * 1000, 0) if r.latency_s is not None else "not flown"]
            for r in fig.replans]
    body = (_table(["at (s)", "why", "latency to its first setpoint (ms)"], rows, {0, 2})
            if rows else "<p>No replan: every path was flown as first planned.</p>")
    if fig.brakes:
        body += "<h3>Brakes</h3>" + _table(
            ["at (s)", "latency from the map (ms)"],
            [[_f(t - t0, 2), _f(lat * 1000, 0)] for t, lat in fig.brakes], {0, 1})
    if fig.failures:
        body += "<h3>Planning failures</h3>" + _table(
            ["at (s)", "what"], [[_f(t - t0, 2), escape(w)] for t, w in fig.failures], {0})
    return body + ('<p class="note">Latency runs from the map that showed the block to the '
                   'first setpoint of the new path (or to the brake).</p>')


def _clearance(rec: FlightRecord, fig: ReportFigures, t0: float,
               true_clearance: np.ndarray | None) -> str:
    series = []
    if rec.map is not None and len(rec.map.samples):
        s = rec.map.samples
        series.append(Series(s[:, 0] - t0, s[:, 1], "centre to the map", "#9467bd"))
    if true_clearance is not None and len(true_clearance):
        series.append(Series(true_clearance[:, 0] - t0, true_clearance[:, 1],
                             "airframe to the true world", "#2ca02c", dashed=True))
    lines = []
    if fig.map_closest is not None:
        d, at, where = fig.map_closest
        lines.append(f"Closest to a mapped obstacle: {d:.2f} m at {at - t0:.1f} s, at N "
                     f"{where[0]:.1f} E {where[1]:.1f} m, {-where[2]:.1f} m up.")
    else:
        lines.append("No mapped obstacle: the recording holds no depth frames, or nothing "
                     "was seen.")
    if fig.true_closest is not None:
        d, at = fig.true_closest
        lines.append(f"Closest to the true world (the airframe box against every obstacle): "
                     f"{d:.2f} m at {at - t0:.1f} s.")
    chart = line_chart(series, "time (s)", "clearance (m)", _bands(fig, t0),
                       x_range=(0.0, max(fig.last_s - t0, 1.0)), y_floor=0.0) if series else ""
    return chart + "".join(f"<p>{escape(line)}</p>" for line in lines) + (
        '<p class="note">To the map: from the vehicle\'s position to the nearest occupied '
        'voxel centre in the map of that moment, the ground at take-off height left out.</p>')


def _mission(fig: ReportFigures) -> str:
    if fig.mission_problem is not None:
        return f"<p>{escape(fig.mission_problem)}</p>"

    def where(p) -> str:
        if p.target_ned is None:
            return "-"
        n, e, d = p.target_ned
        up = f"{_f(-d, 1)} m up"
        return up if not (math.isfinite(n) and math.isfinite(e)) else \
            f"N {_f(n, 1)} E {_f(e, 1)}, {up}"

    rows = [[str(p.seq), escape(p.kind), where(p) if p.target_ned or p.kind != "land"
             else "where the vehicle is", _f(p.closest_m),
             _f(p.at_s - fig.first_s, 1) if p.at_s is not None else "-"] for p in fig.items]
    return _table(["item", "kind", "target (local NED)", "closest pass (m)", "at (s)"], rows,
                  {0, 3, 4}) + ('<p class="note">A take-off by its height alone, when the '
                                'vehicle first got there; the home item (0) is not listed.'
                                '</p>')


def _texts(fig: ReportFigures, t0: float) -> str:
    if not fig.texts:
        return "<p>None.</p>"
    rows = [[_f(x.t_s - t0, 2), "avoidd" if x.ours else "received",
             _SEVERITY[x.severity] if 0 <= x.severity < len(_SEVERITY) else str(x.severity),
             escape(x.text)] for x in fig.texts]
    return _table(["at (s)", "from", "severity", "text"], rows, {0})


def _data(fig: ReportFigures) -> str:
    data = {
        "flights": len(fig.flights), "flight_time_s": round(fig.flight_time_s, 3),
        "distance_m": round(fig.distance_m, 3), "max_speed_m_s": round(fig.max_speed_m_s, 3),
        "holds": len(fig.holds), "replans": len(fig.replans), "paths": fig.paths,
        "replan_latencies_s": [r.latency_s for r in fig.replans],
        "brakes": len(fig.brakes), "failures": len(fig.failures),
        "map_closest_m": fig.map_closest[0] if fig.map_closest else None,
        "true_closest_m": fig.true_closest[0] if fig.true_closest else None,
        "items": [{"seq": p.seq, "kind": p.kind, "closest_m": p.closest_m}
                  for p in fig.items],
        "statustexts": len(fig.texts),
    }
    text = json.dumps(data).replace("</", "<\\/")
    return f'<script type="application/json" id="report-data">{text}</script>'


def render_page(rec: FlightRecord, fig: ReportFigures, title: str,
                true_clearance: np.ndarray | None = None, notes: Sequence[str] = ()) -> str:
    t0 = rec.first_s
    started = time.strftime("%Y-%m-%d %H:%M:%S UTC",
                            time.gmtime(t0 + rec.clock_to_wall_s))
    true_track = len(rec.true_track) > 0
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{escape(title)}</h1>",
        f'<p>Recording began {started}; times below are seconds since then.</p>',
        "".join(f'<p class="note">{escape(n)}</p>' for n in notes),
        _section("summary", "Summary", _summary(rec, fig, t0)),
        _section("track", "Track over the map, from above", _plan(rec, fig, true_track)),
        _section("altitude-speed", "Altitude and speed", _over_time(rec, fig, t0)),
        _section("health", "Health: holds and their causes", _health(fig, t0)),
        _section("replans", "Replans and their latencies", _planning(fig, t0)),
        _section("clearance", "Closest approach to obstacles",
                 _clearance(rec, fig, t0, true_clearance)),
        _section("mission", "Mission items and how close each was passed", _mission(fig)),
        _section("statustext", "STATUSTEXT", _texts(fig, t0)),
        _data(fig), "</body></html>",
    ]
    return "\n".join(parts) + "\n"
