"""What the app's form screens share: the ``FormKit`` and how a refusal is placed.

The routes of the profile screens (``_profile``) and of the status and trip
screens (``_forms``) are added by their own modules; both get the app's
sessions, CSRF check, rendering and upload through one ``FormKit``, and both
show a refused document the same way (``refusal``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fastapi import Request
from fastapi.responses import HTMLResponse, Response

from robethichor._errors import RobEthiChorError
from robethichor.agent import Agent, DocumentKind, MediaType

from . import _documents as docs
from ._pairing import Session
from ._terms import DomainTerms

__all__ = ["FormKit", "refusal"]


@dataclass(frozen=True)
class FormKit:
    """What the form routes share with the rest of the app."""

    agent: Agent
    terms: DomainTerms
    render: Callable[..., HTMLResponse]
    session_of: Callable[[Request], tuple[str, Session]]
    checked_form: Callable[[Request], Any]
    lang_of: Callable[[Request, Session | None], str]
    done: Callable[[Session, str, str], Response]
    upload: Callable[[DocumentKind, bytes, MediaType], None]


def refusal(kit: FormKit, error: RobEthiChorError, kind: str, lang: str = "en"
            ) -> tuple[dict[str, list[str]], list[str]]:
    """Violations by form control, and the rest (parse errors, unplaced violations).

    A violation whose focus is a context profile but whose message names
    one of its grades belongs to that grade's control. Messages are shown
    with labels in place of IRIs.
    """
    name, terms = kit.agent.name, kit.terms
    placed: dict[str, list[str]] = {}
    general: list[str] = []
    for violation in docs.violations_of(error):
        control = docs.control_of(violation.focus, name, kind)
        if control is None or control.startswith("cp-"):
            named = [docs.control_of(token, name, kind)
                     for token in docs.TOKEN.findall(violation.message)]
            control = next((c for c in named if c and c.startswith("g-")), None)
        text = docs.plain(violation.message, terms, name, lang)
        if control:
            placed.setdefault(control, []).append(text)
        else:
            general.append(text)
    if not placed and not general:
        general.append(docs.plain(error.message, terms, name, lang))
    return placed, general
