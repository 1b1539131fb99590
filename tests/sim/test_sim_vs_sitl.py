"""The simulator against ArduPilot Copter SITL on the same scripted probes.

SITL's figures were measured with bench/sim_vs_sitl.py and are kept as data
(tests/data/sitl_responses.json, with downsampled traces); here the project's simulated
vehicle is flown through the same probes in memory (bench/sitl_probes.py) and each figure
is checked against SITL's within its stated tolerance (bench/sitl_figures.py's TOLERANCES,
the README's table).
Where the simulator does not match today the case is an expected failure, strict: when the
model is changed to match, the test goes red until the mark (and the data, if re-measured)
is updated.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from avoidd.sim.options import SimOptions  # noqa: E402
from bench.sitl_figures import (  # noqa: E402
    MOTION_PROBES,
    REST_SPEED_M_S,
    TOLERANCES,
    ProbeTrace,
    Sample,
    figures,
    report_lag_s,
    rest_after,
    version_text,
)
from bench.sitl_probes import run_in_memory  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data" / "sitl_responses.json"
SITL = json.loads(DATA.read_text())
_ACCEL = ("the simulator's horizontal acceleration and jerk limits (3 m/s^2, 10 m/s^3) are "
          "above SITL's (WPNAV_ACCEL 2.5 m/s^2, PSC_JERK_XY 5 m/s^3) and its thrust follows "
          "the controller at once, with no attitude loop between")
_LAG = ("the simulator's reference rises at a jerk limit of 10 m/s^3 (SITL's PSC_JERK_XY is "
        "5) and its thrust follows the controller at once, with no attitude loop between")
MISMATCHES: dict[tuple[str, str], str] = {
    ("rates", "other_types"): "the simulator streams ATTITUDE, positions, SYS_STATUS and "
                              "more unasked; SITL sends only HEARTBEAT, STATUSTEXT and "
                              "PARAM_VALUE",
    ("rates", "attitude_hz"): "the simulator streams ATTITUDE at 10 Hz from boot; SITL "
                              "sends none until asked",
    ("arming", "arm_s"): "the simulator arms after --ekf-ready-s (5 s); SITL's EKF takes "
                         "about 40 s to accept GPS",
    ("step", "delay_s"): f"SITL takes 0.41 s to reach 0.2 m/s, the simulator 0.2 s: {_LAG}",
    ("brake", "delay_s"): f"SITL takes 0.41 s to reach 0.2 m/s, the simulator 0.2 s: {_LAG}",
    ("ramp", "overshoot_m"): f"SITL overshoots a stopped ramp by more: {_ACCEL}",
    ("ramp", "rest_s"): f"SITL takes longer to rest after the ramp stops: {_ACCEL}",
    ("brake", "rise_s"): f"SITL reaches 2 m/s later: {_ACCEL}",
    ("brake", "stop_m"): f"SITL brakes from 2 m/s over a longer distance: {_ACCEL}",
    ("brake", "rest_s"): f"SITL takes longer to rest after braking: {_ACCEL}",
    ("guid_timeout", "rest_s"): f"SITL takes longer to rest after the timeout: {_ACCEL}",
    ("loiter", "stop_m"): "SITL's LOITER brakes over a longer distance (LOIT_BRK_ACCEL, "
                          "LOIT_BRK_JERK); the simulator holds its controller's stopping "
                          "point",
}


@pytest.fixture(scope="module")
def sim() -> dict:
    """The simulator's figures, flown once through every probe in memory."""
    result = run_in_memory().result()
    assert result["error"] is None, result["error"]
    return result["figures"]


def _cases() -> list:
    cases = []
    for probe, figure in TOLERANCES:
        reason = MISMATCHES.get((probe, figure))
        marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
        cases.append(pytest.param(probe, figure, marks=marks, id=f"{probe}-{figure}"))
    return cases


@pytest.mark.parametrize(("probe", "figure"), _cases())
def test_simulator_matches_sitl(sim: dict, probe: str, figure: str) -> None:
    want = SITL["figures"][probe][figure]
    got = sim[probe][figure]
    tol = TOLERANCES[(probe, figure)]
    assert want is not None and got is not None, f"SITL {want}, simulator {got}"
    assert abs(got - want) <= tol + 1e-9, f"SITL {want}, simulator {got}, tolerance {tol}"


def test_streams_on_request_send_what_sitl_sends_unasked() -> None:
    """`--streams-on-request` (not the default, which the other tools rely on): nothing but
    HEARTBEAT before the probes ask, as SITL with its stream rates 0."""
    result = run_in_memory(SimOptions(streams_on_request=True)).result()
    assert result["error"] is None, result["error"]
    for figure in ("heartbeat_hz", "local_position_ned_hz", "attitude_hz"):
        want, got = SITL["figures"]["rates"][figure], result["figures"]["rates"][figure]
        assert abs(got - want) <= TOLERANCES[("rates", figure)] + 1e-9, (figure, want, got)


def test_every_mismatch_is_a_toleranced_figure() -> None:
    assert set(MISMATCHES) <= set(TOLERANCES)


def test_the_data_holds_every_figure_and_trace() -> None:
    assert SITL["error"] is None
    assert SITL["sw_version"] and SITL["git_hash"]
    for probe, figure in TOLERANCES:
        assert SITL["figures"][probe][figure] is not None, (probe, figure)
    for probe in MOTION_PROBES:
        trace = SITL["traces"][probe]
        assert len(trace) > 50
        assert all(b[0] > a[0] for a, b in zip(trace, trace[1:], strict=False))
    # SITL kept real time while it was measured, so its figures are not stretched.
    assert abs(SITL["clock_ratio"] - 1.0) < 0.02


def test_figures_from_the_recorded_trace_are_the_recorded_figures() -> None:
    """The figures are a function of the trace: recomputed from SITL's downsampled trace
    they come out near what was measured at the full rate."""
    for probe in ("step", "brake"):
        trace = ProbeTrace(probe, 0.0, (0.0, 0.0), 1.0, {"stop": 3.0})
        trace.samples = [Sample(t, x, 0.0, -2.0, v, 0.0, 0.0)
                         for t, x, v in SITL["traces"][probe]]
        again = figures(trace)
        for name, value in SITL["figures"][probe].items():
            if name == "report_lag_s":  # needs the true velocity, not kept in the trace
                continue
            assert math.isclose(again[name], value, abs_tol=0.15), (probe, name)


def _trace(name: str, t: np.ndarray, x: np.ndarray, events: dict | None = None) -> ProbeTrace:
    v = np.gradient(x, t)
    tr = ProbeTrace(name, 10.0, (5.0, 0.0), -1.0, events or {})
    tr.samples = [Sample(10.0 + ti, 5.0 - xi, 0.0, -2.0, -vi, 0.0, 0.0)
                  for ti, xi, vi in zip(t, x, v, strict=True)]
    return tr


def test_step_figures_on_a_known_response() -> None:
    """A first-order approach to 3.3 m (time constant 1 s) flown south: rise to 2.7 m at
    ln(11) s, 0.3 m past the 3 m target, at rest when the speed 3.3 exp(-t) < 0.1."""
    t = np.arange(0.0, 8.0, 0.01)
    f = figures(_trace("step", t, 3.3 * (1.0 - np.exp(-t))))
    assert f["rise_s"] == pytest.approx(math.log(3.3 / 0.6), abs=0.02)
    assert f["overshoot_m"] == pytest.approx(0.3, abs=0.01)
    assert f["rest_s"] == pytest.approx(math.log(3.3 / REST_SPEED_M_S), abs=0.02)
    assert f["peak_m_s"] == pytest.approx(3.3, abs=0.05)


def test_brake_figures_on_a_known_response() -> None:
    """2 m/s for 3 s, then a constant 1 m/s^2 deceleration: 2 m to stop, 2 s to rest."""
    t = np.arange(0.0, 8.0, 0.01)
    x = np.where(t < 3.0, 2.0 * t, 6.0 + 2.0 * np.minimum(t - 3.0, 2.0)
                 - 0.5 * np.minimum(t - 3.0, 2.0) ** 2)
    f = figures(_trace("brake", t, x, {"stop": 3.0}))
    assert f["stop_m"] == pytest.approx(2.0, abs=0.01)
    assert f["rest_s"] == pytest.approx(1.9, abs=0.05)  # below 0.1 m/s, 0.1 s before 0


def test_report_lag_on_a_known_delay() -> None:
    """An estimate that reports the true speed 0.15 s late, flown south."""
    t = np.arange(0.0, 8.0, 0.05)

    def speed(at: np.ndarray) -> np.ndarray:
        return np.clip(at, 0.0, 2.0) - np.clip(at - 3.0, 0.0, 2.0)

    tr = ProbeTrace("brake", 0.0, (0.0, 0.0), -1.0)
    tr.truth = [(ti, -vi, 0.0) for ti, vi in zip(t, speed(t), strict=True)]
    tr.samples = [Sample(ti, 0.0, 0.0, -2.0, -vi, 0.0, 0.0)
                  for ti, vi in zip(t, speed(t - 0.15), strict=True)]
    assert report_lag_s(tr) == pytest.approx(0.15, abs=0.011)
    tr.truth = []
    assert report_lag_s(tr) is None


def test_rest_is_none_while_still_moving() -> None:
    t = np.arange(0.0, 3.0, 0.1)
    assert rest_after(t, np.full(t.size, 0.5), 0.0) is None
    assert rest_after(t, np.zeros(t.size), 1.0) == 0.0


def test_version_text() -> None:
    assert version_text((4 << 24) | (7 << 16) | (0 << 8) | 0) == "4.7.0-dev"
    assert version_text((4 << 24) | (5 << 16) | (7 << 8) | 255) == "4.5.7-official"
    assert version_text(None) is None


def test_the_bench_compares_and_records_as_the_test_does(sim: dict) -> None:
    from bench.sim_vs_sitl import compare, record_text

    rows = compare(SITL["figures"], sim)
    assert [(p, f) for p, f, *_ in rows] == list(TOLERANCES)
    failing = {(p, f) for p, f, _, _, _, ok in rows if not ok}
    assert failing == set(MISMATCHES)
    assert json.loads(record_text(SITL)) == SITL
