"""The failsafe ladder as a table: input ages -> action, reasons, restart flag, MAV_STATE."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
import shipped_settings

from avoidd.config import Config, ConfigError, config_from_mapping, default_config
from avoidd.mavlink.codec import mavlink
from avoidd.safety.health import (
    LINE_LEN,
    Action,
    Health,
    HealthInputs,
    HealthLimits,
    HealthMonitor,
    Problem,
    Reason,
    assess,
)
from avoidd.settings_from_config import camera_expected, health_limits, planner_expected

OK, HOLD, STOP = Action.OK, Action.HOLD, Action.STOP_STREAMING
BOOT, STANDBY = mavlink.MAV_STATE_BOOT, mavlink.MAV_STATE_STANDBY
ACTIVE, CRITICAL = mavlink.MAV_STATE_ACTIVE, mavlink.MAV_STATE_CRITICAL
LIMITS = shipped_settings.health()

# Flying a mission with every input fresh.
HEALTHY = HealthInputs(
    link_age_s=0.4, mode_is_guided=True, pose_age_s=0.03, camera_age_s=0.03,
    camera_frozen_s=0.0, map_age_s=0.1, planner_age_s=0.2, planner_alive=True,
    camera_expected=True, planner_expected=True, flying_mission=True,
)

# Start-up: nothing has arrived yet, no mission.
NOTHING_YET = dict(link_age_s=None, pose_age_s=None, camera_age_s=None, map_age_s=None,
                   planner_age_s=None, mode_is_guided=False, flying_mission=False)


def given(**changes: Any) -> HealthInputs:
    return dataclasses.replace(HEALTHY, **changes)


ROWS: list[tuple[str, dict[str, Any], Action, tuple[str, ...], bool, int]] = [
    # id, changes from HEALTHY, action, reasons, restart_planner, system_status
    ("healthy flying", {}, OK, (), False, ACTIVE),
    ("healthy idle", dict(flying_mission=False), OK, (), False, STANDBY),
    # camera: lost, never, frozen, each at and just past its limit
    ("camera at limit", dict(camera_age_s=0.3), OK, (), False, ACTIVE),
    ("camera past limit", dict(camera_age_s=0.31), HOLD, ("camera lost 0.31 s",), False,
     CRITICAL),
    ("camera never, flying", dict(camera_age_s=None), HOLD, ("no camera frames yet",), False,
     CRITICAL),
    ("camera never, idle", dict(camera_age_s=None, flying_mission=False), HOLD,
     ("no camera frames yet",), False, BOOT),
    ("camera NaN", dict(camera_age_s=math.nan), HOLD, ("camera lost >9999 s",), False,
     CRITICAL),
    ("camera negative age is fresh", dict(camera_age_s=-0.01), OK, (), False, ACTIVE),
    ("frozen at limit", dict(camera_frozen_s=0.3), OK, (), False, ACTIVE),
    ("frozen past limit", dict(camera_frozen_s=0.31), HOLD, ("camera frozen 0.31 s",), False,
     CRITICAL),
    ("frozen and lost", dict(camera_age_s=0.5, camera_frozen_s=1.5), HOLD,
     ("camera lost 0.50 s", "camera frozen 1.50 s"), False, CRITICAL),
    ("frozen does not apply with no frame yet", dict(camera_age_s=None, camera_frozen_s=1.0),
     HOLD, ("no camera frames yet",), False, CRITICAL),
    # camera (and map) not expected: their ages do not matter
    ("no camera expected", dict(camera_expected=False, camera_age_s=None, camera_frozen_s=9.0,
                                map_age_s=None), OK, (), False, ACTIVE),
    ("no camera expected, pose still checked", dict(camera_expected=False, pose_age_s=0.6),
     HOLD, ("pose stale 0.60 s",), False, CRITICAL),
    # pose
    ("pose at limit", dict(pose_age_s=0.5), OK, (), False, ACTIVE),
    ("pose past limit", dict(pose_age_s=0.51), HOLD, ("pose stale 0.51 s",), False, CRITICAL),
    ("pose never", dict(pose_age_s=None, flying_mission=False), HOLD, ("no pose yet",), False,
     BOOT),
    # pose jump: hold until it has settled
    ("pose jumped just now", dict(pose_jump_age_s=0.0), HOLD, ("pose jumped 0.00 s",), False,
     CRITICAL),
    ("pose jump settling", dict(pose_jump_age_s=0.99), HOLD, ("pose jumped 0.99 s",), False,
     CRITICAL),
    ("pose jump settled", dict(pose_jump_age_s=1.0), OK, (), False, ACTIVE),
    ("pose jump NaN holds", dict(pose_jump_age_s=math.nan), HOLD, ("pose jumped >9999 s",),
     False, CRITICAL),
    ("pose jump with no camera expected", dict(camera_expected=False, pose_jump_age_s=0.5),
     HOLD, ("pose jumped 0.50 s",), False, CRITICAL),
    # map
    ("map at limit", dict(map_age_s=1.0), OK, (), False, ACTIVE),
    ("map past limit", dict(map_age_s=1.01), HOLD, ("map stale 1.01 s",), False, CRITICAL),
    ("map never", dict(map_age_s=None), HOLD, ("no map yet",), False, CRITICAL),
    # slow but steady streams (a CPU short of time) are judged against their own period:
    # three periods late is lost, and never later than five times the configured limit
    ("camera slow but steady", dict(camera_age_s=0.5, camera_period_s=0.34), OK, (), False,
     ACTIVE),
    ("camera slow, three periods late", dict(camera_age_s=1.03, camera_period_s=0.34), HOLD,
     ("camera lost 1.03 s",), False, CRITICAL),
    ("camera very slow: at five times the limit", dict(camera_age_s=1.5, camera_period_s=2.0),
     OK, (), False, ACTIVE),
    ("camera very slow: past five times the limit",
     dict(camera_age_s=1.51, camera_period_s=2.0), HOLD, ("camera lost 1.51 s",), False,
     CRITICAL),
    ("a fast camera stretches nothing", dict(camera_age_s=0.31, camera_period_s=0.03), HOLD,
     ("camera lost 0.31 s",), False, CRITICAL),
    ("a NaN period stretches nothing", dict(camera_age_s=0.31, camera_period_s=math.nan),
     HOLD, ("camera lost 0.31 s",), False, CRITICAL),
    ("map slow but steady", dict(map_age_s=2.0, map_period_s=1.0), OK, (), False, ACTIVE),
    ("map slow, three periods late", dict(map_age_s=3.01, map_period_s=1.0), HOLD,
     ("map stale 3.01 s",), False, CRITICAL),
    ("map never, however slow", dict(map_age_s=None, map_period_s=1.0), HOLD, ("no map yet",),
     False, CRITICAL),
    # planner: silent or crashed -> restart; not answered yet -> still starting, no restart
    ("planner at limit", dict(planner_age_s=2.0), OK, (), False, ACTIVE),
    ("planner silent", dict(planner_age_s=2.01), HOLD, ("planner silent 2.01 s",), True,
     CRITICAL),
    ("planner never answered", dict(planner_age_s=None, flying_mission=False), HOLD,
     ("no planner answer yet",), False, BOOT),
    ("planner crashed", dict(planner_alive=False), HOLD, ("planner down",), True, CRITICAL),
    ("planner crashed before answering", dict(planner_alive=False, planner_age_s=None,
                                              flying_mission=False),
     HOLD, ("planner down",), True, CRITICAL),
    ("no planner expected", dict(planner_expected=False, planner_alive=False,
                                 planner_age_s=None), OK, (), False, ACTIVE),
    # autopilot link
    ("link at limit", dict(link_age_s=2.0), OK, (), False, ACTIVE),
    ("link past limit", dict(link_age_s=2.01), STOP, ("no autopilot heartbeat 2.01 s",), False,
     CRITICAL),
    ("link long gone", dict(link_age_s=123.4), STOP, ("no autopilot heartbeat 123 s",), False,
     CRITICAL),
    ("link before the first heartbeat", dict(link_age_s=None, flying_mission=False), STOP,
     ("no autopilot heartbeat yet",), False, BOOT),
    # several at once: worst action wins, every reason listed, most severe first
    ("link loss dominates holds", dict(link_age_s=2.5, pose_age_s=2.5, camera_age_s=0.4),
     STOP, ("no autopilot heartbeat 2.50 s", "pose stale 2.50 s", "camera lost 0.40 s"),
     False, CRITICAL),
    ("holds in order", dict(planner_alive=False, map_age_s=3.0, pose_age_s=0.7,
                            camera_frozen_s=0.9),
     HOLD, ("pose stale 0.70 s", "camera frozen 0.90 s", "map stale 3.00 s", "planner down"),
     True, CRITICAL),
    ("a lost input among start-up ones is critical", dict(
        camera_age_s=None, map_age_s=None, pose_age_s=0.8, flying_mission=False),
     HOLD, ("pose stale 0.80 s", "no camera frames yet", "no map yet"), False, CRITICAL),
    ("start-up", NOTHING_YET, STOP,
     ("no autopilot heartbeat yet", "no pose yet", "no camera frames yet", "no map yet",
      "no planner answer yet"), False, BOOT),
]


@pytest.mark.parametrize(("changes", "action", "reasons", "restart", "status"),
                         [row[1:] for row in ROWS], ids=[row[0] for row in ROWS])
def test_ladder(changes: dict[str, Any], action: Action, reasons: tuple[str, ...],
                restart: bool, status: int) -> None:
    health = assess(given(**changes), LIMITS)
    assert health.action is action
    assert health.reasons == reasons
    assert health.restart_planner is restart
    assert health.system_status == status
    assert health.ok is (action is OK)


def test_limits_are_the_ones_passed() -> None:
    tight = shipped_settings.health(camera_timeout_s=0.1, pose_timeout_s=0.1, map_timeout_s=0.05,
                         planner_timeout_s=0.1, link_timeout_s=0.3)
    health = assess(HEALTHY, tight)
    assert [p.reason for p in health.problems] == [
        Reason.NO_LINK, Reason.MAP, Reason.PLANNER_SILENT]
    assert assess(given(camera_age_s=0.2), shipped_settings.health(camera_timeout_s=0.25)).ok


def test_frozen_check_off_at_zero() -> None:
    assert assess(given(camera_frozen_s=100.0), shipped_settings.health(camera_frozen_s=0.0)).ok
    assert not assess(given(camera_frozen_s=100.0), LIMITS).ok


@pytest.mark.parametrize("changes", [
    dict(link_age_s=0.0), dict(camera_age_s=0.0, camera_frozen_s=0.0), dict(pose_age_s=0.29)])
def test_assess_keeps_no_state(changes: dict[str, Any]) -> None:
    """The verdict on the same inputs is the same after other inputs were judged: nothing
    from one tick leaks into the next (the supervisor's state is passed in, not kept)."""
    inputs = given(**changes)
    before = assess(inputs, LIMITS)
    lost = assess(given(link_age_s=99.0, camera_age_s=99.0, pose_age_s=99.0), LIMITS)
    assert lost != before
    assert assess(inputs, LIMITS) == before


# --- resuming after a link loss ----------------------------------------------------------


def run(steps: list[dict[str, Any]]) -> list[Health]:
    """Tick by tick, feeding each Health.awaiting_guided into the next inputs."""
    out: list[Health] = []
    awaiting = False
    for changes in steps:
        health = assess(given(awaiting_guided=awaiting, **changes), LIMITS)
        awaiting = health.awaiting_guided
        out.append(health)
    return out


def test_after_a_loss_in_guided_resume_only_in_guided() -> None:
    ticks = run([
        dict(),  # flying in GUIDED
        dict(link_age_s=2.5, pose_age_s=2.5),  # lost; last mode seen: GUIDED
        dict(link_age_s=0.1, pose_age_s=0.1, mode_is_guided=False),  # back in RTL
        dict(link_age_s=0.1, mode_is_guided=False),
        dict(link_age_s=0.1, mode_is_guided=True),  # the pilot selects GUIDED
        dict(link_age_s=0.1, mode_is_guided=True),
    ])
    assert [h.action for h in ticks] == [OK, STOP, STOP, STOP, OK, OK]
    assert [h.awaiting_guided for h in ticks] == [False, True, True, True, False, False]
    assert ticks[2].reasons == ("link back, not in GUIDED",)
    assert ticks[2].system_status == STANDBY
    assert ticks[4].system_status == ACTIVE


def test_back_in_guided_resumes_at_once_but_waits_for_a_fresh_pose() -> None:
    ticks = run([
        dict(link_age_s=3.0, pose_age_s=3.0),
        dict(link_age_s=0.0, pose_age_s=3.0),  # HEARTBEAT back, still GUIDED, no pose yet
        dict(link_age_s=0.0, pose_age_s=0.02),
    ])
    assert [h.action for h in ticks] == [STOP, HOLD, OK]
    assert ticks[1].reasons == ("pose stale 3.00 s",)


def test_waiting_for_guided_with_another_problem_is_critical() -> None:
    ticks = run([dict(link_age_s=3.0), dict(link_age_s=0.1, mode_is_guided=False,
                                            camera_age_s=1.0)])
    assert ticks[1].action is STOP
    assert ticks[1].reasons == ("link back, not in GUIDED", "camera lost 1.00 s")
    assert ticks[1].system_status == CRITICAL


def test_the_latch_holds_through_the_whole_loss() -> None:
    """Once set, a mode change reported during the loss does not clear it."""
    ticks = run([dict(link_age_s=2.1), dict(link_age_s=4.0, mode_is_guided=False),
                 dict(link_age_s=0.1, mode_is_guided=False)])
    assert [h.awaiting_guided for h in ticks] == [True, True, True]
    assert ticks[2].action is STOP


def test_a_loss_outside_guided_sets_nothing() -> None:
    ticks = run([dict(mode_is_guided=False, flying_mission=False),
                 dict(link_age_s=5.0, mode_is_guided=False, flying_mission=False),
                 dict(link_age_s=0.2, mode_is_guided=False, flying_mission=False)])
    assert [h.action for h in ticks] == [OK, STOP, OK]
    assert not any(h.awaiting_guided for h in ticks)


def test_no_heartbeat_ever_sets_nothing() -> None:
    health = assess(given(link_age_s=None, mode_is_guided=True), LIMITS)
    assert health.action is STOP and not health.awaiting_guided


# --- text: reasons, STATUSTEXT line, edge detector ---------------------------------------


@pytest.mark.parametrize("reason", list(Reason))
@pytest.mark.parametrize("age", [None, 0.0, 0.31, 9.999, 12.34, 123.4, 9998.0, 1e9, math.inf,
                                 math.nan])
def test_every_reason_text_is_short(reason: Reason, age: float | None) -> None:
    assert 0 < len(Problem(reason, age).text) <= 32


def test_statustext_fits_and_counts_what_it_leaves_out() -> None:
    everything = given(link_age_s=1e9, pose_age_s=1e9, camera_age_s=1e9, camera_frozen_s=1e9,
                       map_age_s=1e9, planner_age_s=1e9)
    health = assess(everything, LIMITS)
    assert len(health.problems) == 6
    assert health.statustext == "stop: no autopilot heartbeat >9999 s +5"
    assert len(health.statustext) <= LINE_LEN == 42


@pytest.mark.parametrize(("changes", "line"), [
    ({}, "healthy"),
    (dict(camera_age_s=0.4), "hold: camera lost 0.40 s"),
    (dict(pose_age_s=0.6, map_age_s=1.5), "hold: pose stale 0.60 s, map stale 1.50 s"),
    (dict(pose_age_s=0.6, map_age_s=1.5, planner_alive=False),
     "hold: pose stale 0.60 s +2"),  # both and "+1" would not fit
    (dict(link_age_s=2.5, pose_age_s=2.5), "stop: no autopilot heartbeat 2.50 s +1"),
])
def test_statustext_line(changes: dict[str, Any], line: str) -> None:
    assert assess(given(**changes), LIMITS).statustext == line


@pytest.mark.parametrize(("changes", "severity"), [
    ({}, mavlink.MAV_SEVERITY_INFO),
    (dict(pose_age_s=1.0), mavlink.MAV_SEVERITY_WARNING),
    (dict(link_age_s=3.0), mavlink.MAV_SEVERITY_CRITICAL),
])
def test_severity(changes: dict[str, Any], severity: int) -> None:
    assert assess(given(**changes), LIMITS).severity == severity


def test_monitor_speaks_once_per_change_and_on_recovery() -> None:
    monitor = HealthMonitor()
    ticks = [
        dict(),
        dict(),
        dict(camera_age_s=0.31),
        dict(camera_age_s=0.45),  # same reason, older: not news
        dict(camera_age_s=0.6, pose_age_s=0.7),
        dict(camera_age_s=0.7, pose_age_s=0.1),
        dict(),
        dict(),
    ]
    said = [monitor.update(assess(given(**t), LIMITS)) for t in ticks]
    assert said == [
        None,
        None,
        "hold: camera lost 0.31 s",
        None,
        "hold: pose stale 0.70 s +1",
        "hold: camera lost 0.70 s",
        "healthy again",
        None,
    ]


def test_monitor_announces_a_first_problem_and_a_switch_of_action() -> None:
    monitor = HealthMonitor()
    assert monitor.update(assess(given(link_age_s=None), LIMITS)) == \
        "stop: no autopilot heartbeat yet"
    assert monitor.update(assess(given(link_age_s=None), LIMITS)) is None
    assert monitor.update(assess(given(map_age_s=2.0), LIMITS)) == "hold: map stale 2.00 s"


# --- limits and configuration ------------------------------------------------------------


def test_default_config_gives_the_default_limits() -> None:
    assert health_limits(default_config()) == HealthLimits(
        camera_timeout_s=0.3, camera_frozen_s=0.3, pose_timeout_s=0.5, map_timeout_s=1.0,
        planner_timeout_s=2.0, link_timeout_s=2.0, pose_settle_s=1.0, hold_kind="position")


def test_limits_come_from_the_safety_section_and_the_link_timeout() -> None:
    config = config_from_mapping({
        "link": {"heartbeat_timeout_s": 5},
        "safety": {"camera_timeout_s": 0.2, "camera_frozen_s": 0, "pose_timeout_s": 0.4,
                   "map_timeout_s": 2, "planner_timeout_s": 3, "hold_kind": "brake"},
    })
    assert health_limits(config) == shipped_settings.health(
        camera_timeout_s=0.2, camera_frozen_s=0.0, pose_timeout_s=0.4, map_timeout_s=2.0,
        planner_timeout_s=3.0, link_timeout_s=5.0, hold_kind="brake")


@pytest.mark.parametrize(("safety", "word"), [
    ({"hold_kind": "land"}, "safety.hold_kind"),
    ({"camera_timeout_s": 0.01}, "safety.camera_timeout_s"),
    ({"link_timeout_s": 2.0}, "safety.link_timeout_s: unknown key"),  # it is link's
])
def test_bad_safety_settings_name_the_key(safety: dict[str, Any], word: str) -> None:
    with pytest.raises(ConfigError) as info:
        config_from_mapping({"safety": safety})
    assert word in str(info.value)


@pytest.mark.parametrize(("source", "planner", "camera", "planning"), [
    ("sim", "informed_rrt_star", True, True),
    ("v4l2", "rrt_connect", True, True),
    ("none", "informed_rrt_star", False, True),
    ("sim", "straight_line", False, False),
    ("none", "straight_line", False, False),
])
def test_what_is_expected_follows_the_config(source: str, planner: str, camera: bool,
                                             planning: bool) -> None:
    config = config_from_mapping({"camera": {"source": source},
                                  "planning": {"planner": planner}})
    assert isinstance(config, Config)
    assert camera_expected(config) is camera
    assert planner_expected(config) is planning
