""""What would my robot do?" in a real Chromium: the unsaved cards against the personas.

A robot at the airport holds persona A's profile and status (uploaded through
the operator's API). On the phone the user moves one card, so the cards are a
draft that differs from what is saved, and asks what the robot would do. The
screen must show, for every bundled persona, the outcome that
``robethichor negotiate --first 1`` gives on the same files (the draft written
as a Turtle file by the test itself, from persona A's graph with that one
grade changed); nothing may be saved by the preview. axe-core runs on the
screen with the preview.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from agent_support import PERSONAS, REPLICATION, persona_file, single_agent
from app_support import (
    PHONE,
    drag_card,
    paired_page,
    require_chromium,
    screenshot,
    serious_violations,
)
from rdflib import Graph, Literal, URIRef
from rdflib.namespace import XSD

from robethichor.app._terms import DomainTerms
from robethichor.cli import main
from robethichor.ontology import RE, load_domain

pytestmark = [pytest.mark.slow, pytest.mark.network]

require_chromium()

AIR = "https://w3id.org/robethichor/airport#"
TERMS = DomainTerms(load_domain())
CONTEXT = REPLICATION / "airport" / "context.ttl"


def _changed_profile(disposition: str, grade: int, path: Path) -> None:
    """Persona A's profile with the airport grade of ``disposition`` set to ``grade``."""
    graph = Graph().parse(persona_file("A", "ethic_profiles.ttl"))
    for cp in graph.subjects(RE.forContextClass, URIRef(AIR + "Airport")):
        for node in graph.objects(cp, RE.hasGrade):
            if str(graph.value(node, RE.gradedDisposition)) == disposition:
                graph.set((node, RE.gradeValue, Literal(grade, datatype=XSD.integer)))
    path.write_text(graph.serialize(format="turtle"), encoding="utf-8")


def _airport_grades(graph: Graph) -> dict[str, int]:
    out = {}
    for cp in graph.subjects(RE.forContextClass, URIRef(AIR + "Airport")):
        for node in graph.objects(cp, RE.hasGrade):
            out[str(graph.value(node, RE.gradedDisposition))] = int(
                graph.value(node, RE.gradeValue))
    return out


def _exported(page, robot) -> dict[str, int]:
    """The airport grades the robot holds, as the app exports them to the user."""
    response = page.request.get(robot.url + "/app/profile.ttl")
    assert response.status == 200
    return _airport_grades(Graph().parse(data=response.text(), format="turtle"))


def _cli(capsys, draft: Path, persona: str) -> dict:
    code = main(["negotiate", "--context", str(CONTEXT), "--first", "1", "--json",
                 "--user", str(draft), str(persona_file("A", "user_status_airport.ttl")),
                 "--user", str(persona_file(persona, "ethic_profiles.ttl")),
                 str(persona_file(persona, "user_status_airport.ttl"))])
    out = capsys.readouterr().out
    assert code == 0, out
    return json.loads(out)


@pytest.fixture(scope="module")
def robot():
    with single_agent("robot-p") as agent:
        agent.expect(agent.put_file("/context", CONTEXT))
        agent.expect(agent.put_file("/profile", persona_file("A", "ethic_profiles.ttl")))
        agent.expect(agent.put_file("/status", persona_file("A", "user_status_airport.ttl")))
        yield agent


def test_the_preview_shows_what_robethichor_negotiate_decides_and_saves_nothing(
        robot, browser, tmp_path, capsys):
    elderly = next(d for d in TERMS.dispositions if d.endswith("#d3"))
    start = _airport_grades(Graph().parse(persona_file("A", "ethic_profiles.ttl")))[elderly]
    changed = 0 if start else 5
    context, page = paired_page(browser, robot, viewport=PHONE, is_mobile=True,
                                has_touch=True, locale="en-GB")
    try:
        saved_before = _exported(page, robot)
        assert saved_before == _airport_grades(Graph().parse(
            persona_file("A", "ethic_profiles.ttl")))
        page.goto(robot.url + "/app/profile")
        assert page.locator("h2#place-h").inner_text().endswith(TERMS.label(AIR + "Airport"))
        drag_card(page, TERMS.description(elderly), changed)
        with page.expect_navigation():
            page.get_by_role("button", name="What would my robot do?").click()
        shown = page.locator("#preview li.encounter")
        assert shown.count() == len([p for p in PERSONAS.iterdir() if p.is_dir()])
        # The draft is still on the cards, ready to save.
        assert page.locator(f"section.level[data-level='{changed}']").locator(
            ".what", has_text=TERMS.description(elderly)).count() == 1
        found = serious_violations(page)
        assert not found, found
        assert "https://w3id.org" not in page.locator("main").inner_text()
        screenshot(page, "preview")
        rows = shown.evaluate_all("""els => els.map(e => ({
            name: e.querySelector('h3').textContent, key: e.dataset.encounter,
            winner: e.dataset.winner, rounds: Number(e.dataset.rounds),
            verdict: e.querySelector('.verdict').textContent,
            explanation: e.querySelector('.explanation').textContent}))""")
        # The preview saved nothing: the robot still holds persona A's grades.
        assert _exported(page, robot) == saved_before
    finally:
        context.close()
    draft = tmp_path / "draft_profile.ttl"
    _changed_profile(elderly, changed, draft)
    winners = set()
    for row in rows:
        persona = row["key"]
        expected = _cli(capsys, draft, persona)
        side = {1: "me", 2: "them", None: "none"}[expected["winner"]]
        assert (row["winner"], row["rounds"]) == (side, expected["rounds"]), (persona, row)
        assert str(expected["rounds"]) in row["verdict"]
        assert row["explanation"].strip()
        winners.add(side)
    print(f"preview: {len(rows)} encounters, outcomes {sorted(winners)}")
