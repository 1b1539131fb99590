"""The service's flight logs: the pruning rule as a table, the names, a daemon flight in
memory leaving a tlog that pymavlink opens with avoidd's setpoints in it, the cap deleting
the oldest flights first, and a folder that cannot be written."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from avoidd.check_config import check_config_main
from avoidd.flight_logs import FlightLogs, flight_log_name, folder_problem, is_flight_log, prune
from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mission.wpl import read_wpl
from avoidd.sim.harness import Pipe
from avoidd.sim.in_memory import make_flight

ROOT = Path(__file__).resolve().parents[1]
A, B, C = ("2026-05-01_10-00-00Z.tlog", "2026-05-01_10-00-00Z.2.tlog",
           "2026-05-02_09-00-00Z.tlog")


@pytest.mark.parametrize(("logs", "cap", "keep", "deleted"), [
    ([], 100, None, []),
    ([(A, 50), (C, 50)], 100, None, []),                    # at the cap: nothing goes
    ([(A, 50), (C, 51)], 100, None, [A]),                   # over: the oldest goes
    ([(C, 60), (A, 60), (B, 60)], 100, None, [A, B]),       # by date, then .2 after its twin
    ([(A, 60), (B, 60), (C, 60)], 130, None, [A]),
    ([(A, 60), (C, 200)], 100, C, [A]),                     # the flight being written stays
    ([(A, 500)], 100, A, []),                               # even alone over the cap
    ([("notes.txt", 900), (A, 60), (C, 60)], 100, None, [A]),  # not ours: neither counts nor goes
    ([("2026-05-01.tlog", 900), (A, 60)], 100, None, []),
])
def test_prune_deletes_the_oldest_flight_logs_until_under_the_cap(logs, cap, keep, deleted):
    assert prune(logs, cap, keep) == deleted


def test_names_are_the_utc_start_and_a_second_flight_in_that_second_gets_a_number():
    wall = 1777629627.9  # 2026-05-01 10:00:27.9 UTC
    assert flight_log_name(wall) == "2026-05-01_10-00-27Z.tlog"
    taken = {"2026-05-01_10-00-27Z.tlog", "2026-05-01_10-00-27Z.2.tlog"}
    assert flight_log_name(wall, taken) == "2026-05-01_10-00-27Z.3.tlog"
    assert all(is_flight_log(n) for n in taken)
    assert not is_flight_log("mavlink.tlog")


class _Tap(Pipe):
    """One direction of the in-memory link, feeding the flight logs what the daemon's
    receive loop and `_send` feed them (the armed state as the daemon core believes it)."""

    def __init__(self, logs: FlightLogs, sent: bool) -> None:
        super().__init__()
        self.logs, self.sent = logs, sent
        self.armed = lambda: False

    def carry(self, data: bytes, now: float = 0.0) -> bytes:
        self.logs.observe(data, now, self.sent, self.armed())
        return super().carry(data, now)


def test_a_daemon_flight_in_memory_leaves_one_tlog_with_avoidds_setpoints(tmp_path):
    wall_at_zero = time.time()  # the harness's clock starts at 0
    logs = FlightLogs(tmp_path, 100_000_000, clock_to_wall_s=wall_at_zero)
    up, down = _Tap(logs, sent=True), _Tap(logs, sent=False)
    flight = make_flight(up=up, down=down)
    up.armed = down.armed = lambda: flight.companion.session.state.armed
    flight.upload(read_wpl(ROOT / "missions" / "demo.waypoints"))
    assert not logs.flying and not list(tmp_path.iterdir())  # nothing before arming
    flight.start()
    flight.fly_to_end()
    logs.close()

    files = sorted(tmp_path.iterdir())
    assert len(files) == 1 and logs.written == files and is_flight_log(files[0].name)
    started = time.gmtime(wall_at_zero + flight.sim.track[0].t_s)
    assert files[0].name[:10] == time.strftime("%Y-%m-%d", started)
    tlog = mavutil.mavlink_connection(str(files[0]))
    ours, types = 0, set()
    while (msg := tlog.recv_match()) is not None:
        assert msg.get_type() != "BAD_DATA"
        assert wall_at_zero <= msg._timestamp <= wall_at_zero + flight.harness.now
        if msg.get_srcComponent() == 196:
            ours += 1
            types.add(msg.get_type())
    assert {"SET_POSITION_TARGET_LOCAL_NED", "HEARTBEAT", "STATUSTEXT"} <= types, types
    assert ours > 100


def _heartbeats(n: int) -> bytes:
    codec = Codec(1, 1)
    return b"".join(codec.encode(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3))
                    for _ in range(n))


def test_the_cap_deletes_the_oldest_flights_first_and_nothing_else(tmp_path):
    for name in (A, C):
        (tmp_path / name).write_bytes(b"x" * 400)
    (tmp_path / "notes.txt").write_bytes(b"y" * 5000)
    logs = FlightLogs(tmp_path, 1000, clock_to_wall_s=1893456000.0)  # 2030-01-01
    assert (tmp_path / A).exists() and (tmp_path / C).exists()  # 800 B: under the cap
    logs.observe(_heartbeats(10), 0.0, sent=False, armed=True)
    logs.observe(_heartbeats(1), 1.0, sent=False, armed=False)
    assert [p.name for p in logs.written] == ["2030-01-01_00-00-00Z.tlog"]
    assert logs.written[0].stat().st_size > 200  # with 800 B before it: over 1000
    assert not (tmp_path / A).exists()
    assert (tmp_path / C).exists() and (tmp_path / "notes.txt").exists()


def test_a_folder_that_cannot_be_written_is_one_line_and_no_flight_logs(tmp_path, caplog):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    folder = str(blocker / "flights")
    assert folder_problem(folder) == f"{blocker} is not a folder"
    with caplog.at_level(logging.WARNING):
        assert FlightLogs.for_daemon(folder, 10, 0.0) is None
    assert [r.getMessage() for r in caplog.records] == [
        f"recording.folder: cannot write flight logs into {folder} (Not a directory): flight "
        "logs are off until avoidd restarts"]
    assert folder_problem(tmp_path / "new" / "flights") is None


def test_a_flight_alone_over_the_cap_stops_being_logged_once_and_the_folder_keeps_it(
        tmp_path, caplog):
    (tmp_path / A).write_bytes(b"x" * 400)
    logs = FlightLogs(tmp_path, 1000, clock_to_wall_s=1893456000.0)
    chunk = _heartbeats(5)  # 5 frames of 21 bytes, each stamped with 8
    with caplog.at_level(logging.WARNING):
        for second in range(60):
            logs.observe(chunk, float(second), sent=False, armed=True)
            time.sleep(0.002)  # let the writer thread keep up, as a disk does
    logs.observe(b"", 60.0, sent=False, armed=False)
    (flight,) = logs.written
    assert not (tmp_path / A).exists()  # deleted first, while the flight went on
    assert [p.name for p in tmp_path.iterdir()] == [flight.name]
    assert 1000 < flight.stat().st_size < 1000 + 11 * len(chunk) * 2  # stopped at a check
    warned = [r.getMessage() for r in caplog.records]
    assert warned == [f"flight log {flight} reached recording.max_total_mb (0.001 MB): the rest "
                      "of this flight is not logged"]


def test_check_config_warns_about_a_flight_log_folder_it_cannot_write(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    config = tmp_path / "config.yaml"
    config.write_text(f"camera:\n  source: none\nrecording:\n  folder: {blocker}/flights\n")
    assert check_config_main(config) == 0
    out, err = capsys.readouterr()
    assert f"flight logs in {blocker}/flights (at most 1000 MB)" in out
    assert err == (f"warning: recording.folder: {blocker} is not a folder: the daemon would "
                   "fly without flight logs\n")
    config.write_text("camera:\n  source: none\nrecording:\n  flight_logs: false\n"
                      f"  folder: {blocker}/flights\n")
    assert check_config_main(config) == 0
    out, err = capsys.readouterr()
    assert "flight logs off" in out and err == ""
