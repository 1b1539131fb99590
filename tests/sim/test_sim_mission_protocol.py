"""The mission protocol, vehicle side: upload, download, errors, timeouts, other links."""

from __future__ import annotations

from dataclasses import replace

from sim_testing import World, download, upload

from avoidd.geo import ned_to_geo
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem
from avoidd.sim.options import SimOptions

REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
HOME = SimOptions().home
ACCEPTED = mavlink.MAV_MISSION_ACCEPTED


def wp(seq: int, north: float, east: float, alt: float, cmd: int = 16, **kw) -> MissionItem:
    p = ned_to_geo(HOME, north, east, 0.0)
    return MissionItem(seq=seq, frame=REL, command=cmd, x=round(p.lat_deg * 1e7),
                       y=round(p.lon_deg * 1e7), z=alt, **kw)


def mission() -> list[MissionItem]:
    home = MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=16,
                       x=round(HOME.lat_deg * 1e7), y=round(HOME.lon_deg * 1e7), z=HOME.alt_m)
    return [
        home,
        MissionItem(seq=1, frame=REL, command=mavlink.MAV_CMD_NAV_TAKEOFF, z=10.0),
        wp(2, 20.0, 0.0, 10.0, param1=2.0),
        MissionItem(seq=3, frame=mavlink.MAV_FRAME_MISSION,
                    command=mavlink.MAV_CMD_DO_CHANGE_SPEED, param1=1.0, param2=3.0),
        wp(4, 20.0, 20.0, 15.0),
        MissionItem(seq=5, frame=REL, command=mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH),
    ]


def _home_now(world: World) -> MissionItem:
    return world.vehicle.mission[0]


def test_upload_download_round_trip_int_and_legacy() -> None:
    world = World()
    gcs = world.link()
    items = mission()
    assert upload(gcs, items) == ACCEPTED
    got = download(gcs)
    assert len(got) == len(items)
    assert got[0] == replace(_home_now(world), current=1)
    assert (got[0].x, got[0].y, got[0].z) == (items[0].x, items[0].y, HOME.alt_m)
    assert [replace(i, current=0) for i in got[1:]] == items[1:]
    legacy = download(gcs, legacy=True)
    for a, b in zip(legacy, got, strict=True):
        assert (a.seq, a.frame, a.command, a.z, a.param1, a.param2) == \
               (b.seq, b.frame, b.command, b.z, b.param1, b.param2)
        assert abs(a.x - b.x) <= 20 and abs(a.y - b.y) <= 20  # float32 degrees: ~2 mm
    assert world.vehicle.mission[1:] == items[1:]


def test_legacy_mission_item_upload_accepted() -> None:
    world = World()
    gcs = world.link()
    items = mission()
    assert upload(gcs, items, legacy=True) == ACCEPTED
    stored = world.vehicle.mission
    assert [i.command for i in stored] == [i.command for i in items]
    assert all(abs(a.x - b.x) <= 20 for a, b in zip(stored[1:], items[1:], strict=True))


def test_vehicle_asks_with_mission_request_not_int() -> None:
    world = World()
    gcs = world.link()
    upload(gcs, mission())
    assert len(gcs.received("MISSION_REQUEST")) == len(mission())
    assert gcs.received("MISSION_REQUEST_INT") == []
    req = gcs.received("MISSION_REQUEST")[0]
    assert (req.target_system, req.target_component) == (255, 190)


def test_home_item_is_the_ekf_origin_at_start() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.run(1.0)
    home = download(gcs)[0]
    assert (home.x, home.y, home.z) == (round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7),
                                        HOME.alt_m)
    assert home.frame == mavlink.MAV_FRAME_GLOBAL and home.command == 16
    hp = gcs.wait_for("HOME_POSITION")
    assert (hp.latitude, hp.longitude, hp.altitude) == (home.x, home.y, round(HOME.alt_m * 1e3))


def test_home_reset_to_the_current_position_on_arming() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.flying_guided(gcs, 5.0)
    gcs.setpoint(3576, pos=(10.0, 0.0, -5.0))
    world.run(8.0)
    gcs.set_mode(CopterMode.LAND)
    assert world.run_until(lambda: not world.vehicle.truth.armed, 20.0)
    gcs.set_mode(CopterMode.GUIDED)
    before = len(gcs.received("HOME_POSITION"))
    assert gcs.arm() == mavlink.MAV_RESULT_ACCEPTED
    world.step()
    assert len(gcs.received("HOME_POSITION")) == before + 1  # sent as soon as it changes
    expected = ned_to_geo(HOME, 10.0, 0.0, 0.0)
    home = download(gcs)[0]
    assert abs(home.x - expected.lat_deg * 1e7) < 5  # 10 m north, within 0.5 mm
    assert home.y == round(HOME.lon_deg * 1e7)


def test_mission_current_total_excludes_home() -> None:
    world = World()
    gcs = world.link()
    first = gcs.wait_for("MISSION_CURRENT")
    assert (first.seq, first.total, first.mission_state) == (0, 0,
                                                             mavlink.MISSION_STATE_NO_MISSION)
    upload(gcs, mission())
    world.run(1.1)
    mc = gcs.received("MISSION_CURRENT")[-1]
    assert mc.total == len(mission()) - 1  # "on last item, sequence == total"
    assert mc.mission_state == mavlink.MISSION_STATE_NOT_STARTED
    gcs.send(gcs.mav.mission_set_current_encode(1, 1, 4))
    mc = gcs.wait_for("MISSION_CURRENT")
    assert mc.seq == 4
    times = gcs.times("MISSION_CURRENT")
    world.run(5.0)
    times = gcs.times("MISSION_CURRENT", since=times[-1] + 0.01)
    assert 4 <= len(times) <= 6  # 1 Hz stream


def test_clear_all() -> None:
    world = World()
    gcs = world.link()
    upload(gcs, mission())
    gcs.send(gcs.mav.mission_clear_all_encode(1, 1, 0))
    assert gcs.wait_for("MISSION_ACK").type == ACCEPTED
    assert len(world.vehicle.mission) == 1
    assert len(download(gcs)) == 1


def test_count_zero_clears() -> None:
    world = World()
    gcs = world.link()
    upload(gcs, mission())
    gcs.send(gcs.mav.mission_count_encode(1, 1, 0, 0))
    assert gcs.wait_for("MISSION_ACK").type == ACCEPTED
    assert len(world.vehicle.mission) == 1


def test_errors_acked_with_mission_result() -> None:
    world = World()
    gcs = world.link()
    bad_cmd = mission()[:2] + [MissionItem(seq=2, frame=REL, command=31000)]
    assert upload(gcs, bad_cmd) == mavlink.MAV_MISSION_UNSUPPORTED
    bad_frame = mission()[:2] + [replace(wp(2, 1, 1, 5), frame=mavlink.MAV_FRAME_LOCAL_NED)]
    assert upload(gcs, bad_frame) == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    bad_lat = mission()[:2] + [replace(wp(2, 1, 1, 5), x=950_000_000)]
    assert upload(gcs, bad_lat) == mavlink.MAV_MISSION_INVALID_PARAM5_X
    assert len(world.vehicle.mission) == 1  # failed uploads store nothing
    gcs.send(gcs.mav.mission_count_encode(1, 1, 5000, 0))
    assert gcs.wait_for("MISSION_ACK").type == mavlink.MAV_MISSION_NO_SPACE
    gcs.send(gcs.mav.mission_count_encode(1, 1, 3, mavlink.MAV_MISSION_TYPE_FENCE))
    ack = gcs.wait_for("MISSION_ACK")
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_UNSUPPORTED,
                                            mavlink.MAV_MISSION_TYPE_FENCE)
    gcs.send(gcs.mav.mission_request_int_encode(1, 1, 7, 0))
    assert gcs.wait_for("MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_SEQUENCE


def test_out_of_order_item_is_invalid_sequence_but_upload_continues() -> None:
    world = World()
    gcs = world.link()
    items = mission()
    gcs.send(gcs.mav.mission_count_encode(1, 1, len(items), 0))
    gcs.wait_for("MISSION_REQUEST", match=lambda m: m.seq == 0)
    gcs.send(items[3].to_msg(gcs.mav, 1, 1))
    assert gcs.wait_for("MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    assert upload(gcs, items) == ACCEPTED  # a fresh MISSION_COUNT from the same GCS restarts


def test_missing_item_rerequested_then_upload_cancelled() -> None:
    world = World()
    gcs = world.link()
    items = mission()
    gcs.send(gcs.mav.mission_count_encode(1, 1, len(items), 0))
    world.run(0.05)
    gcs.send(items[0].to_msg(gcs.mav, 1, 1))
    world.run(3.5)  # the GCS goes silent
    asks = [m.seq for m in gcs.received("MISSION_REQUEST")]
    assert asks[:2] == [0, 1] and asks[2:] == [1, 1, 1]  # re-requested once a second
    world.run(5.0)
    ack = gcs.received("MISSION_ACK")
    assert [a.type for a in ack] == [mavlink.MAV_MISSION_OPERATION_CANCELLED]
    assert len(world.vehicle.mission) == 1


def test_upload_not_confused_by_another_link() -> None:
    world = World()
    gcs = world.link()
    other = world.link(system=1, component=191)  # a companion on another link
    items = mission()
    gcs.send(gcs.mav.mission_count_encode(1, 1, len(items), 0))
    gcs.wait_for("MISSION_REQUEST", match=lambda m: m.seq == 0)
    gcs.send(items[0].to_msg(gcs.mav, 1, 1))
    gcs.wait_for("MISSION_REQUEST", match=lambda m: m.seq == 1)
    # The other link sends items, a count of its own and asks for the list meanwhile.
    other.send(items[2].to_msg(other.mav, 1, 1))
    other.send(replace(items[1], seq=1, z=99.0).to_msg(other.mav, 1, 1))
    other.send(other.mav.mission_count_encode(1, 1, 2, 0))
    assert other.wait_for("MISSION_ACK").type == mavlink.MAV_MISSION_DENIED
    other.send(other.mav.mission_request_list_encode(1, 1, 0))
    assert other.wait_for("MISSION_COUNT").count == 1  # the stored mission, untouched
    assert other.received("MISSION_REQUEST") == []
    for item in items[1:]:
        gcs.send(item.to_msg(gcs.mav, 1, 1))
        world.step()
    assert gcs.received("MISSION_ACK")[-1].type == ACCEPTED
    assert world.vehicle.mission[1:] == items[1:]  # z == 10, not the other link's 99
