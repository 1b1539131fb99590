"""bench/sitl.py's quick set flown on ArduPilot Copter SITL: dense_field to the end, and again
with the pilot selecting LOITER on the way. It needs a SITL binary in $ARDUCOPTER, built from
source as the project's SITL notes say; CI cannot build one, so there it is skipped."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench import sitl  # noqa: E402

ARDUCOPTER = os.environ.get("ARDUCOPTER")
LOITER_STOP_WITHIN_S = 5.0

pytestmark = [
    pytest.mark.realtime,
    pytest.mark.skipif(not ARDUCOPTER, reason="$ARDUCOPTER is not set (an ArduPilot Copter "
                                              "SITL binary, which CI cannot build)"),
    pytest.mark.skipif(sitl.MAVPROXY is None, reason="MAVProxy is not installed"),
]


@pytest.mark.timeout(1200)
def test_quick_set_finishes_without_collision_and_loiter_stops_the_vehicle(tmp_path, capsys):
    assert sitl.main(["--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    figures = json.loads(out[-1])
    assert figures["runs"] == 2, out
    assert figures["finished"] == 2, out
    assert figures["collisions"] == 0, out
    assert figures["min_clearance_m"] > 0
    assert figures["takeover_stop_s"] is not None, out
    assert figures["takeover_stop_s"] < LOITER_STOP_WITHIN_S
