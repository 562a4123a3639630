"""``robethichor demo --app``: two robots with their apps, for a person to play Alice and Bob.

Two agents start on loopback as in ``robethichor demo``, with the personas'
data loaded: Alice's robot has persona A's profile and airport status, Bob's
persona B's, and both are at the airport, so "Negotiate now" works at once;
the people at the browsers may change any of it. The demo prints one pairing
URL per robot (and its QR code on stderr), how to get a fresh one (a link
works once), and serves until Ctrl-C, or for ``hold`` seconds when given.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

from robethichor.agent import load_persona, spawn_pair

from ._pairing import qr_terminal

__all__ = ["run_app_demo"]

USERS = {"robot-a": "Alice", "robot-b": "Bob"}
PERSONAS = {"robot-a": "A", "robot-b": "B"}
_PAIR = ("robot-a", "robot-b")  # the order of USERS: the two agents spawn_pair starts


def _print(line: str) -> None:
    print(line, flush=True)  # a pipe (a script, a test) sees each URL at once


def run_app_demo(*, hold: float | None = None, ready_timeout: float = 120.0,
                 out: Callable[[str], None] = _print) -> int:
    """Start both agents, print their pairing URLs, serve until Ctrl-C (or ``hold`` s); 0."""
    print("starting two agents with their apps on 127.0.0.1 ...", file=sys.stderr)
    agents = spawn_pair(_PAIR, args=["--log-level", "warning", "--timeout", "10"],
                        ready_timeout=ready_timeout)
    stop = threading.Event()
    previous: dict[signal.Signals, Any] = {}  # Any: signal.signal's handler union
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            if threading.current_thread() is threading.main_thread():
                previous[sig] = signal.signal(sig, lambda *_: stop.set())
        for agent in agents:
            load_persona(agent, PERSONAS[agent.name], "airport")
            pairing = agent.expect(agent.http().get("/pairing"))
            user = USERS[agent.name]
            out(f"{user} ({agent.name}): {pairing['url']}")
            print(qr_terminal(pairing["url"]), file=sys.stderr)
        out("both robots are at the airport with Alice's and Bob's profiles and statuses")
        out("each link works once, within "
            f"{round(pairing['expires_in'] / 60)} minutes; Ctrl-C stops both robots")
        for agent in agents:
            out(f"a fresh link for {USERS[agent.name]}: curl -s -H \"Authorization: Bearer "
                f"$(cat {agent.token_file})\" {agent.url}/pairing")
        stop.wait(hold)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for agent in agents:
            agent.stop()
    return 0
