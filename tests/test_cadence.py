"""How often a stream arrives, from its timestamps (avoidd.cadence)."""

from __future__ import annotations

import pytest

from avoidd.cadence import Cadence


def _fed(*stamps: float | None) -> Cadence:
    cadence = Cadence(keep=3)
    for t in stamps:
        cadence.seen(t)
    return cadence


@pytest.mark.parametrize(("stamps", "period"), [
    ((), None),
    ((1.0,), None),
    ((1.0, 1.0, 1.0), None),  # the same stamp again is no new arrival
    ((None, 1.0, None, 1.5), 0.5),
    ((0.0, 0.1, 0.2, 0.3), 0.1),
    ((0.0, 0.1, 0.6, 0.7), 0.5),  # one late arrival counts at once
    ((0.0, 0.1, 0.6, 0.7, 0.8, 0.9), 0.1),  # and is forgotten after `keep` on time
    ((5.0, 6.0, 1.0), None),  # back in time: a restarted source, counted afresh
    ((5.0, 6.0, 1.0, 1.2), 0.2),
])
def test_period(stamps, period) -> None:
    got = _fed(*stamps).period_s
    assert got == (None if period is None else pytest.approx(period))


@pytest.mark.parametrize(("stamps", "typical"), [
    ((), None),
    ((1.0, 1.5), 0.5),
    ((0.0, 0.3, 0.6, 0.9), 0.3),  # slow but steady
    ((0.0, 0.1, 0.2, 2.2), 0.1),  # a dropout that just ended is not the stream's rhythm
    ((0.0, 0.1, 1.1, 2.1), 1.0),  # a stream that slowed for good is
])
def test_typical(stamps, typical) -> None:
    got = _fed(*stamps).typical_s
    assert got == (None if typical is None else pytest.approx(typical))
