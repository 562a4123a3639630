"""What every route of the app shares: the ``Kit`` of one robot and its dependencies.

The app's routes live in ``APIRouter`` modules (``_session_routes``,
``_pages``, ``_profile``, ``_asking``, ``_forms``, ``_live``), written once
for every robot: what differs between robots (the agent, its domain's terms,
its pairing store, the per-robot helpers) is one ``Kit``, which ``install``
keeps in the connector's ``app.state`` and each route receives through
FastAPI's ``Depends``:

- ``KitDep``: the robot's ``Kit`` (pages anyone may open: pairing);
- ``PairedDep``: a paired browser (``Paired``), else the 401 page;
- ``PostedDep``: a paired browser's POST (``Posted``) whose CSRF token and
  origin were checked, else the 403 page.

A refused document is shown the same way on every form (``refusal``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any
from urllib.parse import urlsplit

from fastapi import Depends, Request
from fastapi.responses import HTMLResponse, RedirectResponse
from jinja2 import Environment, FileSystemLoader, select_autoescape
from starlette.datastructures import FormData

from robethichor._errors import RobEthiChorError
from robethichor.agent import Agent, DocumentKind, MediaType

from . import _documents as docs
from ._catalog import LANGUAGES, choose_language, translate
from ._changes import Changes
from ._dilemmas import Dilemmas
from ._pairing import PairingStore, Session
from ._terms import DomainTerms

if TYPE_CHECKING:  # built by ``install``; only their types are needed here
    from ._preview import Encounters

__all__ = [
    "SCREENS",
    "Kit",
    "KitDep",
    "NotPaired",
    "Paired",
    "PairedDep",
    "Posted",
    "PostedDep",
    "Refused",
    "kit_of",
    "refusal",
]

_HERE = Path(__file__).resolve().parent
_env = Environment(loader=FileSystemLoader(_HERE / "templates"),
                   autoescape=select_autoescape(("html",)), trim_blocks=True, lstrip_blocks=True)

SCREENS = ("home", "profile", "status", "trip", "knows", "negotiations", "privacy")
#: Where ``install`` keeps the robot's ``Kit`` on the connector (``app.state``).
STATE_KEY = "robethiapp"


class NotPaired(Exception):
    """No paired session: the connector answers with the 401 page."""


class Refused(Exception):
    """A POST without the session's CSRF token, or from another origin: the 403 page."""


@dataclass(frozen=True)
class Kit:
    """One robot's app: its agent and terms, pairing store, and per-robot helpers."""

    agent: Agent
    terms: DomainTerms
    store: PairingStore
    #: The session cookie's name (``cookie_name``: one per robot).
    cookie: str
    encounters: Encounters
    dilemmas: Dilemmas
    changes: Changes

    def session_of(self, request: Request) -> tuple[str, Session]:
        """The request's session id and session; ``NotPaired`` without one."""
        sid = request.cookies.get(self.cookie)
        found = self.store.session(sid)
        if found is None or sid is None:
            raise NotPaired()
        return sid, found

    async def checked_form(self, request: Request) -> tuple[str, Session, FormData]:
        """The session and form of a POST, after the CSRF token and the origin are checked."""
        sid, found = self.session_of(request)
        origin = request.headers.get("origin")
        if origin is not None and origin != "null":
            if urlsplit(origin).netloc != request.headers.get("host", ""):
                raise Refused()
        form = await request.form()
        given = form.get("csrf")
        if not isinstance(given, str) or not self.store.csrf_ok(found, given):
            raise Refused()
        return sid, found, form

    def lang_of(self, request: Request, found: Session | None) -> str:
        """The session's language, else the browser's best one the app speaks."""
        return choose_language(found.lang if found else None,
                               request.headers.get("accept-language"))

    def render(self, request: Request, template: str, found: Session | None, *,
               status: int = 200, lang: str | None = None, fragment: bool = False,
               **values: Any) -> HTMLResponse:  # Any: each template's own values
        """``template`` rendered for ``found`` in its language, with its pending notices."""
        lang = lang or self.lang_of(request, found)
        terms, name = self.terms, self.agent.name

        def t(key: str, **fmt: Any) -> str:  # Any: the catalog's format values
            return translate(key, lang, **fmt)

        html = _env.get_template(template).render(
            t=t, lang=lang, languages=LANGUAGES, robot=name, csrf=found.csrf if found
            else "", paired=found is not None, screens=SCREENS,
            notices=self._notices(found, lang, fragment),
            show_terms=request.query_params.get("terms") == "1", path=request.url.path,
            label=lambda iri: terms.label(iri, lang),
            definition=lambda iri: docs.plain(terms.definition(iri, lang), terms, name, lang),
            **values)
        return HTMLResponse(html, status_code=status)

    def _notices(self, found: Session | None, lang: str, fragment: bool) -> list[str]:
        """The session's notices, said once: a catalog key, or (key, a warning of the agent's).

        A warning's terms are said by their labels, as everywhere on screen. A
        fragment (part of a page, or of a live update) leaves them to the next page.
        """
        if fragment or found is None:
            return []
        notices = [
            translate(n, lang) if isinstance(n, str) else
            translate(n[0], lang, message=docs.plain(n[1], self.terms, self.agent.name, lang))
            for n in found.notices]
        found.notices.clear()
        return notices

    def done(self, found: Session, screen: str, notice: str,
             warnings: Iterable[str] = ()) -> RedirectResponse:
        """Saved: back to ``screen``, which shows ``notice`` and the upload's warnings."""
        found.notices.append(notice)
        found.notices.extend(("app.warning", w) for w in warnings)
        return RedirectResponse(f"/app/{screen}" if screen != "home" else "/app/",
                                status_code=303)

    def upload(self, kind: DocumentKind, body: bytes, media: MediaType) -> list[str]:
        """Save through the agent; the warnings of its answer, for the next page to show."""
        return [str(w) for w in self.agent.upload(kind, body, media).get("warnings", ())]


def kit_of(request: Request) -> Kit:
    """The ``Kit`` that ``install`` kept on the connector serving ``request``."""
    kit = getattr(request.app.state, STATE_KEY)
    if not isinstance(kit, Kit):  # app.state is untyped: say what is wrong if it is not
        raise TypeError(f"the connector has no RobEthiApp Kit under app.state.{STATE_KEY}")
    return kit


KitDep = Annotated[Kit, Depends(kit_of)]


@dataclass(frozen=True)
class Paired:
    """A request from a paired browser: the robot's kit, the session and its language."""

    kit: Kit
    request: Request
    sid: str
    session: Session

    @property
    def lang(self) -> str:
        return self.kit.lang_of(self.request, self.session)

    def render(self, template: str, **values: Any) -> HTMLResponse:  # Any: as Kit.render
        """``template`` for this session (``Kit.render``)."""
        return self.kit.render(self.request, template, self.session, **values)


@dataclass(frozen=True)
class Posted(Paired):
    """A paired browser's POST, its CSRF token and origin checked, with its form."""

    form: FormData


def paired(request: Request, kit: KitDep) -> Paired:
    """The ``PairedDep`` dependency: ``NotPaired`` (the 401 page) without a session."""
    sid, found = kit.session_of(request)
    return Paired(kit, request, sid, found)


async def posted(request: Request, kit: KitDep) -> Posted:
    """The ``PostedDep`` dependency: ``Refused`` (403) without the CSRF token or origin."""
    sid, found, form = await kit.checked_form(request)
    return Posted(kit, request, sid, found, form)


PairedDep = Annotated[Paired, Depends(paired)]
PostedDep = Annotated[Posted, Depends(posted)]


def refusal(kit: Kit, error: RobEthiChorError, kind: str, lang: str = "en"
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
