"""Wake a robot's open live-history streams when it records a negotiation.

Apart from the live screen (``_live``) so that the ``Kit`` that holds one
imports no route module: the routes depend on the kit, never the other way round.
"""

from __future__ import annotations

import asyncio
import threading
import time

from robethichor.agent import Agent, NegotiationRecord

__all__ = ["Changes"]


class Changes:
    """Wakes the open streams of one agent when it records a negotiation (from any thread)."""

    def __init__(self, agent: Agent) -> None:
        self.agent = agent
        self._lock = threading.Lock()
        self._waiting: set[tuple[asyncio.AbstractEventLoop, asyncio.Event]] = set()
        self.last_id: str | None = None
        self.open = 0
        agent.negotiation_manager.on_record(self.recorded)

    def recorded(self, record: NegotiationRecord) -> None:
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
