"""Sans-I/O: the scripted inputs bench/sim_vs_sitl.py sends to an autopilot (ArduPilot SITL
or the project's simulator), so both vehicles are measured by the same code (the figures:
bench/sitl_figures.py), and a test can fly the simulator through it in memory.

A ProbeDriver is fed every message the vehicle sends (`observe`) and asked POLL_HZ times a
second what to send (`poll`), both with the caller's clock. As a ground station would, it
first only listens (which messages come unasked), then asks for LOCAL_POSITION_NED and
SIM_STATE, selects GUIDED and arms until the vehicle lets it (boot to armable), sets
GUID_TIMEOUT with PARAM_SET, takes off to ALT_M, then runs the motion probes one after
another, each from rest along its own axis (north or south, so the vehicle stays near home):
- step: a position target STEP_M ahead;
- ramp: a position+velocity target moving at SPEED_M_S for MOVE_S, then still;
- brake: a velocity target of SPEED_M_S for MOVE_S, then zero;
- guid_timeout: the ramp's moving target, then silence (GUID_TIMEOUT expiry with the
  velocity feed-forward in the last target);
- loiter: the velocity target, then LOITER with RC1-4 at mid (RC_CHANNELS_OVERRIDE).
Figures are along the probe's axis from where it started, on LOCAL_POSITION_NED (the
estimate both autopilots report); SIM_STATE (the true state) only tells how late that is.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterator

from avoidd.mavlink.codec import Codec, MAVLinkMessage, mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.sim.options import SimOptions
from avoidd.sim.vehicle import SimVehicle
from bench.sitl_figures import (
    ALT_M,
    MOTION_PROBES,
    REST_SPEED_M_S,
    SPEED_M_S,
    STEP_M,
    ProbeTrace,
    Sample,
    figures,
    version_text,
)

POLL_HZ = 20.0
STREAM_HZ = 20.0  # LOCAL_POSITION_NED, once asked
RATES_WINDOW_S = 5.0  # listened to before anything is asked
MOVE_S = 3.0
GUID_TIMEOUT_S = 0.5
SETTLE_S = 2.0
ARM_WITHIN_S = 120.0
POSITION_ONLY = 3576  # MAVLink: POSITION_TARGET_TYPEMASK, x/y/z used
POS_VEL = 3520
VELOCITY_ONLY = 3527
GCS = (255, 190)
TARGET = (1, 1)
RC_MID = 1500
RC_IGNORE = 65535


class ProbeFailed(RuntimeError):
    """A step of the script did not happen in time; one line saying which."""


class ProbeDriver:
    """The scripted ground station; `figures` holds per-probe results as they come."""

    def __init__(self, probes: tuple[str, ...] = MOTION_PROBES,
                 guid_timeout_s: float = GUID_TIMEOUT_S) -> None:
        self.mav = mavlink.MAVLink(None, *GCS)
        self.now = 0.0
        self.probes = probes
        self.guid_timeout_s = guid_timeout_s
        self.figures: dict[str, dict[str, float | None]] = {}
        self.traces: dict[str, ProbeTrace] = {}
        self.sw_version: int | None = None  # AUTOPILOT_VERSION.flight_sw_version
        self.git_hash: str | None = None  # AUTOPILOT_VERSION.flight_custom_version
        self.error: str | None = None
        self.done = False
        self.mode: int | None = None
        self.armed = False
        self.pos: Sample | None = None
        self._boot: tuple[float, float] | None = None  # (arrival, time_boot_ms s), last seen
        self._first_heartbeat_s: float | None = None
        self._counting = False
        self._counts: Counter[str] = Counter()
        self._param: tuple[float, float] | None = None  # (arrival, value) of GUID_TIMEOUT
        self._acks: list[tuple[float, int, int]] = []  # (arrival, command, result)
        self._out: list[MAVLinkMessage] = []
        self._trace: ProbeTrace | None = None
        self._positions: list[tuple[float, float]] = []  # (arrival, time_boot_ms s)
        self.unasked_params: list[str] = []  # PARAM_VALUEs sent before anything was asked
        self.phase = "connect"  # the step of the script now, for a progress line
        self._next_heartbeat_s = 0.0
        self._script = self._run()

    # --- the caller's side -----------------------------------------------------------------
    def observe(self, msg: MAVLinkMessage, now: float) -> None:
        """One message from the vehicle, arrived at `now`."""
        if (msg.get_srcSystem(), msg.get_srcComponent()) != TARGET:
            return
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        if self._counting:
            self._counts[kind] += 1
        if kind == "HEARTBEAT":
            if self._first_heartbeat_s is None:
                self._first_heartbeat_s = now
            self.mode = msg.custom_mode
            self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "LOCAL_POSITION_NED":
            self.pos = Sample(now, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz,
                              msg.time_boot_ms / 1000.0)
            self._positions.append((now, msg.time_boot_ms / 1000.0))
            self._boot = (now, msg.time_boot_ms / 1000.0)
            if self._trace is not None:
                self._trace.samples.append(self.pos)
        elif kind == "SIM_STATE" and self._trace is not None:
            self._trace.truth.append((now, msg.vn, msg.ve))
        elif kind == "PARAM_VALUE":
            name = str(msg.param_id).rstrip("\x00")
            if self._counting:
                self.unasked_params.append(name)
            if name == "GUID_TIMEOUT":
                self._param = (now, msg.param_value)
        elif kind == "COMMAND_ACK":
            self._acks.append((now, msg.command, msg.result))
        elif kind == "AUTOPILOT_VERSION":
            self.sw_version = msg.flight_sw_version
            self.git_hash = bytes(msg.flight_custom_version).rstrip(b"\0").decode(
                "ascii", "replace")

    def poll(self, now: float) -> list[MAVLinkMessage]:
        """What to send at `now`; `done` once the script ended (`error` says if it failed)."""
        self.now = now
        self._out = []
        if now >= self._next_heartbeat_s:
            self._next_heartbeat_s = now + 1.0
            self._out.append(self.mav.heartbeat_encode(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
        if not self.done:
            try:
                next(self._script)
            except StopIteration:
                self.done = True
            except ProbeFailed as err:
                self.error, self.done = str(err), True
        return self._out

    def result(self) -> dict:
        """Per-probe figures, with the version and any error."""
        return {"sw_version": version_text(self.sw_version),
                "git_hash": self.git_hash, "error": self.error,
                "clock_ratio": self.clock_ratio(), "unasked_params": self.unasked_params,
                "figures": self.figures}

    def clock_ratio(self) -> float | None:
        """Autopilot seconds per caller second over the run (1.0: SITL kept real time; less:
        it was starved of CPU and the figures, timed on the caller's clock, are stretched)."""
        if len(self._positions) < 2:
            return None
        (a0, b0), (a1, b1) = self._positions[0], self._positions[-1]
        return round((b1 - b0) / (a1 - a0), 4) if a1 > a0 else None

    # --- the script ------------------------------------------------------------------------
    def _run(self) -> Iterator[None]:
        yield from self._until(lambda: self._first_heartbeat_s is not None, 60, "a HEARTBEAT")
        steps = (("rates", self._rates), ("streams", self._request_streams),
                 ("arming", self._arm), ("param_set", self._param_set),
                 ("takeoff", self._takeoff))
        for phase, step in steps:
            self.phase = phase
            yield from step()
        for i, name in enumerate(self.probes):
            self.phase = name
            yield from self._probe(name, 1.0 if i % 2 == 0 else -1.0)

    def _send(self, msg: MAVLinkMessage) -> None:
        self._out.append(msg)

    def _wait(self, seconds: float) -> Iterator[None]:
        end = self.now + seconds
        while self.now < end - 1e-9:
            yield

    def _until(self, done: Callable[[], bool], timeout_s: float, what: str,
               every: Callable[[], None] | None = None) -> Iterator[None]:
        end = self.now + timeout_s
        while not done():
            if self.now > end:
                raise ProbeFailed(f"no {what} within {timeout_s:g} s")
            if every is not None:
                every()
            yield

    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self._send(self.mav.command_long_encode(*TARGET, command, 0, *p))

    def _acked(self, command: int, since: float) -> int | None:
        for at, cmd, result in self._acks:
            if cmd == command and at >= since:
                return result
        return None

    def _rates(self) -> Iterator[None]:
        """Listen only: what the vehicle streams to a ground station that has asked nothing."""
        self._counts.clear()
        self._counting = True
        yield from self._wait(RATES_WINDOW_S)
        self._counting = False
        hz = {k: round(n / RATES_WINDOW_S, 2) for k, n in sorted(self._counts.items())}
        others = [k for k in hz if k not in ("HEARTBEAT", "STATUSTEXT")]
        self.figures["rates"] = {"heartbeat_hz": hz.get("HEARTBEAT", 0.0),
                                 "local_position_ned_hz": hz.get("LOCAL_POSITION_NED", 0.0),
                                 "attitude_hz": hz.get("ATTITUDE", 0.0),
                                 "other_types": float(len(others))}
        self.figures["rates_seen"] = hz  # type: ignore[assignment]

    def _request_streams(self) -> Iterator[None]:
        """LOCAL_POSITION_NED and SIM_STATE (the true state, SITL's and the simulator's) at
        STREAM_HZ, and AUTOPILOT_VERSION once."""
        self._command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        asked = [-math.inf]

        def ask() -> None:
            if self.now - asked[0] >= 2.0:
                asked[0] = self.now
                for msg_id in (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                               mavlink.MAVLINK_MSG_ID_SIM_STATE):
                    self._command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id,
                                  1e6 / STREAM_HZ)

        ask()  # once at least, if the vehicle streams LOCAL_POSITION_NED already
        yield from self._until(lambda: self.pos is not None and self.now - self.pos.t_s < 0.5,
                               ARM_WITHIN_S, "LOCAL_POSITION_NED", ask)

    def _arm(self) -> Iterator[None]:
        """GUIDED, then arm, each tried every half second: boot to armable on the vehicle's
        clock (time_boot_ms of the newest LOCAL_POSITION_NED plus the time since)."""
        last = [-math.inf]

        def attempt() -> None:
            if self.now - last[0] < 0.5:
                return
            last[0] = self.now
            if self.mode != CopterMode.GUIDED:
                self._send(self.mav.set_mode_encode(
                    TARGET[0], mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, CopterMode.GUIDED))
            else:
                self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

        since = self.now
        yield from self._until(
            lambda: self._acked(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, since)
            == mavlink.MAV_RESULT_ACCEPTED, ARM_WITHIN_S, "arming", attempt)
        at = next(a for a, c, r in self._acks if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
                  and r == mavlink.MAV_RESULT_ACCEPTED)
        arrival, boot_s = self._boot if self._boot is not None else (at, math.nan)
        self.figures["arming"] = {"arm_s": round(boot_s + at - arrival, 2)}

    def _param_set(self) -> Iterator[None]:
        """PARAM_SET GUID_TIMEOUT; answered when a PARAM_VALUE carries it back."""
        sent = self.now
        self._param = None
        self._send(self.mav.param_set_encode(*TARGET, b"GUID_TIMEOUT", self.guid_timeout_s,
                                             mavlink.MAV_PARAM_TYPE_REAL32))
        end = self.now + 3.0
        while self._param is None and self.now < end:
            yield
        if self._param is None:
            self.figures["param_set"] = {"answered": 0.0, "reply_s": None, "value": None}
        else:
            self.figures["param_set"] = {"answered": 1.0,
                                         "reply_s": round(self._param[0] - sent, 3),
                                         "value": round(self._param[1], 3)}

    def _takeoff(self) -> Iterator[None]:
        self._command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, ALT_M)
        yield from self._until(lambda: self.pos is not None and -self.pos.d > ALT_M - 0.15,
                               30, f"climb to {ALT_M} m")
        yield from self._wait(3.0)

    def _setpoint(self, type_mask: int, n: float = 0.0, e: float = 0.0, d: float = 0.0,
                  vn: float = 0.0) -> None:
        self._send(self.mav.set_position_target_local_ned_encode(
            0, *TARGET, mavlink.MAV_FRAME_LOCAL_NED, type_mask, n, e, d, vn, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0))

    def _rc_mid(self) -> None:
        self._send(self.mav.rc_channels_override_encode(
            *TARGET, RC_MID, RC_MID, RC_MID, RC_MID, RC_IGNORE, RC_IGNORE, RC_IGNORE,
            RC_IGNORE))

    def _guided(self) -> Iterator[None]:
        def ask() -> None:
            self._send(self.mav.set_mode_encode(
                TARGET[0], mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, CopterMode.GUIDED))
        yield from self._until(lambda: self.mode == CopterMode.GUIDED, 10, "GUIDED", ask)

    def _probe(self, name: str, axis: float) -> Iterator[None]:
        """Settle (rest, then SETTLE_S on a position target where it rests), then the probe,
        recorded from its first input."""
        if self.mode != CopterMode.GUIDED:
            yield from self._guided()
        end = self.now + 8.0
        while self.pos is not None and math.hypot(self.pos.vn, self.pos.ve) >= REST_SPEED_M_S \
                and self.now < end:
            yield
        assert self.pos is not None
        hold = (self.pos.n, self.pos.e, -ALT_M)
        settle_end = self.now + SETTLE_S
        while self.now < settle_end:
            self._setpoint(POSITION_ONLY, *hold)
            yield
        trace = ProbeTrace(name, self.now, hold[:2], axis)
        self._trace = trace
        self.traces[name] = trace
        yield from getattr(self, f"_{name}")(trace, hold, axis)
        self._trace = None
        self.figures[name] = figures(trace)

    def _for(self, seconds: float, send: Callable[[float], None]) -> Iterator[None]:
        """Call `send(t from start)` every poll for `seconds`."""
        start = self.now
        while self.now < start + seconds - 1e-9:
            send(self.now - start)
            yield

    def _step(self, tr: ProbeTrace, hold: tuple, axis: float) -> Iterator[None]:
        n, e, d = hold
        yield from self._for(8.0, lambda t: self._setpoint(POSITION_ONLY, n + axis * STEP_M,
                                                           e, d))

    def _moving(self, tr: ProbeTrace, hold: tuple, axis: float, t: float) -> None:
        """The ramp's target: moving at SPEED_M_S along the axis from the hold point."""
        n, e, d = hold
        self._setpoint(POS_VEL, n + axis * SPEED_M_S * t, e, d, axis * SPEED_M_S)
        tr.events["last_target_m"] = SPEED_M_S * t

    def _ramp(self, tr: ProbeTrace, hold: tuple, axis: float) -> Iterator[None]:
        n, e, d = hold
        yield from self._for(MOVE_S, lambda t: self._moving(tr, hold, axis, t))
        tr.events["stop"] = MOVE_S
        yield from self._for(6.0, lambda t: self._setpoint(
            POS_VEL, n + axis * SPEED_M_S * MOVE_S, e, d))

    def _guid_timeout(self, tr: ProbeTrace, hold: tuple, axis: float) -> Iterator[None]:
        yield from self._for(MOVE_S, lambda t: self._moving(tr, hold, axis, t))
        tr.events["stop"] = self.now - tr.start_s
        yield from self._wait(7.0)

    def _velocity(self, axis: float, speed: float) -> None:
        self._setpoint(VELOCITY_ONLY, vn=axis * speed)

    def _brake(self, tr: ProbeTrace, hold: tuple, axis: float) -> Iterator[None]:
        yield from self._for(MOVE_S, lambda t: self._velocity(axis, SPEED_M_S))
        tr.events["stop"] = MOVE_S
        yield from self._for(5.0, lambda t: self._velocity(axis, 0.0))

    def _loiter(self, tr: ProbeTrace, hold: tuple, axis: float) -> Iterator[None]:
        def fly(t: float) -> None:
            self._velocity(axis, SPEED_M_S)
            if t >= MOVE_S - 0.5 and round(t * POLL_HZ) % 4 == 0:
                self._rc_mid()  # RC3 at mid before LOITER, so it holds its height

        yield from self._for(MOVE_S, fly)
        tr.events["stop"] = self.now - tr.start_s
        self._send(self.mav.set_mode_encode(
            TARGET[0], mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, CopterMode.LOITER))
        yield from self._for(7.0, lambda t: self._rc_mid() if round(t * POLL_HZ) % 4 == 0
                             else None)
        if self.mode != CopterMode.LOITER:
            raise ProbeFailed("the vehicle never entered LOITER")


def run_in_memory(options: SimOptions | None = None, timeout_s: float = 300.0,
                  step_s: float = 0.01) -> ProbeDriver:
    """The probes flown against the project's simulated vehicle in memory, on its own clock;
    GUID_TIMEOUT is set by the probes' PARAM_SET, as on SITL."""
    options = options or SimOptions()
    vehicle = SimVehicle(options, now=0.0)
    channel = vehicle.open_channel()
    codec = Codec(*GCS)
    driver = ProbeDriver()
    steps, per_poll = 0, round(1.0 / (POLL_HZ * step_s))
    while not driver.done and steps * step_s < timeout_s:
        now = steps * step_s
        vehicle.update(now)
        for msg in codec.decode(vehicle.drain(channel)):
            driver.observe(msg, now)
        if steps % per_poll == 0:
            for msg in driver.poll(now):
                vehicle.receive(channel, codec.encode(msg), now)
        steps += 1
    return driver
