"""RobEthiApp: the companion web app of the paper, served by every agent under ``/app``.

A traveller pairs a phone with the robot (a QR code the agent prints, or
``GET /pairing`` for the operator), then tells the robot their ethical
profile, their status and their trip, sees what the robot infers and why,
follows its negotiations and can delete everything. The pages are rendered
on the server from the agent's own state and every save goes through
``Agent.upload``, so the app validates and reasons exactly as the REST API
does; all assets ship in the package (no CDN), since robots are often
offline. The app is a view of one ``robethichor.agent.Agent``: the connector
includes it (``include_app``), and it uses only the agent's and the
ontology's public API.

One robot serves one user at a time: every paired browser sees that user's
data, and "delete everything" ends every session, so the robot can be handed
to the next traveller.
"""

from __future__ import annotations

import os
import weakref
from typing import Any

from ._catalog import LANGUAGES, translate
from ._pairing import CODE_TTL, SESSION_TTL, PairingStore, qr_svg, qr_terminal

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

_STORES: weakref.WeakKeyDictionary[Any, PairingStore] = weakref.WeakKeyDictionary()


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


def pairing_for(agent: Any) -> PairingStore:
    """The pairing codes and sessions of ``agent`` (one store per agent object)."""
    store = _STORES.get(agent)
    if store is None:
        store = _STORES[agent] = PairingStore(code_ttl=_code_ttl())
    return store


def include_app(api: Any, agent: Any, *, guard: list[Any]) -> None:
    """Add ``/app`` and the operator's ``GET /pairing`` (behind ``guard``) to the connector."""
    from ._routes import install

    install(api, agent, guard=guard, store=pairing_for(agent))


def cookie_name(agent_name: str) -> str:
    from ._routes import cookie_name as name

    return name(agent_name)


def run_app_demo(**options: Any) -> int:
    """``robethichor demo --app`` (see ``robethichor.app._demo``)."""
    from ._demo import run_app_demo as run

    return run(**options)


def announce_pairing(agent: Any, base_url: str) -> str:
    """A fresh pairing URL for ``agent`` at ``base_url`` and its QR code, for the terminal."""
    from ._routes import pairing_url

    code, ttl = pairing_for(agent).new_code()
    url = pairing_url(base_url, code)
    minutes = max(1, round(ttl / 60))
    return (f"RobEthiApp: pair a phone with {agent.name} within {minutes} min at\n{url}\n"
            + qr_terminal(url))
