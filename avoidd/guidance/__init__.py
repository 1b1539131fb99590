"""Guidance: turn a path into a stream of position + velocity setpoints."""
