"""RobEthiApp: the companion web app of the paper, served by every agent under ``/app``.

A traveller pairs a phone with the robot (a QR code the agent prints, or
``GET /pairing`` for the operator), then tells the robot their ethical
profile, their status and their trip, sees what the robot infers and why,
follows its negotiations and can delete everything. The pages are rendered
on the server from the agent's own state and every save goes through
``Agent.upload``, so the app validates and reasons exactly as the REST API
does; all assets ship in the package (no CDN), since robots are often
offline. The app is a view of one ``robethichor.agent.Agent`` and sits
above the agent layer: the CLI passes ``include_app`` to the connector as a
mount and ``announce_pairing`` to the process, and the app uses only the
agent's and the ontology's public API (the agent never imports the app).

One robot serves one user at a time: every paired browser sees that user's
data, and "delete everything" ends every session, so the robot can be handed
to the next traveller.
"""

from __future__ import annotations

import os
import weakref
from typing import Any

from fastapi import FastAPI

from robethichor.agent import Agent

from ._catalog import LANGUAGES, translate
from ._demo import run_app_demo
from ._pairing import CODE_TTL, SESSION_TTL, PairingStore, qr_svg, qr_terminal
from ._routes import cookie_name, install, pairing_url

__all__ = [
    "CODE_TTL",
    "LANGUAGES",
    "SESSION_TTL",
    "PairingStore",
    "announce_pairing",
    "cookie_name",
    "include_app",
    "pairing_for",
    "qr_svg",
    "qr_terminal",
    "run_app_demo",
    "translate",
]

_STORES: weakref.WeakKeyDictionary[Agent, PairingStore] = weakref.WeakKeyDictionary()


def _code_ttl() -> float:
    """``ROBETHICHOR_PAIRING_TTL`` (seconds, 1 to 3600) or the default five minutes.

    An operator who shows the code on a screen next to the robot may want it
    shorter; tests use it to see a code expire.
    """
    raw = os.environ.get("ROBETHICHOR_PAIRING_TTL", "")
    try:
        value = float(raw)
    except ValueError:
        return CODE_TTL
    return value if 1 <= value <= 3600 else CODE_TTL


def pairing_for(agent: Agent) -> PairingStore:
    """The pairing codes and sessions of ``agent`` (one store per agent object)."""
    store = _STORES.get(agent)
    if store is None:
        store = _STORES[agent] = PairingStore(code_ttl=_code_ttl())
    return store


def include_app(api: FastAPI, agent: Agent,
                guard: list[Any]) -> None:  # Any: FastAPI's Depends markers
    """Add ``/app`` and the operator's ``GET /pairing`` (behind ``guard``) to the connector.

    A ``robethichor.agent.Mount``: ``create_app(agent, ..., mounts=[include_app])``.
    """
    install(api, agent, guard=guard, store=pairing_for(agent))


def announce_pairing(agent: Agent, base_url: str) -> str:
    """A fresh pairing URL for ``agent`` at ``base_url`` and its QR code, for the terminal.

    A ``robethichor.agent.Announce``: ``run_agent`` writes it to stderr once it listens.
    """
    code, ttl = pairing_for(agent).new_code()
    url = pairing_url(base_url, code)
    minutes = max(1, round(ttl / 60))
    return (f"RobEthiApp: pair a phone with {agent.name} within {minutes} min at\n{url}\n"
            + qr_terminal(url))
