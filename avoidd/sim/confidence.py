"""What a count of flights says with confidence: exact binomial (Clopper-Pearson) bounds on a
rate, one-sided, and nearest-rank percentiles.

"0 collisions in 3,000 flights" means the collision rate is under 0.1 % with 95 %
confidence: the largest rate at which seeing so few is still at least 5 % likely. The bound
is exact (no normal approximation, which says nothing at 0 events) and found by bisection on
the binomial tail, summed in log space, so it needs no scipy and holds for any count the
suite can fly. Pure functions: the scenario suite, the release gate and their tests share
them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence

CONFIDENCE = 0.95
_BISECTIONS = 100  # halvings of [0, 1]: far below a double's resolution of a rate


def upper_bound(events: int, trials: int, confidence: float = CONFIDENCE) -> float:
    """The one-sided upper confidence bound on a rate seen `events` times in `trials`: the
    rate p at which P(X <= events) = 1 - confidence. 1.0 with no trials (nothing known)."""
    _check(events, trials, confidence)
    if events == trials:
        return 1.0
    alpha = 1.0 - confidence
    return _bisect(lambda p: _tail(events, trials, p, below=True) > alpha)


def lower_bound(events: int, trials: int, confidence: float = CONFIDENCE) -> float:
    """The one-sided lower confidence bound: the rate p at which P(X >= events) =
    1 - confidence. 0.0 with no events (or no trials)."""
    _check(events, trials, confidence)
    if events == 0:
        return 0.0
    alpha = 1.0 - confidence
    return _bisect(lambda p: _tail(events, trials, p, below=False) < alpha)


def rate(events: int, trials: int) -> float | None:
    """events / trials, None with no trials."""
    return events / trials if trials else None


def percentile(values: Iterable[float], q: float) -> float:
    """The nearest-rank q-th percentile (0 < q <= 100) of the finite values; NaN without any.
    Nearest rank, as the suite's p95 has always been: the figure is a value some flight had."""
    if not 0.0 < q <= 100.0:
        raise ValueError(f"percentile: q must be in (0, 100], not {q!r}")
    ordered = sorted(v for v in values if math.isfinite(v))
    if not ordered:
        return math.nan
    return ordered[max(0, math.ceil(q / 100.0 * len(ordered)) - 1)]


def percentiles(values: Sequence[float], qs: Sequence[float], key: str,
                digits: int = 3) -> dict[str, float | None]:
    """{f"{key}_p{q}": value} for each q, rounded; None where there is no finite value."""
    out: dict[str, float | None] = {}
    for q in qs:
        value = percentile(values, q)
        out[f"{key}_p{q:g}"] = round(value, digits) if math.isfinite(value) else None
    return out


def _check(events: int, trials: int, confidence: float) -> None:
    if not 0 <= events <= trials:
        raise ValueError(f"confidence bound: need 0 <= events <= trials, got {events} of "
                         f"{trials}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence bound: confidence must be in (0, 1), not {confidence!r}")


def _bisect(below_root: Callable[[float], bool]) -> float:
    """The p in [0, 1] where `below_root(p)` turns from True to False."""
    lo, hi = 0.0, 1.0
    for _ in range(_BISECTIONS):
        mid = (lo + hi) / 2.0
        if below_root(mid):
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2.0


def _tail(k: int, n: int, p: float, *, below: bool) -> float:
    """P(X <= k) (`below`) or P(X >= k) for X ~ Binomial(n, p), 0 < p < 1, summing the
    terms of that side from k outwards in log space (each term from the last one)."""
    if p <= 0.0:
        return 1.0 if below or k == 0 else 0.0
    if p >= 1.0:
        return 1.0 if not below or k == n else 0.0
    log_p, log_q = math.log(p), math.log1p(-p)
    first = (math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1)
             + k * log_p + (n - k) * log_q)
    logs = [first]
    term = first
    if below:
        for i in range(k, 0, -1):  # term(i-1) = term(i) * i / (n - i + 1) * q / p
            term += math.log(i / (n - i + 1)) + log_q - log_p
            logs.append(term)
    else:
        for i in range(k, n):  # term(i+1) = term(i) * (n - i) / (i + 1) * p / q
            term += math.log((n - i) / (i + 1)) + log_p - log_q
            logs.append(term)
    top = max(logs)
    return math.exp(top) * math.fsum(math.exp(x - top) for x in logs)
