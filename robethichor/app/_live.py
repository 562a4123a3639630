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
from collections.abc import AsyncIterator
from typing import Any

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, Response
from sse_starlette import EventSourceResponse

from ._catalog import translate
from ._kit import Kit, KitDep, NotPaired, PairedDep
from ._pairing import Session
from ._screens import negotiation_view

__all__ = ["HISTORY", "live_fragment", "router", "version_of"]

#: How many negotiations the history shows (the robot keeps more; the API lists them all).
HISTORY = 50

#: Seconds between re-renders when nothing was announced (rounds at a resource).
TICK = 2.0
#: Open streams one robot serves at once (one user, a few devices); more poll instead.
MAX_STREAMS = 8
#: What the browser waits before reconnecting a dropped stream, in milliseconds.
RETRY_MS = 1000


def version_of(fragment: str) -> str:
    """The id of a history fragment: a short digest of its bytes."""
    return hashlib.sha256(fragment.encode()).hexdigest()[:16]


def history(kit: Kit, lang: str) -> list[dict[str, Any]]:  # Any: a view is template values
    """The latest negotiations, newest first (a live page stays small)."""
    agent = kit.agent
    latest = agent.negotiation_manager.records()[-HISTORY:]
    records = [agent.negotiation(r.id) for r in latest]
    views = [negotiation_view(r, kit.terms, lang, lambda k, **f: translate(k, lang, **f))
             for r in records if r is not None]
    return sorted(views, key=lambda v: -v["recorded_at"])


def rounds(kit: Kit) -> list[dict[str, Any]]:  # Any: the agent's JSON of a round
    """The robot's latest rounds at resources, newest first: order, place, holding."""
    latest: list[dict[str, Any]] = kit.agent.negotiations()["rounds"][-HISTORY:]
    return latest[::-1]


def live_fragment(kit: Kit, request: Request, found: Session) -> str:
    """The history as the live region shows it (the same bytes for page, poll and event)."""
    return bytes(kit.render(request, "_history.html", found, fragment=True,
                            records=history(kit, kit.lang_of(request, found)),
                            rounds=rounds(kit), me=kit.agent.name).body).decode()


router = APIRouter()


@router.get("/negotiations/live")
def negotiations_live(user: PairedDep) -> HTMLResponse:
    """The history fragment, for a page that polls (no ``EventSource``, or 503)."""
    return HTMLResponse(live_fragment(user.kit, user.request, user.session))


@router.get("/negotiations/events")
async def negotiation_events(request: Request, kit: KitDep, since: str = "") -> Response:
    """The history as server-sent events: one whenever it changes."""
    kit.session_of(request)  # not paired: the 401 page, and the browser polls instead
    if kit.changes.open >= MAX_STREAMS:
        return Response(status_code=503, headers={"Retry-After": "5"})
    return EventSourceResponse(_stream(kit, request, since), ping=15)


async def _stream(kit: Kit, request: Request, since: str) -> AsyncIterator[dict[str, Any]]:
    """The events of one stream, while its session lasts (``Any``: sse-starlette's fields)."""
    changes = kit.changes
    last = request.headers.get("last-event-id") or since
    changes.open += 1
    first = True
    try:
        while True:
            try:
                _, found = kit.session_of(request)
            except NotPaired:  # the session ended: so does the stream
                return
            waiter = changes.subscribe()
            try:
                await run_in_threadpool(changes.stored)
                html = await run_in_threadpool(live_fragment, kit, request, found)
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
