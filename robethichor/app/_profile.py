"""The ethical profile screens: one card screen per kind of place, import and export.

A profile is set by sorting the domain's dispositions, as cards, into the
levels of the domain's own grade scale ("matters most" ... "not at all"),
one kind of place (context class) at a time; "start from my airport
profile" seeds one place from another's grades. Every card is a real form
control (a ``<select>`` named ``g-<place>-<disposition>``), which the script
hides and drives when it can (drag, or the arrow keys), so the page works
without JavaScript and saves through the same document, ``Agent.upload``
and SHACL as before. Saving one place keeps the grades of the others.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from starlette.datastructures import FormData

from robethichor._errors import InputError, RobEthiChorError
from robethichor.agent import DocumentKind, MediaType

from . import _documents as docs
from ._catalog import translate
from ._kit import Kit, Paired, PairedDep, Posted, PostedDep, refusal
from ._preview import place_names
from ._screens import knowledge

__all__ = ["level_names", "place_or_default", "router"]

_FORMATS = {".ttl": "text/turtle", ".jsonld": "application/ld+json", ".json": "application/json"}
#: Level names of a six-level scale, from the top; other scales name only their ends.
_SIX = ("top", "5.4", "5.3", "5.2", "5.1", "bottom")


def level_names(low: int, high: int, lang: str) -> dict[int, str]:
    """Each grade of the scale ``low..high`` named for people ("matters most" ... "not at all")."""
    names: dict[int, str] = {}
    for grade in range(high, low - 1, -1):
        if high - low == 5:
            key = _SIX[high - grade]
        else:
            key = "top" if grade == high else "bottom" if grade == low else ""
        names[grade] = (translate(f"cards.level.{key}", lang, grade=grade) if key
                        else translate("cards.level.other", lang, grade=grade))
    return names


# -- the places (context classes) and their saved grades ----------------------------------


def _saved(kit: Kit, ci: int) -> dict[int, str]:
    """The saved grades of place ``ci``: disposition index -> grade."""
    current = docs.profile_grades(kit.agent.ethics_manager.profile)
    classes = kit.terms.context_classes
    out = {}
    for di, disposition in enumerate(kit.terms.dispositions):
        grade = current.get((classes[ci].iri, disposition))
        if grade is not None:
            out[di] = str(grade)
    return out


def _counts(kit: Kit) -> dict[int, int]:
    """How many dispositions each place grades (place index -> count)."""
    current = docs.profile_grades(kit.agent.ethics_manager.profile)
    iris = {node.iri: ci for ci, node in enumerate(kit.terms.context_classes)}
    out: dict[int, int] = {}
    for cls, _ in current:
        if cls in iris:
            out[iris[cls]] = out.get(iris[cls], 0) + 1
    return out


def _default_place(kit: Kit) -> int:
    """The robot's own place when it knows one, else the first graded, else the first leaf."""
    classes = kit.terms.context_classes
    situation = knowledge(kit.agent).situation
    here = set(situation.context_classes) if situation is not None else set()
    leaves = [ci for ci, node in enumerate(classes)
              if not any(other.parent == node.iri for other in classes)]
    graded = _counts(kit)
    for ci in leaves:
        if classes[ci].iri in here:
            return ci
    return min(graded) if graded else (leaves[0] if leaves else 0)


def _place_of(kit: Kit, raw: object) -> int | None:
    """The place index a form or query names, if it names one."""
    text = str(raw or "")
    return int(text) if text.isdigit() and int(text) < len(kit.terms.context_classes) else None


def place_or_default(kit: Kit, raw: object) -> int:
    """The place ``raw`` names, else the default place (``_default_place``)."""
    ci = _place_of(kit, raw)
    return _default_place(kit) if ci is None else ci


def _form_values(kit: Kit, form: FormData, ci: int) -> dict[int, str]:
    """The cards of place ``ci`` as the form sorted them: disposition index -> grade."""
    out: dict[int, str] = {}
    for key, value in form.multi_items():
        parts = key.split("-")
        if (len(parts) == 3 and parts[0] == "g" and parts[1] == str(ci)
                and parts[2].isdigit() and int(parts[2]) < len(kit.terms.dispositions)
                and value):
            out[int(parts[2])] = str(value)
    return out


def _profile_body(kit: Kit, ci: int, values: dict[int, str]) -> bytes:
    """The profile document of place ``ci``'s cards; the other places keep their saved grades."""
    grades: dict[tuple[int, int], str] = {
        (other, di): value for other in range(len(kit.terms.context_classes)) if other != ci
        for di, value in _saved(kit, other).items()}
    grades.update({(ci, di): value for di, value in values.items()})
    return docs.profile_document(kit.agent.name, kit.terms, grades)


# -- the card screen ------------------------------------------------------------------------


def _levels(kit: Kit, ci: int, values: dict[int, str], errors: dict[str, list[str]],
            names: dict[int, str], lang: str) -> list[dict[str, Any]]:  # Any: template values
    """The scale's levels from the top, each with its cards, and the unsorted ones last."""
    terms = kit.terms
    low, high = terms.scale
    levels: list[dict[str, Any]] = [
        {"value": str(g), "name": names[g], "grade": g, "cards": []}
        for g in range(high, low - 1, -1)]
    unsorted: dict[str, Any] = {"value": "", "name": translate("cards.unsorted", lang),
                                "grade": None, "cards": []}
    by_value = {level["value"]: level for level in levels}
    for di, disposition in enumerate(terms.dispositions):
        key = f"g-{ci}-{di}"
        value = values.get(di, "")
        card = {"key": key, "iri": disposition, "value": value,
                "text": terms.description(disposition, lang), "errors": errors.get(key, [])}
        by_value.get(value, unsorted)["cards"].append(card)
    return [*levels, unsorted]


def _profile_page(user: Paired, ci: int, *, values: dict[int, str] | None = None,
                  errors: dict[str, list[str]] | None = None,
                  general: list[str] | None = None, seeded_from: int | None = None,
                  notice: str = "", status: int = 200,
                  **more: Any) -> HTMLResponse:  # Any: template values
    """Place ``ci``'s cards (``values``, else the saved grades), with what was refused."""
    kit, lang = user.kit, user.lang
    terms, classes = kit.terms, kit.terms.context_classes
    low, high = terms.scale
    names = level_names(low, high, lang)
    values = _saved(kit, ci) if values is None else values
    errors = errors or {}
    graded = _counts(kit)
    places = [{"ci": i, "iri": node.iri, "count": graded.get(i, 0), "depth": node.depth}
              for i, node in enumerate(classes)]
    seeds = [p for p in places if p["count"] and p["ci"] != ci]
    place = terms.label(classes[ci].iri, lang)
    links = [(key, f"{terms.description(terms.dispositions[int(key.split('-')[2])], lang)} "
                   f"({place})") for key in errors if key.startswith(f"g-{ci}-")]
    return user.render(
        "profile.html", screen="profile", place=classes[ci], ci=ci, places=places,
        seeds=seeds, levels=_levels(kit, ci, values, errors, names, lang),
        grades=[(str(g), names[g]) for g in range(high, low - 1, -1)],
        error_links=links, general=general or [], low=low, high=high,
        seeded_from=None if seeded_from is None else classes[seeded_from],
        notice=notice, has_profile=kit.agent.ethics_manager.profile is not None,
        status=status, **more)


router = APIRouter()


@router.get("/profile")
def profile_get(user: PairedDep, c: str = "", start: str = "", draft: str = "",
                answered: str = "") -> HTMLResponse:
    """One place's cards; seeded from another place (``start``) or a questionnaire's draft."""
    kit = user.kit
    ci = place_or_default(kit, c)
    seed = _place_of(kit, start)
    if seed is not None and seed != ci:
        return _profile_page(user, ci, values=_saved(kit, seed), seeded_from=seed)
    if draft:
        # The questionnaire's result: a draft on the cards, saved only by the user.
        low, high = kit.terms.scale
        values = {di: v for di, v in enumerate(draft.split(",")[:len(kit.terms.dispositions)])
                  if v.lstrip("-").isdigit() and low <= int(v) <= high}
        count = int(answered) if answered.isdigit() else 0
        return _profile_page(user, ci, values=values, notice=translate(
            "ask.drafted", user.lang, count=count))
    return _profile_page(user, ci)


@router.post("/profile")
async def profile_post(user: PostedDep) -> Response:
    """Save one place's cards (the other places keep theirs); a refusal on the same page."""
    kit = user.kit
    ci = _place_of(kit, user.form.get("context"))
    if ci is None:
        return _profile_page(user, _default_place(kit), status=400, general=[
            translate("cards.no_place", user.lang)])
    values = _form_values(kit, user.form, ci)
    body = _profile_body(kit, ci, values)
    try:
        warnings = await run_in_threadpool(kit.upload, DocumentKind.PROFILE, body,
                                           MediaType.TURTLE)
    except RobEthiChorError as error:
        placed, general = refusal(kit, error, "profile", user.lang)
        elsewhere = [text for key, texts in placed.items()
                     if not key.startswith(f"g-{ci}-") for text in texts]
        return _profile_page(user, ci, values=values, errors=placed,
                             general=general + elsewhere, status=422)
    user.session.notices.append("app.saved")
    user.session.notices.extend(("app.warning", w) for w in warnings)
    return RedirectResponse(f"/app/profile?c={ci}", status_code=303)


@router.post("/profile/preview")
async def profile_preview(user: PostedDep) -> Response:
    """"What would my robot do?": the cards as they are, negotiated in memory, unsaved."""
    kit, lang = user.kit, user.lang
    ci = place_or_default(kit, user.form.get("context"))
    values = _form_values(kit, user.form, ci)
    body = _profile_body(kit, ci, values)
    situation = knowledge(kit.agent).situation
    cm = kit.agent.context_manager
    if situation is None or cm.context is None:
        return _profile_page(user, ci, values=values, preview=[],
                             preview_note=translate("preview.no_place", lang))
    try:
        outcomes = await run_in_threadpool(
            kit.encounters.preview, body, cm.status, cm.context, cm.observations,
            place_names(situation.context_classes))
    except RobEthiChorError as error:
        placed, general = refusal(kit, error, "profile", lang)
        return _profile_page(user, ci, values=values, errors=placed, general=general,
                             status=422)
    shown = [{"name": o.name, "key": o.key, "winner": o.winner, "rounds": o.rounds,
              "explanation": docs.plain(o.explanation, kit.terms, kit.agent.name, lang)}
             for o in outcomes]
    note = "" if outcomes else translate("preview.nobody", lang)
    if cm.status is None:
        note = translate("preview.no_status", lang)
    return _profile_page(user, ci, values=values, preview=shown, preview_note=note)


# -- import and export ----------------------------------------------------------------------


@router.post("/profile/import")
async def profile_import(user: PostedDep) -> Response:
    """A profile file (Turtle, JSON-LD or the paper's JSON) saved as the user's profile."""
    kit, lang = user.kit, user.lang
    upload_file = user.form.get("file")
    filename = getattr(upload_file, "filename", "") or ""
    if upload_file is None or isinstance(upload_file, str) or not filename:
        return _profile_page(user, _default_place(kit), status=400,
                             general=[translate("profile.import.empty", lang)])
    media = _FORMATS.get(Path(filename).suffix.lower())
    if media is None:
        return _profile_page(user, _default_place(kit), status=415,
                             general=[translate("profile.import.bad_type", lang)])
    body = await upload_file.read()
    try:
        warnings = await run_in_threadpool(kit.upload, DocumentKind.PROFILE, body,
                                           MediaType(media))
    except RobEthiChorError as error:
        general = _import_refusal(user, error, filename)
        return _profile_page(user, _default_place(kit), general=general, status=422)
    return kit.done(user.session, "profile", "app.saved", warnings)


def _import_refusal(user: Posted, error: RobEthiChorError, filename: str) -> list[str]:
    """Why an imported file was refused, naming the user's file and line."""
    general = refusal(user.kit, error, "import", user.lang)[1]
    source = getattr(error, "source", None)
    if isinstance(error, InputError) and source:
        # Name the user's file and line, not the agent's "request body".
        where = f"{source}:{error.line}: " if error.line else f"{source}: "
        text = error.message.removeprefix(where)
        general = [translate("app.file_line", user.lang, file=Path(filename).name,
                             line=error.line, message=text) if error.line else
                   f"{Path(filename).name}: {text}"]
    return general


@router.get("/profile.ttl")
def profile_turtle(user: PairedDep) -> Response:
    """The saved profile as Turtle, for download."""
    profile = user.kit.agent.ethics_manager.profile
    if profile is None:
        return Response(status_code=404)
    text = profile.graph.serialize(format="turtle")
    return Response(text, media_type="text/turtle", headers={
        "Content-Disposition": 'attachment; filename="ethic_profiles.ttl"'})


@router.get("/profile.json")
def profile_export_json(user: PairedDep) -> Response:
    """The saved profile as the paper's ``ethic_profiles.json``, for download."""
    profile = user.kit.agent.ethics_manager.profile
    if profile is None:
        return Response(status_code=404)
    disposition = 'attachment; filename="ethic_profiles.json"'
    return Response(docs.profile_json(profile, user.kit.terms), media_type="application/json",
                    headers={"Content-Disposition": disposition})
