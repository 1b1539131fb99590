"""The daemon's in-process planning port (planners with no process of their own): a poll
returns what the work waiting gives, steps chained as the planner process chains them, it
is heard at every call, and a restart drops the leg."""

from __future__ import annotations

from avoidd.planning.service import InlinePlanning


class _Replanner:
    """Each step gives one update while work is left; cancel drops the work."""

    def __init__(self, steps: int) -> None:
        self.left = 0
        self.steps = steps
        self.cancels = 0
        self.world = object()
        self.requests: list[tuple] = []

    @property
    def has_work(self) -> bool:
        return self.left > 0

    def request(self, leg_id, start, goal) -> None:
        self.requests.append((leg_id, start, goal))
        self.left = self.steps

    def step(self, now: float) -> list[str]:
        if not self.left:
            return []
        self.left -= 1
        return [f"update {self.steps - self.left} at {now}"]

    def cancel(self) -> None:
        self.cancels += 1
        self.left = 0


def test_a_poll_chains_the_steps_the_work_needs_and_is_heard():
    replanner = _Replanner(steps=3)
    planning = InlinePlanning(replanner, now=0.0)  # type: ignore[arg-type]
    assert planning.alive and planning.last_heard_s == 0.0
    assert not planning.ready(0.5) and planning.poll(0.5) == []
    planning.request(1, (0.0, 0.0, -1.0), (5.0, 0.0, -1.0), 1.0)
    assert planning.ready(1.0)
    assert planning.poll(1.1) == ["update 1 at 1.1", "update 2 at 1.1", "update 3 at 1.1"]
    assert not planning.ready(1.2) and planning.last_heard_s == 1.2


def test_a_chain_is_bounded_and_the_rest_comes_with_the_next_poll():
    replanner = _Replanner(steps=6)
    planning = InlinePlanning(replanner)  # type: ignore[arg-type]
    planning.request(1, (0.0, 0.0, -1.0), (5.0, 0.0, -1.0), 0.0)
    first = planning.poll(0.1)
    assert 1 <= len(first) < 6
    assert len(first) + len(planning.poll(0.2)) == 6


def test_a_restart_or_a_rebuild_drops_the_leg():
    old = _Replanner(steps=3)
    planning = InlinePlanning(old)  # type: ignore[arg-type]
    planning.request(1, (0.0, 0.0, -1.0), (5.0, 0.0, -1.0), 0.0)
    planning.restart()
    assert planning.restarts == 1 and old.world is None and planning.poll(0.1) == []
    new = _Replanner(steps=1)
    planning.rebuild(new)  # type: ignore[arg-type]
    assert planning.restarts == 2 and planning.replanner is new and old.cancels >= 2
