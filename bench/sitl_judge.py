"""Figures of flights flown on ArduPilot SITL (bench/sitl.py), from their true tracks: the
scenario suite's verdict (avoidd.sim.scenario.judge_track), how fast a pilot's LOITER stops
the vehicle and how far it goes after the daemon is killed. No I/O."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from avoidd.sim.scenario import TrackVerdict
from avoidd.sim.track import TrackSample

AT_REST_M_S = 0.1  # as the fault suite calls a vehicle at rest
KINDS = ("mission", "takeover", "kill9")


def speed_m_s(s: TrackSample) -> float:
    return math.hypot(s.vn_m_s, s.ve_m_s)


def stop_time_s(track: Sequence[TrackSample], since_s: float) -> float | None:
    """Seconds from `since_s` until the vehicle is first at rest after it, None if never."""
    for s in track:
        if s.t_s >= since_s and speed_m_s(s) < AT_REST_M_S:
            return s.t_s - since_s
    return None


def estimate_error_m(estimates: Sequence[tuple[float, Sequence[float], Sequence[float]]]
                     ) -> float | None:
    """Largest horizontal distance between the EKF's position and the true one: the camera
    renders from the EKF's, so the daemon cannot see this error and keeps its margin from
    obstacles where the EKF puts the vehicle, not where it is."""
    if not estimates:
        return None
    return max(math.hypot(e[0] - t[0], e[1] - t[1]) for _, e, t in estimates)


@dataclass(frozen=True)
class Overshoot:
    speed_m_s: float  # at the kill
    furthest_m: float  # largest horizontal distance from the kill point afterwards
    rest_m: float  # the distance where the track ends


def overshoot(track: Sequence[TrackSample], kill_s: float) -> Overshoot | None:
    """How far the vehicle went from where it was at `kill_s` (the last sample before it)."""
    before = [s for s in track if s.t_s <= kill_s]
    after = [s for s in track if s.t_s > kill_s]
    if not before or not after:
        return None
    at = before[-1]

    def away(s: TrackSample) -> float:
        return math.hypot(s.north_m - at.north_m, s.east_m - at.east_m)

    return Overshoot(speed_m_s(at), max(away(s) for s in after), away(after[-1]))


@dataclass
class SitlRun:
    """One flight on SITL: a world's mission flown to the end, the same with the pilot taking
    over on the way, or one whose daemon is killed."""

    world: str
    kind: str  # one of KINDS
    finished: bool  # the daemon said the mission finished and the vehicle landed, disarmed
    verdict: TrackVerdict | None
    takeover_stop_s: float | None = None
    kill: Overshoot | None = None
    kill_bound_m: float | None = None  # the README's bound at the speed of the kill
    orphans: int | None = None  # the killed daemon's children still alive a second later
    ekf_error_m: float | None = None  # estimate_error_m
    error: str = ""


def row(r: SitlRun) -> str:
    """One line for a terminal."""
    v = r.verdict
    parts = [f"{r.world:<16} {r.kind:<8}", "finished" if r.finished else "UNFINISHED"]
    if v is not None and not v.clearance.samples:
        parts.append("never airborne")
    elif v is not None:
        parts += ["HIT" if v.clearance.collided else "no hit", f"clear {v.clearance.min_m:.2f} m",
                  f"path/opt {v.path_ratio:.3f}", f"mission {v.mission_s:.1f} s"]
    if r.takeover_stop_s is not None:
        parts.append(f"LOITER stop {r.takeover_stop_s:.2f} s")
    if r.kill is not None:
        parts.append(f"kill at {r.kill.speed_m_s:.2f} m/s: furthest {r.kill.furthest_m:.2f} m, "
                     f"rest {r.kill.rest_m:.2f} m (bound {r.kill_bound_m or math.nan:.2f} m)")
    if r.orphans is not None:
        parts.append(f"children left {r.orphans}")
    if r.ekf_error_m is not None:
        parts.append(f"EKF off by up to {r.ekf_error_m:.2f} m")
    if r.error:
        parts.append(r.error)
    return "  ".join(parts)


def summary(runs: Sequence[SitlRun]) -> dict:
    """The JSON figures: `runs` and `finished` count the flights meant to finish (every
    kind but kill9); collisions and clearance are over every flight, the killed one too."""
    meant = [r for r in runs if r.kind != "kill9"]
    judged = [r.verdict for r in runs if r.verdict is not None and r.verdict.clearance.samples]
    stops = [r.takeover_stop_s for r in runs if r.takeover_stop_s is not None]
    kills = [r.kill.furthest_m for r in runs if r.kill is not None]
    return {
        "runs": len(meant),
        "finished": sum(r.finished for r in meant),
        "collisions": sum(v.clearance.collided for v in judged),
        "min_clearance_m": _rounded(min((v.clearance.min_m for v in judged), default=None)),
        "takeover_stop_s": _rounded(max(stops, default=None)),
        "kill9_overshoot_m": _rounded(max(kills, default=None)),
        "per_flight": [_flight(r) for r in runs],
    }


def _flight(r: SitlRun) -> dict:
    v = r.verdict
    out: dict = {"world": r.world, "kind": r.kind, "finished": r.finished}
    if v is not None and v.clearance.samples:
        out.update(collided=v.clearance.collided, min_clearance_m=_rounded(v.clearance.min_m),
                   path_ratio=_rounded(v.path_ratio), mission_s=_rounded(v.mission_s))
    if r.takeover_stop_s is not None:
        out["takeover_stop_s"] = _rounded(r.takeover_stop_s)
    if r.kill is not None:
        out.update(kill_speed_m_s=_rounded(r.kill.speed_m_s), kill_furthest_m=_rounded(
            r.kill.furthest_m), kill_rest_m=_rounded(r.kill.rest_m),
            kill_bound_m=_rounded(r.kill_bound_m))
    if r.orphans is not None:
        out["orphans"] = r.orphans
    if r.ekf_error_m is not None:
        out["ekf_error_m"] = _rounded(r.ekf_error_m)
    if r.error:
        out["error"] = r.error
    return out


def _rounded(x: float | None) -> float | None:
    return round(x, 3) if x is not None and math.isfinite(x) else None
