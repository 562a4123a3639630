"""The status screen in a real Chromium: conditions by their class hierarchy, the order sortable.

A robot at the airport holds a status (uploaded through the operator's API)
of three conditions in a declared disclosure order, and the user's age, from
which a rule infers "elderly". The screen must nest each narrower condition
inside its broader one (as the ontology says: a wheelchair user is
disabled), mark the inferred condition, and let the order be changed by
drag on a phone and by the keyboard alone on a desktop; each change is
saved with "Save my status" and read back from the robot (the page is
rendered from what the robot holds). axe-core runs on every state.
"""

from __future__ import annotations

import re

import pytest
from agent_support import REPLICATION, single_agent
from app_support import (
    DESKTOP,
    PHONE,
    page_height,
    paired_page,
    require_chromium,
    screenshot,
    serious_violations,
    tab_to,
)
from rdflib import RDFS, Literal, URIRef

from robethichor.app._terms import DomainTerms
from robethichor.ontology import load_domain

pytestmark = [pytest.mark.slow, pytest.mark.network]

require_chromium()

PAPER = "https://w3id.org/robethichor/paper#"
TERMS = DomainTerms(load_domain())
STATUS = """
@prefix : <urn:test:status#> .
@prefix re: <https://w3id.org/robethichor/core#> .
@prefix paper: <https://w3id.org/robethichor/paper#> .
:user a re:User ; re:age 80 .
:status a re:UserStatus ; re:statusOf :user ; re:hasAssertion :a1, :a2, :a3 .
:a1 a re:ConditionAssertion ; re:condition paper:wheelchair_user ; re:disclosureOrder 1 .
:a2 a re:ConditionAssertion ; re:condition paper:travelling_with_pets ; re:disclosureOrder 2 .
:a3 a re:ConditionAssertion ; re:condition paper:non_native_speaker ; re:disclosureOrder 3 .
"""


def _english(iri: str) -> str:
    return next(str(v) for v in TERMS.graph.objects(URIRef(iri), RDFS.label)
                if isinstance(v, Literal) and v.language == "en")


WHEELCHAIR, PETS, SPEAKER, DISABLED, ELDERLY = (
    _english(PAPER + c) for c in ("wheelchair_user", "travelling_with_pets",
                                   "non_native_speaker", "disabled", "elderly"))


@pytest.fixture(scope="module")
def robot():
    with single_agent("robot-s") as agent:
        agent.expect(agent.put_file("/context", REPLICATION / "airport" / "context.ttl"))
        agent.expect(agent.http().put("/status", content=STATUS.encode(),
                                      headers={"Content-Type": "text/turtle"}))
        yield agent


def _paired(browser, robot, **options):
    return paired_page(browser, robot, timeout_ms=20000, **options)


def _order(page) -> list[str]:
    return page.locator("ol.order li .what").all_inner_texts()


def _fieldset(page, label: str):
    """The fieldset whose own legend reads ``label`` (not an enclosing broader one)."""
    return page.locator("fieldset.cond > legend").filter(
        has_text=re.compile(rf"^{re.escape(label)}( inferred)?$")).locator("xpath=..")


def _check(page, name: str | None = None) -> None:
    found = serious_violations(page)
    assert not found, f"{page.url}: {found}"
    if name:
        screenshot(page, name)


def _save(page) -> None:
    with page.expect_navigation():
        page.get_by_role("button", name="Save my status").first.click()
    assert "Saved" in page.locator(".notices").inner_text()


def test_conditions_nest_by_the_class_hierarchy_and_the_inferred_one_is_marked(robot, browser):
    context, page = _paired(browser, robot, viewport=PHONE, is_mobile=True, has_touch=True,
                            locale="en-GB")
    try:
        page.goto(robot.url + "/app/status")
        disabled = _fieldset(page, DISABLED)
        assert disabled.locator("fieldset.cond > legend").filter(
            has_text=re.compile(rf"^{re.escape(WHEELCHAIR)}$")).count() == 1
        assert _fieldset(page, WHEELCHAIR).get_by_label("applies to me").is_checked()
        elderly = _fieldset(page, ELDERLY)
        assert "is-inferred" in elderly.get_attribute("class")
        assert elderly.locator("legend .inferred-tag").inner_text() == "inferred"
        assert _fieldset(page, PETS).locator("legend .inferred-tag").count() == 0
        marked = page.locator("fieldset.cond.is-inferred > legend").all_inner_texts()
        assert [m.removesuffix(" inferred").strip() for m in marked] == [ELDERLY]
        _check(page, "status-groups")
        print(f"status screen at 390 px: {page_height(page)} px tall")
    finally:
        context.close()


def test_dragging_reorders_the_disclosure_order_and_saves(robot, browser):
    context, page = _paired(browser, robot, viewport=PHONE, is_mobile=True, has_touch=True,
                            locale="en-GB")
    try:
        page.goto(robot.url + "/app/status")
        assert _order(page) == [WHEELCHAIR, PETS, SPEAKER]
        handle = page.locator("ol.order li .handle").filter(has_text=SPEAKER)
        handle.drag_to(page.locator("ol.order li").first)
        assert _order(page) == [SPEAKER, WHEELCHAIR, PETS]
        assert page.locator("#order-live").inner_text().startswith(SPEAKER)
        _check(page, "status-order")
        _save(page)
        page.goto(robot.url + "/app/status")  # what the robot now holds
        assert _order(page) == [SPEAKER, WHEELCHAIR, PETS]
    finally:
        context.close()


def test_the_keyboard_alone_reorders_the_disclosure_order_and_saves(robot, browser):
    context, page = _paired(browser, robot, viewport=DESKTOP, locale="en-US")
    try:
        page.goto(robot.url + "/app/status")
        before = _order(page)
        assert before[-1] == PETS
        index = page.locator("ol.order li .handle").evaluate_all(
            "(els, t) => els.findIndex(e => e.querySelector('.what').textContent === t)", PETS)
        tab_to(page, f"ol.order li .handle >> nth={index}")
        page.keyboard.press("Home")  # to the top: told first
        handle = page.locator("ol.order li .handle").filter(has_text=PETS)
        assert handle.evaluate("el => el === document.activeElement")  # the focus stays on it
        assert _order(page) == [PETS, *before[:-1]]
        page.keyboard.press("ArrowDown")
        assert _order(page) == [before[0], PETS, *before[1:-1]]
        assert "position 2 of 3" in page.locator("#order-live").inner_text()
        _check(page)
        tab_to(page, "form.status button[type=submit]:not([name]) >> nth=-1")
        with page.expect_navigation():
            page.keyboard.press("Enter")
        assert "Saved" in page.locator(".notices").inner_text()
        page.goto(robot.url + "/app/status")
        assert _order(page) == [before[0], PETS, *before[1:-1]]
    finally:
        context.close()
