"""The three processes a user runs, for the MAVProxy tests: `avoidd sim` (the autopilot,
routing to the companion), `avoidd run` from a config, and MAVProxy as the GCS, over
loopback UDP; and waiting for what the GCS heard."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from pathlib import Path

from test_e2e_udp import BIN, MAVPROXY, ROOT, StatusListener

from avoidd.sim.ports import free_port
from avoidd.sim.processes import Process


@contextlib.contextmanager
def sim_daemon_and_mavproxy(tmp_path: Path, config_text: str,
                            status: StatusListener) -> Iterator[Process]:
    """MAVProxy (yielded once it is online), forwarding what it hears to `status`; the
    daemon's config is `config_text` (YAML, every section but `link`)."""
    daemon_port, gcs_port = free_port(), free_port()
    config = tmp_path / "config.yaml"
    config.write_text(f"link:\n  url: udpin:127.0.0.1:{daemon_port}\n{config_text}")
    procs: list[Process] = []
    try:
        procs.append(Process("avoidd sim", [str(BIN / "avoidd"), "sim", "--tcp-port", "0",
                                            "--udp-out", f"127.0.0.1:{daemon_port}",
                                            "--udp-out", f"127.0.0.1:{gcs_port}",
                                            "--ekf-ready-s", "2"], cwd=ROOT))
        procs.append(Process("avoidd run", [str(BIN / "avoidd"), "run", "--config",
                                            str(config)], cwd=ROOT))
        gcs = Process("mavproxy", [MAVPROXY, f"--master=udpin:127.0.0.1:{gcs_port}",
                                   f"--out=udpout:127.0.0.1:{status.port}",
                                   "--no-state", "--nowait"], stdin=True, cwd=tmp_path)
        procs.append(gcs)
        gcs.wait_for("online system 1", 30)
        yield gcs
    finally:
        for p in reversed(procs):
            p.stop()


def wait_text(status: StatusListener, text: str, timeout_s: float) -> None:
    """`text` in what the GCS heard, STATUSTEXT chunks of 50 characters joined."""
    end = time.monotonic() + timeout_s
    while text not in "".join(status.texts):
        assert time.monotonic() < end, f"GCS never got {text!r}; got {status.texts}"
        time.sleep(0.05)
