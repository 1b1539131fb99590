"""SET_POSITION_TARGET_LOCAL_NED type masks, and the simulator reading them as ArduPilot does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from avoidd.mavlink.codec import Codec
from avoidd.mavlink.setpoints import (
    MASK_POSITION,
    MASK_POSITION_VELOCITY,
    MASK_POSITION_VELOCITY_YAW,
    MASK_POSITION_YAW,
    MASK_VELOCITY,
    MASK_VELOCITY_YAW,
    Setpoint,
    encode_setpoint,
)
from avoidd.sim.setpoints import SetpointKind, decode_setpoint


def _round_trip(sp: Setpoint):
    codec = Codec(1, 196)
    msg = encode_setpoint(codec.mav, sp, 1000, 1, 1)
    (decoded,) = Codec(1, 1).decode(codec.encode(msg))
    return decoded


def test_masks_are_those_ardupilot_documents() -> None:
    assert (MASK_POSITION, MASK_POSITION_YAW) == (3576, 2552)
    assert (MASK_POSITION_VELOCITY, MASK_POSITION_VELOCITY_YAW) == (3520, 2496)
    # 0b100111000111: position, acceleration and yaw rate ignored (ArduPilot also ignores
    # the force bit, 512, whenever acceleration is ignored).
    assert (MASK_VELOCITY, MASK_VELOCITY_YAW) == (3527, 2503)


def test_the_failsafe_hold_is_a_velocity_alone() -> None:
    hold = Setpoint(None, (0.0, 0.0, 0.0))
    assert hold.type_mask == MASK_VELOCITY == 3527
    msg = _round_trip(hold)
    assert msg.type_mask == 3527
    assert (msg.vx, msg.vy, msg.vz, msg.yaw) == (0.0, 0.0, 0.0, 0.0)


def test_a_velocity_carries_a_yaw() -> None:
    sp = Setpoint(None, (1.5, -0.5, 0.25), 1.25)
    assert sp.type_mask == MASK_VELOCITY_YAW
    msg = _round_trip(sp)
    assert msg.type_mask == MASK_VELOCITY_YAW
    assert (msg.vx, msg.vy, msg.vz) == (1.5, -0.5, 0.25)
    assert math.isclose(msg.yaw, 1.25, rel_tol=1e-6)
    # The simulated Copter reads it as a velocity target with a yaw, as ArduPilot does.
    decoded = decode_setpoint(msg, np.zeros(3), 0.0)
    assert decoded.kind is SetpointKind.VELOCITY
    assert decoded.pos_ned is None
    np.testing.assert_allclose(decoded.vel_ned, (1.5, -0.5, 0.25))
    assert math.isclose(decoded.yaw_rad, 1.25, rel_tol=1e-6)


def test_a_velocity_setpoint_needs_a_velocity() -> None:
    with pytest.raises(ValueError, match="needs a velocity"):
        Setpoint(None, None)
    with pytest.raises(ValueError, match="needs a velocity"):
        Setpoint(None, None, 0.5)


def test_non_finite_setpoints_are_refused() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        _round_trip(Setpoint(None, (math.nan, 0.0, 0.0), 0.1))
    with pytest.raises(ValueError, match="non-finite"):
        _round_trip(Setpoint(None, (0.0, 0.0, 0.0), math.inf))
