"""A mission item as MAVLink carries it (MISSION_ITEM_INT fields), independent of any link."""

from __future__ import annotations

import math
from dataclasses import dataclass

from avoidd.mavlink.codec import MAVLinkMessage, mavlink

# MAVLink: MAV_FRAME values whose x/y are latitude/longitude in degE7.
GLOBAL_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}


@dataclass(frozen=True)
class MissionItem:
    """One stored item. `x`/`y` are degE7 integers in global frames, metres otherwise; a float
    only when a legacy MISSION_ITEM carried NaN or infinity there."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int | float = 0
    y: int | float = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1

    @classmethod
    def from_msg(cls, msg: MAVLinkMessage) -> MissionItem:
        """From MISSION_ITEM_INT, or legacy MISSION_ITEM (float lat/lon degrees).

        Never raises, as it runs inside the mission download: a legacy item's NaN or infinite
        x/y is kept as that float (round() and int() would raise), and `to_step` skips it,
        naming the item."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1.0
            x, y = _whole(x * scale), _whole(y * scale)
        return cls(
            seq=msg.seq, frame=msg.frame, command=msg.command,
            param1=msg.param1, param2=msg.param2, param3=msg.param3, param4=msg.param4,
            x=x, y=y, z=float(msg.z), current=msg.current,
            autocontinue=msg.autocontinue,
        )

    def to_msg(self, mav: mavlink.MAVLink, target_system: int,
               target_component: int) -> MAVLinkMessage:
        return mav.mission_item_int_encode(
            target_system, target_component, self.seq, self.frame, self.command,
            self.current, self.autocontinue, self.param1, self.param2, self.param3,
            self.param4, self.x, self.y, self.z, mavlink.MAV_MISSION_TYPE_MISSION,
        )

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    def command_name(self) -> str:
        entry = mavlink.enums["MAV_CMD"].get(self.command)
        return entry.name if entry else f"MAV_CMD {self.command}"


def _whole(value: float) -> int | float:
    """The nearest integer, or `value` itself when there is none (NaN, infinity)."""
    return round(value) if math.isfinite(value) else float(value)
