import pytest

from avoidd.mavlink.timesync import TimeSync


def test_offset_from_round_trip_and_mapping():
    ts = TimeSync()
    boot_at = 100.0  # the autopilot booted at our t = 100 s
    tc1, ts1 = ts.request(now=150.0)
    assert tc1 == 0
    # The reply takes 20 ms each way; the autopilot stamps at 150.02 s ours = 50.02 s its.
    assert ts.on_reply(int((150.02 - boot_at) * 1e9), ts1, now=150.04)
    assert ts.offset_s == pytest.approx(boot_at, abs=1e-6)
    assert ts.to_local(60_000) == pytest.approx(160.0, abs=1e-6)


def test_shortest_round_trip_wins_and_foreign_replies_ignored():
    ts = TimeSync()
    _, slow = ts.request(now=10.0)
    ts.on_reply(int(9.3e9), slow, now=10.4)  # asymmetric 400 ms round trip
    _, fast = ts.request(now=11.0)
    ts.on_reply(int(10.005e9), fast, now=11.01)
    assert ts.offset_s == pytest.approx(1.0, abs=1e-6)
    assert not ts.on_reply(int(5e9), 123456, now=12.0)


def test_fallback_from_message_timestamps_before_any_reply():
    ts = TimeSync()
    assert ts.to_local(1000) is None
    ts.observe(time_boot_ms=5000, now=105.03)
    ts.observe(time_boot_ms=6000, now=106.01)  # less delayed: a tighter bound
    assert ts.offset_s == pytest.approx(100.01)
    assert not ts.synced


def test_an_autopilot_reboot_voids_the_old_offset():
    ts = TimeSync()
    _, ts1 = ts.request(now=100.0)
    ts.on_reply(int(90.0e9), ts1, now=100.02)  # booted at our t = 10 s
    ts.observe(time_boot_ms=90_500, now=100.5)
    assert ts.offset_s == pytest.approx(10.01, abs=1e-6)
    ts.observe(time_boot_ms=2_000, now=200.0)  # rebooted at our t = 198 s
    assert not ts.synced
    assert ts.offset_s == pytest.approx(198.0)


def _round_trip(ts: TimeSync, sent: float, rtt: float) -> bool:
    _, ts1 = ts.request(now=sent)
    return ts.on_reply(int((sent + rtt / 2) * 1e9), ts1, now=sent + rtt)


def test_rtt_is_the_longest_of_the_last_three_round_trips():
    ts = TimeSync()
    assert ts.rtt_s is None
    for i, rtt in enumerate((0.01, 0.4, 0.02, 0.03)):
        _round_trip(ts, 10.0 + i, rtt)
    assert ts.rtt_s == pytest.approx(0.4)  # one slow reply counts for three
    _round_trip(ts, 20.0, 0.02)
    assert ts.rtt_s == pytest.approx(0.03)


def test_a_reply_too_slow_to_sync_with_still_says_the_link_is_slow():
    ts = TimeSync()
    assert not _round_trip(ts, 10.0, 0.9)
    assert not ts.synced
    assert ts.rtt_s == pytest.approx(0.9)
