"""Settings objects as the shipped defaults derive them (avoidd.settings_from_config), for
tests that build one module on its own: the settings classes declare no defaults of their
own, so this is the tests' one way to say "the defaults, but ...".

Two differ from the daemon's, because their tests were written for scenes without them: the
planner's has no altitude limits, the map's marks no box free around the vehicle.
"""

from __future__ import annotations

from dataclasses import replace

from avoidd.config import default_config
from avoidd.mapping.settings import MapSettings
from avoidd.mavlink.session import SessionSettings
from avoidd.planning.settings import PlannerSettings
from avoidd.safety.health import HealthLimits
from avoidd.sensing.filters import FilterSettings
from avoidd.sensing.obstacle_distance import SectorSettings
from avoidd.settings_from_config import (
    filter_settings,
    health_limits,
    map_settings,
    planner_settings,
    sector_settings,
    session_settings,
)

CONFIG = default_config()


def planner(**changes) -> PlannerSettings:
    """The planner's settings, with no altitude limits unless `changes` give them."""
    return replace(planner_settings(CONFIG), **({"min_down_m": None, "max_down_m": None}
                                                | changes))


def local_map(**changes) -> MapSettings:
    """The map's settings, with no box marked free around the vehicle unless `changes` give
    one."""
    return replace(map_settings(CONFIG), **({"vehicle_clear_half_m": None} | changes))


def filters(**changes) -> FilterSettings:
    return replace(filter_settings(CONFIG), **changes)


def sectors(**changes) -> SectorSettings:
    return replace(sector_settings(CONFIG), **changes)


def health(**changes) -> HealthLimits:
    return replace(health_limits(CONFIG), **changes)


def session(**changes) -> SessionSettings:
    return replace(session_settings(CONFIG), **changes)
