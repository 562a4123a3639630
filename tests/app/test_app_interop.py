"""The negotiations screen says which vocabularies met and what was translated, in Chromium.

Two robots of different vocabularies negotiate over real Zenoh with
examples/interop/ (as tests/agent/test_interop_agents.py starts them): Ada's robot
runs the hospital module 1.0 and Ben's 2.0, both with the 1.0-to-2.0
mapping; Carla's Acme robot asks Dan's (the bundled airport, with Acme's
SSSOM file) about Acme's own lift task. Each user's phone (390x844) must
name both robots' versions in plain words, and Dan's the task his robot read
in its own terms, with the mapping's file and line, in English and in
Italian, and each screen what its own robot speaks; every page axe-clean.
The sentences are written out here, so the test fails if the screen says
anything else.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from agent_support import READY_S, peer_record
from app_support import (
    PHONE,
    paired_page,
    require_chromium,
    screenshot,
    serious_violations,
)

from robethichor.agent import spawn_pair

pytestmark = [pytest.mark.slow, pytest.mark.network]

require_chromium()

INTEROP = Path(__file__).resolve().parents[2] / "examples" / "interop"
USERS = INTEROP / "users"
HOS = "https://w3id.org/robethichor/hospital#"


def _configure(agent, user: str, status: str, context: str) -> None:  # noqa: ANN001
    agent.expect(agent.put_file("/profile", USERS / f"{user}-profile.ttl"))
    agent.expect(agent.put_file("/status", USERS / status))
    agent.expect(agent.put_file("/context", INTEROP / context))


def _negotiations(browser, robot, locale: str):  # noqa: ANN001, ANN202
    """A phone paired with ``robot`` in ``locale``, on the negotiations screen."""
    context, page = paired_page(browser, robot, viewport=PHONE, is_mobile=True,
                                has_touch=True, locale=locale)
    page.goto(robot.url + "/app/negotiations")
    return context, page


def _shown(page, record_id: str) -> tuple[list[str], list[str]]:  # noqa: ANN001
    """What the record's vocabulary part says: the version lines and the readings."""
    part = page.locator(f"article[data-id='{record_id}'] .interop")
    return part.locator(".speaks").all_inner_texts(), part.locator(
        ".translations li").all_inner_texts()


def test_both_robots_name_the_hospital_versions_each_speaks(browser):
    args = ["--log-level", "warning", "--mapping", str(INTEROP / "hospital-v1-v2.ttl")]
    a, b = spawn_pair(("ada-robot", "ben-robot"),
                      args=[*args, "--domain", str(INTEROP / "hospital-v1.ttl")],
                      second_args=[*args, "--domain", str(INTEROP / "hospital-v2.ttl")],
                      ready_timeout=READY_S)
    try:
        _configure(a, "ada", "ada-v1.ttl", "context-hospital.ttl")
        _configure(b, "ben", "ben-v2.ttl", "context-hospital.ttl")
        mine = a.expect(a.http().post("/negotiations", json={
            "peer": "ben-robot", "tasks": [HOS + "traverseCorridor", HOS + "accompanyToRoom"]}))
        peer_record(b, mine["id"])
        ada, ada_page = _negotiations(browser, a, "en-GB")
        ben, ben_page = _negotiations(browser, b, "it-IT")
        try:
            # Only what differs is said: the shared core and hospital modules are the same.
            assert _shown(ada_page, mine["id"]) == (
                ["ben-robot speaks hospital 2.0, your robot 1.0."], [])
            assert _shown(ben_page, mine["id"]) == (
                ["ada-robot parla hospital 1.0, il tuo robot 2.0."], [])
            # What each robot speaks itself (/health's ontologies), by the ontologies' labels.
            assert ada_page.locator(".own-vocabulary").inner_text() == (
                "Your robot speaks: interop example: hospital conditions, version 1.0, "
                "RobEthiChor core ontology 0.1.0, RobEthiChor hospital domain 0.1.0, "
                "RobEthiChor paper domain module 0.1.0.")
            assert ben_page.locator(".own-vocabulary").inner_text() == (
                "Il tuo robot parla: interop example: hospital conditions, version 2.0, "
                "ontologia di base di RobEthiChor 0.1.0, dominio ospedale di RobEthiChor 0.1.0, "
                "modulo di dominio dell'articolo RobEthiChor 0.1.0.")
            ada_page.locator(f"article[data-id='{mine['id']}'] .interop summary").click()
            assert "https://example.org/interop/hospital/2.0" in ada_page.locator(
                f"article[data-id='{mine['id']}'] .interop dl").inner_text()
            assert serious_violations(ada_page) == []
            assert serious_violations(ben_page) == []
        finally:
            ada.close()
            ben.close()
    finally:
        a.stop()
        b.stop()


def test_the_vendor_task_dans_robot_read_is_said_in_english_and_in_italian(browser):
    acme = ["--log-level", "warning", "--domain", str(INTEROP / "acme-airport.ttl")]
    ours = ["--log-level", "warning", "--mapping", str(INTEROP / "acme-robethichor.sssom.tsv")]
    a, b = spawn_pair(("carla-robot", "dan-robot"), args=acme, second_args=ours,
                      ready_timeout=READY_S)
    try:
        _configure(a, "carla", "carla-acme.ttl", "context-airport.ttl")
        _configure(b, "dan", "dan-airport.ttl", "context-airport.ttl")
        mine = a.expect(a.http().post("/negotiations", json={
            "peer": "dan-robot", "tasks": ["https://example.org/acme/airport#liftRide"]}))
        peer_record(b, mine["id"])
        for locale, expected in (
            ("en-GB", (["carla-robot also speaks acme airport 3.1, which your robot does not."],
                       ["Your robot read carla-robot's task \u201clift ride\u201d as \u201ctake "
                        "the elevator\u201d (the same meaning, by a mapping in "
                        "acme-robethichor.sssom.tsv, line 16)."])),
            ("it-IT", (["carla-robot parla anche acme airport 3.1, che il tuo robot non "
                        "conosce."],
                       ["Il tuo robot ha letto il compito \u201clift ride\u201d di carla-robot "
                        "come \u201cprendere l'ascensore\u201d (lo stesso significato, secondo "
                        "una corrispondenza in acme-robethichor.sssom.tsv, riga 16)."])),
        ):
            context, page = _negotiations(browser, b, locale)
            try:
                assert _shown(page, mine["id"]) == expected
                assert serious_violations(page) == []
                screenshot(page, f"negotiations-interop-{locale[:2]}")
            finally:
                context.close()
        # Carla's robot read nothing (Dan's robot named the task in Carla's words back).
        carla, page = _negotiations(browser, a, "en-GB")
        try:
            assert _shown(page, mine["id"])[1] == []
        finally:
            carla.close()
    finally:
        a.stop()
        b.stop()
