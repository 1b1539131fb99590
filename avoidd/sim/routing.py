"""Which received messages the vehicle handles and which it forwards, as ArduPilot routes.

A message is for this vehicle when it has no target, or targets system 0 or 1 with component
0 or 1. It is forwarded to the other links unless it is addressed to this exact component
(target_system 1 and target_component 1): broadcasts, other components of system 1 (the
companion) and other systems (the GCS) all get through.
"""

from __future__ import annotations

from dataclasses import dataclass

from avoidd.mavlink.codec import MAVLinkMessage


@dataclass(frozen=True)
class Route:
    handle: bool
    forward: bool


def route(msg: MAVLinkMessage, system_id: int, component_id: int) -> Route:
    target_system = getattr(msg, "target_system", None)
    if target_system is None or target_system == 0:
        return Route(handle=True, forward=True)
    if target_system != system_id:
        return Route(handle=False, forward=True)
    target_component = getattr(msg, "target_component", 0)
    if target_component == component_id:
        return Route(handle=True, forward=False)
    return Route(handle=target_component == 0, forward=True)
