"""Clopper-Pearson one-sided 95 % bounds against published and closed-form values, and the
nearest-rank percentiles the suite reports."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest

from avoidd.sim.confidence import lower_bound, percentile, percentiles, rate, upper_bound

# (events, trials, upper, lower): one-sided 95 % exact bounds. 0 of n and n of n have closed
# forms, 1 - 0.05 ** (1 / n) and 0.05 ** (1 / n); the others are the two-sided 90 %
# Clopper-Pearson intervals of the usual tables (5 of 10: 0.2224-0.7776; 1 of 10's upper
# 0.3942; 1 of 100's upper 0.0466, under the Poisson 4.74 %).
TABLE = [
    (0, 3000, 1 - 0.05 ** (1 / 3000), 0.0),
    (0, 10, 0.2589, 0.0),
    (0, 20, 0.1391, 0.0),
    (10, 10, 1.0, 0.7411),
    (1, 10, 0.3942, 1 - 0.95 ** 0.1),
    (5, 10, 0.7776, 0.2224),
    (1, 100, 0.0466, 0.0005),
    (3000, 3000, 1.0, 0.05 ** (1 / 3000)),
]


@pytest.mark.parametrize("events, trials, upper, lower", TABLE)
def test_bounds_match_the_table(events: int, trials: int, upper: float, lower: float) -> None:
    assert upper_bound(events, trials) == pytest.approx(upper, abs=6e-5)
    assert lower_bound(events, trials) == pytest.approx(lower, abs=6e-5)


def test_no_collision_in_3000_flights_is_under_a_tenth_of_a_percent() -> None:
    bound = upper_bound(0, 3000)
    assert 0.00099 < bound < 0.001


def _exact_tail(k: int, n: int, p: float, below: bool) -> float:
    q = Fraction(p)
    span = range(k + 1) if below else range(k, n + 1)
    return float(sum(math.comb(n, i) * q**i * (1 - q) ** (n - i) for i in span))


@pytest.mark.parametrize("events, trials", [(0, 7), (1, 7), (3, 25), (12, 40), (39, 40)])
def test_the_bound_is_where_the_exact_tail_is_five_percent(events: int, trials: int) -> None:
    assert _exact_tail(events, trials, upper_bound(events, trials), True) == \
        pytest.approx(0.05, abs=1e-9)
    if events:  # with none, the lower bound is 0 itself
        assert _exact_tail(events, trials, lower_bound(events, trials), False) == \
            pytest.approx(0.05, abs=1e-9)


def test_bounds_tighten_with_more_flights_and_bracket_the_rate() -> None:
    uppers = [upper_bound(0, n) for n in (10, 100, 1000, 10000)]
    assert uppers == sorted(uppers, reverse=True)
    for k, n in [(3, 100), (50, 100), (97, 100)]:
        assert lower_bound(k, n) < k / n < upper_bound(k, n)
    assert upper_bound(0, 0) == 1.0 and lower_bound(0, 0) == 0.0
    assert rate(0, 0) is None and rate(3, 4) == 0.75


@pytest.mark.parametrize("events, trials, confidence, what", [
    (-1, 3, 0.95, "0 <= events <= trials"), (4, 3, 0.95, "0 <= events <= trials"),
    (1, 3, 1.0, "confidence must be"), (1, 3, 0.0, "confidence must be"),
])
def test_bad_counts_say_what_is_wrong(events: int, trials: int, confidence: float,
                                      what: str) -> None:
    for bound in (upper_bound, lower_bound):
        with pytest.raises(ValueError, match=what):
            bound(events, trials, confidence)


def test_nearest_rank_percentiles() -> None:
    values = [float(v) for v in range(1, 101)]
    assert percentile(values, 50) == 50.0
    assert percentile(values, 95) == 95.0
    assert percentile(values, 100) == 100.0
    assert percentile([3.0, math.nan, 1.0, math.inf, 2.0], 50) == 2.0
    assert math.isnan(percentile([], 50))
    assert percentiles([0.5, 0.1, 0.3], [5, 50], "clear") == {"clear_p5": 0.1, "clear_p50": 0.3}
    assert percentiles([], [50], "ratio") == {"ratio_p50": None}
    with pytest.raises(ValueError, match="q must be"):
        percentile(values, 0)
