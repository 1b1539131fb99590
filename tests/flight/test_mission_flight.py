"""The daemon flies Mission Planner missions in the simulator, in memory."""

from __future__ import annotations

import dataclasses
import math

from avoidd.config import default_config
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem
from avoidd.sim.harness import Pipe
from avoidd.sim.in_memory import make_flight
from avoidd.sim.options import SimOptions


def _flying_past_item_2(items, config=None):
    """A flight of `items` that has just reached item 2 (the first waypoint)."""
    f = make_flight(config=config)
    f.upload(items)
    f.start()
    assert f.harness.run_until(lambda: "avoidd: item 2 reached" in f.texts(), 120)
    return f


def with_mission(config, **changes):
    return dataclasses.replace(config, mission=dataclasses.replace(config.mission, **changes))


def test_demo_mission_flies_every_waypoint_in_order_and_lands(demo_items):
    f = make_flight()
    f.upload(demo_items)
    f.start()
    f.fly_to_end()
    assert max(f.misses()) < 0.5, f.misses()
    last = f.sim.track[-1]
    assert last.landed and not last.armed
    # LAND with no position lands where the vehicle is: at the last waypoint (5 N, 3 E).
    assert math.hypot(last.north_m - 5.0, last.east_m - 3.0) < 0.5
    texts = f.texts()
    assert any(t.startswith("avoidd: mission loaded: 7 items") for t in texts), texts
    assert "avoidd: mission started at item 1" in texts
    assert "avoidd: item 6 reached" in texts
    assert "avoidd: item 7: landing" in texts
    assert texts[-1] == "avoidd: mission finished"
    assert f.sim.autopilot.mission.current_seq == 7  # the GCS saw the progress item by item
    assert not any("mission changed" in t for t in texts)  # progress is not a new mission
    assert f.sim.statustexts_seen  # what reached the GCS went through the vehicle's routing


def test_change_speed_item_is_honoured(demo_items):
    f = make_flight()
    f.upload(demo_items)
    f.start()
    f.fly_to_end()
    speeds = [(s.t_s, math.hypot(s.vn_m_s, s.ve_m_s)) for s in f.sim.track]
    cruise = default_config().guidance.cruise_speed_m_s
    reached3 = next(t for t, _, _, _, x in f.gcs.statustexts if x == "avoidd: item 3 reached")
    before = max(v for t, v in speeds if t < reached3)
    after = max(v for t, v in speeds if t > reached3)
    assert before < cruise * 1.15  # the autopilot's position loop adds a little to the feed-forward
    assert 3.6 < after < 4.0 * 1.15  # DO_CHANGE_SPEED 4 m/s


def test_unsupported_item_is_skipped_with_a_warning(demo_items):
    servo = MissionItem(4, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_SET_SERVO, 9, 1900)
    items = demo_items[:4] + [servo] + [dataclasses.replace(i, seq=i.seq + 1)
                                        for i in demo_items[4:]]
    f = make_flight()
    f.upload(items)
    f.start()
    f.fly_to_end()
    warnings = [(sev, x) for _, _, _, sev, x in f.gcs.statustexts if "skip" in x]
    assert (mavlink.MAV_SEVERITY_WARNING,
            "avoidd: item 4 skipped: DO_SET_SERVO unsupported") in warnings
    assert (mavlink.MAV_SEVERITY_WARNING,
            "avoidd: skipping item 4: DO_SET_SERVO unsupported") in warnings
    assert max(f.misses()) < 0.5
    assert f.texts()[-1] == "avoidd: mission finished"


def test_mission_download_survives_dropped_items(demo_items):
    dropped = Pipe(loss=0.0, drop=None)
    rng = iter([True, False, True, True, False] * 50)

    def drop_some_items(msg) -> bool:
        return msg.get_type() in ("MISSION_ITEM_INT", "MISSION_COUNT") and next(rng)

    dropped.drop = drop_some_items
    f = make_flight(down=dropped)
    f.upload(demo_items)
    assert f.harness.run_until(lambda: f.companion.session.mission is not None, 30)
    assert dropped.dropped > 3
    assert list(f.companion.session.mission[1:]) == [
        dataclasses.replace(i, current=0) for i in demo_items[1:]]
    f.start()
    f.fly_to_end()
    assert max(f.misses()) < 0.5


def test_command_retry_after_dropped_ack(demo_items):
    takeoffs_sent: list[int] = []

    def count_takeoffs(msg) -> bool:
        if msg.get_type() == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            takeoffs_sent.append(msg.confirmation)
        return False

    acks_dropped: list[int] = []

    def drop_first_takeoff_ack(msg) -> bool:
        if (msg.get_type() == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_NAV_TAKEOFF
                and not acks_dropped):
            acks_dropped.append(1)
            return True
        return False

    f = make_flight(up=Pipe(drop=count_takeoffs), down=Pipe(drop=drop_first_takeoff_ack))
    f.upload(demo_items)
    f.start()
    f.fly_to_end()
    assert acks_dropped == [1]
    assert takeoffs_sent[:2] == [0, 1]  # resent with confirmation incremented
    assert max(f.misses()) < 0.5
    assert not any("NAV_TAKEOFF" in t for t in f.texts())  # the retry hid the loss


def test_pilot_override_stops_setpoints_and_guided_resumes(demo_items):
    f = _flying_past_item_2(demo_items)
    h = f.harness
    h.run_for(1.0)
    f.gcs.set_mode(CopterMode.LOITER, h.now)
    assert h.run_until(lambda: f.sim.truth.mode == CopterMode.LOITER, 2)
    switched = h.now
    h.run_for(5.0)
    late = [t for t, _ in f.sim.setpoints_received if t > switched + 0.2]
    assert late == []
    assert any(t.startswith("avoidd: paused by pilot (LOITER)") for t in f.texts())
    held = f.sim.truth
    f.gcs.set_mode(CopterMode.GUIDED, h.now)
    f.fly_to_end()
    assert any(t.startswith("avoidd: mission resumed at item 3") for t in f.texts())
    assert max(f.misses()) < 0.5
    assert held.armed and not held.landed


def test_mission_reuploaded_mid_flight_is_flown(demo_items):
    f = _flying_past_item_2(demo_items, with_mission(default_config(), refresh_interval_s=2.0))
    moved = dataclasses.replace(demo_items[5], x=demo_items[5].x - 450)  # ~5 m further south
    changed = demo_items[:5] + [moved] + demo_items[6:]
    f.upload(changed)
    f.fly_to_end()
    assert any(t.startswith("avoidd: mission changed") for t in f.texts()), f.texts()
    assert max(f.misses()) < 0.5, f.misses()  # misses() measures against the new mission


def test_start_on_auto_switches_to_guided(demo_items):
    f = make_flight(config=with_mission(default_config(), start_on_auto=True))
    f.upload(demo_items)
    f.start()
    f.gcs.set_mode(CopterMode.LOITER, f.harness.now)
    assert f.harness.run_until(lambda: f.sim.truth.mode == CopterMode.LOITER, 2)
    f.gcs.set_mode(CopterMode.AUTO, f.harness.now)
    f.fly_to_end()
    assert "avoidd: mission started at item 1" in f.texts()
    assert max(f.misses()) < 0.5


def test_shutdown_leaves_vehicle_holding(demo_items):
    f = _flying_past_item_2(demo_items)
    h = f.harness
    h.run_for(1.5)
    f.sim.receive(f.channel, f.companion.stop(h.now), h.now)
    h.detach(f.companion)
    stopped_at = f.sim.truth
    h.run_for(20)
    drift = math.dist((stopped_at.north_m, stopped_at.east_m, stopped_at.down_m),
                      (f.sim.truth.north_m, f.sim.truth.east_m, f.sim.truth.down_m))
    assert drift < 3.0  # brakes from cruise speed and holds: no fly-on to the next waypoint
    assert f.sim.truth.mode == CopterMode.GUIDED and not f.sim.truth.landed
    assert "avoidd: stopping: holding position" in [t[4] for t in f.gcs.statustexts]


def test_velocity_targets_hold_at_the_end_of_a_mission_without_landing(demo_items):
    # guidance.target velocity: a velocity target would fly on until GUID_TIMEOUT once the
    # stream ends; a mission that ends on a waypoint holds there instead, as position
    # targets do by themselves.
    config = default_config()
    config = dataclasses.replace(config, guidance=dataclasses.replace(config.guidance,
                                                                      target="velocity"))
    sent = []
    f = make_flight(config=config)
    send = f.companion.session.send_setpoint
    f.companion.session.send_setpoint = lambda sp, now: (sent.append(sp), send(sp, now))
    f.upload(demo_items[:-1])  # no LAND
    f.start()
    assert f.harness.run_until(lambda: "avoidd: mission finished, holding position"
                               in f.texts(), 120), f.texts()
    assert any(sp.position_ned is None and sp.yaw_rad is not None for sp in sent)
    assert sent[-1].position_ned is not None and sent[-1].velocity_ned == (0.0, 0.0, 0.0)
    f.harness.run_for(3.0 + 3.0)  # past GUID_TIMEOUT (3 s in the simulator)
    last = f.sim.truth
    assert math.hypot(last.north_m - 5.0, last.east_m - 3.0) < 0.3  # item 6: 5 N, 3 E
    assert max(f.misses()) < 0.5, f.misses()
    assert last.mode == CopterMode.GUIDED and not last.landed


def test_the_daemon_asks_for_what_it_reads_from_an_autopilot_that_streams_nothing(demo_items):
    """As on SITL, whose stream rates are 0: the daemon's own SET_MESSAGE_INTERVAL requests
    are all it needs to fly the mission (`--streams-on-request`)."""
    f = make_flight(options=SimOptions(ekf_ready_s=2.0, streams_on_request=True))
    f.upload(demo_items)
    f.start()
    f.fly_to_end()
    assert max(f.misses()) < 0.5, f.misses()
    assert f.texts()[-1] == "avoidd: mission finished"
    last = f.sim.track[-1]
    assert last.landed and not last.armed
