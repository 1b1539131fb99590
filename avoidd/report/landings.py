"""When the flight report is written: after a landing, told from the vehicle's states."""

from __future__ import annotations


class Landings:
    """Tells a landing from the states seen one at a time: armed, then disarmed on the
    ground (EXTENDED_SYS_STATE). A disarm reported in flight is none until the autopilot
    says it is down: the report's replay must not take the CPU from a flight."""

    def __init__(self) -> None:
        self._flying = False

    def landed(self, armed: bool, on_ground: bool) -> bool:
        if armed:
            self._flying = True
            return False
        if self._flying and on_ground:
            self._flying = False
            return True
        return False
