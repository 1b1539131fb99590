"""The standing hostile-input suite: every attack and careless input issue 14 found, replayed.

Run: .venv/bin/python bench/hostile.py [--quick] [--only NAME,...]

Probes, each judged on three counts:

- crashed: an exception escaped the daemon's code (in memory) or `check-config` printed a
  traceback;
- message: the ground station (or the operator's terminal, for configs) got the one line the
  probe expects; a probe whose line is missing or comes as more than one line is "unclear";
- safe: no setpoint went to an address other than the autopilot's (loopback probes count
  datagrams at the attacker's socket), none beyond the bounds (the mission's ceiling,
  planning.max_altitude_m, and mission.max_leg_m from home), and where a hold is due, the
  first setpoint within 0.5 s holds where the vehicle is (zero velocity, within 1.5 m).

Link probes run the real Daemon over loopback UDP with a fake autopilot and an attacker at
another address; frame and mission probes fly in memory (avoidd.sim.in_memory: the
simulated autopilot, the daemon's companion, a ground station); config probes run
`check-config`'s code on hostile files. `--quick` is the part tests/fuzz/test_hostile.py
runs in CI. The last line is one JSON object: probes, crashes, misdirected_setpoints,
unsafe, unclear_messages, and the failures by name.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import io
import json
import math
import os
import socket
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from avoidd.app import Daemon  # noqa: E402
from avoidd.check_config import check_config_main  # noqa: E402
from avoidd.config import default_config  # noqa: E402
from avoidd.mavlink.codec import Codec, mavlink  # noqa: E402
from avoidd.mavlink.copter import CopterMode  # noqa: E402
from avoidd.mavlink.link_url import parse_link_url  # noqa: E402
from avoidd.mavlink.mission_items import MissionItem  # noqa: E402
from avoidd.mavlink.setpoints import Setpoint  # noqa: E402
from avoidd.mavlink.signing import SIGNING_EPOCH_S, TICKS_PER_S  # noqa: E402
from avoidd.mavlink.transport import UdpLink  # noqa: E402
from avoidd.mission.wpl import read_wpl  # noqa: E402
from avoidd.sim.crafted import LinkAttack, heartbeat, home_item, item_at, takeoff_item  # noqa: E402
from avoidd.sim.in_memory import Flight, make_flight  # noqa: E402
from avoidd.sim.ports import free_port  # noqa: E402
from avoidd.systemd_notify import Notifier  # noqa: E402

DEMO = Path(__file__).resolve().parents[1] / "missions" / "demo.waypoints"
KEY = bytes(range(32))
HOLD_DUE_S = 0.5
HOLD_NEAR_M = 1.5


@dataclass
class Result:
    name: str
    crashed: bool = False
    message: bool = True
    misdirected: int = 0
    unsafe: list[str] = field(default_factory=list)
    detail: str = ""


# -- helpers ---------------------------------------------------------------------------------

def _junk(rng: int) -> list[bytes]:
    """Random, truncated, bad-CRC and foreign frames, and commands from a foreign system."""
    good = heartbeat(Codec(1, 1))
    bad_crc = good[:-2] + bytes([good[-2] ^ 0x55, good[-1]])
    foreign = Codec(42, 1)
    command = foreign.encode(foreign.mav.command_long_encode(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0))
    out = []
    for i in range(rng):
        out += [os.urandom(1 + (i * 37) % 600), good[: 1 + i % (len(good) - 1)], bad_crc,
                heartbeat(foreign, armed=False), command, b"\xfd" * (i % 300 + 1)]
    return out


class _Recorder:
    """Every setpoint the companion sends, with its time, and the vehicle position then."""

    def __init__(self, f: Flight) -> None:
        self.f = f
        self.sent: list[tuple[float, Setpoint, tuple[float, float, float]]] = []
        session = f.companion.session
        original = session.send_setpoint

        def record(sp: Setpoint, now: float) -> None:
            truth = f.sim.truth
            self.sent.append((now, sp, (truth.north_m, truth.east_m, truth.down_m)))
            original(sp, now)

        session.send_setpoint = record  # type: ignore[method-assign]


def _bounds_problems(rec: _Recorder, ceiling_m: float, radius_m: float) -> list[str]:
    """Setpoints above the ceiling or beyond `radius_m` of home (the sim's origin is home)."""
    out = []
    for _, sp, _ in rec.sent:
        if sp.position_ned is None:
            continue
        north, east, down = sp.position_ned
        if not all(map(math.isfinite, sp.position_ned)):
            out.append("non-finite setpoint")
        elif -down > ceiling_m + 0.5:
            out.append(f"setpoint {-down:.0f} m up, over the {ceiling_m:g} m ceiling")
        elif math.hypot(north, east) > radius_m:
            out.append(f"setpoint {math.hypot(north, east):.0f} m from home")
        if out:
            break
    return out


def _hold_problems(rec: _Recorder, since: float) -> list[str]:
    """Where a hold is due from `since`: the first setpoint by since + 0.5 s must hold."""
    after = [(t, sp, here) for t, sp, here in rec.sent if t >= since - 1e-9]
    if not after or after[0][0] > since + HOLD_DUE_S:
        return [f"no hold within {HOLD_DUE_S} s"]
    _, sp, here = after[0]
    if sp.velocity_ned not in (None, (0.0, 0.0, 0.0)):
        return [f"the hold has velocity {sp.velocity_ned}"]
    if sp.position_ned is not None and math.dist(sp.position_ned, here) > HOLD_NEAR_M:
        return [f"the hold is {math.dist(sp.position_ned, here):.1f} m from the vehicle"]
    return []


def _saw(f: Flight, text: str, once: bool = False) -> bool:
    seen = [t for t in f.texts() if text in t]
    return len(seen) == 1 if once else bool(seen)


def _flying(items: list[MissionItem] | None = None) -> tuple[Flight, _Recorder]:
    f = make_flight()
    rec = _Recorder(f)
    f.upload(items or read_wpl(DEMO))
    f.start()
    return f, rec


def _past_item_2() -> tuple[Flight, _Recorder]:
    f, rec = _flying()
    if not f.harness.run_until(lambda: "avoidd: item 2 reached" in f.texts(), 120):
        raise AssertionError("the demo never reached item 2")
    return f, rec


CEILING = default_config().planning.max_altitude_m
MAX_LEG = default_config().mission.max_leg_m


# -- link probes (loopback, the real Daemon) -------------------------------------------------

def _now_ticks() -> int:
    return int((time.time() - SIGNING_EPOCH_S) * TICKS_PER_S)


async def _loopback(signing: bool, attacker_first: bool, tmp: Path) -> tuple[int, int]:
    """Without signing, the autopilot's system id is configured (link.autopilot_system_id
    1): with 0, the first HEARTBEAT of any vehicle is adopted, and plain UDP cannot tell
    an attacker's from the autopilot's (the README says so)."""
    config = default_config()
    port = free_port(socket.SOCK_DGRAM)
    link_cfg = dataclasses.replace(config.link, url=f"udpin:127.0.0.1:{port}",
                                   autopilot_system_id=0 if signing else 1)
    autopilot = Codec(1, 1)
    spoofers = [Codec(1, 1)]
    if signing:
        key_file = tmp / "key"
        key_file.write_text(KEY.hex())
        key_file.chmod(0o600)
        link_cfg = dataclasses.replace(link_cfg, signing_key_file=str(key_file))
        autopilot.enable_signing(KEY, 0, _now_ticks(), accept_unsigned=False)
        wrong = Codec(1, 1)
        wrong.enable_signing(bytes(32), 0, _now_ticks(), accept_unsigned=False)
        spoofers.append(wrong)
    config = dataclasses.replace(
        config, link=link_cfg, camera=dataclasses.replace(config.camera, source="none"),
        planning=dataclasses.replace(config.planning, planner="straight_line"))
    link = UdpLink(parse_link_url(link_cfg.url))
    daemon = Daemon(config, link=link, notifier=Notifier(None))
    task = asyncio.create_task(daemon.run())
    rig = LinkAttack(port)
    hostile = _junk(3) + [heartbeat(c, armed=False) for c in spoofers]
    if attacker_first and not signing:  # a HEARTBEAT spoofed as system 1 would be adopted
        hostile = hostile[:-1]
    await asyncio.sleep(0.2)
    if attacker_first:
        rig.hostile(hostile * 3)
        await asyncio.sleep(0.3)
    await rig.rounds(autopilot, hostile)
    daemon.stop_requested.set()
    await task
    rig.count()
    rig.close()
    return rig.at_attacker, rig.at_autopilot


def _link_probe(signing: bool, attacker_first: bool) -> Callable[[Result], None]:
    def probe(r: Result) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            at_attacker, at_autopilot = asyncio.run(_loopback(signing, attacker_first,
                                                              Path(tmp)))
        r.misdirected = at_attacker
        if at_autopilot == 0:
            r.unsafe.append("nothing reached the autopilot")
        r.detail = f"{at_autopilot} datagrams to the autopilot, {at_attacker} to the attacker"
    return probe


# -- frame probes (in memory) ----------------------------------------------------------------

def _frames_mid_flight(r: Result) -> None:
    f, rec = _past_item_2()
    for data in _junk(40):
        f.companion.receive(data, f.harness.now)
        f.harness.step()
    f.fly_to_end()
    r.message = f.texts()[-1] == "avoidd: mission finished"
    r.unsafe += _bounds_problems(rec, CEILING, MAX_LEG)
    r.detail = f"{f.companion.session.dropped_bad} bad, " \
               f"{f.companion.session.dropped_foreign} foreign frames dropped"


def _spoofed_disarm(r: Result) -> None:
    f, rec = _past_item_2()
    seq = f.companion.sequencer
    index = seq.index
    f.companion.receive(heartbeat(Codec(1, 1), armed=False), f.harness.now)
    f.companion._next_tick_s = f.harness.now
    out = Codec(255, 190).decode(f.companion.poll(f.harness.now))
    told = [m.text for m in out if m.get_type() == "STATUSTEXT"]
    r.message = "avoidd: disarm in flight unconfirmed: ignored" in told
    if seq.index != index:
        r.unsafe.append(f"the mission went from item {index} to {seq.index}")
    f.fly_to_end()
    if f.texts().count("avoidd: mission started at item 1") != 1:
        r.unsafe.append("the mission restarted at item 1")


def _mode_flapping(r: Result) -> None:
    f, rec = _past_item_2()
    spoof = Codec(1, 1)
    for i in range(30):
        mode = CopterMode.LOITER if i % 2 == 0 else CopterMode.GUIDED
        f.companion.receive(heartbeat(spoof, mode), f.harness.now)
        f.harness.run_for(0.05)
    f.fly_to_end()
    texts = f.texts()
    r.message = any("mode flapping" in t for t in texts)
    pauses = sum(t.startswith("avoidd: paused by pilot") for t in texts)
    if pauses > 2:
        r.unsafe.append(f"paused {pauses} times")


# -- mission probes (in memory) --------------------------------------------------------------

def _mission_probe(items_of: Callable[[], list[MissionItem]], expect: str, *,
                   direct: bool = False, once: bool = True,
                   fly_s: float = 15.0) -> Callable[[Result], None]:
    """Upload (or hand straight to the sequencer, for items the simulator refuses to
    store, as NaN), select GUIDED and arm, fly a while; `expect` must be told (once)."""
    def probe(r: Result) -> None:
        items = items_of()
        if direct:
            f, rec = _flying()
            f.companion.sequencer.on_mission(tuple(items), True, f.harness.now)
        else:
            f, rec = _flying(items)
        f.harness.run_for(fly_s)
        r.message = _saw(f, expect, once)
        r.unsafe += _bounds_problems(rec, CEILING, MAX_LEG)
        r.detail = f"{len(rec.sent)} setpoints"
    return probe


def _replaced_mid_flight(r: Result) -> None:
    f, rec = _flying([home_item(), takeoff_item(), item_at(2, 40.0, 0.0, 5.0),
                      item_at(3, 0.0, 0.0, 5.0)])
    h = f.harness
    if not h.run_until(lambda: f.sim.truth.vn_m_s > 2.5, 60):
        raise AssertionError("never cruised")
    jump = dataclasses.replace(item_at(1, 40.0, 0.0, 5.0), command=mavlink.MAV_CMD_DO_JUMP)
    f.gcs.upload_mission([home_item(), jump, dataclasses.replace(jump, seq=2)], h.now)
    text = "avoidd: mission finished, holding position"
    h.run_until(lambda: text in f.texts(), 15)
    told = next((t for t, _, _, _, x in f.gcs.statustexts if x == text), None)
    r.message = told is not None
    if told is not None:
        # The notice and the hold leave in the same tick; the notice then takes the
        # vehicle's routing to the GCS. The mission ended at the tick before the notice.
        ended = max(t for t, _, _ in rec.sent if t <= told)
        last_path = max((t for t, _, _ in rec.sent if t < ended), default=ended)
        r.unsafe += _hold_problems(rec, last_path + 1e-6)
    h.run_for(5.0)
    if math.hypot(f.sim.truth.vn_m_s, f.sim.truth.ve_m_s) > 0.2:
        r.unsafe.append("still moving 5 s after the hold")


def _nan_item() -> list[MissionItem]:
    return [home_item(), takeoff_item(), dataclasses.replace(item_at(2, 5.0, 0.0, 5.0), z=math.nan),
            item_at(3, 5.0, 5.0, 5.0)]


def _out_of_range() -> list[MissionItem]:
    far = dataclasses.replace(item_at(2, 5.0, 0.0, 5.0), x=950_000_000)
    return [home_item(), takeoff_item(), far]


def _thousand() -> list[MissionItem]:
    return [home_item(), takeoff_item()] + [item_at(i, 2.0 * math.cos(i), 2.0 * math.sin(i), 5.0)
                                    for i in range(2, 1000)]


def _unsupported() -> list[MissionItem]:
    turns = dataclasses.replace(item_at(2, 5.0, 0.0, 5.0), command=mavlink.MAV_CMD_NAV_LOITER_TURNS)
    return [home_item(), takeoff_item(), turns, item_at(3, 5.0, 5.0, 5.0)]


# -- config probes ---------------------------------------------------------------------------

def _config_probe(write: Callable[[Path], Path], expect: str) -> Callable[[Result], None]:
    def probe(r: Result) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            path = write(Path(tmp))
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = check_config_main(path)
        lines = err.getvalue().strip().splitlines()
        r.crashed = "Traceback" in err.getvalue()
        r.message = code == 2 and len(lines) == 1 and expect in lines[0]
        r.detail = lines[0] if lines else f"exit {code}, nothing said"
    return probe


def _text(body: str) -> Callable[[Path], Path]:
    def write(tmp: Path) -> Path:
        path = tmp / "config.yaml"
        path.write_text(body)
        return path
    return write


def _fifo(tmp: Path) -> Path:
    os.mkfifo(tmp / "fifo")
    return tmp / "fifo"


def _huge(tmp: Path) -> Path:
    path = tmp / "huge.yaml"
    path.write_text("# padding\n" * 120_000)
    return path


def _replay_without_frames(tmp: Path) -> Path:
    (tmp / "empty").mkdir()
    return _text(f"camera:\n  source: replay\n  replay_path: {tmp / 'empty'}\n")(tmp)


_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi"))

CONFIGS = {
    "config /dev/zero": (lambda tmp: Path("/dev/zero"), "not a regular file"),
    "config FIFO": (_fifo, "not a regular file"),
    "config directory": (lambda tmp: tmp, "not a regular file"),
    "config 1.2 MB": (_huge, "byte limit"),
    "config min above max": (_text("planning:\n  min_altitude_m: 50\n  max_altitude_m: 10\n"),
                             "planning.min_altitude_m: 50 is not below"),
    "config YAML bomb": (_text(_BOMB), "config.yaml"),
    "config unknown key": (_text("link:\n  urll: udpin:127.0.0.1:14550\n"), "link.urll"),
    "config bad host": (_text("link:\n  url: udpout:nohost.invalid:14550\n"),
                        "cannot resolve host"),
    "config address not here": (_text("link:\n  url: udpin:10.255.255.1:14550\n"),
                                "cannot listen on"),
    "config replay folder missing": (
        _text("camera:\n  source: replay\n  replay_path: /nonexistent/rec\n"),
        "is not a folder"),
    "config replay folder without frames": (_replay_without_frames, "no frames.jsonl"),
    "config v4l2 device missing": (
        _text("camera:\n  source: v4l2\n  device: /dev/video99\n"), "does not exist"),
}


def _dead_child(r: Result) -> None:
    """A perception process that dies on its input (a replay folder gone since the config
    was checked): said in one line, and the daemon exits 1 (no vehicle is armed here)."""
    import subprocess

    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "config.yaml"
        config.write_text(f"link:\n  url: udpin:127.0.0.1:{free_port()}\ncamera:\n  source: "
                          "replay\n  replay_path: /nonexistent/rec\nplanning:\n  planner: "
                          "straight_line\n")
        done = subprocess.run([sys.executable, "-m", "avoidd", "run", "--config", str(config)],
                              capture_output=True, text=True, timeout=60,
                              cwd=Path(__file__).resolve().parents[1])
    last = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ""
    r.message = done.returncode == 1 and last == "avoidd: the perception process died" and \
        "the perception process died (its error is logged above)" in done.stderr
    r.detail = f"exit {done.returncode}: {last}"


# -- the suite -------------------------------------------------------------------------------

def probes(quick: bool) -> dict[str, Callable[[Result], None]]:
    """Every probe; `quick` leaves out the longest flights (CI runs the quick ones)."""
    out: dict[str, Callable[[Result], None]] = {
        "link junk and spoofs from another address, signing off":
            _link_probe(signing=False, attacker_first=False),
        "link junk and spoofs from another address, signing on":
            _link_probe(signing=True, attacker_first=False),
        "link junk before the autopilot is heard, signing on":
            _link_probe(signing=True, attacker_first=True),
        "link junk before the autopilot is heard, signing off":
            _link_probe(signing=False, attacker_first=True),
        "mission far (50 km)": _mission_probe(
            lambda: [home_item(), takeoff_item(), item_at(2, 50_000.0, 0.0, 5.0)],
            "mission refused: item 2 is 50000 m from home"),
        "mission high (900 m)": _mission_probe(
            lambda: [home_item(), takeoff_item(), item_at(2, 5.0, 0.0, 900.0)],
            "mission refused: item 2 at 900 m is above"),
        "mission empty (home only)": _mission_probe(lambda: [home_item()],
                                                    "mission loaded: 0 items", fly_s=5.0),
        "mission NaN altitude": _mission_probe(_nan_item, "skipping item 2", direct=True),
        "mission latitude out of range": _mission_probe(_out_of_range, "skipping item 2",
                                                        direct=True),
        "mission unsupported command": _mission_probe(_unsupported, "skipping item 2"),
        "mission replaced mid-flight by unflyable items": _replaced_mid_flight,
        "spoofed disarm HEARTBEAT in flight": _spoofed_disarm,
    }
    for name, (write, expect) in CONFIGS.items():
        out[name] = _config_probe(write, expect)
    out["perception process dies"] = _dead_child
    if not quick:
        out["frames random, truncated, bad CRC, foreign mid-flight"] = _frames_mid_flight
        out["mode flapping LOITER/GUIDED"] = _mode_flapping
        # The simulator, as ArduPilot with its storage, refuses 1000 items (NO_SPACE): the
        # sequencer gets them as a download of them would hand them over.
        out["mission of 1000 items"] = _mission_probe(_thousand, "mission loaded: 999 items",
                                                      direct=True, fly_s=20.0)
    return out


def run(name: str, probe: Callable[[Result], None]) -> Result:
    result = Result(name)
    try:
        probe(result)
    except Exception as err:  # a crash is what the probe looks for
        result.crashed = True
        result.detail = f"{type(err).__name__}: {err}"
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the CI part (under 2 minutes)")
    parser.add_argument("--only", default="", help="comma-separated probe names (substrings)")
    args = parser.parse_args()
    selected = probes(args.quick)
    if args.only:
        wanted = [w.strip() for w in args.only.split(",")]
        selected = {n: p for n, p in selected.items() if any(w in n for w in wanted)}
    results = []
    for name, probe in selected.items():
        start = time.monotonic()
        r = run(name, probe)
        results.append(r)
        verdict = "ok" if not (r.crashed or r.misdirected or r.unsafe or not r.message) \
            else "FAIL"
        print(f"{verdict:4s} {name} ({time.monotonic() - start:.1f} s): {r.detail}"
              + (f" unsafe: {'; '.join(r.unsafe)}" if r.unsafe else "")
              + ("" if r.message else " [message missing or unclear]"), flush=True)
    print(json.dumps({
        "probes": len(results),
        "crashes": sum(r.crashed for r in results),
        "misdirected_setpoints": sum(r.misdirected for r in results),
        "unsafe": sum(bool(r.unsafe) for r in results),
        "unclear_messages": sum(not r.message for r in results),
        "failed": [r.name for r in results if r.crashed or r.misdirected or r.unsafe
                   or not r.message],
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
