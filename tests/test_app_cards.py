"""The card screen of RobEthiApp in a real Chromium: sort, don't fill in.

One robot with its app; a phone (390×844, pointer) sorts persona A's airport
grades into the levels by drag, a desktop browser moves a card by the keyboard
alone, and "start from my airport profile" seeds the hospital. Each save is
checked through the operator's API (what the robot's Ethics Manager holds),
so the cards go through the same document and SHACL path as any upload.
axe-core runs on every state of the screen.
"""

from __future__ import annotations

import re

import pytest
from agent_support import REPLICATION, persona_file, single_agent
from app_support import (
    DESKTOP,
    PHONE,
    SCREENSHOTS,
    card_handle,
    chromium_path,
    drag_card,
    page_height,
    serious_violations,
    tab_to,
)
from rdflib import Graph, URIRef

from robethichor.app._terms import DomainTerms
from robethichor.ontology import RE, load_domain

pytestmark = [pytest.mark.slow, pytest.mark.network]

sync_api = pytest.importorskip("playwright.sync_api")
if chromium_path() is None:
    pytest.skip("Debian's chromium is not installed (apt-get install -y chromium)",
                allow_module_level=True)

AIR = "https://w3id.org/robethichor/airport#"
HOS = "https://w3id.org/robethichor/hospital#"
TERMS = DomainTerms(load_domain())
HEIGHTS: dict[str, int] = {}


def _grades(graph: Graph, context_class: str) -> dict[str, int]:
    """disposition -> grade of one context profile in ``graph``."""
    out = {}
    for cp in graph.subjects(RE.forContextClass, URIRef(context_class)):
        for grade in graph.objects(cp, RE.hasGrade):
            out[str(graph.value(grade, RE.gradedDisposition))] = int(
                graph.value(grade, RE.gradeValue))
    return out


def _persona_a(context_class: str) -> dict[str, int]:
    return _grades(Graph().parse(persona_file("A", "ethic_profiles.ttl")), context_class)


def _saved(page, context_class: str) -> dict[str, int]:
    """What the robot now holds, as the app exports it (the user's own session)."""
    response = page.request.get(page.url.split("/app/")[0] + "/app/profile.ttl")
    assert response.status == 200
    return _grades(Graph().parse(data=response.text(), format="turtle"), context_class)


@pytest.fixture(scope="module")
def robot():
    with single_agent("robot-c") as agent:
        agent.expect(agent.put_file("/context", REPLICATION / "airport" / "context.ttl"))
        yield agent


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=chromium_path(),
                                              args=["--no-sandbox"])
        try:
            yield launched
        finally:
            launched.close()


def _paired(browser, robot, **options):
    context = browser.new_context(**options)
    context.set_default_timeout(15000)
    page = context.new_page()
    page.goto(robot.expect(robot.http().get("/pairing"))["url"])
    with page.expect_navigation():
        page.get_by_role("button", name="Pair this browser").click()
    return context, page


@pytest.fixture(scope="module")
def phone(browser, robot):
    context, page = _paired(browser, robot, viewport=PHONE, is_mobile=True, has_touch=True,
                            locale="en-GB")
    try:
        yield page
    finally:
        context.close()


@pytest.fixture(scope="module")
def desktop(browser, robot):
    context, page = _paired(browser, robot, viewport=DESKTOP, locale="en-US")
    try:
        yield page
    finally:
        context.close()


def _check(page, name: str | None = None) -> None:
    found = serious_violations(page)
    assert not found, f"{page.url}: {found}"
    visible = page.locator("body").inner_text()
    assert "https://w3id.org" not in visible
    if name:
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(SCREENSHOTS / f"{name}.png"), full_page=True)
        HEIGHTS[name] = page_height(page)


def _place(page, label: str) -> None:
    places = page.get_by_role("navigation", name="Kinds of place")
    with page.expect_navigation():
        places.get_by_role("link", name=re.compile(rf"^{re.escape(label)}\b")).click()


def test_dragging_the_cards_reproduces_persona_a_airport_profile_in_at_most_18_moves(robot, phone):
    phone.goto(robot.url + "/app/profile")
    _place(phone, TERMS.label(AIR + "Airport"))
    assert phone.locator("section.level.unsorted li.card").count() == len(TERMS.dispositions)
    _check(phone)
    HEIGHTS["profile-empty"] = page_height(phone)
    target = _persona_a(AIR + "Airport")
    moves = 0
    for disposition, grade in sorted(target.items()):
        drag_card(phone, TERMS.description(disposition), grade)
        moves += 1
    assert moves <= 18
    assert phone.locator("section.level.unsorted li.card").count() == 0
    for disposition, grade in target.items():
        level = phone.locator(f"section.level[data-level='{grade}']")
        assert level.locator(".what", has_text=TERMS.description(disposition)).count() == 1
    _check(phone, "profile")
    with phone.expect_navigation():
        phone.get_by_role("button", name="Save my profile").click()
    assert "Saved" in phone.locator(".notices").inner_text()
    assert _saved(phone, AIR + "Airport") == target


def test_the_keyboard_moves_a_card_and_the_move_saves(robot, desktop):
    desktop.goto(robot.url + "/app/profile")
    before = _saved(desktop, AIR + "Airport")
    elderly = next(d for d in TERMS.dispositions if d.endswith("#d3"))
    text = TERMS.description(elderly)
    handle = card_handle(desktop, text)
    tab_to(desktop, "li.card .handle >> nth=" + str(
        desktop.locator("li.card .handle").evaluate_all(
            "(els, t) => els.findIndex(e => e.querySelector('.what').textContent === t)", text)))
    assert handle.evaluate("el => el === document.activeElement")
    start = before[elderly]
    desktop.keyboard.press("ArrowUp")  # one level up: matters more
    assert handle.evaluate("el => el === document.activeElement")  # the focus stays on it
    assert desktop.locator("#sort-live").inner_text().startswith(text)
    assert desktop.locator(f"section.level[data-level='{start + 1}']").locator(
        ".what", has_text=text).count() == 1
    _check(desktop)
    tab_to(desktop, "form.sorter button[type=submit]")
    with desktop.expect_navigation():
        desktop.keyboard.press("Enter")
    assert "Saved" in desktop.locator(".notices").inner_text()
    after = _saved(desktop, AIR + "Airport")
    assert after == {**before, elderly: start + 1}


def test_start_from_my_airport_profile_seeds_the_hospital(robot, phone):
    phone.goto(robot.url + "/app/profile")
    _place(phone, TERMS.label(HOS + "Hospital"))
    assert phone.locator("section.level.unsorted li.card").count() == len(TERMS.dispositions)
    airport = _saved(phone, AIR + "Airport")
    with phone.expect_navigation():
        phone.get_by_role("link", name=re.compile(r"Start from my airport profile")).click()
    assert "Started from your airport profile" in phone.locator("main").inner_text()
    _check(phone, "profile-seeded")
    with phone.expect_navigation():
        phone.get_by_role("button", name="Save my profile").click()
    assert _saved(phone, HOS + "Hospital") == airport
    assert _saved(phone, AIR + "Airport") == airport  # the other place kept its grades


def test_heights_at_phone_size_are_reported():
    print({k: f"{v} px" for k, v in HEIGHTS.items()})
    assert HEIGHTS["profile"] < 5678  # main 1e89d72: one select per disposition, 5,678 px
