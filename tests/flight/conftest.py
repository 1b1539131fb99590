from __future__ import annotations

from pathlib import Path

import pytest

from avoidd.mavlink.mission_items import MissionItem
from avoidd.mission.wpl import read_wpl

DEMO = Path(__file__).resolve().parents[2] / "missions" / "demo.waypoints"


@pytest.fixture
def demo_items() -> list[MissionItem]:
    return read_wpl(DEMO)
