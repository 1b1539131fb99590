"""The report's numbers from a FlightRecord, pure: what the page prints and draws.

- holds: from the daemon's health events, each hold from its first reason to the next
  "ok", with every reason seen in between; a hold still on at the end ends there.
- replans: each replanned path (its reason), with the latency to its first setpoint when
  it was flown (the latency runs from the map that showed the block); brakes and planning
  failures beside them.
- mission items: each item's target in local NED (placed as the daemon places it, from
  the EKF origin and home) and the closest the track came to it, in 3D; a take-off by how
  far below its height the vehicle stayed, at the first moment it got there (or at its
  highest); a landing where the vehicle is has no place.
- closest approach to the map: the smallest of the replay's samples of distance to the
  nearest occupied voxel.
- true clearance: given (from the simulator's world), its smallest value and when.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from avoidd.mission.steps import Frame, Land, MissionError, Takeoff, Waypoint, to_steps
from avoidd.report.flight import FlightRecord, Text

__all__ = ["Hold", "ItemPass", "Replan", "ReportFigures", "figures"]


@dataclass(frozen=True)
class Hold:
    start_s: float
    end_s: float | None  # None: still holding when the recording ends
    action: str  # "hold" or "stop"
    reasons: tuple[str, ...]

    def duration_s(self, last_s: float) -> float:
        return (self.end_s if self.end_s is not None else last_s) - self.start_s


@dataclass(frozen=True)
class Replan:
    t_s: float
    reason: str
    latency_s: float | None  # to the first setpoint flown; None: never flown (replaced)


@dataclass(frozen=True)
class ItemPass:
    seq: int
    kind: str
    target_ned: tuple[float, float, float] | None  # None: no place (a take-off, RTL)
    closest_m: float | None  # None: nothing to measure against
    at_s: float | None


@dataclass
class ReportFigures:
    first_s: float
    last_s: float
    flights: list[tuple[float, float]]
    flight_time_s: float
    distance_m: float
    max_speed_m_s: float
    max_altitude_m: float  # above the EKF origin
    holds: list[Hold] = field(default_factory=list)
    replans: list[Replan] = field(default_factory=list)
    paths: int = 0  # every path flown, replans included
    brakes: list[tuple[float, float]] = field(default_factory=list)  # (t_s, latency_s)
    failures: list[tuple[float, str]] = field(default_factory=list)  # (t_s, kind: detail)
    items: list[ItemPass] = field(default_factory=list)
    mission_problem: str | None = None
    map_closest: tuple[float, float, tuple[float, float, float]] | None = None  # d, t, NED
    true_closest: tuple[float, float] | None = None  # d, t
    texts: list[Text] = field(default_factory=list)


def holds_of(events: list[dict]) -> list[Hold]:
    out: list[Hold] = []
    start, action, reasons = None, "", []
    for e in (e for e in events if e.get("kind") == "health"):
        if e.get("action") == "ok":
            if start is not None:
                out.append(Hold(start, e["t_s"], action, tuple(reasons)))
            start, reasons = None, []
            continue
        if start is None:
            start, action = e["t_s"], e.get("action", "hold")
        elif e.get("action") == "stop":
            action = "stop"  # the worst rung the hold reached
        for r in e.get("reasons", []):
            if _reason_name(r) not in {_reason_name(x) for x in reasons}:
                reasons.append(r)
    if start is not None:
        out.append(Hold(start, None, action, tuple(reasons)))
    return out


def _reason_name(text: str) -> str:
    """A reason without its age ("camera lost 1.60 s" -> "camera lost")."""
    words = text.split()
    while words and (words[-1] == "s" or _number(words[-1])):
        words.pop()
    return " ".join(words)


def _number(word: str) -> bool:
    try:
        float(word.lstrip(">"))
    except ValueError:
        return False
    return True


def replans_of(events: list[dict]) -> list[Replan]:
    """Each replanned path with the latency of the first replan flown after it (a replan
    replaced before it was flown gets none)."""
    out: list[Replan] = []
    for e in events:
        kind = e.get("kind")
        if kind == "path" and e.get("replan"):
            out.append(Replan(e["t_s"], str(e.get("reason", "")), None))
        elif kind == "replan_flown" and out and out[-1].latency_s is None:
            last = out[-1]
            out[-1] = Replan(last.t_s, last.reason, float(e["latency_s"]))
    return out


def item_passes(rec: FlightRecord) -> tuple[list[ItemPass], str | None]:
    """Each mission item after home with the closest pass; a problem line instead when the
    mission or where it sits is unknown."""
    if not rec.mission:
        return [], "no mission download in the recording"
    if rec.origin is None or rec.home is None:
        return [], "the recording has no GPS_GLOBAL_ORIGIN or HOME_POSITION: items not placed"
    try:
        steps = to_steps(rec.mission, Frame(rec.origin, rec.home))
    except MissionError as err:
        return [], f"mission not placed: {err}"
    track = rec.track
    pos, t = track[:, 1:4], track[:, 0]
    out = []
    for step in steps:
        kind = type(step).__name__.lower()
        target = getattr(step, "position", None)
        closest = at = None
        if isinstance(step, Takeoff) and len(track):
            want_down = rec.origin.alt_m - rec.home.alt_m - step.altitude_m
            reached = np.flatnonzero(pos[:, 2] <= want_down)
            i = int(reached[0]) if len(reached) else int(np.argmin(pos[:, 2]))
            closest, at = float(abs(pos[i, 2] - want_down)), float(t[i])
            target = (math.nan, math.nan, want_down)
        elif isinstance(step, Waypoint | Land) and target is not None and len(track):
            want = np.asarray(target, float)
            axes = np.isfinite(want)  # a keep-horizontal item: its height alone
            miss = np.linalg.norm(pos[:, axes] - want[axes], axis=1)
            i = int(np.argmin(miss))
            closest, at = float(miss[i]), float(t[i])
        out.append(ItemPass(step.seq, kind, None if target is None else
                            tuple(float(v) for v in target), closest, at))
    return out, None


def _airborne_track(rec: FlightRecord) -> np.ndarray:
    track = rec.track
    if not rec.flights:
        return track[:0]
    keep = np.zeros(len(track), bool)
    for a, b in rec.flights:
        keep |= (track[:, 0] >= a) & (track[:, 0] <= b)
    return track[keep]


def figures(rec: FlightRecord, true_clearance: np.ndarray | None = None) -> ReportFigures:
    """`true_clearance`: (T, 2) t_s and distance to the true world, for a simulated flight."""
    flying = _airborne_track(rec)
    steps = np.diff(flying[:, 1:4], axis=0) if len(flying) > 1 else np.zeros((0, 3))
    # Only consecutive samples of one flight count towards the distance.
    gaps = np.diff(flying[:, 0]) < 1.0 if len(flying) > 1 else np.zeros(0, bool)
    speed = np.linalg.norm(rec.track[:, 4:7], axis=1) if len(rec.track) else np.zeros(0)
    items, problem = item_passes(rec)
    fig = ReportFigures(
        first_s=rec.first_s, last_s=rec.last_s, flights=rec.flights,
        flight_time_s=sum(b - a for a, b in rec.flights),
        distance_m=float(np.linalg.norm(steps[gaps], axis=1).sum()),
        max_speed_m_s=float(speed.max()) if len(speed) else 0.0,
        max_altitude_m=float(-rec.track[:, 3].min()) if len(rec.track) else 0.0,
        holds=holds_of(rec.events), replans=replans_of(rec.events),
        paths=sum(1 for e in rec.events if e.get("kind") == "path"),
        brakes=[(e["t_s"], float(e["latency_s"])) for e in rec.events
                if e.get("kind") == "brake"],
        failures=[(e["t_s"], f"{e.get('failure', '')}: {e.get('detail', '')}".rstrip(": "))
                  for e in rec.events if e.get("kind") == "failure"],
        items=items, mission_problem=problem, texts=list(rec.texts))
    if rec.map is not None and len(rec.map.samples):
        s = rec.map.samples
        finite = np.isfinite(s[:, 1])
        if finite.any():
            i = int(np.flatnonzero(finite)[np.argmin(s[finite, 1])])
            fig.map_closest = (float(s[i, 1]), float(s[i, 0]), tuple(map(float, s[i, 2:5])))
    if true_clearance is not None and len(true_clearance):
        i = int(np.argmin(true_clearance[:, 1]))
        fig.true_closest = (float(true_clearance[i, 1]), float(true_clearance[i, 0]))
    return fig
