"""The app installed on a connector: its routes under ``/app``, and ``GET /pairing``.

The routes themselves are module-level functions of the ``APIRouter``
modules (``_session_routes``, ``_pages``, ``_profile``, ``_asking``,
``_forms``, ``_live``), the same for every robot; ``install`` keeps the
robot's ``Kit`` in the connector's ``app.state``, where their dependencies
(``_kit``) find it, and adds the routers, the static files, the 401/403
pages and the headers. Every page needs a paired session (cookie); every state-changing request is
a POST that carries the session's CSRF token and, when the browser sends an
``Origin``, comes from this origin. Saving goes through ``Agent.upload``
(see ``_documents``), so the app and the REST API validate and reason alike.
Pages are rendered on the server; the one script keeps the negotiation
history live (server-sent events, ``_live``; polling when those fail) and
drives the cards. Responses carry a strict Content-Security-Policy (own scripts and
styles only), ``no-store`` and no referrer, so the pairing code in the URL
never leaves the page.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

from fastapi import APIRouter, FastAPI, Request, Response
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, Field

from robethichor.agent import Agent

from . import _asking, _forms, _live, _pages, _profile, _session_routes
from ._changes import Changes
from ._dilemmas import Dilemmas
from ._kit import STATE_KEY, Kit, KitDep, NotPaired, Refused, kit_of
from ._pages import purge
from ._pairing import PairingStore, qr_svg
from ._preview import Encounters
from ._terms import DomainTerms

__all__ = ["PairingAnswer", "cookie_name", "install", "pairing_url", "purge"]

_HERE = Path(__file__).resolve().parent
_CSP = ("default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
        "connect-src 'self'; form-action 'self'; frame-ancestors 'none'; base-uri 'none'")


def cookie_name(agent_name: str) -> str:
    """One cookie name per robot: browsers share cookies across ports of one host."""
    safe = "".join(ch if ch.isalnum() else "_" for ch in agent_name)
    return f"robethiapp_{safe}"


def pairing_url(base: str, code: str) -> str:
    """The URL a phone opens to pair with the robot at ``base``."""
    return f"{base.rstrip('/')}/app/pair?code={code}"


class PairingAnswer(BaseModel):
    """``GET /pairing``: a single-use URL to open on the phone, as text and as a QR code."""

    url: str
    svg: str = Field(description="the URL as an SVG QR code")
    expires_in: float = Field(description="seconds the code stays valid")


def pairing(request: Request, response: Response, kit: KitDep) -> PairingAnswer:
    """A fresh pairing code for the operator to show (the route is behind the bearer token)."""
    code, ttl = kit.store.new_code()
    url = pairing_url(str(request.base_url), code)
    response.headers["Cache-Control"] = "no-store"
    return PairingAnswer(url=url, svg=qr_svg(url), expires_in=ttl)


def _app_router() -> APIRouter:
    """Every route under ``/app``, in the order the screens read (no path parameters)."""
    app = APIRouter(prefix="/app", include_in_schema=False)
    for module in (_session_routes, _pages, _profile, _asking, _forms, _live):
        app.include_router(module.router)
    return app


def install(api: FastAPI, agent: Agent, *, guard: list[Any], store: PairingStore) -> None:
    """Add the app's routes to the connector ``api`` of ``agent``.

    ``guard`` is the connector's dependencies of an operator's route (its
    bearer token; ``Any``: FastAPI's ``Depends`` markers).
    """
    terms = DomainTerms(agent.domain)
    setattr(api.state, STATE_KEY, Kit(
        agent=agent, terms=terms, store=store, cookie=cookie_name(agent.name),
        encounters=Encounters(agent), dilemmas=Dilemmas(terms), changes=Changes(agent)))
    api.add_api_route("/pairing", pairing, methods=["GET"], dependencies=guard,
                      response_model=PairingAnswer,
                      summary="A single-use pairing URL for the companion app, and its QR code")
    api.include_router(_app_router())
    api.mount("/app/static", StaticFiles(directory=_HERE / "static"), name="app-static")
    api.add_exception_handler(NotPaired, _not_paired)
    api.add_exception_handler(Refused, _refused)
    api.middleware("http")(_headers)


async def _not_paired(request: Request, _: Exception) -> HTMLResponse:
    return kit_of(request).render(request, "unpaired.html", None, status=401,
                                  message="pair.needed")


async def _refused(request: Request, _: Exception) -> HTMLResponse:
    return kit_of(request).render(request, "unpaired.html", None, status=403,
                                  message="app.forbidden")


async def _headers(request: Request,
                   call_next: Callable[[Request], Awaitable[Response]]) -> Response:
    """Every ``/app`` answer: a strict CSP, no sniffing, no referrer, ``no-store``."""
    response = await call_next(request)
    if request.url.path.startswith("/app"):
        response.headers["Content-Security-Policy"] = _CSP
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["Referrer-Policy"] = "no-referrer"
        response.headers.setdefault("Cache-Control", "no-store")
    return response
