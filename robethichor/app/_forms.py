"""Two of the screens the user fills in: the status and the trip (the profile is ``_profile``).

Each form becomes a document (``_documents``) handed to ``Agent.upload``; a
refusal is shown on the same page, each SHACL violation next to the control
it came from (``_kit.refusal``), and the previous document stays in force.
The routes are this module's ``router``; what they share with the other
screens (sessions, CSRF, rendering) comes through ``_kit``'s dependencies.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, Response
from starlette.datastructures import FormData

from robethichor._errors import RobEthiChorError
from robethichor.agent import DocumentKind, MediaType
from robethichor.ontology import RE

from . import _documents as docs
from ._bcbp import BoardingPassError, parse_bcbp
from ._catalog import translate
from ._kit import Kit, Paired, PairedDep, PostedDep, refusal
from ._screens import knowledge, rule_label
from ._terms import DomainTerms, Node

__all__ = ["condition_groups", "router"]

router = APIRouter()

# -- status -------------------------------------------------------------------------------


def _status_rows_now(kit: Kit) -> list[docs.StatusRow]:
    """The saved status as the form's rows, one per condition of the domain."""
    status = kit.agent.context_manager.status
    by_condition = {a.condition: a for a in (status.assertions if status else ())}
    rows = []
    for index, node in enumerate(kit.terms.conditions):
        found = by_condition.get(node.iri)
        rows.append(docs.StatusRow(
            index, holds=bool(found and found.holds), refused=bool(found and not found.holds),
            disclosable=found.disclosable if found else True,
            order=found.order if found else None))
    return rows


def _status_rows_posted(terms: DomainTerms, form: FormData) -> list[docs.StatusRow]:
    """The rows as the form posted them, one per condition of the domain."""
    rows = []
    for index, _node in enumerate(terms.conditions):
        order = form.get(f"o-{index}")
        rows.append(docs.StatusRow(
            index, holds=form.get(f"h-{index}") == "on",
            refused=form.get(f"n-{index}") == "on",
            disclosable=form.get(f"d-{index}") == "on",
            order=int(order) if isinstance(order, str) and order.isdigit() else None))
    return rows


def _status_page(user: Paired, rows: list[docs.StatusRow] | None = None, *,
                 errors: dict[str, list[str]] | None = None,
                 general: list[str] | None = None, status: int = 200) -> HTMLResponse:
    """The status form (``rows``, else the saved status), with what the rules inferred."""
    kit, lang = user.kit, user.lang
    terms = kit.terms
    rows = rows if rows is not None else _status_rows_now(kit)
    known = knowledge(kit.agent)
    inferred: dict[str, str] = {}
    if known.situation is not None:
        for condition in known.situation.conditions:
            if condition.inferred_by:
                inferred[condition.term] = rule_label(
                    terms, condition.inferred_by, lambda k, **f: translate(k, lang, **f))
    ordered = sorted((r for r in rows if r.holds and not r.refused),
                     key=lambda r: (r.order if r.order is not None else 10**6, r.index))
    return user.render("status.html", screen="status", nodes=terms.conditions,
                       groups=condition_groups(terms.conditions), rows=rows, ordered=ordered,
                       inferred=inferred, errors=errors or {}, general=general or [],
                       status=status)


@router.get("/status")
def status_get(user: PairedDep) -> HTMLResponse:
    """The status form as saved."""
    return _status_page(user)


@router.post("/status")
async def status_post(user: PostedDep) -> Response:
    """Save the status (or move a condition in the disclosure order first)."""
    kit = user.kit
    rows = _status_rows_posted(kit.terms, user.form)
    move = user.form.get("move")
    if isinstance(move, str) and ":" in move:
        _move(rows, move)
    body = docs.status_document(kit.agent.name, kit.terms, rows)
    try:
        warnings = await run_in_threadpool(kit.upload, DocumentKind.STATUS, body,
                                           MediaType.TURTLE)
    except RobEthiChorError as error:
        placed, general = refusal(kit, error, "status", user.lang)
        return _status_page(user, rows, errors=placed, general=general, status=422)
    return kit.done(user.session, "status", "app.saved", warnings)


# -- trip ---------------------------------------------------------------------------------


def _trip_page(user: Paired, *, values: dict[int, str] | None = None,
               bad: dict[int, str] | None = None, general: list[str] | None = None,
               info: str = "", bcbp: str = "", status: int = 200) -> HTMLResponse:
    """The trip form (``values``, else the saved observations), with what was inferred."""
    kit, lang = user.kit, user.lang
    terms = kit.terms
    if values is None:
        values = docs.trip_values(kit.agent.context_manager.observations, terms.attributes)
    known = knowledge(kit.agent)
    inferred = []
    if known.situation is not None:
        for inference in known.situation.inferences:
            name = rule_label(terms, inference.rule, lambda k, **f: translate(k, lang, **f))
            inferred.append({"label": terms.label(inference.object, lang), "rule": name})
    return user.render("trip.html", screen="trip", attributes=terms.attributes,
                       values=values, bad=bad or {}, general=general or [], info=info,
                       bcbp=bcbp, inferred=inferred, status=status)


@router.get("/trip")
def trip_get(user: PairedDep) -> HTMLResponse:
    """The trip form as saved."""
    return _trip_page(user)


@router.post("/trip")
async def trip_post(user: PostedDep) -> Response:
    """Save the trip, or first fill its dates in from a boarding pass (``action=bcbp``)."""
    kit = user.kit
    terms = kit.terms
    values = {i: str(user.form.get(f"a-{i}") or "") for i in range(len(terms.attributes))}
    if user.form.get("action") == "bcbp":
        return _boarding_pass(user, values, str(user.form.get("bcbp") or ""))
    body, bad = docs.observations_document(kit.agent.name, terms.attributes, values)
    if bad:
        return _trip_page(user, values=values, bad=bad, status=422)
    try:
        warnings = await run_in_threadpool(kit.upload, DocumentKind.OBSERVATIONS, body,
                                           MediaType.TURTLE)
    except RobEthiChorError as error:
        _, general = refusal(kit, error, "trip", user.lang)
        return _trip_page(user, values=values, general=general, status=422)
    return kit.done(user.session, "trip", "app.saved", warnings)


def _boarding_pass(user: Paired, values: dict[int, str], text: str) -> HTMLResponse:
    """The trip form with a boarding pass's date put into the hub's times (not saved)."""
    terms, lang = user.kit.terms, user.lang
    try:
        boarding = parse_bcbp(text)
    except BoardingPassError as error:
        return _trip_page(user, values=values, bcbp=text, status=422,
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
    return _trip_page(user, values=values, bcbp=text, info=info)


def condition_groups(nodes: tuple[Node, ...]) -> list[dict[str, Any]]:
    """The conditions as a tree by their class hierarchy: each broader one holds its narrower.

    ``DomainTerms.conditions`` lists them depth first with each one's
    direct broader condition, so one pass nests them.
    """
    by_iri: dict[str, dict[str, Any]] = {}
    roots: list[dict[str, Any]] = []
    for index, node in enumerate(nodes):
        group: dict[str, Any] = {"index": index, "children": []}
        parent = by_iri.get(node.parent) if node.parent else None
        (parent["children"] if parent is not None else roots).append(group)
        by_iri.setdefault(node.iri, group)
    return roots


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
