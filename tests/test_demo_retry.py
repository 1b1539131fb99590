"""`avoidd demo`'s pilot: a vehicle the autopilot disarmed on the ground (the daemon waited
for a camera late to start) is armed again instead of ending the demo."""

from __future__ import annotations

import asyncio

import pytest

from avoidd.clock import Clock
from avoidd.mavlink.copter import CopterMode
from avoidd.sim.demo import _script


class _Vehicle:
    """Stands in for the ground station's view: the first arming ends in an auto-disarm 10 s
    later on the ground; each one after it climbs to 5 m, flies 20 s and lands."""

    def __init__(self, clock: Clock, late_flights: int = 1) -> None:
        self.clock = clock
        self.vehicle_mode: int | None = CopterMode.STABILIZE
        self.upload_state = "idle"
        self.armings: list[float] = []
        self.late_flights = late_flights

    def upload_mission(self, items, now: float) -> None:
        self.upload_state = "accepted"

    def set_mode(self, mode: int, now: float) -> None:
        self.vehicle_mode = mode

    def arm(self, now: float) -> None:
        if not self.vehicle_armed:
            self.armings.append(now)

    def _since_armed(self) -> tuple[float, bool] | None:
        if not self.armings:
            return None
        return self.clock.now() - self.armings[-1], len(self.armings) <= self.late_flights

    @property
    def vehicle_armed(self) -> bool:
        state = self._since_armed()
        return state is not None and state[0] < (10.0 if state[1] else 20.0)

    @property
    def local_position(self) -> tuple[float, float, float]:
        state = self._since_armed()
        if state is None or state[1] or not 2.0 < state[0] < 18.0:
            return (0.0, 0.0, 0.0)
        return (1.0, 0.0, -5.0)


def test_a_disarm_on_the_ground_is_retried_until_the_vehicle_flies(capsys) -> None:
    clock = Clock(500.0, start_s=0.0)
    vehicle = _Vehicle(clock, late_flights=2)
    asyncio.run(_script(vehicle, clock, [], timeout_s=200.0))
    assert len(vehicle.armings) == 3  # two disarms on the ground, then the flight
    assert capsys.readouterr().out.count("arming again") == 2
    assert not vehicle.vehicle_armed and clock.now() - vehicle.armings[-1] >= 20.0


def test_the_retries_end_with_the_demos_timeout() -> None:
    clock = Clock(500.0, start_s=0.0)
    vehicle = _Vehicle(clock, late_flights=1000)
    with pytest.raises(TimeoutError, match="the end of the mission"):
        asyncio.run(_script(vehicle, clock, [], timeout_s=40.0))
    assert 3 <= len(vehicle.armings) <= 5
