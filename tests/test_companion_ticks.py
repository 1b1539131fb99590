"""The setpoint loop's schedule (Companion.poll): a tick when due, and an early one when
planning has news. News that nobody collects (the planner process's outbox while the pilot
has the vehicle in LOITER, or while the daemon holds) must not make every received message
a tick, nor push the next tick ever further away: the daemon's tick loop sleeps until
`next_deadline()` and feeds the health check on waking (issue 15: after a LOITER the daemon
held on 'camera lost' for ever longer stretches while frames kept coming)."""

from __future__ import annotations

from avoidd.companion import Companion
from avoidd.sim.in_memory import blind_config


class UncollectedNews:
    """A planner outbox holding an update the sequencer does not take: not flying a leg,
    it never polls."""

    def __init__(self) -> None:
        self.polled = 0

    def request(self, leg_id, start, goal, now: float) -> None:
        pass

    def cancel(self) -> None:
        pass

    def progress(self, reference, vehicle, velocity, now: float) -> None:
        pass

    def poll(self, now: float) -> list:
        self.polled += 1
        return []

    def ready(self, now: float) -> bool:
        return True


def _messages(companion: Companion, start: float, seconds: float, rate_hz: float):
    """poll() after each received message, as the daemon's receive loop calls it; yields
    each call's time."""
    for i in range(int(seconds * rate_hz)):
        now = start + i / rate_hz
        companion.poll(now)
        yield now


def test_uncollected_planning_news_never_pushes_the_next_tick_beyond_one_period():
    c = Companion(blind_config(), 0.0, planning=UncollectedNews())
    period = c.setpoint_period_s
    worst = 0.0
    for now in _messages(c, 0.0, 10.0, 150.0):  # LOCAL_POSITION_NED, ATTITUDE and the rest
        worst = max(worst, c.next_deadline() - now)
    assert worst <= period + 1e-9


def test_uncollected_planning_news_does_not_turn_every_message_into_a_tick():
    c = Companion(blind_config(), 0.0, planning=UncollectedNews())
    ticks, last = 0, None
    for _ in _messages(c, 0.0, 10.0, 150.0):
        if c.last_tick_s != last:
            ticks, last = ticks + 1, c.last_tick_s
    rate_hz = ticks / 10.0
    assert rate_hz <= 2.0 / c.setpoint_period_s  # the 20 Hz loop, an early tick at most more
    assert rate_hz >= 0.9 / c.setpoint_period_s


def test_news_that_comes_between_ticks_is_still_acted_on_at_once():
    news = {"waiting": False}

    class Planning(UncollectedNews):
        def poll(self, now: float) -> list:
            news["waiting"] = False
            return []

        def ready(self, now: float) -> bool:
            return news["waiting"]

    c = Companion(blind_config(), 0.0, planning=Planning())
    c.poll(0.0)  # the tick due at start
    assert c.last_tick_s == 0.0
    c.poll(0.01)
    assert c.last_tick_s == 0.0  # not due, no news
    news["waiting"] = True
    c.poll(0.02)
    assert c.last_tick_s == 0.02  # a new path does not wait for the next tick
