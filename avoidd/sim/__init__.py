"""The built-in simulator: an ArduPilot-Copter-like vehicle speaking MAVLink (`avoidd sim`)."""
