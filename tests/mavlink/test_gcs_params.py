"""avoidd's own parameters over MAVLink (avoidd.tuning): a ground station's pymavlink
(`param_request_list_send`, `param_set_send`, as MAVProxy's param module calls them) sends
through the simulated autopilot, which routes to component 196 as ArduPilot does, and the
daemon's core answers, applies, keeps, or refuses in flight saying why."""

from __future__ import annotations

import functools
import logging
import math
from pathlib import Path

import pytest

from avoidd.config import load_config
from avoidd.mavlink.codec import mavlink
from avoidd.mission.wpl import read_wpl
from avoidd.params_file import keep
from avoidd.sim.in_memory import Flight, make_flight

DEMO = Path(__file__).resolve().parents[2] / "missions" / "demo.waypoints"
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


class _Wire:
    """What pymavlink writes its frames to: the ground station's link."""

    def __init__(self) -> None:
        self.data = bytearray()

    def write(self, data: bytes) -> None:
        self.data += data


class Gcs:
    """pymavlink as a GCS's sender (system 255), into the simulated ground station's link."""

    def __init__(self, flight: Flight) -> None:
        self.flight = flight
        self.wire = _Wire()
        self.mav = mavlink.MAVLink(self.wire, srcSystem=255, srcComponent=190)

    def flush(self, run_s: float = 0.3) -> None:
        self.flight.gcs.send_bytes(bytes(self.wire.data))
        self.wire.data.clear()
        self.flight.harness.run_for(run_s)

    def answers(self, since: int = 0) -> list[tuple[str, float]]:
        return [(name, value) for _, comp, name, value in self.flight.gcs.param_values[since:]
                if comp == 196]

    def set(self, name: str, value: float, component: int = 196) -> list[tuple[str, float]]:
        since = len(self.flight.gcs.param_values)
        self.mav.param_set_send(1, component, name.encode(), value, REAL32)
        self.flush()
        return self.answers(since)

    def texts(self) -> list[str]:
        return self.flight.texts()


@pytest.fixture
def rig(tmp_path):
    params = tmp_path / "params.yaml"
    flight = make_flight(keep=functools.partial(keep, params))
    return flight, Gcs(flight), params


def test_the_list_has_the_three_parameters_at_their_values(rig):
    flight, gcs, _ = rig
    gcs.mav.param_request_list_send(1, 196)
    gcs.flush()
    config = flight.companion.config
    names, values = zip(*gcs.answers())
    assert names == ("AVD_CRUISE_SPD", "AVD_MAP_BUDGET", "AVD_MARGIN")
    assert values == pytest.approx((config.guidance.cruise_speed_m_s,
                                    config.guidance.map_budget_m, config.planning.margin_m))


def test_read_by_name_and_by_index(rig):
    _, gcs, _ = rig
    gcs.mav.param_request_read_send(1, 196, b"AVD_MARGIN", -1)
    gcs.mav.param_request_read_send(1, 196, b"", 1)
    gcs.mav.param_request_read_send(1, 196, b"", 7)  # no such index: no answer
    gcs.mav.param_request_read_send(1, 0, b"", 0)  # every component's first: not ours
    gcs.mav.param_request_read_send(1, 0, b"AVD_CRUISE_SPD", -1)  # by name: ours
    gcs.flush()
    assert [name for name, _ in gcs.answers()] == ["AVD_MARGIN", "AVD_MAP_BUDGET",
                                                   "AVD_CRUISE_SPD"]


def test_a_set_on_the_ground_applies_answers_and_is_kept_for_the_next_start(rig, tmp_path):
    flight, gcs, params = rig
    assert gcs.set("AVD_CRUISE_SPD", 2.0) == [("AVD_CRUISE_SPD", 2.0)]
    assert flight.companion.config.guidance.cruise_speed_m_s == 2.0
    assert flight.companion.sequencer.flight.speed_m_s == 2.0
    restarts = flight.companion.planning.restarts
    assert gcs.set("AVD_MARGIN", 0.2) == [("AVD_MARGIN", pytest.approx(0.2))]
    assert flight.companion.planning.restarts == restarts + 1  # the planner rebuilt
    assert flight.companion.planning.replanner.settings.planner.margin_m == 0.2
    assert "avoidd: AVD_CRUISE_SPD set to 2 (guidance.cruise_speed_m_s)" in gcs.texts()
    config_path = tmp_path / "config.yaml"
    config_path.write_text(f"gcs:\n  params_file: \"{params}\"\n")
    again = load_config(config_path)
    assert (again.guidance.cruise_speed_m_s, again.planning.margin_m) == (2.0, 0.2)


def test_out_of_range_is_refused_in_the_configs_words(rig):
    flight, gcs, params = rig
    assert gcs.set("AVD_CRUISE_SPD", 9.0) == [("AVD_CRUISE_SPD", 3.0)]  # the value in force
    assert ("avoidd: AVD_CRUISE_SPD refused: guidance.cruise_speed_m_s: 9 exceeds "
            "guidance.max_speed_m_s (8)") in "".join(gcs.texts())
    assert not params.exists()


def test_sets_for_another_component_or_name_are_not_ours(rig):
    flight, gcs, _ = rig
    assert gcs.set("AVD_MARGIN", 0.3, component=1) == []  # the autopilot's: not ours
    assert gcs.set("AVD_MARGIN", 0.3, component=0) == []  # a broadcast set: not ours either
    assert flight.companion.config.planning.margin_m == 0.1
    assert gcs.set("WPNAV_SPEED", 500) == []
    assert "avoidd: no parameter WPNAV_SPEED" in gcs.texts()


def test_a_refusal_resent_is_answered_each_time_but_told_once(rig, caplog):
    flight, gcs, _ = rig
    with caplog.at_level(logging.WARNING, logger="avoidd.companion"):
        for _ in range(3):  # as MAVProxy resends a set answered with another value
            assert gcs.set("AVD_MARGIN", 5.0) == [("AVD_MARGIN", pytest.approx(0.1))]
        for name in ("NOPE_1", "NOPE_1", "NOPE_2"):
            gcs.set(name, 1.0)
    told = [t for t in gcs.texts() if "AVD_MARGIN refused" in t or "no parameter" in t]
    assert told == ["avoidd: AVD_MARGIN refused: planning.margin_m: 5 is out of range (0 "
                    "to 1)", "avoidd: no parameter NOPE_1", "avoidd: no parameter NOPE_2"]
    assert len([r for r in caplog.records if "parameter AVD_MARGIN" in r.getMessage()]) == 1
    flight.harness.run_for(3.0)
    gcs.set("AVD_MARGIN", 5.0)  # later: told again
    assert len([r for r in caplog.records if "parameter AVD_MARGIN" in r.getMessage()]) == 2


def test_in_flight_what_is_unsafe_is_refused_and_the_speed_changes_at_once(rig, caplog):
    flight, gcs, _ = rig
    flight.upload(read_wpl(DEMO))
    flight.start()
    h = flight.harness
    assert h.run_until(lambda: flight.companion.sequencer.flight.leg_state == "flying", 30)
    h.run_for(3.0)
    with caplog.at_level(logging.WARNING, logger="avoidd.companion"):
        assert gcs.set("AVD_MARGIN", 0.05) == [("AVD_MARGIN", pytest.approx(0.1))]
    refusal = "AVD_MARGIN refused: not while armed (the planner is rebuilt with it)"
    assert f"avoidd: {refusal}" in "".join(gcs.texts())
    lines = [r.getMessage() for r in caplog.records if "AVD_" in r.getMessage()]
    assert lines == [f"GCS parameter {refusal}"]  # one clear line
    assert gcs.set("AVD_MAP_BUDGET", 3.0) == [("AVD_MAP_BUDGET", 1.5)]  # more: refused
    assert gcs.set("AVD_MAP_BUDGET", 1.0) == [("AVD_MAP_BUDGET", 1.0)]  # less: taken
    assert flight.companion.sequencer.flight.settings.map_budget_m == 1.0
    # The cruise speed: at once, as a DO_CHANGE_SPEED would.
    assert gcs.set("AVD_CRUISE_SPD", 1.0) == [("AVD_CRUISE_SPD", 1.0)]
    h.run_for(4.0)
    recent = [s for s in flight.sim.track if s.t_s >= h.now - 1.5]
    assert recent and max(math.hypot(s.vn_m_s, s.ve_m_s) for s in recent) < 1.1
