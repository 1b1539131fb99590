"""avoidd: obstacle-avoidance companion daemon for ArduPilot Copter."""

__version__ = "0.1.0"
