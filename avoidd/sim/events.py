"""Things the flight core reports outward, collected per step and sent by the vehicle facade."""

from __future__ import annotations

from dataclasses import dataclass, field

from avoidd.mavlink.codec import mavlink


@dataclass
class Events:
    texts: list[tuple[int, str]] = field(default_factory=list)  # (MAV_SEVERITY, text)
    items_reached: list[int] = field(default_factory=list)  # MISSION_ITEM_REACHED.seq
    home_changed: bool = False
    origin_set: bool = False
    mission_current_changed: bool = False

    def text(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.texts.append((severity, text))

    def take(self) -> Events:
        """Everything collected so far, leaving this collector empty."""
        out = Events(self.texts, self.items_reached, self.home_changed, self.origin_set,
                     self.mission_current_changed)
        self.texts, self.items_reached = [], []
        self.home_changed = self.origin_set = self.mission_current_changed = False
        return out
