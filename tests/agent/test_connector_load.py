"""The connector of a real agent under a flood of idle connections.

The read timeouts: a real uvicorn server on 127.0.0.1 with the connector's
protocol and body guard, their timeouts shortened (module constants, read when
a connection opens or a request starts) so the tests need not wait 10 and 30 s.

Two helper processes open 1,500 TCP connections each to the agent's HTTP port
and send nothing: six times the 512 idle connections the connector keeps
(it closes the oldest), so the suite stays quick. A real client still gets its
answer, and the flood writes almost nothing to the log. (With 2 x 10,000
connections, the same check took 25 s to open them on the loaded 2-core test
machine and the health request was then answered in 22 ms.)
"""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest
import uvicorn
from agent_support import READY_S, single_agent

from robethichor.agent import _connector

pytestmark = [pytest.mark.network, pytest.mark.slow]

HOLDER = textwrap.dedent("""
    import socket, sys
    port, count = int(sys.argv[1]), int(sys.argv[2])
    held = []
    for _ in range(count):
        s = socket.socket()
        s.setblocking(False)
        try:
            s.connect(("127.0.0.1", port))
        except BlockingIOError:
            pass
        held.append(s)
    print("holding", len(held), flush=True)
    sys.stdin.read()
""")


CONNECTIONS = 1500


def test_thousands_of_idle_connections_leave_the_connector_reachable():
    with single_agent("robot-load") as agent:
        port = int(agent.url.rsplit(":", 1)[1])
        log_before = len(agent.log_text())
        holders = [subprocess.Popen([sys.executable, "-c", HOLDER, str(port), str(CONNECTIONS)],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                   for _ in range(2)]
        try:
            for holder in holders:
                assert holder.stdout.readline().startswith(f"holding {CONNECTIONS}")
            health = agent.expect(agent.http().get("/health"))
            assert health["status"] == "ok" and health["authenticated"] is True
            assert agent.expect(agent.http().get("/negotiations"))["negotiations"] == []
        finally:
            for holder in holders:
                holder.stdin.close()
                try:
                    holder.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    holder.kill()
                    holder.wait(timeout=10)
        assert agent.alive()
        assert len(agent.log_text()) - log_before < 20_000  # no line per connection


async def _echo(scope: dict[str, Any], receive: Any, send: Any) -> None:
    """Reads the whole body, then answers with its length."""
    size, more = 0, True
    while more:
        message = await receive()
        if message["type"] == "http.disconnect":
            return
        size += len(message.get("body", b""))
        more = message.get("more_body", False)
    text = str(size).encode()
    await send({"type": "http.response.start", "status": 200,
                "headers": [(b"content-length", str(len(text)).encode())]})
    await send({"type": "http.response.body", "body": text})


@contextmanager
def _server(monkeypatch: pytest.MonkeyPatch, *, header: float, body: float) -> Iterator[int]:
    monkeypatch.setattr(_connector, "HEADER_TIMEOUT", header)
    monkeypatch.setattr(_connector, "BODY_TIMEOUT", body)
    app = _connector._BodyLimit(_echo, limit=1024, token=b"secret")
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning",
                                           lifespan="off", **_connector.server_limits()))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + READY_S
        while not server.started:
            assert time.monotonic() < deadline and thread.is_alive(), "server did not start"
            time.sleep(0.01)
        yield server.servers[0].sockets[0].getsockname()[1]
    finally:
        server.should_exit = True
        thread.join(10)


def _read_all(sock: socket.socket) -> bytes:
    """Everything until the server closes (a bounded wait: 10 s without a byte fails)."""
    sock.settimeout(10)
    out = b""
    while chunk := sock.recv(4096):
        out += chunk
    return out


def _request(port: int, data: bytes) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(data)
        return _read_all(sock)


def test_a_connection_that_never_finishes_its_request_head_is_closed(monkeypatch):
    with _server(monkeypatch, header=0.5, body=30.0) as port:
        with socket.create_connection(("127.0.0.1", port), timeout=10) as slow:
            slow.sendall(b"GET / HTTP/1.1\r\nHost: x\r\nX-Partial: ")  # no end of head
            # Closed without an answer; a request that completes its head is answered.
            assert _read_all(slow) == b""
        answer = _request(port, b"GET / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        assert answer.startswith(b"HTTP/1.1 200") and answer.endswith(b"0")


def test_a_body_that_stops_arriving_gets_408_and_the_connection_closed(monkeypatch):
    head = (b"POST / HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer secret\r\n"
            b"Content-Length: 100\r\n\r\n")
    with _server(monkeypatch, header=30.0, body=0.5) as port:
        answer = _request(port, head + b"only ten b")  # 10 of the 100 bytes, then silence
        assert answer.startswith(b"HTTP/1.1 408")
        assert b"connection: close" in answer.lower()
        # The whole body in time is read and answered.
        answer = _request(port, head.replace(b"Host: x", b"Host: x\r\nConnection: close")
                          + b"x" * 100)
        assert answer.startswith(b"HTTP/1.1 200") and answer.endswith(b"100")
        # Without the token the body is never read: 401 at once, not a 408 later.
        answer = _request(port, head.replace(b"Bearer secret", b"Bearer wrong") + b"x")
        assert answer.startswith(b"HTTP/1.1 401")
