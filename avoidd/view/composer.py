"""What the live view sends when: the daemon's state in, encoded messages out, under a rate
and a bandwidth cap. Sans-I/O: time comes in with the state, bytes go out to whoever sends.

Bounded cost: everything goes at most `rate_hz` times a second (the track at a quarter of
it; the voxels and the depth image only when the perception process made new ones, which it
does at half that rate and at that rate), and the whole stream stays under `max_kbit_s` by
a token bucket holding one second of it. A message that does
not fit is dropped and counted, never queued: the next one carries newer news anyway.
Messages go most useful first (the frames, the pose, the health, the plan, the sectors,
then the track, the voxels and the depth image), so a tight cap starves the bulky ones. The
voxels sent are the nearest that fit half the budget left, so the depth image after them
still goes.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from avoidd.geometry import NED
from avoidd.view import messages as m
from avoidd.view.depth import DepthPreview
from avoidd.view.voxels import NearVoxels

_TRACK_EVERY = 4  # the track goes every 4th update: it changes slowly and is the longest
_VOXEL_SHARE = 0.5  # of the budget left: the depth image after it gets the rest
_TRACK_STEP_M = 0.25  # a point is kept once the vehicle moved this far from the last one
_TRACK_POINTS = 600  # then every other point is dropped: the track's message stays bounded
_VOXEL_BYTES = 16  # a voxel's share of a PointCloud message (12 bytes in base64)
_CLOUD_BYTES = 400  # the rest of it (stamp, frame, fields), with room to spare
_MIN_VOXELS = 100  # fewer than this nearest would show too little to be worth sending


@dataclass(frozen=True)
class ViewSettings:
    """The composer's part of `view` (the perception process reads the rest: the image's
    width, the voxels' radius and count)."""

    rate_hz: float
    max_kbit_s: float


@dataclass(frozen=True)
class ViewState:
    """What the daemon knows at `t_s` (its clock), gathered at the edge each update."""

    t_s: float
    position: NED | None = None
    attitude_rad: tuple[float, float, float] | None = None  # roll, pitch, yaw
    path: tuple[NED, ...] | None = None
    reference: NED | None = None
    holding: bool = False  # a failsafe hold, or holding for want of a path
    holding_at: NED | None = None  # the point held (a failsafe hold trusts none)
    action: str = "unknown"
    reasons: tuple[str, ...] = ()
    phase: str = "idle"
    system_status: int = 0
    sectors_cm: np.ndarray | None = None
    sectors_max_cm: int = 0
    voxels: NearVoxels | None = None
    depth: DepthPreview | None = None


class TokenBucket:
    """Bytes allowed: `rate` a second, at most `capacity` saved up."""

    def __init__(self, rate_bytes_s: float, capacity_bytes: float, now: float) -> None:
        self.rate, self.capacity = rate_bytes_s, capacity_bytes
        self.tokens, self._t = capacity_bytes, now

    def refill(self, now: float) -> None:
        self.tokens = min(self.capacity, self.tokens + max(0.0, now - self._t) * self.rate)
        self._t = max(self._t, now)

    def take(self, n: int) -> bool:
        if n > self.tokens:
            return False
        self.tokens -= n
        return True


@dataclass
class _Seen:
    map_t_s: float | None = None
    depth_seq: int | None = None
    updates: int = 0
    next_s: float = -math.inf
    track: list[NED] = field(default_factory=list)


class ViewComposer:
    """`due(now)` says when to call `compose(state)`; compose yields (topic, bytes) one at a
    time, so the caller can yield to its setpoint loop between them."""

    def __init__(self, settings: ViewSettings, now: float, wall_offset_s: float = 0.0) -> None:
        self.settings = settings
        self.period_s = 1.0 / settings.rate_hz
        rate = settings.max_kbit_s * 1000.0 / 8.0
        self.budget = TokenBucket(rate, rate, now)
        self.wall_offset_s = wall_offset_s
        self.sent: dict[str, int] = dict.fromkeys(m.SCHEMAS, 0)
        self.dropped: dict[str, int] = dict.fromkeys(m.SCHEMAS, 0)
        self.bytes_sent = 0
        self._seen = _Seen()

    def due(self, now: float) -> bool:
        return now >= self._seen.next_s

    @property
    def next_s(self) -> float:
        """When the next update is due."""
        return self._seen.next_s

    def compose(self, state: ViewState) -> Iterator[tuple[str, bytes]]:
        seen = self._seen
        now = state.t_s
        on_time = now - seen.next_s < self.period_s  # late by a period: the grid restarts
        seen.next_s = (seen.next_s if on_time else now) + self.period_s
        seen.updates += 1
        self.budget.refill(now)
        t = now + self.wall_offset_s
        pos, att = state.position, state.attitude_rad
        posed = pos is not None and att is not None and all(map(math.isfinite, (*pos, *att)))
        if posed:
            self._keep_track(pos)  # type: ignore[arg-type]
            yield from self._send(m.TOPIC_TF, m.transforms(t, pos, *att))  # type: ignore[misc]
            yield from self._send(m.TOPIC_POSE, m.vehicle_pose(t, pos, *att))  # type: ignore[misc]
        yield from self._send(m.TOPIC_HEALTH, m.health(
            t, state.action, state.reasons, state.phase, state.holding,
            state.system_status, self.dropped))
        yield from self._send(m.TOPIC_PLAN, m.plan(t, state.path, state.reference,
                                                   state.holding_at))
        if posed and state.sectors_cm is not None:
            yield from self._send(m.TOPIC_SECTORS, m.sector_arcs(
                t, pos, att[2], state.sectors_cm, state.sectors_max_cm))  # type: ignore[index]
        if seen.updates % _TRACK_EVERY == 1:
            yield from self._send(m.TOPIC_TRACK, m.track(t, seen.track))
        if state.voxels is not None and state.voxels.t_s != seen.map_t_s:
            seen.map_t_s = state.voxels.t_s
            yield from self._voxels(t, state.voxels)
        if state.depth is not None and state.depth.seq != seen.depth_seq:
            seen.depth_seq = state.depth.seq
            yield from self._send(m.TOPIC_DEPTH, m.depth_image(
                state.depth.t_s + self.wall_offset_s, state.depth.png))

    def _voxels(self, t: float, voxels: NearVoxels) -> Iterator[tuple[str, bytes]]:
        """As many of the nearest voxels as half the budget left lets go now; dropped when
        fewer than _MIN_VOXELS would fit (of a map that holds more)."""
        fit = int((self.budget.tokens * _VOXEL_SHARE - _CLOUD_BYTES) // _VOXEL_BYTES)
        if fit < min(_MIN_VOXELS, len(voxels.centres)):
            self.dropped[m.TOPIC_VOXELS] += 1
            return
        yield from self._send(m.TOPIC_VOXELS, m.voxel_cloud(t, voxels.centres[:max(fit, 0)]))

    def _send(self, topic: str, message: dict) -> Iterator[tuple[str, bytes]]:
        data = m.encode(message)
        if not self.budget.take(len(data)):
            self.dropped[topic] += 1
            return
        self.sent[topic] += 1
        self.bytes_sent += len(data)
        yield topic, data

    def _keep_track(self, pos: NED) -> None:
        track = self._seen.track
        if track and math.dist(track[-1], pos) < _TRACK_STEP_M:
            return
        track.append(tuple(pos))  # type: ignore[arg-type]
        if len(track) > _TRACK_POINTS:
            del track[1:-1:2]
