"""One pymavlink MAVLink object used only to *build* outgoing message objects.

It never packs: each link packs with its own Codec, so sequence numbers count per link as
they do on an autopilot's serial ports.
"""

from __future__ import annotations

from avoidd.mavlink.codec import mavlink

FACTORY = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
