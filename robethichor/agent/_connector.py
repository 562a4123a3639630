"""The REST connector: how the user's companion app (or curl) talks to one robot.

Routes (all but ``GET /health`` need ``Authorization: Bearer <token>``):

* ``PUT /profile``, ``PUT /status``, ``PUT /context`` — a document in Turtle
  (``text/turtle``), JSON-LD (``application/ld+json``) or the paper's JSON
  (``application/json``). SHACL-validated; 422 with the report when it does
  not conform, 400 when it cannot be parsed, 415 for another media type. A
  rejected upload changes nothing: the previous document stays in force.
* ``POST /observations`` — observations of the robot's surroundings (same
  media types); the Ethical Context Manager infers the context from them.
* ``POST /goal`` — ``{"goal": name}``: the Mission Controller plans it.
* ``POST /negotiations`` — ``{"peer", "tasks"?, "resource"?, "strategy"?,
  "arrival"?, "timeout"?}``: negotiate now; answers the outcome. With
  ``"resource"`` and no ``"peer"`` (and ``"use_for"?``), join that resource's
  k-party round: answers once the order is known, with ``order``, ``place``,
  the reason of every place and ``holding`` (``_rounds``);
* ``POST /resources/{name}/release`` — stop using the resource and hand it on.
* ``GET /context``, ``GET /profile/active``, ``GET /negotiations/{id}``,
  ``GET /negotiations`` (ids and drop counters), ``GET /health`` (without the
  token only ``{"status": "ok"}``; with it readiness, whether sessions are
  authenticated and in which protocol (``robethichor``, or ``ros-compat``
  under ``agent --ros-compat``), peers and drop counters by reason),
  ``GET /openapi.json`` (the OpenAPI document, behind the token too).
* ``GET /negotiations/{id}/proof`` — the outcome statement both robots signed;
  ``DELETE /negotiations`` — erase every record, in the records file too
  (docs/audit.md).
* ``PUT /party`` — only when the agent runs with ``--experiments``: a party
  computed elsewhere (graded weights and conditions), for
  ``experiment ... --transport zenoh``; checked against the agent's domain
  (``check_party``: 422 naming the unknown term, and the previous party stays).

Every route declares its answer's model (``_schemas``), so ``GET /openapi.json``
describes every answer, errors and the SHACL report included. Routes that
mount from outside the agent layer (RobEthiApp's ``/app``) come in through
``create_app(..., mounts=...)``.

Bodies are capped (``max_body`` bytes, 413 beyond it), checked on the
``Content-Length`` header and again on the bytes actually streamed, so a
chunked upload cannot get around the cap; a body is never read before the
token is checked, and must arrive within ``BODY_TIMEOUT`` (else 408), on
``/app`` too, where at most ``MAX_OPEN_APP_BODIES`` are read at once; an
answer sent before its body was read closes the connection. The server
closes connections that send no request head within ``HEADER_TIMEOUT`` and
keeps few idle ones (``server_limits``).
Handlers never log bodies; the uvicorn access log (on stderr) shows methods
and paths only, with the values of secret query parameters (the app's pairing
``code``, a ``token``) replaced by ``[redacted]`` (``RedactedAccessLog``).
"""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import re
from collections.abc import Callable, Sequence
from typing import Any

from fastapi import Depends, FastAPI
from starlette.requests import ClientDisconnect
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from uvicorn.protocols.http.h11_impl import H11Protocol

from . import _routes
from ._agent import Agent

__all__ = ["DEFAULT_MAX_BODY", "Mount", "RedactedAccessLog", "create_app", "server_limits"]

#: 1 MiB: a scalability status with 300 conditions in Turtle is about 100 KiB.
DEFAULT_MAX_BODY = 1024 * 1024

#: A hook that adds routes to the connector: ``mount(api, agent, guard)``, where
#: ``guard`` is the dependency list that demands the bearer token. The CLI
#: passes RobEthiApp's ``include_app``; the agent layer does not know the app.
Mount = Callable[[FastAPI, Agent, list[Any]], None]  # Any: as FastAPI's Depends() returns


class _BodyLimit:
    """ASGI middleware: the token first, then 413 when a body is larger than ``limit`` bytes.

    Nothing is buffered here: a request with a body and without the right
    bearer token is answered 401 before a byte of the body is read (except on
    the app's own ``/app`` pages, which use their paired-session cookie), and
    the size is counted on the bytes the route actually reads, so a chunked
    upload cannot get around the cap either.

    Every body, ``/app`` included, must arrive within ``BODY_TIMEOUT``. An
    answer sent before its request's body was read (the app's "not paired"
    page) closes the connection, so a body trickling in after it holds
    nothing. The middleware cannot check the app's cookie, so at most
    ``MAX_OPEN_APP_BODIES`` ``/app`` bodies are read at once: a newcomer
    cuts the oldest (503), as the idle-connection cap does, so a flood of
    slow bodies costs a bounded number of connections and never locks a
    real client out for long.
    """

    def __init__(self, app: ASGIApp, *, limit: int, token: bytes) -> None:
        self.app = app
        self.limit = limit
        self.token = token
        self.open_app_bodies: dict[object, asyncio.Event] = {}  # oldest first

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        has_body = False
        authorization = b""
        for key, value in scope.get("headers", ()):
            if key == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    await _plain(send, 400, "bad Content-Length")
                    return
                if declared > self.limit:
                    await _too_large(send, self.limit)
                    return
                has_body = has_body or declared > 0
            elif key == b"transfer-encoding":
                has_body = True
            elif key == b"authorization":
                authorization = value
        path = scope.get("path", "")
        own_auth = path.startswith(_OWN_AUTH_PREFIXES)
        if has_body and not own_auth:
            scheme, _, given = authorization.partition(b" ")
            ok = hmac.compare_digest(given.strip(), self.token)
            if scheme.lower() != b"bearer" or not ok:
                await _plain(send, 401, "missing or wrong bearer token",
                             headers=[(b"www-authenticate", b"Bearer")])
                return
        key = object()
        evicted = self._admit(key) if has_body and own_auth else None
        try:
            await self._serve(scope, receive, send, has_body=has_body, evicted=evicted,
                              read=lambda: self.open_app_bodies.pop(key, None))
        finally:
            self.open_app_bodies.pop(key, None)

    def _admit(self, key: object) -> asyncio.Event:
        """Count one more ``/app`` body being read; cut the oldest beyond the cap."""
        while len(self.open_app_bodies) >= MAX_OPEN_APP_BODIES:
            oldest = next(iter(self.open_app_bodies))
            self.open_app_bodies.pop(oldest).set()
        event = asyncio.Event()
        self.open_app_bodies[key] = event
        return event

    async def _serve(self, scope: Scope, receive: Receive, send: Send, *, has_body: bool,
                     evicted: asyncio.Event | None, read: Callable[[], object]) -> None:
        exchange = _Exchange(receive, send, limit=self.limit, has_body=has_body,
                             evicted=evicted, read=read)
        try:
            await self.app(scope, exchange.counted, exchange.guarded)
        except ClientDisconnect:
            # The client hung up mid-body: nobody to answer, and nothing for the
            # operator either (uvicorn would log a traceback per hang-up, which a
            # flood of slow bodies turns into a flood of tracebacks).
            return
        except Exception:
            if not exchange.answered:
                raise  # a disconnected route may complain; anything else is real


class _Exchange:
    """One request through ``_BodyLimit``: its body counted and timed, its answer guarded.

    ``counted`` is the route's ``receive`` and ``guarded`` its ``send``. Once
    the middleware answered itself (413, 408, 503), the route is told the
    client left and its late answer goes nowhere.
    """

    def __init__(self, receive: Receive, send: Send, *, limit: int, has_body: bool,
                 evicted: asyncio.Event | None, read: Callable[[], object]) -> None:
        self._receive, self._send, self._limit = receive, send, limit
        self._evicted, self._read = evicted, read
        self.size = 0
        self.answered = False
        self.started = False
        self.body_read = not has_body
        self._loop = asyncio.get_running_loop()
        self._deadline = self._loop.time() + BODY_TIMEOUT

    async def _next_message(self, left: float) -> Message | str:
        """The next ASGI message, or why none came: "late" or "evicted"."""
        evicted = self._evicted
        if evicted is None:
            try:
                return await asyncio.wait_for(self._receive(), timeout=left)
            except TimeoutError:
                return "late"
        if evicted.is_set():
            return "evicted"
        receiving = asyncio.ensure_future(self._receive())
        cut = asyncio.ensure_future(evicted.wait())
        done, _ = await asyncio.wait({receiving, cut}, timeout=left,
                                     return_when=asyncio.FIRST_COMPLETED)
        cut.cancel()
        if receiving in done:
            return receiving.result()
        receiving.cancel()
        return "evicted" if cut in done else "late"

    async def _answer(self, status: int, text: str) -> Message:
        """Answer ``status`` ourselves (unless the route started) and cut the route off."""
        if not self.started:
            await _plain(self._send, status, text)
        self.answered = True
        return {"type": "http.disconnect"}

    async def counted(self) -> Message:
        if self.answered:
            return {"type": "http.disconnect"}
        if self.body_read:
            # No body (left) to bound: a streaming answer (the app's live events)
            # waits here for the client to leave, for as long as it stays.
            return await self._receive()
        message = await self._next_message(max(self._deadline - self._loop.time(), 0.001))
        if message == "late":
            # A body trickled in too slowly: the connection is not worth holding.
            return await self._answer(408, f"request body not received within "
                                      f"{BODY_TIMEOUT:.0f} s")
        if message == "evicted":
            return await self._answer(503, "too many request bodies in flight; try again")
        assert isinstance(message, dict)  # the two strings are handled above
        if message.get("type") == "http.request":
            self.size += len(message.get("body", b""))
            if not message.get("more_body", False):
                self.body_read = True
                self._read()  # no longer an open body: its slot is free
            if self.size > self._limit:
                # Answer 413 ourselves and tell the route the client is gone.
                return await self._answer(413, f"request body larger than {self._limit} bytes")
        return message

    async def guarded(self, message: Message) -> None:
        if self.answered:
            return  # the 413 is out; the route's late answer goes nowhere
        if message.get("type") == "http.response.start" and not self.body_read:
            # Answered before the body was read: close, or the rest of the body
            # could trickle in for ever on a kept-alive connection.
            message = {**message, "headers": [*message.get("headers", ()),
                                              (b"connection", b"close")]}
        self.started = True
        await self._send(message)


#: Routes that authenticate with something else than the bearer token (the app's
#: paired-session cookie); the middleware leaves their check to them.
_OWN_AUTH_PREFIXES = ("/app",)

#: Limits of the uvicorn server (see ``server_limits``) and of one request body.
HEADER_TIMEOUT = 10.0
BODY_TIMEOUT = 30.0
#: How long a new connection may stay idle before the cap can close it.
_GRACE = 0.25
MAX_CONNECTIONS = 512
#: How many ``/app`` request bodies are read at once (see ``_BodyLimit``).
MAX_OPEN_APP_BODIES = 64


def server_limits() -> dict[str, Any]:  # Any: uvicorn.Config's keyword values
    """uvicorn settings that keep the connector reachable under a connection flood.

    * a connection must send a complete request head within ``HEADER_TIMEOUT``
      seconds, and an idle keep-alive connection is closed after 5 s;
    * at most ``MAX_CONNECTIONS`` connections that have not sent a request yet
      are kept: beyond that the oldest idle ones are closed (each after a
      quarter-second grace to send its request head), so 20,000 idle
      connections cost a bounded number of file descriptors and never lock a
      real client out (uvicorn's own ``limit_concurrency`` would answer every
      newcomer 503);
    * incomplete request heads are capped at 16 KiB (h11).
    """
    return {
        "http": _GuardedH11,
        "timeout_keep_alive": 5,
        "h11_max_incomplete_event_size": 16 * 1024,
        "backlog": 1024,
    }


class _GuardedH11(H11Protocol):
    """uvicorn's h11 protocol with a header-read deadline and idle-connection eviction.

    Eviction runs a moment later than the connection, never at once: a real
    client's request head is usually already in its socket buffer, and gets
    read before the sweep, so it is never mistaken for an idle flood.
    """

    idle: dict[_GuardedH11, float] = {}
    sweeping = False

    def connection_made(  # type: ignore[override]  # as uvicorn's: Protocol says BaseTransport
            self, transport: asyncio.Transport) -> None:
        super().connection_made(transport)
        _GuardedH11.idle[self] = self.loop.time()
        if len(_GuardedH11.idle) > MAX_CONNECTIONS and not _GuardedH11.sweeping:
            _GuardedH11.sweeping = True
            self.loop.call_later(_GRACE, _GuardedH11.sweep, self.loop)
        self._head_deadline = self.loop.call_later(HEADER_TIMEOUT, self._head_late)

    @staticmethod
    def sweep(loop: asyncio.AbstractEventLoop) -> None:
        """Close the oldest idle connections beyond the cap (each had its grace)."""
        _GuardedH11.sweeping = False
        while len(_GuardedH11.idle) > MAX_CONNECTIONS:
            oldest, since = next(iter(_GuardedH11.idle.items()))
            if loop.time() - since < _GRACE:
                _GuardedH11.sweeping = True
                loop.call_later(_GRACE, _GuardedH11.sweep, loop)
                return
            _GuardedH11.idle.pop(oldest, None)
            oldest.transport.close()

    def _head_late(self) -> None:
        if self.cycle is None and not self.transport.is_closing():
            self.transport.close()

    def handle_events(self) -> None:
        super().handle_events()
        if self.cycle is not None:
            _GuardedH11.idle.pop(self, None)
            self._head_deadline.cancel()

    def connection_lost(self, exc: Exception | None) -> None:
        _GuardedH11.idle.pop(self, None)
        self._head_deadline.cancel()
        super().connection_lost(exc)


#: Query parameters whose values are secrets: the pairing URL's single-use code, a token.
_SECRET_QUERY = re.compile(r"([?&](?:code|token|access_token)=)[^&#\s]*", re.IGNORECASE)


class RedactedAccessLog(logging.Filter):
    """The uvicorn access log without secrets: ``/app/pair?code=[redacted]``.

    A pairing code in the log would let whoever reads the log pair a phone
    with the robot while the code lives. uvicorn logs ``(client, method,
    path with query, HTTP version, status)``; only the path is rewritten.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        if isinstance(args, tuple) and len(args) >= 3 and isinstance(args[2], str):
            record.args = (*args[:2], _SECRET_QUERY.sub(r"\1[redacted]", args[2]), *args[3:])
        return True


async def _plain(send: Send, status: int, text: str,
                 headers: list[tuple[bytes, bytes]] | None = None) -> None:
    body = json.dumps({"error": text, "detail": text}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [(b"content-type", b"application/json"), (b"connection", b"close"),
                        *(headers or [])],
        }
    )
    await send({"type": "http.response.body", "body": body})


async def _too_large(send: Send, limit: int) -> None:
    await _plain(send, 413, f"request body larger than {limit} bytes")


def create_app(agent: Agent, *, token: str, max_body: int = DEFAULT_MAX_BODY,
               mounts: Sequence[Mount] = ()) -> _BodyLimit:
    """The connector ASGI app for ``agent``, guarded by ``token``, bodies up to ``max_body``.

    The routes are ``_routes``' routers; the agent and the token go into the
    application's state, where their dependencies read them. Each of
    ``mounts`` adds its routes (the companion app's ``/app``) to the API.
    """
    if not token:
        raise ValueError("the connector needs a non-empty bearer token")
    expected = token.encode()
    api = FastAPI(
        title=f"robethichor agent {agent.name}",
        version=agent.version,
        description="RobEthiChor connector: profile, status, context, goal and negotiations "
        "of one robot. Profiles and statuses stay on the robot.",
        # Served behind the token like every route but /health (``_routes``); no browser
        # UI, which could not send the token when it fetches the document.
        openapi_url=None,
        docs_url=None,
        redoc_url=None,
    )
    api.state.agent = agent
    api.state.token = expected
    _routes.install_error_handlers(api)
    api.include_router(_routes.guarded)
    api.include_router(_routes.public)
    if agent.experiments:
        api.include_router(_routes.experiments)
    guard = [Depends(_routes.require_token)]
    for mount in mounts:  # e.g. RobEthiApp on the same origin: /app and GET /pairing
        mount(api, agent, guard)
    return _BodyLimit(api, limit=max_body, token=expected)
