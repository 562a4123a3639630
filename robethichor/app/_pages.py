"""The screens that show rather than ask: home, what the robot knows, negotiations, privacy.

Each route gets the paired browser (``PairedDep``), or its checked POST
(``PostedDep``), from ``_kit``; the screens that fill in documents are
``_profile``, ``_asking`` and ``_forms``. GET pages are plain ``def``:
FastAPI runs them in its threadpool, where reading the agent's state may
wait for a lock; the POSTs are async only to read their form.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from markupsafe import Markup

from robethichor._errors import RobEthiChorError
from robethichor.agent import Agent

from . import _documents as docs
from ._catalog import translate
from ._interop import own_vocabulary
from ._kit import Kit, Paired, PairedDep, PostedDep
from ._live import live_fragment, version_of
from ._pairing import PairingStore
from ._screens import context_view

__all__ = ["purge", "router"]

router = APIRouter()


@router.get("/")
def home(user: PairedDep) -> HTMLResponse:
    """What the robot still needs before it can negotiate."""
    active = user.kit.agent.active_json()
    lang = user.lang
    missing = ", ".join(translate(f"missing.{m}", lang) for m in active["missing"])
    return user.render("home.html", screen="home", missing=missing)


@router.get("/knows")
def knows(user: PairedDep) -> HTMLResponse:
    """What the robot knows of its user and its place, and why."""
    lang = user.lang
    view = context_view(user.kit.agent, user.kit.terms, lang,
                        lambda k, **f: translate(k, lang, **f))
    return user.render("knows.html", screen="knows", view=view)


# -- negotiations -------------------------------------------------------------------------


def _negotiations_page(user: Paired, **values: Any) -> HTMLResponse:  # Any: template values
    """"My negotiations": the live history, the peers to negotiate with, what we speak."""
    agent = user.kit.agent
    live = live_fragment(user.kit, user.request, user.session)
    health = agent.health()
    peers = [p for p in health["peers"] if p != agent.name]
    speaks = own_vocabulary(health["ontologies"], user.kit.terms, user.lang)
    return user.render("negotiations.html", screen="negotiations", peers=peers, speaks=speaks,
                       live=Markup(live), live_version=version_of(live), **values)


@router.get("/negotiations")
def negotiations(user: PairedDep) -> HTMLResponse:
    """The history, live (``_live``), and a form to negotiate now."""
    return _negotiations_page(user, failure="")


@router.post("/negotiations")
async def negotiate(user: PostedDep) -> Response:
    """Negotiate with the chosen peer now; what is missing when the robot is not ready."""
    agent, lang = user.kit.agent, user.lang
    peer = str(user.form.get("peer") or "")
    resource = user.form.get("resource")
    chosen = str(resource) if resource in ("elevator", "corridor") else None
    try:
        await run_in_threadpool(lambda: agent.negotiate(peer, resource=chosen))
    except RobEthiChorError as error:
        missing = agent.active_json()["missing"]
        # Not ready: say what is missing in the user's words, not the API's.
        message = (translate("home.missing", lang, robot=agent.name, what=", ".join(
            translate(f"missing.{m}", lang) for m in missing)) if missing
            else docs.plain(error.message, user.kit.terms, agent.name, lang))
        return _negotiations_page(user, status=422,
                                  failure=translate("neg.failed", lang, message=message))
    return RedirectResponse("/app/negotiations", status_code=303)


# -- privacy ------------------------------------------------------------------------------


def _stored(kit: Kit) -> dict[str, int]:
    """How much the robot keeps of its user, by kind (the privacy screen's counts)."""
    agent = kit.agent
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
        "sessions": kit.store.sessions,
    }


@router.get("/privacy")
def privacy(user: PairedDep) -> HTMLResponse:
    """What the robot keeps, and "delete everything"."""
    return user.render("privacy.html", screen="privacy", stored=_stored(user.kit),
                       unconfirmed=False)


@router.post("/privacy/delete")
async def delete_everything(user: PostedDep) -> Response:
    """Forget the user (after the confirmation box) and end every session."""
    kit = user.kit
    if user.form.get("confirm") != "yes":
        return user.render("privacy.html", screen="privacy", stored=_stored(kit),
                           unconfirmed=True, status=400)
    lang = user.lang
    await run_in_threadpool(purge, kit.agent, kit.store)
    response = kit.render(user.request, "unpaired.html", None, message="privacy.deleted",
                          lang=lang)
    response.delete_cookie(kit.cookie, path="/app")
    return response


def purge(agent: Agent, store: PairingStore) -> None:
    """"Delete everything": profile, status, observations, history and every session."""
    agent.ethics_manager.forget()
    agent.context_manager.forget_user()
    agent.negotiation_manager.forget_records()
    store.end_all()
