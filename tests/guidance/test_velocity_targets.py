"""Path setpoints turned into velocity targets: the companion's position loop."""

from __future__ import annotations

import math

import pytest

from avoidd.guidance.velocity_targets import VERTICAL_LIMIT_M_S, velocity_target
from avoidd.mavlink.setpoints import MASK_VELOCITY_YAW, Setpoint

HERE = (10.0, -2.0, -1.5)


def _close(a, b, tol=1e-9) -> bool:
    return all(math.isclose(x, y, abs_tol=tol) for x, y in zip(a, b, strict=True))


def test_on_the_reference_the_feed_forward_is_sent_with_the_yaw() -> None:
    out = velocity_target(Setpoint(HERE, (2.0, 1.0, -0.5), 0.7), HERE, 1.0, 8.0)
    assert out.position_ned is None
    assert _close(out.velocity_ned, (2.0, 1.0, -0.5))
    assert out.yaw_rad == 0.7
    assert out.type_mask == MASK_VELOCITY_YAW


def test_the_position_error_is_closed_at_the_gain() -> None:
    ref = (HERE[0] + 0.5, HERE[1] - 0.2, HERE[2] + 0.1)
    out = velocity_target(Setpoint(ref, (1.0, 0.0, 0.0), None), HERE, 2.0, 8.0)
    assert _close(out.velocity_ned, (1.0 + 2.0 * 0.5, 2.0 * -0.2, 2.0 * 0.1))
    assert out.yaw_rad is None
    # Behind the reference speeds up, ahead of it slows down: the loop pulls toward it.
    ahead = velocity_target(Setpoint(HERE, (1.0, 0.0, 0.0)), (HERE[0] + 0.4, *HERE[1:]),
                            1.0, 8.0)
    assert _close(ahead.velocity_ned, (0.6, 0.0, 0.0))


def test_a_reference_at_rest_is_approached_and_held() -> None:
    goal = (HERE[0] + 0.3, HERE[1], HERE[2])
    out = velocity_target(Setpoint(goal), HERE, 1.0, 8.0)  # velocity (0, 0, 0): a stop
    assert _close(out.velocity_ned, (0.3, 0.0, 0.0))
    assert _close(velocity_target(Setpoint(goal), goal, 1.0, 8.0).velocity_ned, (0, 0, 0))


def test_the_horizontal_speed_is_limited_keeping_the_direction() -> None:
    ref = (HERE[0] + 3.0, HERE[1] + 4.0, HERE[2])
    out = velocity_target(Setpoint(ref, (3.0, 4.0, 0.0)), HERE, 1.0, 5.0)
    vn, ve, vd = out.velocity_ned
    assert math.isclose(math.hypot(vn, ve), 5.0)
    assert math.isclose(vn / ve, 3.0 / 4.0) and vd == 0.0


def test_the_vertical_speed_is_limited_keeping_the_direction() -> None:
    # A climb over an obstacle: capped, it still climbs along the path, not below it.
    ref = (HERE[0] + 1.0, HERE[1], HERE[2] - 2.0)
    out = velocity_target(Setpoint(ref, (1.0, 0.0, -2.0)), HERE, 1.0, 8.0)
    vn, ve, vd = out.velocity_ned
    assert math.isclose(vd, -VERTICAL_LIMIT_M_S)
    assert math.isclose(vn / vd, 2.0 / -4.0) and ve == 0.0
    out = velocity_target(Setpoint(ref, (1.0, 0.0, -2.0)), HERE, 1.0, 8.0, max_speed_z_m_s=0.5)
    assert math.isclose(out.velocity_ned[2], -0.5)


@pytest.mark.parametrize("sp", [
    Setpoint(None, (0.0, 0.0, 0.0)),  # the failsafe hold: no position trusted
    Setpoint(None, (1.0, 0.0, 0.0), 0.3),  # already a velocity
    Setpoint((20.0, 0.0, -1.5), None, 0.2),  # thesis mode: ArduPilot flies to it itself
    Setpoint((20.0, 0.0, -1.5), None),
])
def test_holds_and_position_only_targets_pass_unchanged(sp: Setpoint) -> None:
    assert velocity_target(sp, HERE, 1.0, 8.0) is sp


def test_no_nan_is_made() -> None:
    far = (1e30, -1e30, 1e30)
    out = velocity_target(Setpoint(far, (0.0, 0.0, 0.0)), HERE, 3.0, 8.0)
    assert all(math.isfinite(v) for v in out.velocity_ned)
    assert math.hypot(*out.velocity_ned[:2]) <= 8.0 + 1e-9
    assert abs(out.velocity_ned[2]) <= VERTICAL_LIMIT_M_S + 1e-9
    huge = Setpoint((1.7e308, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert velocity_target(huge, (-1.7e308, 0.0, 0.0), 3.0, 8.0) is huge
    # A vehicle position that is not finite turns nothing: the path target goes as it is.
    sp = Setpoint((1.0, 2.0, -1.0), (1.0, 0.0, 0.0), 0.1)
    assert velocity_target(sp, (math.nan, 0.0, 0.0), 1.0, 8.0) is sp
    bad = Setpoint((math.nan, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert velocity_target(bad, HERE, 1.0, 8.0) is bad
