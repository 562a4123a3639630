"""The three screens the user fills in: the ethical profile, the status and the trip.

Each form becomes a document (``_documents``) handed to ``Agent.upload``; a
refusal is shown on the same page, each SHACL violation next to the control
it came from (``FormKit.refusal``), and the previous document stays in force.
The routes are added to the app's router by ``install_forms``; what they
share with the other screens (sessions, CSRF, rendering) comes in a
``FormKit``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, Response

from robethichor._errors import InputError, RobEthiChorError
from robethichor.agent import Agent, DocumentKind, MediaType
from robethichor.ontology import RE

from . import _documents as docs
from ._bcbp import BoardingPassError, parse_bcbp
from ._catalog import translate
from ._pairing import Session
from ._screens import knowledge, rule_label
from ._terms import DomainTerms

__all__ = ["FormKit", "install_forms"]

_FORMATS = {".ttl": "text/turtle", ".jsonld": "application/ld+json", ".json": "application/json"}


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


def install_forms(router: APIRouter, kit: FormKit) -> None:
    """Add ``/app/profile``, ``/app/status``, ``/app/trip`` and their posts to ``router``."""
    agent, terms, render, session_of = kit.agent, kit.terms, kit.render, kit.session_of
    checked_form, lang_of, done, upload = kit.checked_form, kit.lang_of, kit.done, kit.upload

    # -- profile ----------------------------------------------------------------------------

    def profile_page(request: Request, found: Session, *, values: dict[str, str] | None = None,
                     errors: dict[str, list[str]] | None = None, general: list[str] | None = None,
                     status: int = 200) -> HTMLResponse:
        current = docs.profile_grades(agent.ethics_manager.profile)
        classes = terms.context_classes
        if values is None:
            values = {}
            for ci, node in enumerate(classes):
                for di, disposition in enumerate(terms.dispositions):
                    grade = current.get((node.iri, disposition))
                    if grade is not None:
                        values[f"g-{ci}-{di}"] = str(grade)
        low, high = terms.scale
        counts = {ci: sum(1 for k in values if k.startswith(f"g-{ci}-")) for ci in
                  range(len(classes))}
        opened = {int(k.split("-")[1]) for k in (errors or {})} | {
            ci for ci, n in counts.items() if n}
        lang = lang_of(request, found)
        links = []
        for key in errors or {}:
            _, ci, di = key.split("-")
            links.append((key, f"{terms.description(terms.dispositions[int(di)], lang)} "
                               f"({terms.label(classes[int(ci)].iri, lang)})"))
        return render(request, "profile.html", found, screen="profile", classes=classes,
                      counts=counts, opened=opened, error_links=links,
                      dispositions=terms.dispositions, values=values, errors=errors or {},
                      general=general or [], grades=[str(g) for g in range(low, high + 1)],
                      low=low, high=high, has_profile=agent.ethics_manager.profile is not None,
                      description=lambda iri: terms.description(iri, lang_of(request, found)),
                      status=status)

    @router.get("/profile")
    def profile_get(request: Request) -> HTMLResponse:
        _, found = session_of(request)
        return profile_page(request, found)

    def _refusal(error: RobEthiChorError, kind: str, lang: str = "en"
                 ) -> tuple[dict[str, list[str]], list[str]]:
        """Violations by form control, and the rest (parse errors, unplaced violations).

        A violation whose focus is a context profile but whose message names
        one of its grades belongs to that grade's control. Messages are shown
        with labels in place of IRIs.
        """
        placed: dict[str, list[str]] = {}
        general: list[str] = []
        for violation in docs.violations_of(error):
            control = docs.control_of(violation.focus, agent.name, kind)
            if control is None or control.startswith("cp-"):
                named = [docs.control_of(token, agent.name, kind)
                         for token in docs.TOKEN.findall(violation.message)]
                control = next((c for c in named if c and c.startswith("g-")), None)
            text = docs.plain(violation.message, terms, agent.name, lang)
            if control:
                placed.setdefault(control, []).append(text)
            else:
                general.append(text)
        if not placed and not general:
            general.append(docs.plain(error.message, terms, agent.name, lang))
        return placed, general

    @router.post("/profile")
    async def profile_post(request: Request) -> Response:
        _, found, form = await checked_form(request)
        values: dict[str, str] = {}
        grades: dict[tuple[int, int], str] = {}
        for key, value in form.multi_items():
            parts = key.split("-")
            if len(parts) == 3 and parts[0] == "g" and parts[1].isdigit() and parts[2].isdigit():
                ci, di = int(parts[1]), int(parts[2])
                if ci < len(terms.context_classes) and di < len(terms.dispositions) and value:
                    values[key] = str(value)
                    grades[(ci, di)] = str(value)
        body = docs.profile_document(agent.name, terms, grades)
        try:
            await run_in_threadpool(upload, DocumentKind.PROFILE, body, MediaType.TURTLE)
        except RobEthiChorError as error:
            placed, general = _refusal(error, "profile", lang_of(request, found))
            return profile_page(request, found, values=values, errors=placed, general=general,
                                status=422)
        return done(found, "profile", "app.saved")

    @router.post("/profile/import")
    async def profile_import(request: Request) -> Response:
        _, found, form = await checked_form(request)
        upload_file = form.get("file")
        filename = getattr(upload_file, "filename", "") or ""
        if upload_file is None or isinstance(upload_file, str) or not filename:
            return profile_page(request, found, general=[translate(
                "profile.import.empty", lang_of(request, found))], status=400)
        media = _FORMATS.get(Path(filename).suffix.lower())
        if media is None:
            return profile_page(request, found, general=[translate(
                "profile.import.bad_type", lang_of(request, found))], status=415)
        body = await upload_file.read()
        try:
            await run_in_threadpool(upload, DocumentKind.PROFILE, body, MediaType(media))
        except RobEthiChorError as error:
            lang = lang_of(request, found)
            general = _refusal(error, "import", lang)[1]
            source = getattr(error, "source", None)
            if isinstance(error, InputError) and source:
                # Name the user's file and line, not the agent's "request body".
                where = f"{source}:{error.line}: " if error.line else f"{source}: "
                text = error.message.removeprefix(where)
                general = [translate("app.file_line", lang, file=Path(filename).name,
                                     line=error.line, message=text) if error.line else
                           f"{Path(filename).name}: {text}"]
            return profile_page(request, found, general=general, status=422)
        return done(found, "profile", "app.saved")

    @router.get("/profile.ttl")
    def profile_turtle(request: Request) -> Response:
        session_of(request)
        profile = agent.ethics_manager.profile
        if profile is None:
            return Response(status_code=404)
        text = profile.graph.serialize(format="turtle")
        return Response(text, media_type="text/turtle", headers={
            "Content-Disposition": 'attachment; filename="ethic_profiles.ttl"'})

    @router.get("/profile.json")
    def profile_export_json(request: Request) -> Response:
        session_of(request)
        profile = agent.ethics_manager.profile
        if profile is None:
            return Response(status_code=404)
        disposition = 'attachment; filename="ethic_profiles.json"'
        return Response(docs.profile_json(profile, terms), media_type="application/json",
                        headers={"Content-Disposition": disposition})

    # -- status -----------------------------------------------------------------------------

    def status_rows_now() -> list[docs.StatusRow]:
        status = agent.context_manager.status
        by_condition = {a.condition: a for a in (status.assertions if status else ())}
        rows = []
        for index, node in enumerate(terms.conditions):
            found = by_condition.get(node.iri)
            rows.append(docs.StatusRow(
                index, holds=bool(found and found.holds), refused=bool(found and not found.holds),
                disclosable=found.disclosable if found else True,
                order=found.order if found else None))
        return rows

    def status_page(request: Request, found: Session, rows: list[docs.StatusRow] | None = None,
                    *, errors: dict[str, list[str]] | None = None,
                    general: list[str] | None = None, status: int = 200) -> HTMLResponse:
        rows = rows if rows is not None else status_rows_now()
        lang = lang_of(request, found)
        known = knowledge(agent)
        inferred: dict[str, str] = {}
        if known.situation is not None:
            for condition in known.situation.conditions:
                if condition.inferred_by:
                    inferred[condition.term] = rule_label(
                        terms, condition.inferred_by, lambda k, **f: translate(k, lang, **f))
        ordered = sorted((r for r in rows if r.holds and not r.refused),
                         key=lambda r: (r.order if r.order is not None else 10**6, r.index))
        return render(request, "status.html", found, screen="status", nodes=terms.conditions,
                      rows=rows, ordered=ordered, inferred=inferred, errors=errors or {},
                      general=general or [], status=status)

    @router.get("/status")
    def status_get(request: Request) -> HTMLResponse:
        _, found = session_of(request)
        return status_page(request, found)

    @router.post("/status")
    async def status_post(request: Request) -> Response:
        _, found, form = await checked_form(request)
        rows = []
        for index, _node in enumerate(terms.conditions):
            order = form.get(f"o-{index}")
            rows.append(docs.StatusRow(
                index, holds=form.get(f"h-{index}") == "on",
                refused=form.get(f"n-{index}") == "on",
                disclosable=form.get(f"d-{index}") == "on",
                order=int(order) if isinstance(order, str) and order.isdigit() else None))
        move = form.get("move")
        if isinstance(move, str) and ":" in move:
            _move(rows, move)
        body = docs.status_document(agent.name, terms, rows)
        try:
            await run_in_threadpool(upload, DocumentKind.STATUS, body, MediaType.TURTLE)
        except RobEthiChorError as error:
            placed, general = _refusal(error, "status", lang_of(request, found))
            return status_page(request, found, rows, errors=placed, general=general, status=422)
        return done(found, "status", "app.saved")

    # -- trip -------------------------------------------------------------------------------

    def trip_page(request: Request, found: Session, *, values: dict[int, str] | None = None,
                  bad: dict[int, str] | None = None, general: list[str] | None = None,
                  info: str = "", bcbp: str = "", status: int = 200) -> HTMLResponse:
        lang = lang_of(request, found)
        if values is None:
            values = docs.trip_values(agent.context_manager.observations, terms.attributes)
        known = knowledge(agent)
        inferred = []
        if known.situation is not None:
            for inference in known.situation.inferences:
                name = rule_label(terms, inference.rule, lambda k, **f: translate(k, lang, **f))
                inferred.append({"label": terms.label(inference.object, lang), "rule": name})
        return render(request, "trip.html", found, screen="trip", attributes=terms.attributes,
                      values=values, bad=bad or {}, general=general or [], info=info,
                      bcbp=bcbp, inferred=inferred, status=status)

    @router.get("/trip")
    def trip_get(request: Request) -> HTMLResponse:
        _, found = session_of(request)
        return trip_page(request, found)

    @router.post("/trip")
    async def trip_post(request: Request) -> Response:
        _, found, form = await checked_form(request)
        lang = lang_of(request, found)
        values = {i: str(form.get(f"a-{i}") or "") for i in range(len(terms.attributes))}
        if form.get("action") == "bcbp":
            text = str(form.get("bcbp") or "")
            try:
                boarding = parse_bcbp(text)
            except BoardingPassError as error:
                return trip_page(request, found, values=values, bcbp=text, status=422,
                                 general=[translate("trip.bcbp.bad", lang, reason=str(error))])
            for i, attribute in enumerate(terms.attributes):
                # A boarding pass dates the times of a transport hub, not a hospital's.
                if attribute.input_type == "datetime-local" and terms.is_below(
                        attribute.owner, str(RE.TransportHub)):
                    clock = values[i][11:16] if len(values[i]) >= 16 else "00:00"
                    values[i] = f"{boarding.date.isoformat()}T{clock}"
            info = translate("trip.bcbp.found", lang, carrier=boarding.carrier,
                             flight=boarding.flight, origin=boarding.origin,
                             destination=boarding.destination, date=boarding.date.isoformat(),
                             seat=boarding.seat)
            return trip_page(request, found, values=values, bcbp=text, info=info)
        body, bad = docs.observations_document(agent.name, terms.attributes, values)
        if bad:
            return trip_page(request, found, values=values, bad=bad, status=422)
        try:
            await run_in_threadpool(upload, DocumentKind.OBSERVATIONS, body, MediaType.TURTLE)
        except RobEthiChorError as error:
            _, general = _refusal(error, "trip", lang)
            return trip_page(request, found, values=values, general=general, status=422)
        return done(found, "trip", "app.saved")


def _move(rows: list[docs.StatusRow], move: str) -> None:
    """Apply an up/down button of the disclosure order to the form's rows."""
    direction, _, raw = move.partition(":")
    ordered = sorted((r for r in rows if r.holds and not r.refused),
                     key=lambda r: (r.order if r.order is not None else 10**6, r.index))
    if not raw.isdigit():
        return
    position = next((k for k, r in enumerate(ordered) if r.index == int(raw)), None)
    if position is None:
        return
    other = position - 1 if direction == "up" else position + 1
    if 0 <= other < len(ordered):
        ordered[position], ordered[other] = ordered[other], ordered[position]
    for rank, row in enumerate(ordered, start=1):
        row.order = rank
