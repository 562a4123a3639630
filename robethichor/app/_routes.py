"""The app's routes under ``/app``, and ``GET /pairing`` for the operator.

Every page needs a paired session (cookie); every state-changing request is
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

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from fastapi import APIRouter, FastAPI, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from jinja2 import Environment, FileSystemLoader, select_autoescape
from markupsafe import Markup
from pydantic import BaseModel, Field

from robethichor._errors import RobEthiChorError
from robethichor.agent import Agent

from . import _documents as docs
from ._catalog import LANGUAGES, choose_language, translate
from ._forms import install_forms
from ._interop import own_vocabulary
from ._kit import FormKit
from ._live import install_live, version_of
from ._pairing import PairingStore, Session, qr_svg
from ._profile import install_profile
from ._screens import context_view, negotiation_view
from ._terms import DomainTerms

__all__ = ["cookie_name", "install"]

_HERE = Path(__file__).resolve().parent
_CSP = ("default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
        "connect-src 'self'; form-action 'self'; frame-ancestors 'none'; base-uri 'none'")

_env = Environment(loader=FileSystemLoader(_HERE / "templates"),
                   autoescape=select_autoescape(("html",)), trim_blocks=True, lstrip_blocks=True)

#: How many negotiations the history shows (the robot keeps more; the API lists them all).
HISTORY = 50
SCREENS = ("home", "profile", "status", "trip", "knows", "negotiations", "privacy")


def cookie_name(agent_name: str) -> str:
    """One cookie name per robot: browsers share cookies across ports of one host."""
    safe = "".join(ch if ch.isalnum() else "_" for ch in agent_name)
    return f"robethiapp_{safe}"


class PairingAnswer(BaseModel):
    """``GET /pairing``: a single-use URL to open on the phone, as text and as a QR code."""

    url: str
    svg: str = Field(description="the URL as an SVG QR code")
    expires_in: float = Field(description="seconds the code stays valid")


class _NotPaired(Exception):
    pass


class _Refused(Exception):
    pass


def install(api: FastAPI, agent: Agent, *, guard: list[Any], store: PairingStore) -> None:
    """Add the app's routes to the connector ``api`` of ``agent``."""

    terms = DomainTerms(agent.domain)
    cookie = cookie_name(agent.name)
    router = APIRouter(prefix="/app", include_in_schema=False)

    # -- sessions, CSRF, rendering --------------------------------------------------------

    def session_of(request: Request) -> tuple[str, Session]:
        sid = request.cookies.get(cookie)
        found = store.session(sid)
        if found is None or sid is None:
            raise _NotPaired()
        return sid, found

    async def checked_form(request: Request) -> tuple[str, Session, Any]:
        """The session and form of a POST, after the CSRF token and the origin are checked."""
        sid, found = session_of(request)
        origin = request.headers.get("origin")
        if origin is not None and origin != "null":
            if urlsplit(origin).netloc != request.headers.get("host", ""):
                raise _Refused()
        form = await request.form()
        given = form.get("csrf")
        if not isinstance(given, str) or not store.csrf_ok(found, given):
            raise _Refused()
        return sid, found, form

    def lang_of(request: Request, found: Session | None) -> str:
        return choose_language(found.lang if found else None,
                               request.headers.get("accept-language"))

    def render(request: Request, template: str, found: Session | None, *, status: int = 200,
               lang: str | None = None, fragment: bool = False, **values: Any) -> HTMLResponse:
        lang = lang or lang_of(request, found)

        def t(key: str, **fmt: Any) -> str:
            return translate(key, lang, **fmt)

        # A notice is a catalog key, or (key, message) for a warning of the agent's
        # (its terms said by their labels, as everywhere on screen).
        # (A fragment, part of a page or of a live update, leaves them to the next page.)
        notices = [] if fragment else [
            t(n) if isinstance(n, str) else
            t(n[0], message=docs.plain(n[1], terms, agent.name, lang))
            for n in (found.notices if found else ())]
        if found and not fragment:
            found.notices.clear()
        html = _env.get_template(template).render(
            t=t, lang=lang, languages=LANGUAGES, robot=agent.name, csrf=found.csrf if found
            else "", paired=found is not None, screens=SCREENS, notices=notices,
            show_terms=request.query_params.get("terms") == "1", path=request.url.path,
            label=lambda iri: terms.label(iri, lang),
            definition=lambda iri: docs.plain(terms.definition(iri, lang), terms, agent.name, lang),
            **values)
        return HTMLResponse(html, status_code=status)

    def done(found: Session, screen: str, notice: str,
             warnings: Iterable[str] = ()) -> RedirectResponse:
        found.notices.append(notice)
        found.notices.extend(("app.warning", w) for w in warnings)
        return RedirectResponse(f"/app/{screen}" if screen != "home" else "/app/",
                                status_code=303)

    def upload(kind: Any, body: bytes, media: Any) -> list[str]:
        """Save through the agent; the warnings of its answer, for the next page to show."""
        return list(agent.upload(kind, body, media).get("warnings", ()))

    # -- pairing ----------------------------------------------------------------------------

    @router.get("/pair")
    def pair_page(request: Request, code: str = "") -> HTMLResponse:
        valid = bool(code) and store.code_is_valid(code)
        return render(request, "pair.html", None, status=200 if valid else 400,
                      code=code if valid else "", refused=not valid)

    @router.post("/pair")
    async def pair(request: Request) -> Response:
        form = await request.form()
        code = form.get("code")
        opened = store.redeem(code) if isinstance(code, str) and code else None
        if opened is None:
            return render(request, "pair.html", None, status=400, code="", refused=True)
        sid, found = opened
        found.lang = choose_language(None, request.headers.get("accept-language"))
        response = RedirectResponse("/app/", status_code=303)
        response.set_cookie(cookie, sid, httponly=True, samesite="strict", path="/app",
                            secure=request.url.scheme == "https", max_age=int(store.session_ttl))
        return response

    @router.post("/unpair")
    async def unpair(request: Request) -> Response:
        sid, found, _ = await checked_form(request)
        store.end(sid)
        response = render(request, "unpaired.html", None, message="pair.unpaired",
                          lang=lang_of(request, found))
        response.delete_cookie(cookie, path="/app")
        return response

    @router.post("/lang")
    async def set_lang(request: Request) -> Response:
        _, found, form = await checked_form(request)
        chosen = form.get("lang")
        if chosen in LANGUAGES:
            found.lang = str(chosen)
        back = form.get("back")
        target = back if isinstance(back, str) and back.startswith("/app/") else "/app/"
        return RedirectResponse(target, status_code=303)

    # -- home -------------------------------------------------------------------------------

    # GET pages are plain ``def``: FastAPI runs them in its threadpool, where reading the
    # agent's state may wait for a lock; the POSTs are async only to read their form.

    @router.get("/")
    def home(request: Request) -> HTMLResponse:
        _, found = session_of(request)
        active = agent.active_json()
        lang = lang_of(request, found)
        missing = ", ".join(translate(f"missing.{m}", lang) for m in active["missing"])
        return render(request, "home.html", found, screen="home", missing=missing)

    kit = FormKit(agent=agent, terms=terms, render=render, session_of=session_of,
                  checked_form=checked_form, lang_of=lang_of, done=done, upload=upload)
    install_profile(router, kit)
    install_forms(router, kit)

    # -- what the robot knows ---------------------------------------------------------------

    @router.get("/knows")
    def knows(request: Request) -> HTMLResponse:
        _, found = session_of(request)
        lang = lang_of(request, found)
        view = context_view(agent, terms, lang, lambda k, **f: translate(k, lang, **f))
        return render(request, "knows.html", found, screen="knows", view=view)

    # -- negotiations -----------------------------------------------------------------------

    def history(lang: str) -> list[dict[str, Any]]:
        """The latest negotiations, newest first (a live page stays small)."""
        latest = agent.negotiation_manager.records()[-HISTORY:]
        records = [agent.negotiation(r.id) for r in latest]
        views = [negotiation_view(r, terms, lang, lambda k, **f: translate(k, lang, **f))
                 for r in records if r is not None]
        return sorted(views, key=lambda v: -v["recorded_at"])

    def rounds() -> list[dict[str, Any]]:
        """The robot's latest rounds at resources, newest first: order, place, holding."""
        return agent.negotiations()["rounds"][-HISTORY:][::-1]

    def live_fragment(request: Request, found: Session) -> str:
        """The history as the live region shows it (the same bytes for page, poll and event)."""
        return bytes(render(request, "_history.html", found, fragment=True,
                            records=history(lang_of(request, found)), rounds=rounds(),
                            me=agent.name).body).decode()

    def negotiations_page(request: Request, found: Session, **values: Any) -> HTMLResponse:
        live = live_fragment(request, found)
        health = agent.health()
        peers = [p for p in health["peers"] if p != agent.name]
        speaks = own_vocabulary(health["ontologies"], terms, lang_of(request, found))
        return render(request, "negotiations.html", found, screen="negotiations", peers=peers,
                      speaks=speaks,
                      live=Markup(live), live_version=version_of(live), **values)

    @router.get("/negotiations")
    def negotiations(request: Request) -> HTMLResponse:
        _, found = session_of(request)
        return negotiations_page(request, found, failure="")

    @router.get("/negotiations/live")
    def negotiations_live(request: Request) -> HTMLResponse:
        _, found = session_of(request)
        return HTMLResponse(live_fragment(request, found))

    install_live(router, agent, session_of, live_fragment)

    @router.post("/negotiations")
    async def negotiate(request: Request) -> Response:
        _, found, form = await checked_form(request)
        lang = lang_of(request, found)
        peer = str(form.get("peer") or "")
        resource = form.get("resource")
        chosen = str(resource) if resource in ("elevator", "corridor") else None
        try:
            await run_in_threadpool(lambda: agent.negotiate(peer, resource=chosen))
        except RobEthiChorError as error:
            missing = agent.active_json()["missing"]
            # Not ready: say what is missing in the user's words, not the API's.
            message = (translate("home.missing", lang, robot=agent.name, what=", ".join(
                translate(f"missing.{m}", lang) for m in missing)) if missing
                else docs.plain(error.message, terms, agent.name, lang))
            return negotiations_page(request, found, status=422,
                                     failure=translate("neg.failed", lang, message=message))
        return RedirectResponse("/app/negotiations", status_code=303)

    # -- privacy ----------------------------------------------------------------------------

    def stored() -> dict[str, int]:
        profile = agent.ethics_manager.profile
        status = agent.context_manager.status
        observations = agent.context_manager.observations
        return {
            "profile": len({c for c, _ in docs.profile_grades(profile)}) if profile else 0,
            "has_profile": profile is not None,
            "status": len(status.assertions) if status else 0,
            "has_status": status is not None,
            "observations": len(observations.graph) if observations else 0,
            "has_observations": observations is not None,
            "history": len(agent.negotiation_manager.records()),
            "sessions": store.sessions,
        }

    @router.get("/privacy")
    def privacy(request: Request) -> HTMLResponse:
        _, found = session_of(request)
        return render(request, "privacy.html", found, screen="privacy", stored=stored(),
                      unconfirmed=False)

    @router.post("/privacy/delete")
    async def delete_everything(request: Request) -> Response:
        _, found, form = await checked_form(request)
        if form.get("confirm") != "yes":
            return render(request, "privacy.html", found, screen="privacy", stored=stored(),
                          unconfirmed=True, status=400)
        lang = lang_of(request, found)
        await run_in_threadpool(purge, agent, store)
        response = render(request, "unpaired.html", None, message="privacy.deleted", lang=lang)
        response.delete_cookie(cookie, path="/app")
        return response

    # -- the operator's pairing endpoint ----------------------------------------------------

    def pairing(request: Request) -> JSONResponse:
        code, ttl = store.new_code()
        url = pairing_url(str(request.base_url), code)
        return JSONResponse({"url": url, "svg": qr_svg(url), "expires_in": ttl},
                            headers={"Cache-Control": "no-store"})

    api.add_api_route("/pairing", pairing, methods=["GET"], dependencies=guard,
                      response_model=PairingAnswer,
                      summary="A single-use pairing URL for the companion app, and its QR code")
    api.include_router(router)
    api.mount("/app/static", StaticFiles(directory=_HERE / "static"), name="app-static")

    @api.exception_handler(_NotPaired)
    async def not_paired(request: Request, _: _NotPaired) -> HTMLResponse:
        response = render(request, "unpaired.html", None, status=401, message="pair.needed")
        return response

    @api.exception_handler(_Refused)
    async def refused(request: Request, _: _Refused) -> HTMLResponse:
        return render(request, "unpaired.html", None, status=403, message="app.forbidden")

    @api.middleware("http")
    async def headers(request: Request, call_next: Callable[..., Any]) -> Response:
        response = await call_next(request)
        if request.url.path.startswith("/app"):
            response.headers["Content-Security-Policy"] = _CSP
            response.headers["X-Content-Type-Options"] = "nosniff"
            response.headers["Referrer-Policy"] = "no-referrer"
            response.headers.setdefault("Cache-Control", "no-store")
        return response


def pairing_url(base: str, code: str) -> str:
    return f"{base.rstrip('/')}/app/pair?code={code}"


def purge(agent: Agent, store: PairingStore) -> None:
    """"Delete everything": profile, status, observations, history and every session."""
    agent.ethics_manager.forget()
    agent.context_manager.forget_user()
    agent.negotiation_manager.forget_records()
    store.end_all()
