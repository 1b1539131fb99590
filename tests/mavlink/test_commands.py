from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.commands import CommandTracker

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def _ack(command: int, result: int):
    return Codec(1, 1).mav.command_ack_encode(command, result)


def test_retry_after_dropped_ack_increments_confirmation():
    tracker = CommandTracker(timeout_s=1.0, retries=3)
    tracker.submit(ARM, (1,), now=0.0)
    due, _ = tracker.poll(0.0)
    assert due == [(ARM, (1.0, 0, 0, 0, 0, 0, 0), 0)]
    assert tracker.poll(0.5) == ([], [])  # not yet timed out
    due, _ = tracker.poll(1.0)  # the ACK was lost: resend with confirmation 1
    assert [(c, conf) for c, _, conf in due] == [(ARM, 1)]
    outcome = tracker.on_ack(_ack(ARM, mavlink.MAV_RESULT_ACCEPTED), 1.1)
    assert outcome is not None and outcome.ok and outcome.attempts == 2
    assert not tracker.pending(ARM)


def test_timeout_after_retries_names_the_command():
    tracker = CommandTracker(timeout_s=0.5, retries=2)
    tracker.submit(ARM, (1,), now=0.0)
    sent = 0
    expired = []
    t = 0.0
    while t < 5 and not expired:
        due, expired = tracker.poll(t)
        sent += len(due)
        t += 0.1
    assert sent == 3
    assert expired[0].result is None
    assert "MAV_CMD_COMPONENT_ARM_DISARM" in expired[0].describe()
    assert "3 attempts" in expired[0].describe()


def test_refusal_names_command_and_result():
    tracker = CommandTracker(timeout_s=1.0, retries=3)
    tracker.submit(ARM, (1,), now=0.0)
    tracker.poll(0.0)
    outcome = tracker.on_ack(_ack(ARM, mavlink.MAV_RESULT_FAILED), 0.1)
    assert outcome is not None and not outcome.ok
    assert outcome.describe() == "MAV_CMD_COMPONENT_ARM_DISARM: MAV_RESULT_FAILED"


def test_same_command_id_is_serialised_and_unsolicited_acks_ignored():
    interval = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    tracker = CommandTracker(timeout_s=1.0, retries=1)
    assert tracker.on_ack(_ack(interval, mavlink.MAV_RESULT_ACCEPTED), 0.0) is None
    tracker.submit(interval, (32, 33333), now=0.0)
    tracker.submit(interval, (30, 33333), now=0.0)
    tracker.submit(interval, (30, 33333), now=0.0)  # duplicate: not queued twice
    due, _ = tracker.poll(0.0)
    assert [p[0] for _, p, _ in due] == [32.0]
    tracker.on_ack(_ack(interval, mavlink.MAV_RESULT_ACCEPTED), 0.1)
    due, _ = tracker.poll(0.1)
    assert [p[0] for _, p, _ in due] == [30.0]
    tracker.on_ack(_ack(interval, mavlink.MAV_RESULT_ACCEPTED), 0.2)
    assert tracker.poll(0.3) == ([], [])
