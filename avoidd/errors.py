"""The small error hierarchy every avoidd module raises from."""

from __future__ import annotations


class AvoiddError(Exception):
    """Base of every error avoidd raises on purpose."""


class LinkError(AvoiddError):
    """The MAVLink link could not be opened or broke."""
