"""What a flight mode sees of the autopilot that runs it.

The modes (flight_modes, guided, auto_mission) are handed the Autopilot every step; typing
them against this Protocol, not the Autopilot class, keeps them below it: the Autopilot
imports its modes, the modes import only this.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from avoidd.geo import GeoPoint
from avoidd.sim.events import Events
from avoidd.sim.mission_store import MissionStore
from avoidd.sim.options import SimOptions
from avoidd.sim.position_control import Limits, PositionController
from avoidd.sim.proximity import VelocityLimit


class ModeVehicle(Protocol):
    options: SimOptions
    limits: Limits
    controller: PositionController
    mission: MissionStore
    events: Events
    origin: GeoPoint
    home_ned: np.ndarray
    armed: bool
    speed_xy_m_s: float

    @property
    def est_pos(self) -> np.ndarray: ...

    @property
    def on_ground(self) -> bool: ...

    def avoidance(self, t: float, position_target: bool = False) -> VelocityLimit | None: ...
