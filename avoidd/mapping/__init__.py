"""The local 3D occupancy map (OctoMap) the planner checks paths against."""
