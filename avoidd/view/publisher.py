"""The live view's I/O edge: foxglove-sdk's WebSocket server, and optionally its MCAP writer,
fed the composer's encoded messages. The only module that imports foxglove; the daemon
imports it only when `view.enabled` is true.

`Channel.log` hands the bytes to the SDK's own threads and returns: it never waits for a
client. A slow client's backlog is capped (BACKLOG), the oldest dropped first, so a stalled
link costs a bounded memory, not the setpoint loop's time.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import foxglove

from avoidd.errors import ViewError
from avoidd.view.messages import SCHEMAS

log = logging.getLogger(__name__)

BACKLOG = 64  # messages per client: ~4 s of updates at the default rate


class FoxglovePublisher:
    """One SDK context of its own (so two daemons in a process, as in the tests, do not share
    channels), a channel per topic, the server, and the MCAP writer when asked."""

    def __init__(self, host: str, port: int, mcap_file: str) -> None:
        """`mcap_file`: also record there ("" records nothing)."""
        self.context = foxglove.Context()
        self.channels = {
            topic: foxglove.Channel(topic, schema=foxglove.Schema(
                name=name, encoding="jsonschema", data=json.dumps(schema).encode()),
                message_encoding="json", context=self.context)
            for topic, (name, schema) in SCHEMAS.items()}
        self.mcap = None
        self.mcap_path = fresh_path(Path(mcap_file)) if mcap_file else None
        if self.mcap_path is not None:
            try:
                self.mcap = foxglove.open_mcap(self.mcap_path, context=self.context)
            except Exception as err:  # the SDK raises its own error types for I/O
                raise ViewError(f"view.mcap_file: cannot write {self.mcap_path}: {err}") \
                    from err
        try:
            self.server = foxglove.start_server(
                name="avoidd", host=host, port=port, context=self.context,
                message_backlog_size=BACKLOG)
        except Exception as err:
            if self.mcap is not None:
                self.mcap.close()
            raise ViewError(f"view: cannot serve on {host}:{port}: {err}") from err
        self.port = self.server.port
        self.url = f"ws://{host}:{self.port}"

    def log(self, topic: str, data: bytes, t_ns: int) -> None:
        self.channels[topic].log(data, log_time=t_ns)

    def close(self) -> None:
        self.server.stop()
        if self.mcap is not None:
            self.mcap.close()


def fresh_path(path: Path) -> Path:
    """`path`, or beside it a name stamped with the UTC time when it exists: a restarted
    service records anew and never overwrites (nor refuses to start over) the last one."""
    if not path.exists():
        return path
    stamp = time.strftime("%Y-%m-%d_%H-%M-%SZ", time.gmtime())
    for n in range(1000):
        candidate = path.with_name(f"{path.stem}-{stamp}{f'-{n}' if n else ''}{path.suffix}")
        if not candidate.exists():
            return candidate
    raise ViewError(f"view.mcap_file: no free name beside {path}")
