from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from avoidd.mission.items import MissionItem
from avoidd.mission.wpl import read_wpl

DEMO = Path(__file__).resolve().parents[2] / "missions" / "demo.waypoints"


def with_mission(config, **changes):
    return dataclasses.replace(config, mission=dataclasses.replace(config.mission, **changes))


@pytest.fixture
def demo_items() -> list[MissionItem]:
    return read_wpl(DEMO)
