"""The local 3D occupancy map (OctoMap) the planner checks paths against."""

from avoidd.mapping.local_map import InsertStats, LocalMap
from avoidd.mapping.occupancy import Occupancy
from avoidd.mapping.settings import MapSettings
from avoidd.mapping.snapshot import MapSnapshot

__all__ = ["InsertStats", "LocalMap", "MapSettings", "MapSnapshot", "Occupancy"]
