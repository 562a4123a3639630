"""The app in Italian in a real Chromium: the ontology's own Italian labels, not only the app's.

A phone whose browser asks for Italian pairs with a robot at the airport.
The card screen, the questionnaire, the status screen and "what the robot
knows" must show the bundled ontologies' ``@it`` labels, descriptions and
definitions (read here from the ontology files, so the test checks what
the pages show against what the ontology says), none of the English ones,
and be axe-clean. The language menu switches the same session back to
English labels.
"""

from __future__ import annotations

import pytest
from agent_support import REPLICATION, persona_file, single_agent
from app_support import (
    PHONE,
    paired_page,
    require_chromium,
    screenshot,
    serious_violations,
)
from rdflib import RDFS, SKOS, Graph, Literal, URIRef

from robethichor._resources import data_dir
from robethichor.ontology import RE

pytestmark = [pytest.mark.slow, pytest.mark.network]

require_chromium()

PAPER = "https://w3id.org/robethichor/paper#"
AIR = "https://w3id.org/robethichor/airport#"
ONTOLOGIES = Graph()
for name in ("core", "paper", "airport", "hospital"):
    ONTOLOGIES.parse(data_dir("ontologies") / f"{name}.ttl")


def _text(iri: str, predicate: URIRef, lang: str) -> str:
    found = [str(v) for v in ONTOLOGIES.objects(URIRef(iri), predicate)
             if isinstance(v, Literal) and v.language == lang]
    assert len(found) == 1, (iri, predicate, lang, found)
    return found[0]


@pytest.fixture(scope="module")
def robot():
    with single_agent("robot-it") as agent:
        agent.expect(agent.put_file("/context", REPLICATION / "airport" / "context.ttl"))
        agent.expect(agent.put_file("/status", persona_file("B", "user_status_airport.ttl")))
        yield agent


@pytest.fixture(scope="module")
def phone(browser, robot):
    context, page = paired_page(browser, robot, viewport=PHONE, is_mobile=True,
                                has_touch=True, locale="it-IT")
    try:
        yield page
    finally:
        context.close()


def _check(page, name: str) -> str:
    assert page.locator("html").get_attribute("lang") == "it"
    found = serious_violations(page)
    assert not found, f"{page.url}: {found}"
    screenshot(page, name)
    return page.locator("main").inner_text()


def test_the_card_screen_shows_the_ontologys_italian_descriptions(robot, phone):
    phone.goto(robot.url + "/app/profile")
    text = _check(phone, "profile-it")
    for d in ("d3", "d9", "d12"):
        assert _text(PAPER + d, RE.description, "it") in text
        assert _text(PAPER + d, RE.description, "en") not in text
    places = phone.get_by_role("navigation", name="Tipi di luogo").inner_text()
    assert _text(AIR + "Airport", RDFS.label, "it") in places


def test_the_questionnaire_asks_in_the_ontologys_italian_labels(robot, phone):
    phone.goto(robot.url + "/app/profile")
    with phone.expect_navigation():
        phone.locator("a[href^='/app/profile/ask']").click()
    text = _check(phone, "ask-it")
    conditions = [str(s) for s in ONTOLOGIES.subjects(RDFS.label, None)
                  if str(s).startswith(PAPER) and (URIRef(s), RE.activates, None) in ONTOLOGIES]
    shown = [c for c in conditions if _text(c, RDFS.label, "it") in text]
    assert len(shown) >= 2, text  # a dilemma between two people, each in Italian words
    assert not [c for c in conditions if f": {_text(c, RDFS.label, 'en')}" in text]


def test_the_status_screen_shows_italian_labels_and_definitions(robot, phone):
    phone.goto(robot.url + "/app/status")
    text = _check(phone, "status-it")
    for condition in ("elderly", "travelling_with_pets", "pregnant"):
        assert _text(PAPER + condition, RDFS.label, "it") in text
        assert _text(PAPER + condition, SKOS.definition, "it") in text
        assert _text(PAPER + condition, SKOS.definition, "en") not in text


def test_what_the_robot_knows_names_the_place_in_italian_and_english_on_request(robot, phone):
    phone.goto(robot.url + "/app/knows")
    text = _check(phone, "knows-it")
    assert _text(AIR + "Airport", RDFS.label, "it") in text
    # The same session in English: the ontology's English labels again.
    phone.get_by_label("Lingua").select_option("en")
    with phone.expect_navigation():
        phone.locator("form[action='/app/lang'] button").click()
    phone.goto(robot.url + "/app/status")
    english = phone.locator("main").inner_text()
    assert _text(PAPER + "elderly", SKOS.definition, "en") in english
    assert _text(PAPER + "elderly", SKOS.definition, "it") not in english
