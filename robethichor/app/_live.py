"""The live negotiation history: server-sent events (sse-starlette), polling as the fallback.

An open "My negotiations" page listens on ``/app/negotiations/events``. The
robot's Negotiation Manager tells every open stream the moment it records a
negotiation (its ``on_record`` listeners run in whichever thread finished
it), so a finished negotiation reaches the page without waiting for a poll;
a tick every ``TICK`` seconds also catches what no record announces (a
round's place in the queue). Each event carries the whole history fragment,
the same bytes the page and ``/app/negotiations/live`` render, with a digest
as its id: a stream sends only when the digest differs from the one the
page has (``?since=`` on the first connection, ``Last-Event-ID`` on a
reconnection), so a reconnect never misses nor repeats one. The page polls
``/live`` instead when the browser has no ``EventSource``, when the stream
fails for good, or when the robot already serves ``MAX_STREAMS`` streams
(503): the page always stays live, only later.
"""

from __future__ import annotations

import asyncio
import hashlib
import threading
import time
from collections.abc import AsyncIterator, Callable
from typing import Any

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response
from sse_starlette import EventSourceResponse

from robethichor.agent import Agent

__all__ = ["Changes", "install_live", "version_of"]

#: Seconds between re-renders when nothing was announced (rounds at a resource).
TICK = 2.0
#: Open streams one robot serves at once (one user, a few devices); more poll instead.
MAX_STREAMS = 8
#: What the browser waits before reconnecting a dropped stream, in milliseconds.
RETRY_MS = 1000


def version_of(fragment: str) -> str:
    """The id of a history fragment: a short digest of its bytes."""
    return hashlib.sha256(fragment.encode()).hexdigest()[:16]


class Changes:
    """Wakes the open streams of one agent when it records a negotiation (from any thread)."""

    def __init__(self, agent: Agent) -> None:
        self.agent = agent
        self._lock = threading.Lock()
        self._waiting: set[tuple[asyncio.AbstractEventLoop, asyncio.Event]] = set()
        self.last_id: str | None = None
        self.open = 0
        agent.negotiation_manager.on_record(self.recorded)

    def recorded(self, record: Any) -> None:
        """A Negotiation Manager listener: wake every stream (no action on the record)."""
        with self._lock:
            self.last_id = record.id
            waiting = list(self._waiting)
        for loop, event in waiting:
            loop.call_soon_threadsafe(event.set)

    def subscribe(self) -> tuple[asyncio.AbstractEventLoop, asyncio.Event]:
        waiter = (asyncio.get_running_loop(), asyncio.Event())
        with self._lock:
            self._waiting.add(waiter)
        return waiter

    def unsubscribe(self, waiter: tuple[asyncio.AbstractEventLoop, asyncio.Event]) -> None:
        with self._lock:
            self._waiting.discard(waiter)

    def stored(self, timeout: float = 1.0) -> None:
        """Wait until the last announced record is stored (listeners run just before that)."""
        wanted = self.last_id
        deadline = time.monotonic() + timeout
        while (wanted is not None and self.agent.negotiation_manager.record(wanted) is None
               and time.monotonic() < deadline):
            time.sleep(0.005)


def install_live(router: APIRouter, agent: Agent, session_of: Callable[[Request], Any],
                 fragment: Callable[[Request, Any], str]) -> None:
    """Add ``GET /app/negotiations/events`` to the app's ``router``."""
    changes = Changes(agent)

    @router.get("/negotiations/events")
    async def negotiation_events(request: Request, since: str = "") -> Response:
        session_of(request)  # not paired: the 401 page, and the browser polls instead
        if changes.open >= MAX_STREAMS:
            return Response(status_code=503, headers={"Retry-After": "5"})

        async def stream() -> AsyncIterator[dict[str, Any]]:
            last = request.headers.get("last-event-id") or since
            changes.open += 1
            first = True
            try:
                while True:
                    try:
                        _, found = session_of(request)
                    except Exception:  # noqa: BLE001 - the session ended: so does the stream
                        return
                    waiter = changes.subscribe()
                    try:
                        await run_in_threadpool(changes.stored)
                        html = await run_in_threadpool(fragment, request, found)
                        version = version_of(html)
                        if version != last or first:
                            event: dict[str, Any] = {"event": "history", "id": version,
                                                     "data": html if version != last else ""}
                            if first:
                                event["retry"] = RETRY_MS
                            yield event
                            last, first = version, False
                        try:
                            await asyncio.wait_for(waiter[1].wait(), timeout=TICK)
                        except TimeoutError:
                            pass
                    finally:
                        changes.unsubscribe(waiter)
            finally:
                changes.open -= 1

        return EventSourceResponse(stream(), ping=15)
