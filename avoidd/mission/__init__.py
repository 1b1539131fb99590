"""Missions as the autopilot stores them, and the sequencer that flies them."""
