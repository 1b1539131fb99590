"""Perception: depth frames placed with the vehicle pose, filtered, and integrated into the
local map, in a worker process so the MAVLink loop never waits for it."""
