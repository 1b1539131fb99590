"""COMMAND_LONG sent to the autopilot, matched to COMMAND_ACK, with retries and timeouts.

MAVLink's command protocol identifies an ACK only by the command id, so commands with the same
id are queued and sent one at a time; different ids run concurrently. Retries resend the same
command with `confirmation` incremented, as the spec asks.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from avoidd.mavlink.codec import MAVLinkMessage, mavlink


def command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry else f"MAV_CMD {command}"


def result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry else f"MAV_RESULT {result}"


@dataclass(frozen=True)
class CommandOutcome:
    """How a command ended. `result` is a MAV_RESULT, or None when it timed out."""

    command: int
    params: tuple[float, ...]
    result: int | None
    attempts: int

    @property
    def ok(self) -> bool:
        return self.result == mavlink.MAV_RESULT_ACCEPTED

    def describe(self) -> str:
        name = command_name(self.command)
        if self.result is None:
            return f"{name}: no COMMAND_ACK after {self.attempts} attempts"
        return f"{name}: {result_name(self.result)}"


@dataclass
class _Pending:
    params: tuple[float, ...]
    next_send_s: float
    attempts: int = 0
    in_progress: bool = False


class CommandTracker:
    """Sans-I/O command transactions: `submit`, feed `on_ack`, call `poll` for what to send."""

    def __init__(self, timeout_s: float, retries: int) -> None:
        self.timeout_s = timeout_s
        self.retries = retries
        self._queues: dict[int, deque[_Pending]] = {}

    def submit(self, command: int, params: tuple[float, ...], now: float) -> None:
        if len(params) > 7:
            raise ValueError(f"{command_name(command)}: at most 7 params, got {len(params)}")
        padded = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        queue = self._queues.setdefault(command, deque())
        if any(p.params == padded for p in queue):
            return
        queue.append(_Pending(padded, next_send_s=now))

    def pending(self, command: int) -> bool:
        return bool(self._queues.get(command))

    def on_ack(self, msg: MAVLinkMessage, now: float) -> CommandOutcome | None:
        """Take a COMMAND_ACK; returns the outcome when it ends a transaction."""
        queue = self._queues.get(msg.command)
        if not queue or queue[0].attempts == 0:
            return None
        head = queue[0]
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            # MAVLink: IN_PROGRESS means the final ACK follows later; stop retrying meanwhile.
            head.in_progress = True
            head.next_send_s = now + self.timeout_s * (self.retries + 1)
            return None
        return self._end(msg.command, msg.result, now)

    def poll(self, now: float) -> tuple[list[tuple[int, tuple[float, ...], int]],
                                        list[CommandOutcome]]:
        """Commands due now as (command, params, confirmation), and transactions that timed out."""
        due: list[tuple[int, tuple[float, ...], int]] = []
        expired: list[CommandOutcome] = []
        for command in list(self._queues):
            queue = self._queues[command]
            while queue and now >= queue[0].next_send_s and (
                queue[0].attempts > self.retries or queue[0].in_progress
            ):
                expired.append(self._end(command, None, now))
            if not queue or now < queue[0].next_send_s:
                continue
            head = queue[0]
            due.append((command, head.params, min(head.attempts, 255)))
            head.attempts += 1
            head.next_send_s = now + self.timeout_s
        return due, expired

    def _end(self, command: int, result: int | None, now: float) -> CommandOutcome:
        queue = self._queues[command]
        head = queue.popleft()
        if queue:
            queue[0].next_send_s = now
        else:
            del self._queues[command]
        return CommandOutcome(command, head.params, result, head.attempts)
