"""What the live view shows, read from where the daemon keeps it: ViewState, which
avoidd.view.composer turns into messages. Beside the daemon, not in avoidd.view, which
perception uses and so may not import the companion."""

from __future__ import annotations

from avoidd.companion import Companion
from avoidd.mission.sequencer import Phase
from avoidd.safety.health import Action
from avoidd.view.composer import ViewState


def view_state(companion: Companion, perception, now: float) -> ViewState:
    """What the live view shows, read from where it lives: the vehicle's state in the MAVLink
    session, the path and hold in the leg being flown, the verdict in the health check, and
    from `perception` (a PerceptionProcess, or None) its newest sectors, and the voxels and
    depth preview it made for the view."""
    state = companion.session.state
    flight = companion.sequencer.flight
    phase = companion.sequencer.phase
    health = companion.health
    position = attitude = None
    if state.position is not None and state.attitude is not None:
        position = state.position.value.ned
        att = state.attitude.value
        attitude = (att.roll_rad, att.pitch_rad, att.yaw_rad)
    flying = phase == Phase.ACTIVE
    failsafe = health is not None and health.action is Action.HOLD
    sp = flight.last_setpoint
    p = perception
    sectors = p.latest_sectors if p is not None else None
    return ViewState(
        t_s=now, position=position, attitude_rad=attitude,
        path=flight.path if flying else None,
        reference=sp.position_ned if flying and sp is not None else None,
        holding=flying and (failsafe or flight.holding_at is not None),
        holding_at=flight.holding_at if flying else None,
        action=health.action.value if health is not None else "unknown",
        reasons=health.reasons if health is not None else (),
        phase=phase.value, system_status=companion.session.system_status,
        sectors_cm=sectors.distances_cm if sectors is not None else None,
        sectors_max_cm=sectors.max_cm if sectors is not None else 0,
        voxels=p.poll_voxels() if p is not None else None,
        depth=p.poll_preview() if p is not None else None)
