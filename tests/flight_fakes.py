"""Fakes for flying a mission without a vehicle or a planner: the autopilot port that
records what the sequencer sends, and a planning port whose answers the test queues."""

from __future__ import annotations

from dataclasses import dataclass, field

from avoidd.mavlink.setpoints import Setpoint
from avoidd.planning.replanner import Update


@dataclass
class RecordingPort:
    """Records what the sequencer sends; the autopilot side of the test."""

    setpoints: list[Setpoint] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)
    commands: list[tuple[int, tuple[float, ...]]] = field(default_factory=list)
    modes: list[int] = field(default_factory=list)

    def set_mode(self, mode: int, now: float) -> None:
        self.modes.append(mode)

    def command(self, command: int, params: tuple[float, ...], now: float) -> None:
        self.commands.append((command, params))

    def statustext(self, text: str, severity: int = 0) -> None:
        self.texts.append(text)

    def send_setpoint(self, sp: Setpoint, now: float) -> None:
        self.setpoints.append(sp)


class QueuedPlanning:
    """A planning port that hands out what `request` queued, on the next poll."""

    def __init__(self) -> None:
        self._due: list[Update] = []

    def request(self, leg_id: int, start, goal, now: float) -> None:
        raise NotImplementedError

    def cancel(self) -> None:
        self._due = []

    def progress(self, *args: object) -> None:
        pass

    def poll(self, now: float) -> list[Update]:
        out, self._due = self._due, []
        return out
