"""State changes are believed only when they agree: a spoofed disarm HEARTBEAT in flight (with
the autopilot's own system id, which plain UDP cannot tell apart) does not reset the mission,
and LOITER/GUIDED heartbeats alternating do not make it pause and resume over and over."""

from __future__ import annotations

from pathlib import Path

from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mission.sequencer import DISARM_CONFIRM_S, Phase
from avoidd.mission.wpl import read_wpl
from avoidd.sim.autopilot import FORCE_DISARM_MAGIC
from avoidd.sim.crafted import heartbeat
from avoidd.sim.in_memory import make_flight

DEMO = Path(__file__).resolve().parents[2] / "missions" / "demo.waypoints"
SPOOF = Codec(1, 1)  # the autopilot's own system and component


def _past_item_2():
    f = make_flight()
    f.upload(read_wpl(DEMO))
    f.start()
    assert f.harness.run_until(lambda: "avoidd: item 2 reached" in f.texts(), 120)
    return f


def test_one_spoofed_disarm_in_flight_does_not_reset_the_mission():
    f = _past_item_2()
    h, seq = f.harness, f.companion.sequencer
    index = seq.index
    f.companion.receive(heartbeat(SPOOF, CopterMode.GUIDED, armed=False), h.now)
    f.companion._next_tick_s = h.now  # a tick sees the disarm before the next real HEARTBEAT
    out = Codec(255, 190).decode(f.companion.poll(h.now))
    assert seq.phase == Phase.ACTIVE and seq.index == index
    told = [m.text for m in out if m.get_type() == "STATUSTEXT"]
    assert told == ["avoidd: disarm in flight unconfirmed: ignored"]
    assert any(m.get_type() == "SET_POSITION_TARGET_LOCAL_NED" for m in out)  # flies on
    f.fly_to_end()
    texts = f.texts()
    assert texts[-1] == "avoidd: mission finished"
    assert texts.count("avoidd: mission started at item 1") == 1  # never back to item 1
    assert max(f.misses()) < 0.5


def test_a_real_disarm_in_flight_is_believed_once_it_persists():
    """A forced disarm in the air (an emergency stop) is real: reported for DISARM_CONFIRM_S
    by every HEARTBEAT, it ends the mission's bookkeeping."""
    f = _past_item_2()
    h, seq = f.harness, f.companion.sequencer
    f.gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, FORCE_DISARM_MAGIC), h.now)
    assert h.run_until(lambda: not f.companion.session.state.armed, 2)
    disarmed = h.now
    assert h.run_until(lambda: seq.phase == Phase.IDLE, 3)
    assert h.now - disarmed >= DISARM_CONFIRM_S - 0.1 or f.companion.session.state.landed
    assert seq.index == 0


def test_mode_flapping_pauses_once_and_resumes_once():
    f = _past_item_2()
    h = f.harness
    # 2.1 s of LOITER and GUIDED alternating, every 70 ms: out of step with the 20 Hz
    # ticks, so some flaps are not overwritten by the vehicle's own HEARTBEAT before a tick
    for i in range(30):
        mode = CopterMode.LOITER if i % 2 == 0 else CopterMode.GUIDED
        f.companion.receive(heartbeat(SPOOF, mode, armed=True), h.now)
        h.run_for(0.07)
    f.fly_to_end()
    texts = f.texts()
    assert sum(t.startswith("avoidd: paused by pilot") for t in texts) <= 2, texts
    assert sum(t.startswith("avoidd: mission resumed") for t in texts) <= 2, texts
    assert any("mode flapping" in t for t in texts), texts
    assert texts[-1] == "avoidd: mission finished"
