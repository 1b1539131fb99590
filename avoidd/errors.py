"""The small error hierarchy every avoidd module raises from."""

from __future__ import annotations


class AvoiddError(Exception):
    """Base of every error avoidd raises on purpose."""


class LinkError(AvoiddError):
    """The MAVLink link could not be opened or broke."""


class CommandFailed(AvoiddError):
    """An autopilot command was refused or never acknowledged."""


class MissionError(AvoiddError):
    """A mission could not be downloaded or one of its items is unusable."""
