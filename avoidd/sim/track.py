"""The simulator's ground-truth track: what really flew, for tests, reports and benchmarks."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path


@dataclass(frozen=True)
class TrackSample:
    """True vehicle state at simulated time `t_s`; position and velocity in local NED metres."""

    t_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float
    yaw_rad: float
    mode: int
    armed: bool
    landed: bool
    setpoints_received: int = 0  # SET_POSITION_TARGET_LOCAL_NED received so far, obeyed or not


def append_sample(f, sample: TrackSample) -> None:
    """Append one sample as a JSON line to an open text file and flush it (readers tail it)."""
    f.write(json.dumps(asdict(sample)) + "\n")
    f.flush()


def read_track(path: Path) -> Iterator[TrackSample]:
    with path.open() as f:
        for line in f:
            if not line.endswith("\n"):
                return  # the simulator is still writing it: read while it flies
            line = line.strip()
            if line:
                yield TrackSample(**json.loads(line))
