"""The asyncio transports move bytes both ways; TCP and serial come back after a break."""

from __future__ import annotations

import asyncio
import os
import socket
import tty

import pytest

from avoidd.errors import LinkError
from avoidd.mavlink.transport import SerialLink, TcpLink, make_link
from avoidd.sim.ports import free_port

pytestmark = pytest.mark.realtime


async def _recv(link, timeout: float = 3.0) -> bytes:
    return await asyncio.wait_for(link.recv(), timeout)


def test_udpin_answers_the_confirmed_sender_and_udpout_sends_to_its_peer():
    async def scenario() -> None:
        port = free_port(socket.SOCK_DGRAM)
        server = make_link(f"udpin:127.0.0.1:{port}")
        client = make_link(f"udpout:127.0.0.1:{port}")
        await server.open()
        await client.open()
        server.send(b"lost")  # nobody has spoken yet: nowhere to send
        client.send(b"hello")
        assert await _recv(server) == b"hello"
        server.send(b"unconfirmed")  # not yet known to be the autopilot: nowhere to send
        server.confirm()
        server.send(b"world")
        assert await _recv(client) == b"world"
        assert server.bytes_in == 5 and server.bytes_out == 5
        await client.close()
        await server.close()

    asyncio.run(scenario())


def test_udp_port_in_use_is_a_clear_error():
    async def scenario() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            link = make_link(f"udpin:127.0.0.1:{s.getsockname()[1]}")
            with pytest.raises(LinkError, match="cannot listen: Address already in use") as err:
                await link.open()
            assert not err.value.permanent  # another daemon may be letting it go: retried

    asyncio.run(scenario())


def test_tcp_client_reconnects_after_the_server_drops_it(monkeypatch):
    monkeypatch.setattr("avoidd.mavlink.transport._RECONNECT_S", 0.05)

    async def scenario() -> None:
        clients: asyncio.Queue = asyncio.Queue()

        async def on_client(reader, writer):
            await clients.put((reader, writer))

        server = await asyncio.start_server(on_client, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        link = make_link(f"tcp:127.0.0.1:{port}")
        assert isinstance(link, TcpLink)
        await link.open()
        reader, writer = await asyncio.wait_for(clients.get(), 3)
        writer.write(b"abc")
        assert await _recv(link) == b"abc"
        writer.close()  # the autopilot side goes away...
        reader, writer = await asyncio.wait_for(clients.get(), 3)  # ...and we come back
        await asyncio.sleep(0.05)
        link.send(b"again")
        assert await asyncio.wait_for(reader.readexactly(5), 3) == b"again"
        await link.close()
        server.close()

    asyncio.run(scenario())


def test_serial_link_over_a_pseudo_terminal():
    """A pty stands in for the UART: bytes cross both ways at the configured baud."""

    async def scenario() -> None:
        master, slave = os.openpty()
        tty.setraw(master)
        link = make_link(f"{os.ttyname(slave)}:921600")
        assert isinstance(link, SerialLink)
        await link.open()
        loop = asyncio.get_running_loop()
        await asyncio.sleep(0.2)
        os.write(master, b"\xfd\x09mavlink")
        got = b""
        while len(got) < 9:
            got += await _recv(link)
        assert got == b"\xfd\x09mavlink"
        link.send(b"setpoint")
        data = await loop.run_in_executor(None, os.read, master, 64)
        assert data == b"setpoint"
        await link.close()
        os.close(master)
        os.close(slave)

    asyncio.run(scenario())


def test_missing_serial_device_is_retried_not_fatal(monkeypatch, caplog):
    monkeypatch.setattr("avoidd.mavlink.transport._RECONNECT_S", 0.05)

    async def scenario() -> None:
        link = make_link("/dev/ttyDOESNOTEXIST:57600")
        await link.open()
        await asyncio.sleep(0.3)
        await link.close()

    asyncio.run(scenario())
    assert "cannot open /dev/ttyDOESNOTEXIST" in caplog.text


@pytest.mark.parametrize("url, words", [
    ("udpout:nohost.invalid:14550", "cannot resolve host 'nohost.invalid'"),
    ("tcp:nohost.invalid:5760", "cannot resolve host 'nohost.invalid'"),
    ("udpin:10.255.255.1:14550", "cannot listen"),
])
def test_a_link_that_can_never_open_is_permanent(url, words):
    async def scenario() -> None:
        with pytest.raises(LinkError, match=words) as err:
            await make_link(url).open()
        assert err.value.permanent
        assert str(err.value).startswith(url)

    asyncio.run(scenario())


def test_the_daemon_retries_a_port_in_use_until_it_is_free():
    from avoidd.app import Daemon
    from avoidd.config import default_config
    from avoidd.systemd_notify import Notifier

    async def scenario() -> None:
        holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        holder.bind(("127.0.0.1", 0))
        port = holder.getsockname()[1]
        daemon = Daemon(default_config(), link=make_link(f"udpin:127.0.0.1:{port}"),
                        notifier=Notifier(None))
        opening = asyncio.create_task(daemon._open_link())
        await asyncio.sleep(0.8)
        assert not opening.done()  # retrying, not failed
        holder.close()
        assert await asyncio.wait_for(opening, 5.0)
        await daemon.link.close()

    asyncio.run(scenario())
