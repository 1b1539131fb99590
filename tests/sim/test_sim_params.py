"""PARAM_SET, PARAM_REQUEST_READ and PARAM_REQUEST_LIST for the parameters the simulator
models, answered as ArduPilot answers them (GCS_Param: a set value is announced on every
link with index -1; a refused one gets "Param write denied" and the old value)."""

from __future__ import annotations

import numpy as np
import pytest

from avoidd.mavlink.codec import mavlink
from avoidd.sim import params
from avoidd.sim.options import SimOptions
from tests.sim.sim_testing import VELOCITY_ONLY, World

# The simulator's own defaults, as it announces them (WPNAV_ACCEL in cm/s/s).
ACCEL_M_S2, JERK_M_S3 = SimOptions().max_accel_m_s2, SimOptions().max_jerk_m_s3

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


def _set(link, name: str, value: float, kind: int = REAL32) -> None:
    link.send(link.mav.param_set_encode(1, 1, name.encode(), value, kind))
    link.world.step()


def _values(link, name: str) -> list:
    return [m for m in link.received("PARAM_VALUE") if m.param_id == name]


def test_read_by_name_and_by_index() -> None:
    world = World(guid_timeout_s=0.5)
    gcs = world.link()
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"GUID_TIMEOUT", -1))
    reply = gcs.wait_for("PARAM_VALUE")
    assert (reply.param_id, reply.param_value, reply.param_type) == ("GUID_TIMEOUT", 0.5,
                                                                     REAL32)
    assert reply.param_index == params.index_of("GUID_TIMEOUT")
    index = params.index_of("WPNAV_ACCEL")
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"", index))
    reply = gcs.wait_for("PARAM_VALUE", match=lambda m: m.param_id == "WPNAV_ACCEL")
    assert reply.param_value == pytest.approx(ACCEL_M_S2 * 100)  # cm/s/s, as ArduPilot
    assert reply.param_index == index and reply.param_count == len(params.PARAMS)


def test_unknown_name_or_index_gets_no_answer() -> None:
    world = World()
    gcs = world.link()
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"NO_SUCH_PARAM", -1))
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"", len(params.PARAMS)))
    _set(gcs, "NO_SUCH_PARAM", 1.0)
    world.run(1.0)
    assert gcs.received("PARAM_VALUE") == []


def test_list_sends_every_modelled_parameter_with_its_index() -> None:
    world = World(avoid_enable=True)
    gcs = world.link()
    gcs.send(gcs.mav.param_request_list_encode(1, 1))
    world.step()
    got = {m.param_id: (m.param_index, m.param_value, m.param_type)
           for m in gcs.received("PARAM_VALUE")}
    assert list(got) == [p.name for p in params.PARAMS]
    assert [i for i, _, _ in got.values()] == list(range(len(params.PARAMS)))
    assert got["AVOID_ENABLE"][1:] == (3.0, mavlink.MAV_PARAM_TYPE_INT8)
    assert got["PSC_JERK_XY"][1] == pytest.approx(JERK_M_S3)


def test_set_is_announced_on_every_link_and_read_back() -> None:
    world = World()
    gcs, companion = world.link(), world.link(1, 191)
    _set(gcs, "GUID_TIMEOUT", 0.5)
    for link in (gcs, companion):
        (echo,) = _values(link, "GUID_TIMEOUT")
        assert (echo.param_value, echo.param_index) == (0.5, 65535)  # index -1
    assert world.vehicle.autopilot.options.guid_timeout_s == 0.5
    _set(gcs, "WPNAV_ACCEL", 150.0)
    assert world.vehicle.autopilot.limits.accel_m_s2 == pytest.approx(1.5)
    assert world.vehicle.autopilot.controller.limits.accel_m_s2 == pytest.approx(1.5)
    _set(gcs, "AVOID_MARGIN", 1.2)
    assert world.vehicle.autopilot.proximity.margin_m == pytest.approx(1.2)
    _set(gcs, "AVOID_ENABLE", 2.0, mavlink.MAV_PARAM_TYPE_INT8)  # proximity only
    assert world.vehicle.autopilot.options.avoid_enable
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"WPNAV_ACCEL", -1))
    world.step()
    assert _values(gcs, "WPNAV_ACCEL")[-1].param_value == pytest.approx(150.0)


def test_a_refused_value_is_named_and_the_old_one_echoed() -> None:
    world = World()
    gcs, companion = world.link(), world.link(1, 191)
    _set(gcs, "WPNAV_ACCEL", 0.0)
    (echo,) = _values(gcs, "WPNAV_ACCEL")
    assert echo.param_value == pytest.approx(ACCEL_M_S2 * 100)
    assert "Param write denied (WPNAV_ACCEL 0)" in gcs.texts()
    assert _values(companion, "WPNAV_ACCEL") == []  # only the link that asked
    assert world.vehicle.autopilot.limits.accel_m_s2 == pytest.approx(ACCEL_M_S2)
    _set(gcs, "GUID_TIMEOUT", float("nan"))  # ArduPilot ignores a value that is not finite
    assert _values(gcs, "GUID_TIMEOUT") == []
    assert world.vehicle.autopilot.options.guid_timeout_s == SimOptions().guid_timeout_s


def _speed_after(world: World, gcs, seconds: float) -> float:
    """Speed `seconds` after one velocity target of 2 m/s, never repeated."""
    world.flying_guided(gcs)
    gcs.setpoint(VELOCITY_ONLY, vel=(2.0, 0.0, 0.0))
    world.run(seconds)
    return world.vehicle.truth.vn_m_s


def test_guid_timeout_set_by_param_set_takes_effect_in_flight() -> None:
    """The probe's step: GUID_TIMEOUT 0.5 by PARAM_SET, as on SITL; a silent velocity target
    is dropped 0.5 s after it came, not after the default 3 s."""
    default = World()
    assert _speed_after(default, default.link(), 2.9) > 1.9
    world = World()
    gcs = world.link()
    _set(gcs, "GUID_TIMEOUT", 0.5)
    assert _speed_after(world, gcs, 2.9) < 0.3


def test_wpnav_accel_set_by_param_set_limits_the_acceleration() -> None:
    world = World()
    gcs = world.link()
    _set(gcs, "WPNAV_ACCEL", 100.0)
    world.flying_guided(gcs)
    start = len(world.vehicle.track)
    gcs.setpoint(VELOCITY_ONLY, vel=(3.0, 0.0, 0.0))
    world.run(1.0)
    vn = np.array([s.vn_m_s for s in world.vehicle.track[start:]])
    t = np.array([s.t_s for s in world.vehicle.track[start:]])
    assert np.diff(vn).max() / np.diff(t).min() <= 1.0 + 0.1
    assert vn[-1] < 1.0  # at the default 2.5 m/s^2 it would be near 2 m/s after 1 s
