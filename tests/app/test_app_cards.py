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
    card_handle,
    drag_card,
    page_height,
    paired_page,
    require_chromium,
    screenshot,
    serious_violations,
    tab_to,
)
from rdflib import Graph, URIRef

from robethichor.app._dilemmas import Dilemmas
from robethichor.app._terms import DomainTerms
from robethichor.ontology import RE, load_domain

pytestmark = [pytest.mark.slow, pytest.mark.network]

require_chromium()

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


def _paired(browser, robot, **options):
    return paired_page(browser, robot, timeout_ms=15000, **options)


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
        screenshot(page, name)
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
    tab_to(desktop, "form.sorter button[type=submit]:not([formaction])")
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


# -- the questionnaire --------------------------------------------------------------------

DILEMMAS = Dilemmas(TERMS)
WHO = {DILEMMAS.who(i, "en"): i for i in range(len(DILEMMAS.items))}


def _side(text: str) -> list[int]:
    return [WHO[w] for w in text.removeprefix("A person: ").split(" · ")]


def _answer_as(page, truth: dict[str, int]) -> tuple[list[int], list[int], int]:
    """Click the answer ``truth`` (disposition -> grade) gives to the dilemma on screen."""
    grade = [truth.get(TERMS.dispositions[DILEMMAS.items[i]], 0) for i in range(len(WHO))]
    choices = page.locator("button.choice")
    shown = choices.all_inner_texts()  # one look at the loaded page, not one a button
    left, right = _side(shown[0]), _side(shown[2])
    diff = sum(grade[i] for i in left) - sum(grade[i] for i in right)
    choice = 1 if diff > 0 else -1 if diff < 0 else 0
    with page.expect_navigation():
        choices.nth({1: 0, 0: 1, -1: 2}[choice]).click()
    return left, right, choice


def test_the_questionnaire_sorts_the_cards_from_dilemmas_and_the_draft_saves(robot, phone):
    phone.goto(robot.url + "/app/profile")
    _place(phone, TERMS.label(HOS + "Hospital"))
    with phone.expect_navigation():
        phone.get_by_role("link", name=re.compile("Rather answer a few dilemmas")).click()
    assert phone.get_by_role("group", name="Who should go first?").count() == 1
    _check(phone, "ask")
    truth = _persona_a(HOS + "Hospital")
    given = []
    while "/app/profile/ask" in phone.url:
        assert len(given) < 30, "more than 30 questions"
        given.append(_answer_as(phone, truth))
    assert "Sorted from your" in phone.locator("main").inner_text()
    assert 1 <= len(given) <= 30
    drafted = {}
    for level in phone.locator("section.level").all():
        value = level.get_attribute("data-level")
        for text in level.locator(".what").all_inner_texts():
            drafted[text] = int(value) if value else None
    grade = [drafted[TERMS.description(TERMS.dispositions[i])] or 0 for i in DILEMMAS.items]
    for left, right, choice in given:  # the draft agrees with every answer the user gave
        diff = sum(grade[i] for i in left) - sum(grade[i] for i in right)
        assert (diff > 0, diff == 0, diff < 0) == (choice > 0, choice == 0, choice < 0)
    _check(phone, "profile-drafted")
    # The user adjusts one card, then saves: the robot holds the draft with that change.
    first = TERMS.dispositions[DILEMMAS.items[0]]
    moved = 0 if grade[0] != 0 else 1
    drag_card(phone, TERMS.description(first), moved)
    with phone.expect_navigation():
        phone.get_by_role("button", name="Save my profile").click()
    saved = _saved(phone, HOS + "Hospital")
    expected = {TERMS.dispositions[i]: g for i, g in zip(DILEMMAS.items, grade, strict=True)}
    assert saved == {**expected, first: moved}


def test_contradicting_answers_are_shown_and_can_be_answered_again(robot, phone):
    phone.goto(robot.url + "/app/profile/ask")
    # As if the user had said: the first before the second, the second before the third,
    # and the third before the first.
    cycle = "0_1_1~1_2_1~0_2_-1"
    form = phone.locator("form.ask")
    form.locator("input[name=answers]").evaluate("(el, v) => { el.value = v; }", cycle)
    form.locator("input[name=question]").evaluate("el => { el.value = '3_4_0'; }")
    with phone.expect_navigation():
        phone.get_by_role("button", name="About equal").click()  # the fourth = the fifth
    section = phone.locator("#contradictions")
    assert "Some answers contradict each other" in section.inner_text()
    assert section.locator("li").count() == 3
    names = [DILEMMAS.who(i, "en") for i in range(3)]
    assert f"A person: {names[2]} before A person: {names[0]}" in section.inner_text()
    _check(phone, "ask-contradiction")
    with phone.expect_navigation():
        section.get_by_role("button", name=re.compile(
            rf"Answer again: A person: {re.escape(names[2])} before")).click()
    choices = phone.locator("button.choice").all_inner_texts()
    assert choices[0] == f"A person: {names[0]}" and choices[2] == f"A person: {names[2]}"
    with phone.expect_navigation():
        phone.locator("button.choice").nth(0).click()  # now: the first before the third
    assert phone.locator("#contradictions").count() == 0
    assert "4 answered" in phone.locator("#ask-progress").inner_text()


def test_heights_at_phone_size_are_reported():
    print({k: f"{v} px" for k, v in HEIGHTS.items()})
    assert HEIGHTS["profile"] < 5678  # main 1e89d72: one select per disposition, 5,678 px
