"""OBSTACLE_DISTANCE as built for ArduPilot: through the codec and back unchanged."""

from __future__ import annotations

import pytest

from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.obstacle_distance import obstacle_distance_message


def test_round_trip_through_the_codec() -> None:
    sectors = [200 + j for j in range(9)] + [65535] * 54 + [300 + j for j in range(9)]
    sender, receiver = Codec(1, 196), Codec(255, 190)
    msg = obstacle_distance_message(sectors, 35, 800, 123_456_789)
    (got,) = receiver.decode(sender.encode(msg))
    assert got.get_type() == "OBSTACLE_DISTANCE"
    assert list(got.distances) == sectors
    assert got.frame == mavlink.MAV_FRAME_BODY_FRD
    assert got.increment_f == 5.0 and got.increment == 5
    assert got.angle_offset == 0.0
    assert (got.min_distance, got.max_distance) == (35, 800)
    assert got.sensor_type == mavlink.MAV_DISTANCE_SENSOR_INFRARED
    assert got.time_usec == 123_456_789
    assert (got.get_srcSystem(), got.get_srcComponent()) == (1, 196)


@pytest.mark.parametrize(("sectors", "min_cm", "max_cm", "match"), [
    ([100] * 71, 35, 800, "72 sectors"),
    ([100] * 71 + [70000], 35, 800, "uint16"),
    ([100] * 72, 0, 800, "min_cm"),
    ([100] * 72, 800, 35, "min_cm"),
    ([100] * 72, 35, 65535, "min_cm"),
])
def test_bad_input_is_refused(sectors: list[int], min_cm: int, max_cm: int, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        obstacle_distance_message(sectors, min_cm, max_cm, 0)
