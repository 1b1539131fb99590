"""Depth sensing: frames, their sources (V4L2 camera, replay, simulator) and filtering."""
