"""MAVLink layer: a sans-I/O session over pymavlink's codec, plus thin asyncio transports."""
