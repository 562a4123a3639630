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

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from robethichor._errors import InputError, RobEthiChorError
from robethichor.agent import DocumentKind, MediaType

from . import _documents as docs
from ._asking import install_questionnaire
from ._catalog import translate
from ._kit import FormKit, refusal
from ._pairing import Session
from ._preview import Encounters, place_names
from ._screens import knowledge

__all__ = ["install_profile", "level_names"]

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


def install_profile(router: APIRouter, kit: FormKit) -> None:
    """Add ``/app/profile`` (the card screens), its import and its exports to ``router``."""
    agent, terms, render, session_of = kit.agent, kit.terms, kit.render, kit.session_of
    checked_form, lang_of, done, upload = kit.checked_form, kit.lang_of, kit.done, kit.upload
    classes = terms.context_classes

    def saved(ci: int) -> dict[int, str]:
        """The saved grades of place ``ci``: disposition index -> grade."""
        current = docs.profile_grades(agent.ethics_manager.profile)
        out = {}
        for di, disposition in enumerate(terms.dispositions):
            grade = current.get((classes[ci].iri, disposition))
            if grade is not None:
                out[di] = str(grade)
        return out

    def counts() -> dict[int, int]:
        current = docs.profile_grades(agent.ethics_manager.profile)
        iris = {node.iri: ci for ci, node in enumerate(classes)}
        out: dict[int, int] = {}
        for cls, _ in current:
            if cls in iris:
                out[iris[cls]] = out.get(iris[cls], 0) + 1
        return out

    def default_place() -> int:
        """The robot's own place when it knows one, else the first graded, else the first leaf."""
        situation = knowledge(agent).situation
        here = set(situation.context_classes) if situation is not None else set()
        leaves = [ci for ci, node in enumerate(classes)
                  if not any(other.parent == node.iri for other in classes)]
        graded = counts()
        for ci in leaves:
            if classes[ci].iri in here:
                return ci
        return min(graded) if graded else (leaves[0] if leaves else 0)

    def place_of(raw: Any) -> int | None:
        text = str(raw or "")
        return int(text) if text.isdigit() and int(text) < len(classes) else None

    def profile_page(request: Request, found: Session, ci: int, *,
                     values: dict[int, str] | None = None,
                     errors: dict[str, list[str]] | None = None,
                     general: list[str] | None = None, seeded_from: int | None = None,
                     notice: str = "", status: int = 200, **more: Any) -> HTMLResponse:
        lang = lang_of(request, found)
        low, high = terms.scale
        names = level_names(low, high, lang)
        values = saved(ci) if values is None else values
        errors = errors or {}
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
        graded = counts()
        places = [{"ci": i, "iri": node.iri, "count": graded.get(i, 0), "depth": node.depth}
                  for i, node in enumerate(classes)]
        seeds = [p for p in places if p["count"] and p["ci"] != ci]
        place = terms.label(classes[ci].iri, lang)
        links = [(key, f"{terms.description(terms.dispositions[int(key.split('-')[2])], lang)} "
                       f"({place})") for key in errors if key.startswith(f"g-{ci}-")]
        return render(request, "profile.html", found, screen="profile", place=classes[ci],
                      ci=ci, places=places, seeds=seeds, levels=[*levels, unsorted],
                      grades=[(str(g), names[g]) for g in range(high, low - 1, -1)],
                      error_links=links, general=general or [], low=low, high=high,
                      seeded_from=None if seeded_from is None else classes[seeded_from],
                      notice=notice, has_profile=agent.ethics_manager.profile is not None,
                      status=status, **more)

    @router.get("/profile")
    def profile_get(request: Request, c: str = "", start: str = "", draft: str = "",
                    answered: str = "") -> HTMLResponse:
        _, found = session_of(request)
        ci = place_of(c)
        ci = default_place() if ci is None else ci
        seed = place_of(start)
        if seed is not None and seed != ci:
            return profile_page(request, found, ci, values=saved(seed), seeded_from=seed)
        if draft:
            # The questionnaire's result: a draft on the cards, saved only by the user.
            low, high = terms.scale
            values = {di: v for di, v in enumerate(draft.split(",")[:len(terms.dispositions)])
                      if v.lstrip("-").isdigit() and low <= int(v) <= high}
            count = int(answered) if answered.isdigit() else 0
            return profile_page(request, found, ci, values=values, notice=translate(
                "ask.drafted", lang_of(request, found), count=count))
        return profile_page(request, found, ci)

    def place_or_default(raw: Any) -> int:
        ci = place_of(raw)
        return default_place() if ci is None else ci

    install_questionnaire(router, kit, place_or_default)

    def form_values(form: Any, ci: int) -> dict[int, str]:
        out: dict[int, str] = {}
        for key, value in form.multi_items():
            parts = key.split("-")
            if (len(parts) == 3 and parts[0] == "g" and parts[1] == str(ci)
                    and parts[2].isdigit() and int(parts[2]) < len(terms.dispositions) and value):
                out[int(parts[2])] = str(value)
        return out

    @router.post("/profile")
    async def profile_post(request: Request) -> Response:
        _, found, form = await checked_form(request)
        ci = place_of(form.get("context"))
        if ci is None:
            return profile_page(request, found, default_place(), status=400, general=[
                translate("cards.no_place", lang_of(request, found))])
        values = form_values(form, ci)
        # The other places keep their saved grades: this screen shows one place.
        grades: dict[tuple[int, int], str] = {
            (other, di): value for other in range(len(classes)) if other != ci
            for di, value in saved(other).items()}
        grades.update({(ci, di): value for di, value in values.items()})
        body = docs.profile_document(agent.name, terms, grades)
        try:
            warnings = await run_in_threadpool(upload, DocumentKind.PROFILE, body, MediaType.TURTLE)
        except RobEthiChorError as error:
            placed, general = refusal(kit, error, "profile", lang_of(request, found))
            elsewhere = [text for key, texts in placed.items()
                         if not key.startswith(f"g-{ci}-") for text in texts]
            return profile_page(request, found, ci, values=values, errors=placed,
                                general=general + elsewhere, status=422)
        found.notices.append("app.saved")
        found.notices.extend(("app.warning", w) for w in warnings)
        return RedirectResponse(f"/app/profile?c={ci}", status_code=303)

    encounters = Encounters(agent)

    @router.post("/profile/preview")
    async def profile_preview(request: Request) -> Response:
        """"What would my robot do?": the cards as they are, negotiated in memory, unsaved."""
        _, found, form = await checked_form(request)
        lang = lang_of(request, found)
        ci = place_or_default(form.get("context"))
        values = form_values(form, ci)
        grades: dict[tuple[int, int], str] = {
            (other, di): value for other in range(len(classes)) if other != ci
            for di, value in saved(other).items()}
        grades.update({(ci, di): value for di, value in values.items()})
        body = docs.profile_document(agent.name, terms, grades)
        situation = knowledge(agent).situation
        if situation is None or agent.context_manager.context is None:
            return profile_page(request, found, ci, values=values, preview=[],
                                preview_note=translate("preview.no_place", lang))
        cm = agent.context_manager
        try:
            outcomes = await run_in_threadpool(
                encounters.preview, body, cm.status, cm.context, cm.observations,
                place_names(situation.context_classes))
        except RobEthiChorError as error:
            placed, general = refusal(kit, error, "profile", lang)
            return profile_page(request, found, ci, values=values, errors=placed,
                                general=general, status=422)
        shown = [{"name": o.name, "key": o.key, "winner": o.winner, "rounds": o.rounds,
                  "explanation": docs.plain(o.explanation, terms, agent.name, lang)}
                 for o in outcomes]
        note = "" if outcomes else translate("preview.nobody", lang)
        if cm.status is None:
            note = translate("preview.no_status", lang)
        return profile_page(request, found, ci, values=values, preview=shown, preview_note=note)

    @router.post("/profile/import")
    async def profile_import(request: Request) -> Response:
        _, found, form = await checked_form(request)
        lang = lang_of(request, found)
        upload_file = form.get("file")
        filename = getattr(upload_file, "filename", "") or ""
        if upload_file is None or isinstance(upload_file, str) or not filename:
            return profile_page(request, found, default_place(), status=400,
                                general=[translate("profile.import.empty", lang)])
        media = _FORMATS.get(Path(filename).suffix.lower())
        if media is None:
            return profile_page(request, found, default_place(), status=415,
                                general=[translate("profile.import.bad_type", lang)])
        body = await upload_file.read()
        try:
            warnings = await run_in_threadpool(upload, DocumentKind.PROFILE, body, MediaType(media))
        except RobEthiChorError as error:
            general = refusal(kit, error, "import", lang)[1]
            source = getattr(error, "source", None)
            if isinstance(error, InputError) and source:
                # Name the user's file and line, not the agent's "request body".
                where = f"{source}:{error.line}: " if error.line else f"{source}: "
                text = error.message.removeprefix(where)
                general = [translate("app.file_line", lang, file=Path(filename).name,
                                     line=error.line, message=text) if error.line else
                           f"{Path(filename).name}: {text}"]
            return profile_page(request, found, default_place(), general=general, status=422)
        return done(found, "profile", "app.saved", warnings)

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
