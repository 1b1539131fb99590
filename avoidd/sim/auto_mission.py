"""AUTO mode: fly the stored mission item by item, straight legs between waypoints.

Supported: NAV_TAKEOFF, NAV_WAYPOINT (param1 = hold s), NAV_SPLINE_WAYPOINT and
NAV_LOITER_TURNS (flown as plain waypoints), NAV_LOITER_TIME, NAV_LOITER_UNLIM, NAV_DELAY,
NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED, DO_JUMP. Other DO_/CONDITION_ items are
stepped over. As ArduPilot: latitude/longitude 0 means "here" and altitude 0 "this altitude";
"Mission: N <type>" on starting and "Reached command #N" on completing each NAV item.
"""

from __future__ import annotations

import numpy as np

from avoidd.geo import GeoPoint, geo_to_ned
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import GLOBAL_FRAMES, MissionItem
from avoidd.sim.flight_modes import (
    HOLD_YAW,
    WP_ACCEPT_M,
    Behaviour,
    Land,
    ReturnToLaunch,
    Step,
    hold_at,
    travel_yaw,
)
from avoidd.sim.mode_vehicle import ModeVehicle
from avoidd.sim.path import Leg

C = mavlink
NAV_NAMES = {
    C.MAV_CMD_NAV_WAYPOINT: "WP", C.MAV_CMD_NAV_SPLINE_WAYPOINT: "SplineWP",
    C.MAV_CMD_NAV_LOITER_UNLIM: "LoitUnlim", C.MAV_CMD_NAV_LOITER_TURNS: "LoitTurns",
    C.MAV_CMD_NAV_LOITER_TIME: "LoitTime", C.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
    C.MAV_CMD_NAV_LAND: "Land", C.MAV_CMD_NAV_TAKEOFF: "Takeoff", C.MAV_CMD_NAV_DELAY: "Delay",
}
RELATIVE_FRAMES = {C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
TERRAIN_FRAMES = {C.MAV_FRAME_GLOBAL_TERRAIN_ALT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
MAX_DO_ITEMS_IN_A_ROW = 1000  # guards against DO_JUMP loops with no NAV item in between


def item_ned(ap: ModeVehicle, item: MissionItem, default_ned: np.ndarray) -> np.ndarray:
    """The NED point an item names; zero lat/lon or altitude fall back to `default_ned`."""
    out = default_ned.copy()
    if item.frame in GLOBAL_FRAMES and (item.x != 0 or item.y != 0):
        north, east, _ = geo_to_ned(ap.origin, GeoPoint(item.lat_deg, item.lon_deg, 0.0))
        out[0], out[1] = north, east
    if item.z != 0:
        if item.frame in RELATIVE_FRAMES:
            out[2] = ap.home_ned[2] - item.z
        elif item.frame in TERRAIN_FRAMES:
            out[2] = -item.z  # the flat ground is at NED down 0
        else:
            out[2] = ap.origin.alt_m - item.z
    return out


class _Nav:
    """One NAV item in progress; `step` returns the target and whether the item is done."""

    is_landing = False
    landed_state = mavlink.MAV_LANDED_STATE_IN_AIR

    def step(self, ap: ModeVehicle, t: float, dt: float) -> tuple[Step, bool]:
        raise NotImplementedError


class _Fly(_Nav):
    """Fly a leg to a point, then hold it `hold_s` seconds (None: forever)."""

    def __init__(self, ap: ModeVehicle, start: np.ndarray, end: np.ndarray,
                 hold_s: float | None, seq: int) -> None:
        self.leg = Leg(start, end, ap.limits, ap.speed_xy_m_s)
        self.hold_s = hold_s
        self.seq = seq
        self.arrived_s: float | None = None

    def step(self, ap: ModeVehicle, t: float, dt: float) -> tuple[Step, bool]:
        if self.arrived_s is None:
            target = self.leg.step(ap.est_pos, dt)
            if self.leg.finished and np.linalg.norm(ap.est_pos - self.leg.end_ned) < WP_ACCEPT_M:
                self.arrived_s = t
                ap.events.items_reached.append(self.seq)
            return (target, travel_yaw(ap)), False
        done = self.hold_s is not None and t - self.arrived_s >= self.hold_s
        return (hold_at(self.leg.end_ned), HOLD_YAW), done


class _Takeoff(_Fly):
    def __init__(self, ap: ModeVehicle, end_down: float, seq: int) -> None:
        start = ap.est_pos.copy() if ap.on_ground else ap.controller.stopping_point()
        end = np.array([start[0], start[1], min(end_down, start[2])])
        super().__init__(ap, start, end, 0.0, seq)
        self.landed_state = mavlink.MAV_LANDED_STATE_TAKEOFF


class _LandAt(_Nav):
    is_landing = True
    landed_state = mavlink.MAV_LANDED_STATE_LANDING

    def __init__(self, ap: ModeVehicle, start: np.ndarray, over: np.ndarray | None) -> None:
        self.approach = None if over is None else Leg(start, over, ap.limits, ap.speed_xy_m_s)
        self.land = Land(ap, over_ned=over)

    def step(self, ap: ModeVehicle, t: float, dt: float) -> tuple[Step, bool]:
        if self.approach is not None:
            target = self.approach.step(ap.est_pos, dt)
            if (self.approach.finished
                    and np.linalg.norm(ap.est_pos - self.approach.end_ned) < WP_ACCEPT_M):
                self.approach = None
            return (target, travel_yaw(ap)), False
        return self.land.step(ap, t, dt), False


class _Rtl(_Nav):
    is_landing = True

    def __init__(self, ap: ModeVehicle) -> None:
        self.rtl = ReturnToLaunch(ap)

    def step(self, ap: ModeVehicle, t: float, dt: float) -> tuple[Step, bool]:
        self.landed_state = self.rtl.landed_state(ap)
        return self.rtl.step(ap, t, dt), False


class _Delay(_Nav):
    def __init__(self, hold: np.ndarray, until_s: float) -> None:
        self.hold = hold
        self.until_s = until_s

    def step(self, ap: ModeVehicle, t: float, dt: float) -> tuple[Step, bool]:
        return (hold_at(self.hold), HOLD_YAW), t >= self.until_s


class Auto(Behaviour):
    def __init__(self, ap: ModeVehicle, t: float) -> None:
        super().__init__(ap)
        self._nav: _Nav | None = None
        self._nav_seq = 0
        self._dest = self._hold.copy() if not ap.on_ground else ap.est_pos.copy()
        self._jumps_done: dict[int, int] = {}
        if ap.armed:
            self.start(ap, t)

    @staticmethod
    def can_start_landed(ap: ModeVehicle) -> bool:
        """ArduPilot refuses AUTO on the ground unless the first NAV item is a take-off."""
        for item in ap.mission.items[1:]:
            if item.command in NAV_NAMES:
                return item.command == mavlink.MAV_CMD_NAV_TAKEOFF
        return False

    @property
    def disarm_on_touchdown(self) -> bool:  # type: ignore[override]
        return self._nav is not None and self._nav.is_landing

    def start(self, ap: ModeVehicle, t: float) -> None:
        store = ap.mission
        seq = store.current_seq
        if store.complete or seq < 1:
            seq = 1
            self._jumps_done.clear()
        store.complete = False
        store.started = True
        self._begin(ap, seq, t)

    def jump_to(self, ap: ModeVehicle, seq: int, t: float) -> None:
        """MISSION_SET_CURRENT while flying AUTO: start that item now."""
        self._dest = ap.controller.stopping_point()
        ap.mission.complete = False
        self._begin(ap, seq, t)

    def step(self, ap: ModeVehicle, t: float, dt: float) -> Step:
        if self._nav is None:
            return super().step(ap, t, dt)
        result, done = self._nav.step(ap, t, dt)
        if done:
            self._complete_nav(ap, t)
        return result

    def on_touchdown(self, ap: ModeVehicle, t: float) -> None:
        if self._nav is not None and self._nav.is_landing:
            self._complete_nav(ap, t)

    def landed_state(self, ap: ModeVehicle) -> int:
        if ap.on_ground:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        return self._nav.landed_state if self._nav is not None else super().landed_state(ap)

    def _complete_nav(self, ap: ModeVehicle, t: float) -> None:
        ap.events.text(f"Reached command #{self._nav_seq}")
        if not isinstance(self._nav, _Fly):
            ap.events.items_reached.append(self._nav_seq)
        if isinstance(self._nav, _Fly):
            self._dest = self._nav.leg.end_ned.copy()
        self._begin(ap, self._nav_seq + 1, t)

    def _begin(self, ap: ModeVehicle, seq: int, t: float) -> None:
        """Run DO items from `seq` up to the next NAV item and start that; or finish."""
        store = ap.mission
        for _ in range(MAX_DO_ITEMS_IN_A_ROW):
            if seq >= store.count or seq < 1:
                break
            item = store.items[seq]
            if item.command in NAV_NAMES:
                self._start_nav(ap, seq, item, t)
                return
            seq = self._do(ap, seq, item)
        self._nav = None
        self._hold = self._dest.copy() if not ap.on_ground else ap.est_pos.copy()
        store.complete = True

    def _do(self, ap: ModeVehicle, seq: int, item: MissionItem) -> int:
        """Execute a DO/CONDITION item; return the next sequence number."""
        if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
            ap.speed_xy_m_s = float(item.param2)
        elif item.command == mavlink.MAV_CMD_DO_JUMP:
            done = self._jumps_done.get(seq, 0)
            if item.param2 < 0 or done < item.param2:
                self._jumps_done[seq] = done + 1
                return int(item.param1)
        return seq + 1

    def _start_nav(self, ap: ModeVehicle, seq: int, item: MissionItem, t: float) -> None:
        ap.mission.current_seq = seq
        ap.events.mission_current_changed = True
        ap.events.text(f"Mission: {seq} {NAV_NAMES[item.command]}")
        self._nav_seq = seq
        cmd = item.command
        start = self._dest
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            self._nav = _Takeoff(ap, item_ned(ap, item, ap.est_pos)[2], seq)
            return
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._nav = _Rtl(ap)
            return
        if cmd == mavlink.MAV_CMD_NAV_DELAY:
            self._nav = _Delay(start, t + max(float(item.param1), 0.0))
            return
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            has_location = item.frame in GLOBAL_FRAMES and (item.x != 0 or item.y != 0)
            over = item_ned(ap, item, start) if has_location else None
            if over is not None:
                over[2] = start[2]
            self._nav = _LandAt(ap, start, over)
            return
        end = item_ned(ap, item, start)
        hold_s: float | None = 0.0
        if cmd in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME):
            hold_s = max(float(item.param1), 0.0)
        elif cmd == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            hold_s = None
        self._nav = _Fly(ap, start, end, hold_s, seq)
