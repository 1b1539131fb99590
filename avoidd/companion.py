"""The daemon's whole behaviour as one sans-I/O object: MAVLink bytes and `now` in, bytes out.

It wires the MAVLink session (protocol) to the mission sequencer (behaviour). The asyncio app
only pumps bytes and time through it; tests and the in-memory simulator drive it directly.
"""

from __future__ import annotations

import logging
from typing import Protocol

from avoidd.config import Config
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.session import (
    CommandDone,
    CompanionSession,
    LinkLost,
    LinkUp,
    MissionDownloadFailed,
    MissionLoaded,
    SessionSettings,
)
from avoidd.mission.sequencer import MissionSequencer, Phase, SequencerSettings
from avoidd.perception.pose_ring import PoseSample
from avoidd.planning.from_config import make_replanner
from avoidd.planning.service import InlinePlanning, PlanningPort

log = logging.getLogger(__name__)


def session_settings(config: Config) -> SessionSettings:
    link, mission = config.link, config.mission
    return SessionSettings(
        system_id=link.system_id,
        component_id=link.component_id,
        autopilot_system_id=link.autopilot_system_id,
        autopilot_component_id=link.autopilot_component_id,
        heartbeat_timeout_s=link.heartbeat_timeout_s,
        pose_rate_hz=link.pose_rate_hz,
        attitude_rate_hz=link.attitude_rate_hz,
        command_timeout_s=link.command_timeout_s,
        command_retries=link.command_retries,
        mission_refresh_s=mission.refresh_interval_s,
        mission_item_timeout_s=mission.item_timeout_s,
        mission_item_retries=mission.item_retries,
    )


def sequencer_settings(config: Config) -> SequencerSettings:
    g = config.guidance
    return SequencerSettings(
        start_on_auto=config.mission.start_on_auto,
        acceptance_radius_m=config.mission.acceptance_radius_m,
        cruise_speed_m_s=g.cruise_speed_m_s,
        max_speed_m_s=g.max_speed_m_s,
        max_accel_m_s2=g.max_accel_m_s2,
        takeoff_alt_tolerance_m=g.takeoff_alt_tolerance_m,
        mode=g.mode,
        yaw_rate_deg_s=g.yaw_rate_deg_s,
        max_lead_m=g.max_lead_m,
        thesis_accept_m=g.thesis_accept_m,
        retry_s=config.planning.retry_s,
    )


class PoseSink(Protocol):
    """Where vehicle poses go for perception (a PoseRing shared with the worker process)."""

    autopilot_offset_s: float | None

    def write(self, sample: PoseSample) -> None: ...


class Companion:
    def __init__(self, config: Config, now: float, poses: PoseSink | None = None,
                 planning: PlanningPort | None = None) -> None:
        """`planning`: where paths come from; inline (in this process) unless given, which
        suits tests and the in-memory simulator; the daemon passes its planner process."""
        self.config = config
        self.session = CompanionSession(session_settings(config), now)
        self.planning = planning or InlinePlanning(make_replanner(config))
        self.sequencer = MissionSequencer(sequencer_settings(config), self.planning,
                                          self.session)
        self.setpoint_period_s = 1.0 / config.guidance.setpoint_rate_hz
        self._next_tick_s = now
        self.last_tick_s: float | None = None
        self.poses = poses
        self._last_pose_ms: int | None = None

    @property
    def link_up(self) -> bool:
        return self.session.link_up

    def receive(self, data: bytes, now: float) -> None:
        self.session.receive(data, now)
        self._handle_events(now)
        if self.poses is not None:
            self._feed_pose(now)

    def _feed_pose(self, now: float) -> None:
        """Each new LOCAL_POSITION_NED, with the latest attitude, stamped on our clock via
        TIMESYNC: that stamp is what camera frames are matched against."""
        state = self.session.state
        if state.position is None or state.attitude is None:
            return
        pos = state.position.value
        if pos.time_boot_ms == self._last_pose_ms:
            return
        self._last_pose_ms = pos.time_boot_ms
        t_s = self.session.timesync.to_local(pos.time_boot_ms)
        att = state.attitude.value
        assert self.poses is not None
        self.poses.autopilot_offset_s = self.session.timesync.offset_s
        self.poses.write(PoseSample(now if t_s is None else t_s, pos.ned, att.roll_rad,
                                    att.pitch_rad, att.yaw_rad))

    def poll(self, now: float) -> bytes:
        """Run the setpoint loop when due, or at once when planning has news (a new path
        must not wait for the next tick), and return the bytes to send."""
        if now >= self._next_tick_s or self.planning.ready(now):
            self._next_tick_s = max(self._next_tick_s + self.setpoint_period_s, now)
            self.last_tick_s = now
            if self.session.link_up:
                self.sequencer.tick(self.session.state, now)
            self._update_health()
        out = self.session.poll(now)
        self._handle_events(now)
        return out

    def next_deadline(self) -> float:
        return self._next_tick_s

    def stop(self, now: float) -> bytes:
        """Shutdown: hold position, stop streaming, return the last bytes to send."""
        self.sequencer.stop(self.session.state, now)
        return self.session.poll(now)

    def _handle_events(self, now: float) -> None:
        for event in self.session.pop_events():
            if isinstance(event, LinkUp):
                log.info("link up: autopilot %d/%d", event.system_id, event.component_id)
            elif isinstance(event, LinkLost):
                log.warning("link lost (%.1f s silent)", event.silent_s)
            elif isinstance(event, MissionLoaded):
                log.info("mission downloaded: %d items%s", len(event.items),
                         " (changed)" if event.changed else "")
                self.sequencer.on_mission(event.items, event.changed, now)
            elif isinstance(event, MissionDownloadFailed):
                log.warning("mission download failed: %s", event.reason)
            elif isinstance(event, CommandDone):
                if not event.outcome.ok:
                    log.warning("command failed: %s", event.outcome.describe())
                self.sequencer.on_command_done(event.outcome, now)

    def _update_health(self) -> None:
        if not self.session.link_up:
            status = mavlink.MAV_STATE_BOOT if self.session.autopilot is None \
                else mavlink.MAV_STATE_CRITICAL
        elif self.sequencer.phase == Phase.ACTIVE:
            status = mavlink.MAV_STATE_ACTIVE
        else:
            status = mavlink.MAV_STATE_STANDBY
        self.session.system_status = status
