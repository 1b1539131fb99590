"""Property tests of mission items on their way to becoming flight: any item becomes a step
or a Skip whose reason the pilot reads beside the item's seq; a WPL file loads or names its
line and field; and a sequencer fed any mission never sends a non-finite setpoint, never
plans toward a skipped item, and holds while no path comes."""

from __future__ import annotations

import math
import struct

import pytest
from flight_fakes import QueuedPlanning, RecordingPort
from hypothesis import given, settings
from hypothesis import strategies as st
from mission_frame import FRAME, HOME, ORIGIN, REL, item_at

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import GLOBAL_FRAMES, MissionItem
from avoidd.mavlink.vehicle_state import (
    Attitude,
    Heartbeat,
    Home,
    LocalPosition,
    Stamped,
    VehicleState,
)
from avoidd.mission.sequencer import MissionSequencer, Phase
from avoidd.mission.settings import SequencerSettings
from avoidd.mission.steps import (
    MAX_ALTITUDE_M,
    ChangeSpeed,
    Land,
    MissionError,
    ReturnToLaunch,
    Skip,
    Takeoff,
    Waypoint,
    check_bounds,
    to_step,
    to_steps,
)
from avoidd.mission.wpl import WplError, format_wpl, parse_wpl
from avoidd.planning.base import FailureKind, Path, PlanningFailure
from avoidd.planning.replanner import PathUpdate, PlanFailed

FAST = settings(max_examples=150, deadline=None)
SLOW = settings(max_examples=100, deadline=None)

HOME_DOWN = ORIGIN.alt_m - HOME.alt_m

WP, TAKEOFF, LAND, RTL, SPEED = (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF,
                                 mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                                 mavlink.MAV_CMD_DO_CHANGE_SPEED)
FRAMES = st.one_of(st.sampled_from(sorted(GLOBAL_FRAMES | {mavlink.MAV_FRAME_LOCAL_NED,
                                                           mavlink.MAV_FRAME_MISSION})),
                   st.integers(0, 255))
COMMANDS = st.one_of(st.sampled_from([WP, WP, TAKEOFF, LAND, RTL, SPEED]),
                     st.integers(0, 65535))
FLOAT32_MAX = struct.unpack("f", b"\xff\xff\x7f\x7f")[0]
# MAVLink floats are float32: anything from NaN to +-3.4e38, plus everyday values.
F32 = st.one_of(st.floats(width=32), st.sampled_from([0.0, -1.0, 1.0, 5.0, 1e4, -1e4,
                                                      FLOAT32_MAX, -FLOAT32_MAX]))
ALT = st.one_of(F32, st.floats(-5, 50), st.floats(1001, 1e9))
INT32 = st.integers(-(2**31), 2**31 - 1)
# degE7 near the origin, at and beyond the +-90 / +-180 limits, or anywhere in int32.
LAT = st.one_of(st.integers(449_990_000, 450_010_000), st.sampled_from([0, 900_000_000,
                900_000_001, -900_000_001]), INT32)
LON = st.one_of(st.integers(75_990_000, 76_010_000), st.sampled_from([0, 1_800_000_000,
                1_800_000_001, -1_800_000_001]), INT32)


@st.composite
def items(draw: st.DrawFn, seq: int | None = None) -> MissionItem:
    frame = draw(FRAMES)
    local = frame == mavlink.MAV_FRAME_LOCAL_NED
    return MissionItem(
        seq=draw(st.integers(0, 65535)) if seq is None else seq,
        frame=frame, command=draw(COMMANDS),
        param1=draw(F32), param2=draw(st.one_of(F32, st.floats(0, 20))),
        param3=draw(F32), param4=draw(F32),
        x=draw(st.integers(-30, 30) if local else LAT),
        y=draw(st.integers(-30, 30) if local else LON),
        z=draw(st.one_of(st.floats(-20, 2), ALT) if local else ALT),
        current=draw(st.integers(0, 1)), autocontinue=draw(st.integers(0, 1)),
    )


def finite(values: tuple[float, ...]) -> bool:
    return all(math.isfinite(v) for v in values)


def check_step(item: MissionItem) -> None:
    """One item's step: flyable values only, or a Skip with a reason."""
    step = to_step(item, FRAME)
    assert step.seq == item.seq
    if isinstance(step, Skip):
        assert isinstance(step.reason, str) and step.reason.strip()
        return
    assert item.command in (WP, TAKEOFF, LAND, RTL, SPEED), step
    if isinstance(step, Takeoff):
        assert item.command == TAKEOFF
        assert math.isfinite(step.altitude_m) and 0 < step.altitude_m <= MAX_ALTITUDE_M
    elif isinstance(step, Waypoint):
        assert item.command == WP and math.isfinite(item.z)
        north, east, down = step.position
        assert math.isfinite(down)
        assert 0.5 <= HOME_DOWN - down <= MAX_ALTITUDE_M, step
        assert finite((north, east)) != step.keep_horizontal
        assert math.isfinite(step.hold_s) and step.hold_s >= 0
        if item.frame in GLOBAL_FRAMES:
            assert abs(item.x) <= 900_000_000 and abs(item.y) <= 1_800_000_000
            assert item.frame not in (mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                                      mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
        else:
            assert item.frame == mavlink.MAV_FRAME_LOCAL_NED
    elif isinstance(step, ChangeSpeed):
        assert item.command == SPEED
        assert step.speed_m_s is None or (math.isfinite(step.speed_m_s) and step.speed_m_s > 0)
    elif isinstance(step, Land):
        assert item.command == LAND
        assert step.position is None or finite(step.position)
    else:
        assert isinstance(step, ReturnToLaunch) and item.command == RTL


@FAST
@given(items())
def test_any_item_becomes_a_flyable_step_or_a_skip_with_a_reason(item: MissionItem) -> None:
    check_step(item)


@FAST
@given(items(), st.sampled_from([math.nan, math.inf, -math.inf]),
       st.sampled_from(["z", "param1", "param2"]))
def test_non_finite_values_never_reach_a_step(item: MissionItem, bad: float, name: str) -> None:
    """A NaN altitude must be a Skip: `nan < limit` is False, so range checks let it by."""
    item = MissionItem(**{**item.__dict__, name: bad})
    check_step(item)
    step = to_step(item, FRAME)
    if name == "z" and item.command in (WP, TAKEOFF):
        assert isinstance(step, Skip) and "altitude" in step.reason


@FAST
@given(st.lists(items(), max_size=40))
def test_to_steps_gives_one_step_per_item_after_home(mission: list[MissionItem]) -> None:
    numbered = [MissionItem(**{**item.__dict__, "seq": i}) for i, item in enumerate(mission)]
    steps = to_steps(numbered, FRAME)
    assert [s.seq for s in steps] == list(range(1, len(numbered)))


# --- the legacy MISSION_ITEM message ------------------------------------------------------

def mission_item_msg(seq: int, frame: int, command: int, x: float, y: float,
                     z: float) -> mavlink.MAVLink_mission_item_message:
    return mavlink.MAVLink_mission_item_message(1, 1, seq, frame, command, 0, 1, 0.0, 0.0,
                                                0.0, 0.0, x, y, z)


@FAST
@given(st.integers(0, 65535), FRAMES, COMMANDS, F32, F32, F32)
def test_legacy_mission_item_never_crashes_the_download(seq: int, frame: int, command: int,
                                                        x: float, y: float, z: float) -> None:
    """MISSION_ITEM carries float lat/lon: a NaN used to raise in round() mid-download."""
    item = MissionItem.from_msg(mission_item_msg(seq, frame, command, x, y, z))
    assert item.seq == seq
    check_step(item)
    if frame in GLOBAL_FRAMES and command == WP and not (math.isfinite(x) and math.isfinite(y)):
        assert isinstance(to_step(item, FRAME), Skip)


# --- Mission Planner .waypoints files -----------------------------------------------------

NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(2**40), 2**40).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e999", "", "abc", "0x10", "1_000", "٣", "+5",
                     "45.0628000", "7.6590000", "-90.0000001", "180.0000001", "0.5"]),
)


@st.composite
def wpl_lines(draw: st.DrawFn) -> str:
    fields = [draw(st.one_of(st.integers(-2, 70000).map(str), NUMBER_TEXT))
              for _ in range(draw(st.sampled_from([12, 12, 12, 11, 13])))]
    return draw(st.sampled_from(["\t", " ", "  \t"])).join(fields)


@settings(FAST, max_examples=100)
@given(st.lists(wpl_lines(), max_size=4), st.sampled_from(["QGC WPL 110", "QGC WPL 120", ""]),
       st.sampled_from(["\n", "\r\n"]))
def test_any_wpl_text_loads_or_names_line_and_field(lines: list[str], header: str,
                                                    newline: str) -> None:
    text = newline.join([header, *lines]) + newline
    try:
        loaded = parse_wpl(text, source="fuzz.waypoints")
    except WplError as err:
        assert str(err).startswith(f"fuzz.waypoints:{err.line}: ")
        assert 1 <= err.line <= len(lines) + 1
        assert err.field is None or f"'{err.field}'" in str(err)
        return
    assert header == "QGC WPL 110"
    for index, item in enumerate(loaded):
        assert item.seq == index
        assert finite((item.param1, item.param2, item.param3, item.param4, item.z))
        assert -(2**31) <= item.x < 2**31 and -(2**31) <= item.y < 2**31
        if item.frame in GLOBAL_FRAMES:
            assert abs(item.x) <= 900_000_000 and abs(item.y) <= 1_800_000_000
        check_step(item)


@FAST
@given(st.lists(items(), max_size=12))
def test_wpl_round_trips_or_refuses_what_it_could_not_read(mission: list[MissionItem]) -> None:
    numbered = [MissionItem(**{**item.__dict__, "seq": i}) for i, item in enumerate(mission)]
    try:
        text = format_wpl(numbered)
    except ValueError as err:
        assert str(err).startswith("item "), err
        bad = (not finite((i.param1, i.param2, i.param3, i.param4, i.z)) or (
            i.frame in GLOBAL_FRAMES and not (abs(i.x) <= 900_000_000
                                              and abs(i.y) <= 1_800_000_000))
            for i in numbered)
        assert any(bad), err
        return
    assert parse_wpl(text) == numbered  # what is written reads back, exactly


# --- the sequencer ------------------------------------------------------------------------

class Planning(QueuedPlanning):
    """A planner that answers every request at once with a straight path ("path"), fails
    ("fail"), or never answers ("never")."""

    def __init__(self, behaviour: str) -> None:
        super().__init__()
        self.behaviour = behaviour
        self.requests: list[tuple[int, tuple[float, float, float],
                                  tuple[float, float, float]]] = []

    def request(self, leg_id: int, start: tuple[float, float, float],
                goal: tuple[float, float, float], now: float) -> None:
        self.requests.append((leg_id, start, goal))
        if self.behaviour == "path":
            path = Path((start, goal), "straight")
            self._due.append(PathUpdate(leg_id, len(self.requests), path, "new", math.inf,
                                        True, None, 0.0))
        elif self.behaviour == "fail":
            self._due.append(PlanFailed(leg_id, PlanningFailure(FailureKind.NO_PATH_FOUND), None))

    def ready(self, now: float) -> bool:
        return bool(self._due)


class Vehicle:
    """A copter that is wherever its last setpoint put it: the harshest follower."""

    def __init__(self, mode: int = CopterMode.GUIDED) -> None:
        self.state = VehicleState()
        self.ned = (3.0, -2.0, HOME_DOWN)  # on the ground at home
        self.mode = mode
        self.in_air = False
        self.state.origin = Stamped(ORIGIN, 0.0)
        self.state.home = Stamped(Home(HOME, (3.0, -2.0, -1.0)), 0.0)
        self.update(0.0)

    def update(self, now: float) -> None:
        s = self.state
        s.heartbeat = Stamped(Heartbeat(self.mode, True, mavlink.MAV_STATE_ACTIVE), now)
        s.position = Stamped(LocalPosition(int(now * 1000), *self.ned, 0.0, 0.0, 0.0), now)
        s.attitude = Stamped(Attitude(int(now * 1000), 0.0, 0.0, 0.0), now)
        landed = mavlink.MAV_LANDED_STATE_IN_AIR if self.in_air \
            else mavlink.MAV_LANDED_STATE_ON_GROUND
        s.landed_state = Stamped(landed, now)


def corrupted(state: VehicleState, field: int, value: float) -> None:
    """One of north, east, down, vn, ve, vd (0-5) or yaw (6) replaced, as a sick EKF sends."""
    pos, att = state.position, state.attitude
    assert pos is not None and att is not None
    if field < 6:
        values = [*pos.value.ned, *pos.value.velocity]
        values[field] = value
        state.position = Stamped(LocalPosition(pos.value.time_boot_ms, *values), pos.received_s)
    else:
        state.attitude = Stamped(Attitude(att.value.time_boot_ms, 0.0, 0.0, value),
                                 att.received_s)


def fly(mission: list[MissionItem], behaviour: str, ticks: int,
        corrupt: dict[int, tuple[int, float]] | None = None
        ) -> tuple[MissionSequencer, RecordingPort, Planning]:
    """Tick a sequencer through `mission` at 20 Hz, checking every output as it goes;
    `corrupt` maps a tick to the vehicle value that is non-finite in it."""
    port, planning, vehicle = RecordingPort(), Planning(behaviour), Vehicle()
    seq = MissionSequencer(SequencerSettings(), planning, port)
    seq.on_mission(tuple(mission), True, 0.0)
    sent = commanded = requested = 0
    for tick in range(ticks):
        now = tick * 0.05
        vehicle.update(now)
        if corrupt and tick in corrupt:
            corrupted(vehicle.state, *corrupt[tick])
        seq.tick(vehicle.state, now)
        step = seq.steps[seq.index] if seq.index < len(seq.steps) else None
        for sp in port.setpoints[sent:]:
            assert sp.is_finite(), sp
            vehicle.ned = sp.position_ned
        for _, start, goal in planning.requests[requested:]:
            assert finite(start) and finite(goal), (start, goal)
            assert isinstance(step, (Takeoff, Waypoint, Land)), step
            assert 0 <= HOME_DOWN - goal[2] <= MAX_ALTITUDE_M, goal
            if isinstance(step, Takeoff):
                assert goal[2] == pytest.approx(HOME_DOWN - step.altitude_m)
            elif isinstance(step, Land):
                assert goal[:2] == step.position[:2]  # type: ignore[index]
            elif step.keep_horizontal:
                assert goal[2] == step.position[2]
            else:
                assert goal == step.position
        for command, params in port.commands[commanded:]:
            assert finite(params), params
            if command == mavlink.MAV_CMD_NAV_TAKEOFF:
                assert isinstance(step, Takeoff) and 0 < params[6] <= MAX_ALTITUDE_M
                vehicle.in_air = True
                vehicle.ned = (vehicle.ned[0], vehicle.ned[1], HOME_DOWN - params[6])
        sent, commanded, requested = (len(port.setpoints), len(port.commands),
                                      len(planning.requests))
    return seq, port, planning


@st.composite
def missions(draw: st.DrawFn) -> list[MissionItem]:
    """Home, then items that are mostly flyable (a take-off and waypoints near home) mixed
    with anything at all, so the sequencer reaches its flying steps too."""
    near = st.tuples(st.floats(-15, 15), st.floats(-15, 15), st.floats(-3, 12), st.floats(0, 1))
    out = [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, WP, x=round(HOME.lat_deg * 1e7),
                       y=round(HOME.lon_deg * 1e7), z=HOME.alt_m)]
    if draw(st.booleans()):
        out.append(MissionItem(1, REL, TAKEOFF, z=draw(st.one_of(st.floats(-1, 10), ALT))))
    for _ in range(draw(st.integers(0, 8))):
        if draw(st.integers(0, 2)):
            n, e, alt, hold = draw(near)
            out.append(item_at(n, e, alt, seq=len(out), param1=hold))
        else:
            out.append(draw(items(seq=len(out))))
    return out


@SLOW
@given(missions(), st.sampled_from(["path", "path", "fail", "never"]))
def test_sequencer_flies_only_toward_accepted_items(mission: list[MissionItem],
                                                    behaviour: str) -> None:
    """15 s of flight with a planner that answers at once, fails, or never answers."""
    seq, port, planning = fly(mission, behaviour, ticks=300)
    steps = to_steps(mission, FRAME)
    try:
        check_bounds(steps, seq._bounds())
    except MissionError as err:  # far or high: refused as a whole, said once
        assert seq.steps == [] and not port.setpoints and not planning.requests
        assert [t for t in port.texts if "refused" in t] == [f"mission refused: {err}"]
        return
    assert seq.steps == steps
    current = {params[0] for command, params in port.commands
               if command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT}
    assert current <= {item.seq for item in mission[1:]}
    if behaviour != "path":
        # Without a path the vehicle never leaves the point it held at.
        assert len({sp.position_ned for sp in port.setpoints}) <= 1
        assert all(sp.velocity_ned == (0.0, 0.0, 0.0) for sp in port.setpoints)
    if not any(isinstance(s, (Takeoff, Waypoint, Land)) for s in steps):
        assert not planning.requests


@SLOW
@given(missions(), st.dictionaries(st.integers(0, 199), st.tuples(
    st.integers(0, 6), st.sampled_from([math.nan, math.inf, -math.inf])), max_size=20))
def test_a_non_finite_vehicle_state_never_becomes_a_setpoint(
        mission: list[MissionItem], corrupt: dict[int, tuple[int, float]]) -> None:
    """A NaN position became a NaN hold setpoint, which encode_setpoint refuses by raising."""
    fly(mission, "path", ticks=200, corrupt=corrupt)


# A telemetry radio carries a few dozen STATUSTEXTs a second beside the setpoints: however
# long the mission, a tick sends a bounded few.
MAX_TEXTS_PER_TICK = 16


def hold_through(mission: list[MissionItem], ticks: int = 20
                 ) -> tuple[MissionSequencer, RecordingPort]:
    """Tick with a planner that never answers, checking the notices of every tick."""
    port, planning, vehicle = RecordingPort(), Planning("never"), Vehicle()
    seq = MissionSequencer(SequencerSettings(), planning, port)
    seq.on_mission(tuple(mission), True, 0.0)
    for tick in range(ticks):
        texts, commands = len(port.texts), len(port.commands)
        vehicle.update(tick * 0.05)
        seq.tick(vehicle.state, tick * 0.05)
        assert len(port.texts) - texts <= MAX_TEXTS_PER_TICK, port.texts[texts:]
        assert len(port.commands) - commands <= 3, port.commands[commands:]
    assert all(sp.is_finite() for sp in port.setpoints)
    assert len({sp.position_ned for sp in port.setpoints}) <= 1
    return seq, port


@SLOW
@given(st.lists(items(), min_size=1, max_size=60), st.booleans())
def test_any_items_hold_without_flooding_the_pilot(mission: list[MissionItem],
                                                   renumber: bool) -> None:
    """Random seqs too (missing, written twice): such a mission is refused, not guessed at,
    as is one out of bounds (too far, too high)."""
    if renumber:
        mission = [MissionItem(**{**item.__dict__, "seq": i}) for i, item in enumerate(mission)]
    seq, port = hold_through(mission)
    numbered = [item.seq for item in mission] == list(range(len(mission)))
    refused = any(t.startswith("mission refused: ") for t in port.texts)
    if numbered:
        try:
            check_bounds(to_steps(mission, FRAME), seq._bounds())
            bounded = True
        except MissionError:
            bounded = False
        assert refused != bounded
    else:
        assert refused
    if refused:
        assert seq.steps == [] and seq.phase == Phase.IDLE and not port.setpoints
        assert sum(t.startswith("mission refused") for t in port.texts) == 1


@pytest.mark.parametrize("mission", [
    [],
    [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, WP)],
], ids=["no items", "home only"])
def test_empty_mission_never_starts(mission: list[MissionItem]) -> None:
    seq, port, planning = fly(mission, "path", ticks=20)
    assert seq.phase == Phase.IDLE and not port.setpoints and not planning.requests


# --- regressions found by the properties above ------------------------------------------


@pytest.mark.parametrize("lat", [math.nan, math.inf, -math.inf])
def test_legacy_item_with_non_finite_latitude_is_skipped_not_raised(lat: float) -> None:
    """round(nan * 1e7) raised ValueError inside the mission download."""
    item = MissionItem.from_msg(mission_item_msg(3, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, WP,
                                                 lat, 7.6, 10.0))
    step = to_step(item, FRAME)
    assert isinstance(step, Skip) and step.seq == 3
    assert "non-finite latitude/longitude" in step.reason


def test_legacy_local_item_rounds_to_the_nearest_metre() -> None:
    item = MissionItem.from_msg(mission_item_msg(1, mavlink.MAV_FRAME_LOCAL_NED, WP,
                                                 1.7, -2.6, -5.0))
    assert (item.x, item.y) == (2, -3)


def test_absolute_takeoff_below_home_is_skipped() -> None:
    """z in MAV_FRAME_GLOBAL is AMSL: 10 m AMSL with home at 241 m took off to -231 m."""
    step = to_step(MissionItem(1, mavlink.MAV_FRAME_GLOBAL, TAKEOFF, z=10.0), FRAME)
    assert isinstance(step, Skip) and "not above home" in step.reason
    ok = to_step(MissionItem(1, mavlink.MAV_FRAME_GLOBAL, TAKEOFF, z=HOME.alt_m + 5), FRAME)
    assert ok == Takeoff(1, pytest.approx(5.0))


@pytest.mark.parametrize("command", [WP, TAKEOFF])
def test_absurd_altitude_is_skipped(command: int) -> None:
    """A float32 altitude of 3.4e38 m went to the planner and into MAV_CMD_NAV_TAKEOFF."""
    step = to_step(item_at(5.0, 5.0, FLOAT32_MAX, seq=2, command=command), FRAME)
    assert isinstance(step, Skip) and f"over {MAX_ALTITUDE_M:g} m" in step.reason


def test_non_finite_altitude_reason_names_the_altitude() -> None:
    step = to_step(MissionItem(4, REL, WP, x=1, y=1, z=math.nan), FRAME)
    assert step == Skip(4, "non-finite altitude (nan)")


def test_a_thousand_unflyable_items_are_told_in_a_few_lines() -> None:
    """Each skipped item sent two STATUSTEXTs and a DO_SET_MISSION_CURRENT in one tick."""
    servo = [MissionItem(i, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_SET_SERVO, 9, 1900)
             for i in range(1, 1001)]
    seq, port = hold_through([MissionItem(0, mavlink.MAV_FRAME_GLOBAL, WP), *servo], ticks=3)
    assert port.texts == [
        "mission loaded: 1000 items, 1000 will be skipped",
        "skipping item 1: DO_SET_SERVO unsupported",
        "skipping item 2: DO_SET_SERVO unsupported",
        "skipping item 3: DO_SET_SERVO unsupported",
        "skipping 997 more items, up to item 1000",
        "mission started at item 1",
        "item 1 skipped: DO_SET_SERVO unsupported",
        "item 2 skipped: DO_SET_SERVO unsupported",
        "item 3 skipped: DO_SET_SERVO unsupported",
        "997 more items up to item 1000 997 skipped",
        "mission finished, holding position",
    ]
    assert port.commands == [(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (1,))]
    assert seq.phase == Phase.FINISHED


def test_speed_changes_between_skips_are_summed_up() -> None:
    speeds = [MissionItem(i, mavlink.MAV_FRAME_MISSION, SPEED, 1, float(i)) for i in range(1, 6)]
    seq, port = hold_through([MissionItem(0, mavlink.MAV_FRAME_GLOBAL, WP), *speeds], ticks=2)
    assert "2 more items up to item 5 done (0 skipped), speed 5.0 m/s" in port.texts
    assert seq.flight.speed_m_s == 5.0


@pytest.mark.parametrize("seqs, problem", [
    ([0, 1, 1, 2], "item 2 of 4 has seq 1"),
    ([0, 2, 3], "item 1 of 3 has seq 2"),
    ([1, 2, 3], "item 0 of 3 has seq 1"),
], ids=["written twice", "missing", "no home"])
def test_misnumbered_mission_is_refused_once(seqs: list[int], problem: str) -> None:
    """to_steps numbered steps by position while reporting item.seq: a guess either way."""
    seq, port = hold_through([MissionItem(s, REL, TAKEOFF, z=5.0) for s in seqs])
    assert [t for t in port.texts if "refused" in t] == [
        f"mission refused: {problem} (items are numbered 0, 1, 2...)"]
    assert seq.phase == Phase.IDLE and not port.setpoints and not port.commands


def test_wpl_refuses_to_write_what_it_could_not_read() -> None:
    item = MissionItem(0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, WP, x=900_000_001, y=0)
    with pytest.raises(ValueError, match=r"item 0: latitude 900000001 is outside"):
        format_wpl([item])
    with pytest.raises(ValueError, match=r"item 0: x nan is not a whole number"):
        format_wpl([MissionItem(0, mavlink.MAV_FRAME_LOCAL_NED, WP, x=math.nan)])


def test_nan_position_waits_and_tells_the_pilot_once() -> None:
    mission = [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, WP), item_at(5.0, 5.0, 5.0)]
    port, planning, vehicle = RecordingPort(), Planning("never"), Vehicle()
    vehicle.ned, vehicle.in_air = (math.nan, 0.0, -3.0), True
    seq = MissionSequencer(SequencerSettings(), planning, port)
    seq.on_mission(tuple(mission), True, 0.0)
    for tick in range(5):
        vehicle.update(tick * 0.05)
        seq.tick(vehicle.state, tick * 0.05)
    assert not port.setpoints and not planning.requests
    assert port.texts.count("vehicle position not finite: waiting") == 1
    seq.stop(vehicle.state, 1.0)
    assert not port.setpoints


def test_nan_yaw_when_a_path_arrives_is_not_followed() -> None:
    """The follower starts from the vehicle's yaw: a NaN one gave NaN yaw setpoints."""
    mission = [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, WP),
               MissionItem(1, REL, TAKEOFF, z=3.0),
               item_at(5.0, 5.0, 5.0, seq=2)]
    seq, port, planning = fly(mission, "path", ticks=100,
                              corrupt={tick: (6, math.nan) for tick in range(100)})
    assert planning.requests and len(port.setpoints) > 10  # it flew, with finite setpoints
