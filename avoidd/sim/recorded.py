"""An in-memory flight recorded as `avoidd record` records a live one: the companion's
MAVLink both ways into mavlink.tlog, the on-board camera's frames into frames/, and what
planning and the health check did into events.jsonl, all on the simulated clock. Tests
and benches get a recording folder in seconds, for replay and `avoidd report`."""

from __future__ import annotations

from pathlib import Path

from avoidd.geometry import NED
from avoidd.mission.ports import FlightObserver
from avoidd.planning.replanner import PlanFailed
from avoidd.report.events import EventsFile
from avoidd.sensing.recording import FrameWriter, TlogWriter
from avoidd.sim.in_memory import Flight

# The tlog's wall-clock stamps: our clock's zero at 2026-05-01 12:00:00 UTC.
CLOCK_TO_WALL_S = 1_777_636_800.0


class _Tee:
    """The companion on its link, with every chunk it hears and sends logged."""

    def __init__(self, peer, tlog: TlogWriter) -> None:
        self.peer, self.tlog = peer, tlog

    def receive(self, data: bytes, now: float) -> None:
        self.tlog.add(data, now)
        self.peer.receive(data, now)

    def poll(self, now: float) -> bytes:
        out = self.peer.poll(now)
        if out:
            self.tlog.add(out, now, sent=True)
        return out


class _Both:
    """Two FlightObservers told the same (the flight's log and the recording's events)."""

    def __init__(self, first: FlightObserver, second: FlightObserver) -> None:
        self.pair = (first, second)

    def on_path(self, now: float, points: tuple[NED, ...], reason: str, replan: bool) -> None:
        for o in self.pair:
            o.on_path(now, points, reason, replan)

    def on_replan_flown(self, latency_s: float) -> None:
        for o in self.pair:
            o.on_replan_flown(latency_s)

    def on_brake(self, now: float, latency_s: float) -> None:
        for o in self.pair:
            o.on_brake(now, latency_s)

    def on_failure(self, now: float, failed: PlanFailed) -> None:
        for o in self.pair:
            o.on_failure(now, failed)

    def on_health(self, now: float, action: str, reasons: tuple[str, ...]) -> None:
        for o in self.pair:
            o.on_health(now, action, reasons)


class FlightRecording:
    """Start recording `flight` into `folder` (a new folder); `close` when it is over."""

    def __init__(self, flight: Flight, folder: str | Path) -> None:
        self.folder = Path(folder)
        companion = flight.companion
        self.tlog = TlogWriter(self.folder, CLOCK_TO_WALL_S,
                               companion.config.link.component_id)
        self.frames = FrameWriter(self.folder) if flight.onboard is not None else None
        self.events = EventsFile(self.folder, lambda: flight.harness.now)
        flight.harness.replace(companion, _Tee(companion, self.tlog))
        both = _Both(flight.log, self.events)
        companion.observer = both
        companion.sequencer.flight.observer = both
        if flight.onboard is not None and self.frames is not None:
            core, frames = flight.onboard.core, self.frames
            add_frame = core.add_frame

            def add_and_record(frame, now):
                frames.add(frame)
                return add_frame(frame, now)

            core.add_frame = add_and_record

    def close(self) -> None:
        self.tlog.close()
        if self.frames is not None:
            self.frames.close()
        self.events.close()
