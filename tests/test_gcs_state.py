"""avoidd.gcs_state and avoidd.mapping.clearance: what the GCS is told, and what it costs."""

from __future__ import annotations

import math

import numpy as np
import octomap
import pytest

from avoidd.gcs_state import (
    CLEARANCE_REACH_M,
    UNKNOWN,
    CapReason,
    GcsState,
    PlannerState,
    named_value_messages,
    next_send_s,
    planner_state,
    values_of,
)
from avoidd.mapping.clearance import clearance_m
from avoidd.mavlink.codec import Codec

S = PlannerState


@pytest.mark.parametrize(("phase", "failsafe", "leg", "takeoff", "state"), [
    ("idle", False, "none", False, S.IDLE),
    ("idle", True, "none", False, S.IDLE),  # a failsafe on the ground holds nothing
    ("active", False, "none", True, S.TAKEOFF),
    ("active", False, "flying", True, S.TAKEOFF),  # the rest of a climb flown as a leg
    ("active", False, "flying", False, S.FLYING),
    ("active", False, "planning", False, S.PLANNING),
    ("active", False, "planning", True, S.PLANNING),
    ("active", False, "gave_up", False, S.GAVE_UP),
    ("active", True, "flying", False, S.FAILSAFE),
    ("active", True, "gave_up", False, S.FAILSAFE),
    ("paused", False, "none", False, S.PAUSED),
    ("handed_over", False, "none", False, S.HANDED_OVER),
    ("finished", False, "none", False, S.FINISHED),
])
def test_the_planner_state(phase, failsafe, leg, takeoff, state):
    assert planner_state(phase, failsafe, leg, takeoff) is state


@pytest.mark.parametrize(("state", "expected"), [
    (GcsState(1.234, S.FLYING, 2.5, CapReason.MAPS, 0.12),
     {"AVD_CLEAR": 1.234, "AVD_STATE": 2, "AVD_SPDCAP": 2.5, "AVD_CAPWHY": 2,
      "AVD_MAPAGE": 0.12}),
    # Unknown is -1, nothing near is the reach, and nothing is infinite on a graph.
    (GcsState(None, S.IDLE, None, CapReason.MISSION, None),
     {"AVD_CLEAR": UNKNOWN, "AVD_STATE": 0, "AVD_SPDCAP": UNKNOWN, "AVD_CAPWHY": 0,
      "AVD_MAPAGE": UNKNOWN}),
    (GcsState(math.inf, S.PLANNING, math.inf, CapReason.MISSION, math.nan),
     {"AVD_CLEAR": CLEARANCE_REACH_M, "AVD_STATE": 3, "AVD_SPDCAP": 100.0, "AVD_CAPWHY": 0,
      "AVD_MAPAGE": UNKNOWN}),
    (GcsState(-0.5, S.FAILSAFE, 0.1, CapReason.LINK, 7200.0),
     {"AVD_CLEAR": 0.0, "AVD_STATE": 5, "AVD_SPDCAP": 0.1, "AVD_CAPWHY": 1,
      "AVD_MAPAGE": 3600.0}),
])
def test_the_values_sent(state, expected):
    assert values_of(state) == pytest.approx(expected)


def test_the_messages_decode_to_the_values_with_their_names_and_time():
    state = GcsState(0.75, S.FLYING, 1.5, CapReason.MOVERS, 0.2)
    sender, receiver = Codec(1, 196), Codec(255, 190)
    data = b"".join(sender.encode(m) for m in named_value_messages(state, 12345))
    got = receiver.decode(data)
    assert [m.get_type() for m in got] == ["NAMED_VALUE_FLOAT"] * 5
    assert {m.name: m.value for m in got} == pytest.approx(values_of(state))
    assert {m.time_boot_ms for m in got} == {12345}
    assert all(len(m.name) <= 10 for m in got)


@pytest.mark.parametrize(("due", "now", "period", "following"), [
    (10.0, 10.0, 1.0, 11.0),
    (10.0, 10.02, 1.0, 11.0),  # polled a little late: the grid holds
    (0.0, 5.0, 1.0, 6.0),  # the link came up 5 s late: no burst to catch up
    (10.0, 10.6, 0.5, 11.1),  # a stall past the next one: a period from now
    (0.0, 0.91, 1.0, 1.91),  # the link came up just before the grid's next: not twice
])
def test_the_next_send(due, now, period, following):
    assert next_send_s(due, now, period) == pytest.approx(following)


def test_the_link_cost_is_150_bytes_each_time():
    """The README's figure: five frames of at most 30 bytes (MAVLink 2, unsigned)."""
    codec = Codec(1, 196)
    state = GcsState(3.0, S.FLYING, 3.0, CapReason.MISSION, 0.1)
    sizes = [len(codec.encode(m)) for m in named_value_messages(state, 1)]
    assert max(sizes) <= 30 and sum(sizes) <= 150


def _tree(occupied: list[tuple[float, float, float]], resolution: float = 0.1):
    tree = octomap.OcTree(resolution)
    for p in occupied:
        tree.updateNode(np.asarray(p, float), True)
    # Free space around, as a real map has: the walk must skip it.
    for x in np.arange(-2.0, 2.0, resolution):
        tree.updateNode(np.array([x, 2.0, 0.0]), False)
    return tree


@pytest.mark.parametrize(("occupied", "position", "expected"), [
    ([(1.05, 0.05, 0.05)], (0.05, 0.05, 0.05), 0.95),  # surface 0.05 before the centre
    ([(1.05, 0.05, 0.05), (0.35, 0.05, 0.05)], (0.05, 0.05, 0.05), 0.25),  # the nearer
    ([(0.05, 2.95, 0.05)], (0.05, 0.05, 0.05), 2.85),  # beyond the first box: the second
    ([(0.05, 0.05, -0.95), (2.05, 0.05, 0.05)], (0.05, 0.05, 0.05), 1.95),  # above the slab
    ([(3.05, 3.05, 0.05)], (0.05, 0.05, 0.05), math.inf),  # in the box's corner, beyond
    ([], (0.05, 0.05, 0.05), math.inf),
    ([(0.05, 0.05, 0.05)], (0.05, 0.05, 0.05), 0.0),  # inside one
])
def test_clearance_to_the_nearest_mapped_voxel(occupied, position, expected):
    got = clearance_m(_tree(occupied), position, CLEARANCE_REACH_M, 0.5)
    assert got == pytest.approx(expected, abs=1e-6)


def test_clearance_without_a_finite_position_is_unknown():
    assert math.isnan(clearance_m(_tree([(1.0, 0.0, 0.0)]), (math.nan, 0, 0), 4.0, 0.5))


def test_the_ground_below_does_not_count_but_a_wall_beside_does():
    ground = [(x, y, 2.05) for x in np.arange(-3, 3, 0.1) for y in np.arange(-3, 3, 0.1)]
    tree = _tree(ground)
    assert clearance_m(tree, (0.05, 0.05, 0.05), 4.0, 0.5) == math.inf
    tree.updateNode(np.array([0.05, 1.05, 0.05]), True)
    assert clearance_m(tree, (0.05, 0.05, 0.05), 4.0, 0.5) == pytest.approx(0.95)
