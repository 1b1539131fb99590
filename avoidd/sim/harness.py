"""Wire sans-I/O peers to the simulated vehicle in memory, on one simulated clock.

No sockets and no sleeping: a flight of minutes runs in seconds, deterministically, which is
what the in-memory tests and the scenario benchmarks need. Each link can lose messages, all at
random or chosen by a predicate (e.g. "drop the first COMMAND_ACK"), to exercise retries; it
can also delay, duplicate and corrupt them, for the fault suite (bench/faults.py).
"""

from __future__ import annotations

import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from avoidd.mavlink.codec import Codec, MAVLinkMessage


class Peer(Protocol):
    def receive(self, data: bytes, now: float) -> None: ...
    def poll(self, now: float) -> bytes: ...


DropRule = Callable[[MAVLinkMessage], bool]


@dataclass
class Pipe:
    """One direction of a link. `loss` drops that fraction at random; `drop` drops by content;
    `duplicate` sends that fraction twice; `corrupt` flips one byte in that fraction, which the
    receiver's CRC check must catch; `delay_s` holds everything that long (on the clock passed
    to `carry`)."""

    loss: float = 0.0
    drop: DropRule | None = None
    seed: int = 0
    dropped: int = 0
    duplicate: float = 0.0
    corrupt: float = 0.0
    delay_s: float = 0.0
    duplicated: int = 0
    corrupted: int = 0
    _rng: random.Random = field(init=False)
    _splitter: Codec = field(init=False)
    _queue: deque[tuple[float, bytes]] = field(init=False)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)
        self._splitter = Codec(0, 0)
        self._queue = deque()

    def carry(self, data: bytes, now: float = 0.0) -> bytes:
        """Send `data` at `now`; return what reaches the far end at `now` (with `delay_s`,
        what was sent that long before)."""
        data = self._mangle(data)
        if self.delay_s <= 0.0 and not self._queue:
            return data
        if data:
            self._queue.append((now + self.delay_s, data))
        out = []
        while self._queue and self._queue[0][0] <= now + 1e-9:
            out.append(self._queue.popleft()[1])
        return b"".join(out)

    def _mangle(self, data: bytes) -> bytes:
        if not data or (self.loss == 0.0 and self.drop is None and self.duplicate == 0.0
                        and self.corrupt == 0.0):
            return data
        kept = []
        for msg in self._splitter.decode(data):
            if self._rng.random() < self.loss or (self.drop is not None and self.drop(msg)):
                self.dropped += 1
                continue
            frame = bytearray(msg.get_msgbuf())
            if self.corrupt > 0.0 and self._rng.random() < self.corrupt:
                frame[self._rng.randrange(len(frame))] ^= self._rng.randrange(1, 256)
                self.corrupted += 1
            kept.append(bytes(frame))
            if self.duplicate > 0.0 and self._rng.random() < self.duplicate:
                kept.append(bytes(frame))
                self.duplicated += 1
        return b"".join(kept)


@dataclass
class _Attached:
    peer: Peer
    channel: int
    up: Pipe
    down: Pipe


class Harness:
    """Steps the vehicle and every attached peer in lock-step at `step_s` of simulated time."""

    def __init__(self, sim, now: float = 0.0, step_s: float = 0.01) -> None:
        self.sim = sim
        self.now = now
        self.step_s = step_s
        self._peers: list[_Attached] = []
        self._tickers: list[Callable[[float], None]] = []
        self.sim.update(now)

    def add_ticker(self, tick: Callable[[float], None]) -> None:
        """Call `tick(now)` after the vehicle's update on every step (on-board sensors)."""
        self._tickers.append(tick)

    def attach(self, peer: Peer, up: Pipe | None = None, down: Pipe | None = None) -> int:
        """Connect `peer`; `up` carries peer -> vehicle, `down` vehicle -> peer."""
        channel = self.sim.open_channel()
        self._peers.append(_Attached(peer, channel, up or Pipe(), down or Pipe()))
        return channel

    def replace(self, peer: Peer, by: Peer) -> None:
        """`by` takes `peer`'s place on its link (a wrapper that also records it)."""
        for attached in self._peers:
            if attached.peer is peer:
                attached.peer = by

    def detach(self, peer: Peer) -> None:
        for attached in list(self._peers):
            if attached.peer is peer:
                self.sim.close_channel(attached.channel)
                self._peers.remove(attached)

    def clear_tickers(self) -> None:
        """Stop every on-board sensor: the daemon's child processes die with it."""
        self._tickers.clear()

    def step(self) -> None:
        self.now += self.step_s
        self.sim.update(self.now)
        for tick in self._tickers:
            tick(self.now)
        for a in self._peers:
            down = a.down.carry(self.sim.drain(a.channel), self.now)
            if down:
                a.peer.receive(down, self.now)
            up = a.up.carry(a.peer.poll(self.now), self.now)
            if up:
                self.sim.receive(a.channel, up, self.now)

    def run_for(self, seconds: float) -> None:
        end = self.now + seconds
        while self.now < end - 1e-9:
            self.step()

    def run_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Step until `done()` is true (returns True) or `timeout_s` passes (returns False)."""
        end = self.now + timeout_s
        while self.now < end:
            if done():
                return True
            self.step()
        return done()
