"""The connector's bounds on a real server: ``/app`` bodies, pairing codes in the access log.

Measured on main 1e89d72: slow bodies on ``/app/*`` were held open without a
token (an answer before the body was read kept the connection alive while
the body trickled in, for ever), and 4,000 of them raised ``/health``'s
latency 80 times; pairing codes were written to the access log in plain text.

Here the connector is served by uvicorn on 127.0.0.1 with its own protocol and
body guard; the deadlines are module constants, shortened where a test waits
them out. The assertions are on behaviour (answered, closed, cut), never on
timing ratios.
"""

from __future__ import annotations

import socket
import time

import pytest
from agent_support import single_agent
from bounds_support import connector

from robethichor.agent import _connector

pytestmark = [pytest.mark.network]

FORM = b"Content-Type: application/x-www-form-urlencoded\r\n"


def _slow(port: int, path: str, *, length: int = 100, extra: bytes = b"") -> socket.socket:
    """A request whose head is complete and whose body stops after two bytes."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=15)
    sock.sendall(f"POST {path} HTTP/1.1\r\nHost: x\r\n".encode() + FORM + extra
                 + f"Content-Length: {length}\r\n\r\nab".encode())
    return sock


def _until_closed(sock: socket.socket) -> bytes:
    """Everything until the server closes (15 s without a byte fails the test)."""
    out = b""
    while chunk := sock.recv(4096):
        out += chunk
    return out


def test_an_app_body_without_a_session_is_answered_and_the_connection_closed():
    with connector() as served:
        sock = _slow(served.port, "/app/status", length=100_000)
        with sock:
            answer = _until_closed(sock)  # before: kept open while the body trickled in
        assert answer.startswith(b"HTTP/1.1 401")
        assert b"connection: close" in answer.lower()


def test_slow_app_bodies_and_heads_are_cut_at_the_api_deadlines(monkeypatch):
    monkeypatch.setattr(_connector, "BODY_TIMEOUT", 1.0)
    monkeypatch.setattr(_connector, "HEADER_TIMEOUT", 1.0)
    with connector() as served:
        # The one body the app reads without a session: the pairing form.
        with _slow(served.port, "/app/pair") as sock:
            answer = _until_closed(sock)
        assert answer.startswith(b"HTTP/1.1 408"), answer[:80]
        # A paired browser's slow body, too.
        browser, csrf = served.paired()
        try:
            cookie = "; ".join(f"{k}={v}" for k, v in browser.cookies.items())
            with _slow(served.port, "/app/status", extra=f"Cookie: {cookie}\r\n".encode()) as s:
                answer = _until_closed(s)
            assert answer.startswith(b"HTTP/1.1 408"), answer[:80]
        finally:
            browser.close()
        # A request head that never ends, on /app as anywhere.
        with socket.create_connection(("127.0.0.1", served.port), timeout=15) as sock:
            sock.sendall(b"POST /app/pair HTTP/1.1\r\nHost: x\r\nX-Partial: ")
            assert _until_closed(sock) == b""


def test_a_flood_of_slow_app_bodies_is_capped_and_health_and_pairing_still_work(monkeypatch):
    cap, flood = 8, 40
    monkeypatch.setattr(_connector, "MAX_OPEN_APP_BODIES", cap)
    monkeypatch.setattr(_connector, "BODY_TIMEOUT", 60.0)  # the flood is not cut by time
    with connector() as served:
        held = [_slow(served.port, "/app/pair") for _ in range(flood)]
        try:
            # The newest `cap` are read; each newcomer cut the oldest, answered 503 and closed.
            for sock in held[:flood - cap]:
                answer = _until_closed(sock)
                assert answer.startswith(b"HTTP/1.1 503"), answer[:80]
            with served.api() as api:
                assert api.get("/health").json()["status"] == "ok"
            browser, _ = served.paired()  # a real user pairs in the middle of the flood
            browser.close()
        finally:
            for sock in held:
                sock.close()


def test_a_client_that_hangs_up_mid_body_leaves_no_traceback_in_the_log():
    """Seen in the flood test: each slow /app body whose client hung up logged
    'Exception in ASGI application' with starlette's ClientDisconnect traceback."""
    import logging

    from agent_support import wait_for

    records: list[logging.LogRecord] = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = records.append  # type: ignore[method-assign]
    logger = logging.getLogger("uvicorn.error")
    try:
        with connector() as served:
            logger.addHandler(handler)  # after uvicorn's Config, which resets its loggers
            for _ in range(3):
                sock = _slow(served.port, "/app/pair")
                wait_for(lambda: served.app.open_app_bodies, timeout=15,
                         what="the body being read")
                sock.close()
                wait_for(lambda: not served.app.open_app_bodies, timeout=15,
                         what="the hung-up body let go")
                # One more round trip through the server's loop: the hung-up request's
                # task has finished (and would have logged) before this is answered.
                with served.api() as api:
                    assert api.get("/health").status_code == 200
    finally:
        logger.removeHandler(handler)
    assert [r.getMessage() for r in records] == []


@pytest.mark.slow  # a real agent process
def test_pairing_codes_are_redacted_in_the_access_log():
    with single_agent("robot-log", args=("--log-level", "info")) as agent:
        link = agent.expect(agent.http().get("/pairing"))["url"]
        code = link.rsplit("code=", 1)[1]
        assert len(code) >= 16
        page = agent.http().get(f"/app/pair?code={code}")
        assert page.status_code == 200
        deadline = time.monotonic() + 15
        while "/app/pair?code=" not in agent.log_text():
            assert time.monotonic() < deadline, agent.log_text()[-2000:]
            time.sleep(0.05)
        log = agent.log_text()
        assert "GET /app/pair?code=[redacted] HTTP/1.1" in log
        assert code not in log
