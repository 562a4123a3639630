"""RobEthiApp in a real headless Chromium, against two real agent processes.

Alice uses a phone (390×844, pointer), Bob a desktop browser driven by the
keyboard only. They pair with their robots, set their profiles and statuses
through the pages, Bob enters his trip and sees the rule infer his boarding
emergency, Alice's robot negotiates the elevator with Bob's, and both
browsers show the outcome and the rounds the CLI computes for the same
inputs (the CLI runs in the test on the profiles exported from the app).
Then the refusals: a reused and an expired pairing code, an out-of-scale
grade, a form without its CSRF token, a session on the wrong robot; and
"delete everything", checked through the operator's API. axe-core runs on
every screen (no serious or critical violation); the phone screenshots are
taken only with ``$ROBETHICHOR_SCREENSHOTS`` set (``docs/app`` refreshes the
docs' ones).

The tests of this module share the two robots and the two browsers and run
in order, as one story.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from datetime import datetime, timedelta
from pathlib import Path

import httpx
import pytest
from agent_support import REPLICATION, agent_pair, persona_file
from app_support import (
    DESKTOP,
    PHONE,
    drag_card,
    require_chromium,
    screenshot,
    serious_violations,
    tab_to,
    wait_until,
)

from robethichor.app import cookie_name
from robethichor.ontology import load_domain

pytestmark = [pytest.mark.slow, pytest.mark.network]

require_chromium()

PAPER = "https://w3id.org/robethichor/paper#"
AIR = "https://w3id.org/robethichor/airport#"
CODE_TTL = 6  # seconds: the robots of this module are started with this pairing code lifetime
AIRPORT_CONTEXT = REPLICATION / "airport" / "context.ttl"
LABELS = load_domain().labels
STATE: dict = {}  # what the story's steps hand to the next ones


@pytest.fixture(scope="module")
def robots():
    previous = os.environ.get("ROBETHICHOR_PAIRING_TTL")
    os.environ["ROBETHICHOR_PAIRING_TTL"] = str(CODE_TTL)
    try:
        with agent_pair(("robot-a", "robot-b")) as (a, b):
            for robot in (a, b):  # what each robot's own sensors say: it is at the airport
                robot.expect(robot.put_file("/context", AIRPORT_CONTEXT))
            yield a, b
    finally:
        if previous is None:
            os.environ.pop("ROBETHICHOR_PAIRING_TTL", None)
        else:
            os.environ["ROBETHICHOR_PAIRING_TTL"] = previous


@pytest.fixture(scope="module")
def alice(browser):
    context = browser.new_context(viewport=PHONE, is_mobile=True, has_touch=True,
                                  locale="en-GB", accept_downloads=True)
    context.set_default_timeout(15000)
    try:
        yield context.new_page()
    finally:
        context.close()


@pytest.fixture(scope="module")
def bob(browser):
    context = browser.new_context(viewport=DESKTOP, locale="en-US", accept_downloads=True)
    context.set_default_timeout(15000)
    try:
        yield context.new_page()
    finally:
        context.close()


def _pairing(robot) -> dict:
    return robot.expect(robot.http().get("/pairing"))


def _screen(page, name: str | None, robot) -> None:
    """axe on the current page (0 serious/critical), no operator token, no IRI; a screenshot
    (when asked for, see ``app_support.SCREENSHOTS``)."""
    found = serious_violations(page)
    assert not found, f"{page.url}: {found}"
    html = page.content()
    assert robot.token not in html
    visible = page.locator("body").inner_text()
    assert "https://w3id.org" not in visible and "urn:robethichor" not in visible, page.url
    assert not re.search(r"\b(re|paper|air|hos|xsd):[A-Za-z]", visible), page.url
    if name is not None:
        screenshot(page, name)


def _fieldset(page, iri: str):
    label = LABELS[iri]
    # Its own legend: a broader condition's fieldset encloses its narrower ones.
    return page.locator("fieldset.cond > legend").filter(
        has_text=re.compile(rf"^{re.escape(label)}\b")).locator("xpath=..")


def _submit(page, button) -> None:
    """Click a button that posts its form, and wait for the answer page."""
    with page.expect_navigation():
        button.click()


def _click_nav(page, name: str) -> None:
    with page.expect_navigation():
        page.get_by_role("navigation").get_by_role("link", name=name).click()


# -- 1. pairing ---------------------------------------------------------------------------


def test_pairing_opens_a_strict_httponly_session_and_a_code_works_once(robots, browser, alice):
    robot_a, _ = robots
    # The operator's endpoint needs the operator's token.
    assert httpx.get(robot_a.url + "/pairing", timeout=10).status_code == 401
    wrong = {"Authorization": "Bearer not-the-token-at-all"}
    assert httpx.get(robot_a.url + "/pairing", headers=wrong, timeout=10).status_code == 401
    # The agent printed a pairing URL and its QR code when it started (its log is stderr).
    log = robot_a.log_text()
    assert "RobEthiApp: pair a phone with robot-a within" in log
    assert f"{robot_a.url}/app/pair?code=" in log and "\u2588" in log
    # Left unused until it expires: the story's last step tries it, past its lifetime by
    # then (its steps take longer than CODE_TTL), so nothing waits for it to expire.
    STATE["late_code"] = (_pairing(robot_a)["url"], time.monotonic())
    shown = _pairing(robot_a)["url"]  # opened (which does not use it up) for axe and a picture
    pairing = _pairing(robot_a)
    assert pairing["svg"].lstrip().startswith("<svg") and pairing["expires_in"] == CODE_TTL
    assert pairing["url"].startswith(robot_a.url + "/app/pair?code=")
    alice.goto(pairing["url"])
    _submit(alice, alice.get_by_role("button", name="Pair this browser"))
    alice.wait_for_url(robot_a.url + "/app/")
    cookies = {c["name"]: c for c in alice.context.cookies()}
    session = cookies[cookie_name("robot-a")]
    assert session["httpOnly"] is True and session["sameSite"] == "Strict"
    assert session["path"] == "/app"
    assert "it needs: your ethical profile, your status." in alice.locator("main").inner_text()
    _screen(alice, "home", robot_a)

    other = browser.new_context(viewport=PHONE)
    try:
        page = other.new_page()
        response = page.goto(pairing["url"])  # the same code again: used up
        assert response.status == 400
        assert "already used or it expired" in page.locator("main").inner_text()
        _screen(page, "pair-refused", robot_a)
        page.goto(shown)
        _screen(page, "pair", robot_a)
    finally:
        other.close()


def test_bob_pairs_with_the_keyboard(robots, bob):
    _, robot_b = robots
    bob.goto(_pairing(robot_b)["url"])
    tab_to(bob, "button[type=submit]")
    # WCAG 2.4.7: the focused control shows a visible outline.
    outline = bob.evaluate("() => { const s = getComputedStyle(document.activeElement);"
                           " return [s.outlineStyle, parseFloat(s.outlineWidth)]; }")
    assert outline[0] != "none" and outline[1] >= 2
    bob.keyboard.press("Enter")
    bob.wait_for_url(robot_b.url + "/app/")
    assert "Your robot" in bob.locator("h1").inner_text()


# -- 2. profiles and statuses through the pages -------------------------------------------


def test_alice_imports_adjusts_and_exports_her_profile(robots, alice, tmp_path_factory):
    robot_a, _ = robots
    _click_nav(alice, "My ethical profile")
    alice.set_input_files("#file", str(persona_file("A", "ethic_profiles.ttl")))
    _submit(alice, alice.get_by_role("button", name="Import"))
    assert "Saved" in alice.locator(".notices").inner_text()
    # The robot is at the airport: its card screen opens there. The phone drags a card.
    assert alice.locator("#place-h").inner_text() == "At the airport"
    drag_card(alice, "Give precedence to the elderly", 5)
    _submit(alice, alice.get_by_role("button", name="Save my profile"))
    assert "Saved" in alice.locator(".notices").inner_text()
    _screen(alice, "profile", robot_a)
    folder = tmp_path_factory.mktemp("exported")
    with alice.expect_download() as download:
        alice.get_by_role("link", name=re.compile("as Turtle")).click()
    path = folder / "alice_profile.ttl"
    download.value.save_as(path)
    assert "gradeValue 5" in path.read_text() or "re:gradeValue 5" in path.read_text()
    with alice.expect_download() as download:
        alice.get_by_role("link", name=re.compile("paper's JSON")).click()
    exported = folder / "ethic_profiles.json"
    download.value.save_as(exported)
    legacy = json.loads(exported.read_text())
    assert legacy["airport"]["d3"] == 5
    # The paper's JSON goes back in as it came out.
    alice.set_input_files("#file", str(exported))
    _submit(alice, alice.get_by_role("button", name="Import"))
    assert "Saved" in alice.locator(".notices").inner_text()
    assert alice.get_by_label("Give precedence to the elderly").input_value() == "5"
    STATE["alice_profile"] = path


def test_alice_sets_her_status_and_its_disclosure_order(robots, alice):
    robot_a, _ = robots
    _click_nav(alice, "My status now")
    _fieldset(alice, PAPER + "is_lost").get_by_label("applies to me").check()
    pets = _fieldset(alice, PAPER + "travelling_with_pets")
    pets.get_by_label("applies to me").check()
    _submit(alice, alice.get_by_role("button", name="Save my status").first)
    assert "Saved" in alice.locator(".notices").inner_text()
    order = alice.locator("ol.order li .name")
    assert order.all_inner_texts() == ["lost", "travelling with pets"]
    _submit(alice, alice.get_by_role("button", name="Move travelling with pets up"))
    assert alice.locator("ol.order li .name").all_inner_texts() == [
        "travelling with pets", "lost"]
    _fieldset(alice, PAPER + "is_lost").get_by_label("may be told to other robots").uncheck()
    _submit(alice, alice.get_by_role("button", name="Save my status").first)
    assert "private" in alice.locator("ol.order li").nth(1).inner_text()
    _screen(alice, "status", robot_a)
    STATE["alice_status"] = [("travelling_with_pets", 1, True), ("is_lost", 2, False)]


def test_bob_sets_profile_status_and_trip_with_the_keyboard(robots, bob):
    _, robot_b = robots
    bob.goto(robot_b.url + "/app/profile")
    # Choosing a file opens the system's file dialog; playwright fills it, the rest is keys.
    bob.set_input_files("#file", str(persona_file("B", "ethic_profiles.ttl")))
    tab_to(bob, "form[action='/app/profile/import'] button")
    with bob.expect_navigation():
        bob.keyboard.press("Enter")
    assert "Saved" in bob.locator(".notices").inner_text()
    _screen(bob, None, robot_b)

    tab_to(bob, "nav a[href='/app/status']")
    bob.keyboard.press("Enter")
    bob.wait_for_url(robot_b.url + "/app/status")
    box = _fieldset(bob, PAPER + "non_native_speaker").get_by_label("applies to me")
    tab_to(bob, f"#{box.get_attribute('id')}")
    bob.keyboard.press("Space")
    tab_to(bob, "form.status > p:last-child button")
    with bob.expect_navigation():
        bob.keyboard.press("Enter")
    assert "Saved" in bob.locator(".notices").inner_text()

    tab_to(bob, "nav a[href='/app/trip']")
    bob.keyboard.press("Enter")
    bob.wait_for_url(robot_b.url + "/app/trip")
    now = datetime.now().astimezone()
    boarding = now + timedelta(minutes=10)
    departure = now + timedelta(minutes=50)  # boarding is near; the flight not within 45 min
    for label, moment in (("boarding time", boarding), ("flight departure time", departure)):
        field = bob.get_by_label(label, exact=True)
        tab_to(bob, f"#{field.get_attribute('id')}")
        bob.keyboard.type(moment.strftime("%m%d%Y"))
        bob.keyboard.press("Tab")
        bob.keyboard.type(moment.strftime("%I%M%p"))
        assert field.input_value() == moment.strftime("%Y-%m-%dT%H:%M")
    gate = bob.get_by_label("flight gate", exact=True)
    tab_to(bob, f"#{gate.get_attribute('id')}")
    bob.keyboard.type("42")
    changed = bob.get_by_label("gate changed", exact=True)
    tab_to(bob, f"#{changed.get_attribute('id')}")
    bob.keyboard.press("Space")
    tab_to(bob, "button[value=save]")
    with bob.expect_navigation():
        bob.keyboard.press("Enter")
    assert "Saved" in bob.locator(".notices").inner_text()
    inferred = bob.locator("ul.inferred-list").inner_text()
    assert "boarding emergency" in inferred and "rushing" not in inferred
    _screen(bob, None, robot_b)

    tab_to(bob, "nav a[href='/app/status']")
    bob.keyboard.press("Enter")
    bob.wait_for_url(robot_b.url + "/app/status")
    note = _fieldset(bob, AIR + "boarding_emergency").locator(".inferred").inner_text()
    assert "boarding emergency" in note
    assert _fieldset(bob, AIR + "boarding_emergency").get_by_label(
        "No, this does not apply to me").count() == 1
    _screen(bob, None, robot_b)
    context = robot_b.expect(robot_b.http().get("/context"))
    assert any("boarding_emergency" in i for i in context["inferences"])
    STATE["bob_status"] = [("non_native_speaker", 1, True)]


def test_the_robot_explains_what_it_knows(robots, alice, bob):
    robot_a, robot_b = robots
    _click_nav(alice, "What the robot knows")
    text = alice.locator("main").inner_text()
    assert "airport: the robot was told so." in text
    assert "Your grades for airport apply" in text
    assert alice.locator("figure.weight").count() == 2  # lost, travelling with pets
    assert alice.locator("svg.bar rect").count() > 0
    _screen(alice, "knows", robot_a)
    tab_to(bob, "nav a[href='/app/knows']")
    bob.keyboard.press("Enter")
    bob.wait_for_url(robot_b.url + "/app/knows")
    weights = bob.locator("figure.weight").all_inner_texts()
    assert any("boarding emergency" in w and "inferred by" in w for w in weights)
    _screen(bob, None, robot_b)


def test_alice_enters_no_trip_and_sees_the_trip_screen(robots, alice):
    robot_a, _ = robots
    _click_nav(alice, "My trip")
    assert alice.get_by_label("gate changed", exact=True).count() == 1
    alice.get_by_label("Boarding pass barcode text (optional)").fill(
        "M1ROSSI/ALICE         EABC123 FCOLHRAZ 0204 152Y012C0042 100")
    _submit(alice, alice.get_by_role("button", name="Read the boarding pass"))
    assert "Flight AZ 204 from FCO to LHR" in alice.locator("main").inner_text()
    _screen(alice, "trip", robot_a)


# -- 3. the negotiation, in both browsers, against the CLI --------------------------------


def _status_file(path: Path, conditions: list[tuple[str, int, bool]], extra: str = "") -> Path:
    lines = ["@prefix re: <https://w3id.org/robethichor/core#> .",
             "@prefix paper: <https://w3id.org/robethichor/paper#> .",
             "@prefix air: <https://w3id.org/robethichor/airport#> .",
             "<urn:t:status> a re:UserStatus ; re:statusOf <urn:t:user> .",
             "<urn:t:user> a re:User ."]
    for name, order, disclosable in conditions:
        prefix = "air" if name == "boarding_emergency" else "paper"
        lines.append(f"<urn:t:status> re:hasAssertion <urn:t:{name}> . <urn:t:{name}> a "
                     f"re:ConditionAssertion ; re:condition {prefix}:{name} ; re:disclosureOrder "
                     f"{order} ; re:disclosable {'true' if disclosable else 'false'} .")
    path.write_text("\n".join(lines) + extra + "\n")
    return path


def test_the_negotiation_shows_the_cli_outcome_in_both_browsers(robots, alice, bob,
                                                                  tmp_path_factory):
    robot_a, robot_b = robots
    tab_to(bob, "nav a[href='/app/negotiations']")
    bob.keyboard.press("Enter")
    bob.wait_for_url(robot_b.url + "/app/negotiations")
    assert bob.locator("article.negotiation").count() == 0
    _click_nav(alice, "My negotiations")
    alice.get_by_label("Other robot").select_option("robot-b")
    alice.get_by_label("What for").select_option("elevator")
    _submit(alice, alice.get_by_role("button", name="Negotiate now"))
    alice.wait_for_url(robot_a.url + "/app/negotiations")
    mine = alice.locator("article.negotiation")
    assert mine.count() == 1
    theirs = bob.locator("article.negotiation")
    theirs.wait_for(timeout=15000)  # the page is live: Bob's browser shows it without a reload

    records = robot_a.expect(robot_a.http().get("/negotiations"))["negotiations"]
    nid = records[0]["id"]
    record_a = robot_a.expect(robot_a.http().get(f"/negotiations/{nid}"))
    record_b = wait_until(lambda: robot_b.http().get(f"/negotiations/{nid}").json()
                          if robot_b.http().get(f"/negotiations/{nid}").status_code == 200
                          else None, timeout=15, what="Bob's record")

    # The CLI on the same inputs: the profiles the app exports, the statuses set in the
    # pages (Bob's boarding emergency as the rule inferred it: disclosable, after his own).
    folder = tmp_path_factory.mktemp("cli")
    bob_profile = folder / "bob_profile.ttl"
    bob_profile.write_text(robot_b_profile(bob))
    alice_status = _status_file(folder / "alice_status.ttl", STATE["alice_status"])
    bob_status = _status_file(folder / "bob_status.ttl",
                              [*STATE["bob_status"], ("boarding_emergency", 2, True)])
    first = "1" if record_a["starter"] == "robot-a" else "2"
    run = subprocess.run(
        [sys.executable, "-m", "robethichor", "negotiate", "--context", str(AIRPORT_CONTEXT),
         "--user", str(STATE["alice_profile"]), str(alice_status),
         "--user", str(bob_profile), str(bob_status), "--first", first, "--json"],
        capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    cli = json.loads(run.stdout)
    if cli["agreement"]:
        expected = {"robot-a": "winner" if cli["winner"] == 1 else "loser",
                    "robot-b": "loser" if cli["winner"] == 1 else "winner"}
    else:
        expected = {"robot-a": "no-agreement", "robot-b": "no-agreement"}
    sender = {name: cli["parties"][k] for k, name in enumerate(("robot-a", "robot-b"))}

    for name, page, record in (("robot-a", alice, record_a), ("robot-b", bob, record_b)):
        article = page.locator("article.negotiation").first
        assert record["outcome"] == expected[name]
        assert article.get_attribute("data-outcome") == expected[name]
        assert record["rounds"] == cli["rounds"]
        assert article.locator(".rounds").inner_text() == str(cli["rounds"])
        assert article.locator(".explanation").inner_text() == record["explanation"]
        summary = article.locator(".summary").inner_text()
        assert f"{cli['rounds']} rounds" in summary
        assert ("you go first" in summary) == (expected[name] == "winner")
        if not cli["agreement"]:  # both accounts say the same: no agreement after N rounds
            assert f"No agreement after {cli['rounds']} rounds" in cli["explanation"]
            assert f"No agreement after {cli['rounds']} rounds" in record["explanation"]
        disclosed = [LABELS[t] for e in cli["transcript"] if e["sender"] == sender[name]
                     and e["kind"] == "offer" for t in e.get("disclosed", ())]
        shown = article.locator(".disclosed").inner_text()
        assert shown == (", ".join(disclosed) if disclosed else "nothing")
    # Only the user's own disclosures: what the peer disclosed never appears on a page.
    alice_text = alice.locator("main").inner_text()
    assert "non-native speaker" not in alice_text and "boarding emergency" not in alice_text
    assert "travelling with pets" not in bob.locator("main").inner_text()
    _screen(alice, "negotiations", robot_a)
    _screen(bob, None, robot_b)


def robot_b_profile(bob) -> str:
    """Bob's profile as his app exports it (fetched with his session, in his browser)."""
    response = bob.request.get(bob.url.split("/app/")[0] + "/app/profile.ttl")
    assert response.status == 200
    return response.text()


# -- 4. refusals ----------------------------------------------------------------------------


def test_an_out_of_scale_grade_or_a_broken_file_is_refused(robots, alice, tmp_path_factory):
    robot_a, _ = robots
    before = robot_a.expect(robot_a.http().get("/profile/active"))["active"]
    _click_nav(alice, "My ethical profile")
    select = alice.get_by_label("Give precedence to the elderly")
    select.evaluate("el => { const o = new Option('9', '9'); el.add(o); el.value = '9'; }")
    _submit(alice, alice.get_by_role("button", name="Save my profile"))
    field = alice.locator("li.card.invalid")
    assert field.count() == 1
    assert field.locator("select").get_attribute("aria-invalid") == "true"
    error = field.locator(".error").inner_text()
    assert "Not accepted" in error and "0 to 5" in error and "9" in error
    assert "Not saved" in alice.get_by_role("alert").inner_text()
    link = alice.get_by_role("alert").get_by_role("link")  # the summary leads to the control
    assert link.get_attribute("href") == "#" + field.locator("select").get_attribute("id")
    assert "Give precedence to the elderly (airport)" in link.inner_text()
    _screen(alice, "profile-refused", robot_a)
    after = robot_a.expect(robot_a.http().get("/profile/active"))["active"]
    assert after == before  # the previous profile stays in force
    broken = tmp_path_factory.mktemp("broken") / "profile.ttl"
    broken.write_text("@prefix re: <https://w3id.org/robethichor/core#> .\nthis is not Turtle\n")
    alice.goto(robot_a.url + "/app/profile")
    alice.set_input_files("#file", str(broken))
    _submit(alice, alice.get_by_role("button", name="Import"))
    assert "profile.ttl, line 2: malformed turtle" in alice.get_by_role("alert").inner_text()
    assert robot_a.expect(robot_a.http().get("/profile/active"))["active"] == before
    alice.goto(robot_a.url + "/app/profile")  # not reload(): that would post the form again
    assert alice.get_by_label("Give precedence to the elderly").input_value() == "5"


def test_a_form_without_its_csrf_token_is_refused(robots, alice):
    robot_a, _ = robots
    before = robot_a.expect(robot_a.http().get("/context"))
    _click_nav(alice, "My status now")
    alice.locator("form.status input[name=csrf]").evaluate("el => el.remove()")
    _fieldset(alice, PAPER + "elderly").get_by_label("applies to me").check()
    with alice.expect_response(lambda r: r.request.method == "POST") as posted:
        _submit(alice, alice.get_by_role("button", name="Save my status").first)
    assert posted.value.status == 403
    assert "refused" in alice.locator("main").inner_text()
    after = robot_a.expect(robot_a.http().get("/context"))
    assert after["version"] == before["version"]
    alice.goto(robot_a.url + "/app/status")
    assert not _fieldset(alice, PAPER + "elderly").get_by_label("applies to me").is_checked()


def test_a_session_cannot_read_or_change_another_robots_user(robots, alice):
    robot_a, robot_b = robots
    before = robot_b.expect(robot_b.http().get("/context"))
    response = alice.goto(robot_b.url + "/app/status")
    assert response.status == 401
    assert "not paired" in alice.locator("main").inner_text()
    assert "non-native speaker" not in alice.content()
    # Alice's session id presented as a session of Bob's robot opens nothing either.
    sid = next(c["value"] for c in alice.context.cookies() if c["name"] == cookie_name("robot-a"))
    alice.context.add_cookies([{"name": cookie_name("robot-b"), "value": sid,
                                "url": robot_b.url + "/app/"}])
    assert alice.goto(robot_b.url + "/app/profile").status == 401
    alice.goto(robot_a.url + "/app/status")
    csrf = alice.locator("form.status input[name=csrf]").input_value()
    # A form on Alice's page cannot even target Bob's robot (CSP form-action 'self'); a
    # request with Alice's cookies and her CSRF token is refused as unpaired.
    posted = alice.request.post(robot_b.url + "/app/status", form={"csrf": csrf, "h-0": "on"},
                                max_redirects=0)
    assert posted.status == 401 and "not paired" in posted.text()
    after = robot_b.expect(robot_b.http().get("/context"))
    assert after["version"] == before["version"]
    alice.context.clear_cookies(name=cookie_name("robot-b"))


def test_a_pairing_code_past_its_lifetime_is_refused(robots, browser):
    robot_a, _ = robots
    late, issued = STATE["late_code"]
    # Waits only if the story ran faster than the code's lifetime (it never has). Before
    # "delete everything", so that cannot be why the code is refused.
    time.sleep(max(0.0, issued + CODE_TTL + 0.5 - time.monotonic()))
    other = browser.new_context(viewport=PHONE)
    try:
        page = other.new_page()
        response = page.goto(late)
        assert response.status == 400
        assert "already used or it expired" in page.locator("main").inner_text()
        assert not page.get_by_role("button", name="Pair this browser").count()
        assert cookie_name("robot-a") not in {c["name"] for c in other.cookies()}
    finally:
        other.close()


# -- 5. privacy -----------------------------------------------------------------------------


def test_delete_everything_leaves_nothing(robots, alice):
    robot_a, robot_b = robots
    alice.goto(robot_a.url + "/app/privacy")
    assert "grades for" in alice.locator("#stored-profile").inner_text()
    assert "Negotiations: 1" in alice.locator("#stored-history").inner_text()
    _screen(alice, "privacy", robot_a)
    _submit(alice, alice.get_by_role("button", name="Delete everything"))
    assert "Tick the box" in alice.get_by_role("alert").inner_text()
    assert robot_a.expect(robot_a.http().get("/profile/active"))["active"] is not None
    alice.get_by_label(re.compile("Yes, delete my profile")).check()
    _submit(alice, alice.get_by_role("button", name="Delete everything"))
    assert "deleted" in alice.locator("main").inner_text()
    _screen(alice, "deleted", robot_a)

    active = robot_a.expect(robot_a.http().get("/profile/active"))
    assert active["active"] is None and {"profile", "status"} <= set(active["missing"])
    assert robot_a.expect(robot_a.http().get("/negotiations"))["negotiations"] == []
    has = robot_a.expect(robot_a.http().get("/context"))["has"]
    assert has["status"] is False and has["observations"] is False
    nid = robot_b.expect(robot_b.http().get("/negotiations"))["negotiations"][0]["id"]
    assert robot_a.http().get(f"/negotiations/{nid}").status_code == 404
    assert alice.goto(robot_a.url + "/app/").status == 401  # every session ended
    # Bob's robot keeps Bob's data: deleting is per robot.
    assert robot_b.expect(robot_b.http().get("/profile/active"))["active"] is not None


def test_bob_says_no_to_an_inferred_condition_then_unpairs(robots, bob):
    _, robot_b = robots
    bob.goto(robot_b.url + "/app/status")
    emergency = _fieldset(bob, AIR + "boarding_emergency")
    emergency.get_by_label("No, this does not apply to me").check()
    _submit(bob, bob.get_by_role("button", name="Save my status").first)
    assert "Saved" in bob.locator(".notices").inner_text()
    assert "You said no" in _fieldset(bob, AIR + "boarding_emergency").inner_text()
    context = robot_b.expect(robot_b.http().get("/context"))
    assert not any("boarding_emergency" in i for i in context["inferences"])
    # Bob asks for the elevator himself, by keyboard. Alice's robot forgot her and cannot
    # negotiate any more, so Bob's robot never proceeds on this one.
    tab_to(bob, "nav a[href='/app/negotiations']")
    bob.keyboard.press("Enter")
    bob.wait_for_url(robot_b.url + "/app/negotiations")
    tab_to(bob, "form[action='/app/negotiations'] button")
    with bob.expect_navigation(timeout=30000):
        bob.keyboard.press("Enter")
    assert bob.locator("article.negotiation").count() == 2
    newest = bob.locator("article.negotiation").first
    assert newest.locator(".decision").inner_text().startswith("it waits")
    bob.goto(robot_b.url + "/app/")
    bob.get_by_label("Language").select_option("it")
    _submit(bob, bob.get_by_role("button", name="Change language"))
    assert bob.locator("h1").inner_text() == "Il tuo robot"
    assert bob.locator("html").get_attribute("lang") == "it"
    _screen(bob, None, robot_b)
    sid = next(c["value"] for c in bob.context.cookies() if c["name"] == cookie_name("robot-b"))
    _submit(bob, bob.get_by_role("button", name="Dissocia questo browser"))
    assert "non è più associato" in bob.locator("main").inner_text()
    assert cookie_name("robot-b") not in {c["name"] for c in bob.context.cookies()}
    replay = bob.request.get(robot_b.url + "/app/status",
                             headers={"Cookie": f"{cookie_name('robot-b')}={sid}"})
    assert replay.status == 401  # the session is gone, not only the cookie
