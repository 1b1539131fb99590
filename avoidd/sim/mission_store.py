"""The stored mission and its progress, shared by the mission server and AUTO."""

from __future__ import annotations

from dataclasses import dataclass, field

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import MissionItem

MAX_ITEMS = 700  # ArduPilot's limit on boards with the mission in flash; counts include home


def placeholder_home() -> MissionItem:
    """Item 0 before the first upload; downloads always replace it with the real home."""
    return MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL,
                       command=mavlink.MAV_CMD_NAV_WAYPOINT)


@dataclass
class MissionStore:
    """Items in sequence (item 0 = home) and the state MISSION_CURRENT reports."""

    items: list[MissionItem] = field(default_factory=lambda: [placeholder_home()])
    current_seq: int = 0
    started: bool = False
    complete: bool = False

    @property
    def count(self) -> int:
        return len(self.items)

    def replace(self, items: list[MissionItem]) -> None:
        """Store a freshly uploaded mission (at least the home item)."""
        self.items = list(items) if items else [placeholder_home()]
        if self.current_seq >= self.count:
            self.current_seq = 0
        self.complete = False

    def clear(self) -> None:
        self.replace([])
        self.current_seq = 0
        self.started = False
