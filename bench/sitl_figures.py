"""Sans-I/O: the figures read from an autopilot's responses to bench/sitl_probes.py's probes,
and the tolerances within which the simulator's must be SITL's (the README's table), kept
apart from the script so a test can check them on traces of known shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

ALT_M = 2.0
STEP_M = 3.0
SPEED_M_S = 2.0
REST_SPEED_M_S = 0.1
MOTION_PROBES = ("step", "ramp", "brake", "guid_timeout", "loiter")

# (probe, figure) -> tolerance, in the figure's unit: what "the simulator matches SITL" means.
# Times within 0.5 s (0.3 s for the rise, 0.1 s for the start delay, 0.05 s for the report
# lag), distances within 0.3 m (0.1 m where a position
# target is held, 0.5 m where a coast or a mode's braking ends), speeds within 0.3 m/s; rates
# within 1 Hz, the same message types; arming within 5 s. Five SITL runs agreed within half
# of these.
TOLERANCES: dict[tuple[str, str], float] = {
    ("rates", "heartbeat_hz"): 0.3,
    ("rates", "local_position_ned_hz"): 1.0,
    ("rates", "attitude_hz"): 1.0,
    ("rates", "other_types"): 0.0,
    ("param_set", "answered"): 0.0,
    ("arming", "arm_s"): 5.0,
    ("step", "delay_s"): 0.1,
    ("step", "rise_s"): 0.3,
    ("step", "overshoot_m"): 0.3,
    ("step", "rest_s"): 0.5,
    ("step", "rest_m"): 0.1,
    ("step", "peak_m_s"): 0.3,
    ("ramp", "lag_m"): 0.3,
    ("ramp", "overshoot_m"): 0.3,
    ("ramp", "rest_s"): 0.5,
    ("ramp", "rest_m"): 0.1,
    ("ramp", "peak_m_s"): 0.3,
    ("brake", "delay_s"): 0.1,
    ("brake", "report_lag_s"): 0.05,
    ("brake", "rise_s"): 0.3,
    ("brake", "stop_m"): 0.3,
    ("brake", "rest_s"): 0.5,
    ("brake", "peak_m_s"): 0.3,
    ("guid_timeout", "rest_m"): 0.5,
    ("guid_timeout", "overshoot_m"): 0.5,
    ("guid_timeout", "rest_s"): 0.5,
    ("guid_timeout", "peak_m_s"): 0.3,
    ("loiter", "stop_m"): 0.5,
    ("loiter", "rest_s"): 0.5,
    ("loiter", "peak_m_s"): 0.3,
    ("loiter", "height_m"): 0.3,
}


@dataclass(frozen=True)
class Sample:
    t_s: float  # arrival, on the driver's clock
    n: float
    e: float
    d: float
    vn: float
    ve: float
    vd: float
    boot_s: float = math.nan  # time_boot_ms, on the autopilot's clock


@dataclass
class ProbeTrace:
    """One motion probe: where it started, its axis, and the times (from its start) that
    its figures are read against."""

    name: str
    start_s: float
    origin: tuple[float, float]
    axis: float  # +1 north, -1 south
    events: dict[str, float] = field(default_factory=dict)
    samples: list[Sample] = field(default_factory=list)
    truth: list[tuple[float, float, float]] = field(default_factory=list)  # SIM_STATE t, vn, ve

    def along(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t from the start, distance along the axis from the origin, horizontal speed)."""
        s = self.samples
        t = np.array([x.t_s - self.start_s for x in s])
        x = np.array([(p.n - self.origin[0]) * self.axis for p in s])
        v = np.array([math.hypot(p.vn, p.ve) for p in s])
        return t, x, v

    def downsampled(self, hz: float = 10.0) -> list[list[float]]:
        """[t, along, speed] at about `hz`, rounded: SITL's trace kept as test data."""
        t, x, v = self.along()
        out, next_t = [], 0.0
        for ti, xi, vi in zip(t, x, v, strict=True):
            if ti + 1e-6 >= next_t:
                out.append([round(float(ti), 2), round(float(xi), 3), round(float(vi), 3)])
                next_t = ti + 1.0 / hz
        return out


def version_text(sw_version: int | None) -> str | None:
    """AUTOPILOT_VERSION.flight_sw_version as "4.7.0-dev" (ArduPilot: major, minor, patch,
    then the release type: 0 dev, 255 official)."""
    if sw_version is None:
        return None
    kind = {0: "dev", 64: "alpha", 128: "beta", 192: "rc", 255: "official"}
    v = sw_version
    return f"{v >> 24}.{(v >> 16) & 255}.{(v >> 8) & 255}-{kind.get(v & 255, str(v & 255))}"


def _first(t: np.ndarray, mask: np.ndarray) -> float | None:
    hits = np.flatnonzero(mask)
    return float(t[hits[0]]) if hits.size else None


def rest_after(t: np.ndarray, v: np.ndarray, since_s: float) -> float | None:
    """Seconds after `since_s` until the speed falls below REST_SPEED_M_S for good."""
    moving = np.flatnonzero((v >= REST_SPEED_M_S) & (t >= since_s))
    later = t[t >= since_s]
    if not later.size:
        return None
    if not moving.size:
        return 0.0
    if moving[-1] + 1 >= t.size:
        return None  # still moving at the end
    return float(t[moving[-1] + 1] - since_s)


def _at(t: np.ndarray, x: np.ndarray, when_s: float) -> float:
    return float(np.interp(when_s, t, x))


def report_lag_s(trace: ProbeTrace, longest_s: float = 0.5) -> float | None:
    """How late the reported velocity (LOCAL_POSITION_NED) follows the true one (SIM_STATE):
    the shift, in 10 ms steps, that best lays the true speed along the axis onto the
    reported one. A lag here moves every figure read from the estimate, not the airframe."""
    if len(trace.truth) < 10 or len(trace.samples) < 10:
        return None
    tt = np.array([x[0] for x in trace.truth])
    vt = np.array([x[1] * trace.axis for x in trace.truth])
    te = np.array([p.t_s for p in trace.samples])
    ve = np.array([p.vn * trace.axis for p in trace.samples])
    keep = te >= tt[0] + longest_s
    shifts = np.arange(0.0, longest_s + 1e-9, 0.01)
    errors = [float(np.mean((ve[keep] - np.interp(te[keep] - sh, tt, vt)) ** 2))
              for sh in shifts]
    return float(shifts[int(np.argmin(errors))])


def figures(trace: ProbeTrace) -> dict[str, float | None]:
    """The probe's figures: delay (to 0.2 m/s), rise time to 90 %, overshoot, time to
    rest, where it rests (from the probe's reference point), peak speed."""
    t, x, v = trace.along()
    if t.size < 2:
        return {}
    ev = trace.events
    peak = round(float(v.max()), 3)
    name = trace.name
    out: dict[str, float | None]
    if name == "step":
        out = {"delay_s": _first(t, v >= 0.1 * SPEED_M_S),
               "rise_s": _first(t, x >= 0.9 * STEP_M), "overshoot_m": float(x.max() - STEP_M),
               "rest_s": rest_after(t, v, 0.0), "rest_m": float(x[-1] - STEP_M)}
    elif name == "ramp":
        end = SPEED_M_S * ev["stop"]
        out = {"lag_m": end - _at(t, x, ev["stop"]), "overshoot_m": float(x.max() - end),
               "rest_s": rest_after(t, v, ev["stop"]), "rest_m": float(x[-1] - end)}
    elif name == "guid_timeout":
        end = ev["last_target_m"]
        out = {"overshoot_m": float(x.max() - end), "rest_s": rest_after(t, v, ev["stop"]),
               "rest_m": float(x[-1] - end)}
    else:  # brake, loiter: from where the stop began
        out = {"stop_m": float(x[-1] - _at(t, x, ev["stop"])),
               "rest_s": rest_after(t, v, ev["stop"])}
        if name == "brake":
            out["report_lag_s"] = report_lag_s(trace)
            out["delay_s"] = _first(t, v >= 0.1 * SPEED_M_S)
            out["rise_s"] = _first(t, v >= 0.9 * SPEED_M_S)
        else:  # the most its height strayed from ALT_M, RC3 at mid
            out["height_m"] = max(abs(-p.d - ALT_M) for p in trace.samples)
    out["peak_m_s"] = peak
    return {k: (None if val is None else round(val, 3)) for k, val in out.items()}
