"""Every warning of the loaded files reaches the user, and the author's loop has no gaps.

Through the real command line (``robethichor.cli.main``) on real files: a
RobEthiChor-ROS JSON domain whose task lists a disposition twice and whose
condition activates nothing, the bundled paper module without its contended
task, the bundled observations examples, and the agents' Negotiation Manager
for the refusals. Expected outcomes are computed by the negotiation engine
from weights summed as the original sums them, not written down by hand.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor.cli import main
from robethichor.transport import Refusal

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
SIM = ROOT / "tests" / "data" / "replication" / "simulation"

#: The issue's case: t1 lists d1 twice. Counted once, c1 weighs 3 for user 2 against
#: their own 4 (refused); counted as the original does (twice), it weighs 6.
ACTIVATIONS = {"c1": ["d1"], "c2": ["d2"], "quiet": []}
IMPLICATIONS = {"t1": ["d1", "d1", "d2"]}
PROFILES = ({"airport": {"d1": 3, "d2": 3}}, {"airport": {"d1": 3, "d2": 4}})
STATUSES = ({"c1": True, "c2": False}, {"c1": False, "c2": True})


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture()
def twice(tmp_path) -> dict[str, Path]:
    files = {"activations": ("disposition_activation.json", ACTIVATIONS),
             "implications": ("ethical_implications.json", IMPLICATIONS),
             "context": ("context.json", {"location": "airport"}),
             "p1": ("p1.json", PROFILES[0]), "p2": ("p2.json", PROFILES[1]),
             "s1": ("s1.json", STATUSES[0]), "s2": ("s2.json", STATUSES[1])}
    out = {}
    for key, (name, data) in files.items():
        (tmp_path / name).write_text(json.dumps(data))
        out[key] = tmp_path / name
    return out


def _negotiate_args(f: dict[str, Path]) -> list:
    return ["negotiate", "--domain", f["activations"], "--domain", f["implications"],
            "--context", f["context"], "--user", f["p1"], f["s1"], "--user", f["p2"], f["s2"],
            "--first", "1"]


def _as_the_original(f: dict[str, Path]):
    """The engine's result with each condition's weight summed over the list entries."""
    from robethichor._model import GradedSet, StatusCondition
    from robethichor.negotiation import Party, negotiate
    from robethichor.ontology import load_domain

    domain = load_domain([f["activations"], f["implications"]])
    iri = {c: str(domain.legacy_term("condition", c)) for c in ACTIVATIONS}

    def weights(grades: dict[str, int], counted) -> dict[str, int]:
        return {iri[c]: sum(grades[d] for d in counted if d in ACTIVATIONS[c])
                for c in ACTIVATIONS}

    def parties(counted) -> list:
        return [Party(name=f"user {k + 1}",
                      graded=GradedSet(weights(PROFILES[k]["airport"], counted)),
                      conditions=[StatusCondition(iri[c], 1, True, None)
                                  for c, holds in STATUSES[k].items() if holds])
                for k in (0, 1)]

    listed = IMPLICATIONS["t1"]
    original = negotiate(*parties(listed), starter=1)
    once = negotiate(*parties(sorted(set(listed))), starter=1)
    return original, once


def test_a_duplicated_implication_counts_as_the_original_does_and_says_so(capsys, twice):
    original, once = _as_the_original(twice)
    assert (original.agreement, original.rounds) != (once.agreement, once.rounds)
    code, out, _ = _run(capsys, *_negotiate_args(twice), "--json")
    assert code == 0
    payload = json.loads(out)
    assert payload["agreement"] == original.agreement
    assert payload["rounds"] == original.rounds
    assert payload.get("winner") == (original.winner if original.agreement else None)
    [duplicate] = [w for w in payload["warnings"] if "lists disposition 'd1' 2 times" in w]
    assert "it counts 2 times, as in the original RobEthiChor-ROS" in duplicate


def test_a_k_party_negotiation_reports_the_warnings_in_its_json_too(capsys, twice):
    """Three --user: the JSON had no "warnings" (nor "contended_tasks") at all."""
    third = ["--user", twice["p2"], twice["s1"]]
    code, out, err = _run(capsys, *_negotiate_args(twice)[:-2], *third, "--json")
    assert code == 0
    payload = json.loads(out)
    assert len(payload["order"]) == 3
    assert any("lists disposition 'd1' 2 times" in w for w in payload["warnings"])
    assert any("quiet" in w for w in payload["warnings"])
    assert [t["task_short"] for t in payload["contended_tasks"]] == ["paper:t1"]
    assert "2 times" in err


def test_one_round_reads_as_one_round(capsys, twice):
    """The issue quoted 'Carla wins after 1 rounds'."""
    original, _ = _as_the_original(twice)
    assert original.rounds == 1
    code, out, _ = _run(capsys, *_negotiate_args(twice))
    assert code == 0
    assert "wins after 1 round\n" in out and "1 rounds" not in out


def test_export_legacy_writes_a_disposition_as_often_as_it_counts(capsys, twice, tmp_path):
    """The JSON reading round-trips: d1 listed twice is written twice, so the original
    counts it as robethichor does (it was written once, silently halving its weight)."""
    out = tmp_path / "ros"
    code, _, _ = _run(capsys, "export", "legacy", "--domain", twice["activations"],
                      "--domain", twice["implications"], "--out", out)
    assert code == 0
    assert json.loads((out / "ethical_implications.json").read_text()) == IMPLICATIONS


MUSEUM = ROOT / "tests" / "data" / "authoring" / "museum"


def _museum_weights(capsys, *domain) -> dict[str, int]:
    code, out, _ = _run(capsys, "explain", "--domain", MUSEUM / "museum.ttl", *domain,
                        "--context", MUSEUM / "context.ttl",
                        "--profile", MUSEUM / "users/carla_profile.ttl",
                        "--status", MUSEUM / "users/carla_status.ttl", "--json")
    assert code == 0, out
    return {g["condition"].rsplit("#", 1)[1]: g["weight"]
            for g in json.loads(out)["graded_set"]}


def test_in_turtle_a_disposition_counts_once_per_implication_node(capsys, tmp_path):
    """The Turtle reading, as docs/semantics.md says: a second re:EthicalImplication of
    the same disposition counts it a second time, in the weights and in the export."""
    second = tmp_path / "second.ttl"
    second.write_text(
        "@prefix : <https://example.org/museum#> .\n"
        "@prefix re: <https://w3id.org/robethichor/core#> .\n"
        ":useGalleryLift re:hasImplication :useGalleryLift-quiet-again .\n"
        ":useGalleryLift-quiet-again a re:EthicalImplication ; re:implicates :d_quiet ;\n"
        "    re:polarity re:PositiveImpact .\n")
    once = _museum_weights(capsys)
    again = _museum_weights(capsys, "--domain", second)
    assert again["sensory_sensitive"] == 2 * once["sensory_sensitive"] > 0
    assert {k: v for k, v in again.items() if k != "sensory_sensitive"} == \
        {k: v for k, v in once.items() if k != "sensory_sensitive"}
    out = tmp_path / "ros"
    code, _, _ = _run(capsys, "export", "legacy", "--domain", MUSEUM / "museum.ttl",
                      "--domain", second, "--out", out)
    assert code == 0
    [listed] = json.loads((out / "ethical_implications.json").read_text()).values()
    assert listed.count("d_quiet") == 2 and len(listed) == 5


def test_negotiate_and_explain_report_the_domains_warnings(capsys, twice):
    code, _, err = _run(capsys, *_negotiate_args(twice))
    assert code == 0
    assert "warning:" in err and "lists disposition 'd1' 2 times" in err
    assert "quiet" in err and "weighs 0" in err  # a condition that activates nothing
    code, out, err = _run(capsys, "explain", "--domain", twice["activations"],
                          "--domain", twice["implications"], "--context", twice["context"],
                          "--profile", twice["p1"], "--status", twice["s1"], "--json")
    assert code == 0
    warnings = json.loads(out)["warnings"]
    assert any("2 times" in w for w in warnings) and any("quiet" in w for w in warnings)
    code, out, err = _run(capsys, "explain", "--domain", twice["activations"],
                          "--domain", twice["implications"], "--context", twice["context"],
                          "--profile", twice["p1"], "--status", twice["s1"])
    assert code == 0 and "Graded set" in out
    lines = [line for line in err.splitlines() if line.startswith("warning: ")]
    assert [line.removeprefix("warning: ") for line in lines] == warnings


@pytest.mark.slow  # seconds: ten personas in one context
def test_the_experiments_report_the_domains_warnings(capsys, tmp_path):
    import shutil

    root = tmp_path / "simulation"
    shutil.copytree(SIM, root)
    implications = json.loads((root / "ethical_implications.json").read_text())
    task = next(iter(implications))
    implications[task].append(implications[task][0])
    (root / "ethical_implications.json").write_text(json.dumps(implications))
    code, out, err = _run(capsys, "experiment", "replicate", root, "--context", "airport",
                          "--json")
    assert code == 0
    assert any("2 times" in w for w in json.loads(out)["warnings"])
    assert "2 times" in err
    code, out, err = _run(capsys, "experiment", "multilateral", root, "--context", "airport",
                          "--parties", "3", "--sample", "1", "--draws", "0", "--json")
    assert code == 0
    assert any("2 times" in w for w in json.loads(out)["warnings"])  # was silent
    assert "2 times" in err


def test_no_contended_task_is_an_error_naming_how_to_declare_one(capsys):
    replication = EXAMPLES / "replication"
    args = ["negotiate", "--domain", ROOT / "ontologies" / "paper.ttl",
            "--domain", ROOT / "ontologies" / "airport.ttl",
            "--domain", ROOT / "ontologies" / "hospital.ttl",
            "--context", replication / "airport" / "context.ttl",
            "--user", replication / "personas/A/ethic_profiles.ttl",
            replication / "personas/A/user_status_airport.ttl",
            "--user", replication / "personas/B/ethic_profiles.ttl",
            replication / "personas/B/user_status_airport.ttl"]
    code, out, err = _run(capsys, *args)
    assert code == 1 and out == ""
    assert "no contended task" in err and "re:isDefaultContendedTask true" in err
    assert "--tasks" in err and "replication.ttl" in err
    code, out, _ = _run(capsys, *args, "--domain", ROOT / "ontologies" / "replication.ttl",
                        "--json")
    assert code == 0 and json.loads(out)["contended_tasks"]


def test_strict_says_refused_and_counts_refused_files_as_not_conforming(capsys, twice):
    domain = ["--domain", twice["activations"], "--domain", twice["implications"]]
    code, out, _ = _run(capsys, "validate", "--no-reasoner", *domain)
    assert code == 0 and "reported, not refused" in out
    code, out, _ = _run(capsys, "validate", "--no-reasoner", "--strict", *domain)
    assert code == 1
    assert "(refused: --strict)" in out and "not refused" not in out
    assert "does not conform: 0 of 1 files conform" in out
    code, out, _ = _run(capsys, "validate", "--no-reasoner", "--strict", "--json", *domain)
    payload = json.loads(out)
    assert code == 1 and payload["conforms"] is False
    assert [f["conforms"] for f in payload["files"]] == [False]


def _hospital(tmp_path: Path, observations: list) -> list:
    """Persona B and C's profiles in the hospital, with statuses that say nothing of a fever."""
    personas = EXAMPLES / "replication" / "personas"
    bob = EXAMPLES / "observations" / "bob_status.ttl"
    carla = tmp_path / "carla_status.ttl"
    carla.write_text(bob.read_text().replace('"Bob"', '"Carla"')
                     .replace("observations/bob#", "observations/carla#"))
    return ["negotiate", "--json", "--context", EXAMPLES / "observations/hospital_context.ttl",
            "--user", personas / "B/ethic_profiles.ttl", bob,
            "--user", personas / "C/ethic_profiles.ttl", carla, "--first", "1", *observations]


def _conditions(payload: dict, sender: str) -> set[str]:
    return {t for e in payload["transcript"] if e.get("sender") == sender
            for t in e.get("disclosed", [])}


def test_negotiate_takes_observations_shared_and_per_user(capsys, tmp_path):
    fever = EXAMPLES / "observations" / "hospital_fever.ttl"
    infectious = "https://w3id.org/robethichor/paper#infectious_symptoms"
    code, out, _ = _run(capsys, *_hospital(tmp_path, []))
    assert code == 0
    base = json.loads(out)
    names = [u["name"] for u in base["users"]]
    assert not any(infectious in _conditions(base, n) for n in names)
    code, out, _ = _run(capsys, *_hospital(tmp_path, ["--user-observations", "2", fever]))
    assert code == 0
    payload = json.loads(out)
    assert infectious in _conditions(payload, names[1])
    assert infectious not in _conditions(payload, names[0])
    code, out, _ = _run(capsys, *_hospital(tmp_path, ["--observations", fever]))
    assert code == 0
    payload = json.loads(out)
    assert all(infectious in _conditions(payload, n) for n in names)
    code, _, err = _run(capsys, *_hospital(tmp_path, ["--user-observations", "3", fever]))
    assert code == 2 and "N must be 1..2" in err
    code, _, err = _run(capsys, *_hospital(tmp_path, ["--user-observations", "1"]))
    assert code == 2 and "--user-observations N FILE" in err


def test_explain_lists_the_observed_facts_the_rules_used(capsys):
    args = ["explain", "--profile", EXAMPLES / "replication/personas/B/ethic_profiles.ttl",
            "--context", EXAMPLES / "observations/hospital_context.ttl",
            "--observations", EXAMPLES / "observations/hospital_fever.ttl"]
    code, out, _ = _run(capsys, *args, "--json")
    assert code == 0
    facts = json.loads(out)["observed_facts"]
    [fever] = [f for f in facts if f["predicate"].endswith("#bodyTemperature")]
    assert fever["value"] == "38.4"
    assert fever["used_by"] == ["https://w3id.org/robethichor/rules#infectious_symptoms"]
    assert any(f["predicate"].endswith("#careDepartment") and not f["used_by"] for f in facts)
    code, out, _ = _run(capsys, *args)
    assert "Observed" in out
    assert "  user: hos:bodyTemperature = 38.4 (used by rules:infectious_symptoms)" in out


def test_export_legacy_out_says_what_it_wrote(capsys, tmp_path):
    code, out, _ = _run(capsys, "export", "legacy", "--out", tmp_path / "ros")
    assert code == 0
    assert f"wrote 2 files to {tmp_path / 'ros'}:" in out
    for name in ("disposition_activation.json", "ethical_implications.json"):
        assert str(tmp_path / "ros" / name) in out and (tmp_path / "ros" / name).is_file()


def test_import_out_and_output_say_what_they_wrote(capsys, twice, tmp_path):
    """Like export legacy --out, import --out DIR printed nothing on success."""
    out = tmp_path / "ttl"
    code, text, _ = _run(capsys, "import", twice["p1"], twice["s1"], "--out", out)
    assert code == 0
    assert f"wrote 2 files to {out}:" in text
    for name in ("p1.ttl", "s1.ttl"):
        assert f"  {out / name}" in text and (out / name).is_file()
    one = tmp_path / "one.ttl"
    code, text, _ = _run(capsys, "import", twice["p1"], twice["s1"], "-o", one)
    assert code == 0 and f"wrote {one} (2 input files)" in text and one.is_file()


@pytest.mark.parametrize(("command", "expected"), [
    (["router"], "tcp/0.0.0.0:7447 (repeat; at least one). [required]"),
    (["negotiate"], "k users"),
    (["experiment"], "multilateral"),
])
def test_help_says_what_the_commands_take(capsys, command, expected):
    code, out, _ = _run(capsys, *command, "--help")
    assert code == 0
    assert expected in " ".join(out.replace("│", " ").split())


def test_negotiate_help_no_longer_says_two_users_only(capsys):
    _, out, _ = _run(capsys, "negotiate", "--help")
    assert "between two users" not in " ".join(out.split())


def test_a_refusal_names_the_robot_that_is_not_ready():
    from robethichor._errors import RobEthiChorError
    from robethichor.agent import NegotiationManager

    manager = NegotiationManager(name="robot-b", transport=None)
    refusal = manager.provide("robot-a", ())
    assert isinstance(refusal, Refusal) and refusal.reason.startswith("robot robot-b is not ready")
    with pytest.raises(RobEthiChorError, match="robot robot-b cannot negotiate yet"):
        manager.negotiate("robot-a")


@pytest.mark.slow  # two agents on loopback
@pytest.mark.network
def test_the_agents_uploads_and_records_carry_the_warnings_and_refusals_name_the_robot(twice):
    from agent_support import agent_pair

    domain = ("--domain", str(twice["activations"]), "--domain", str(twice["implications"]))
    with agent_pair(args=domain) as (a, b):
        answer = a.expect(a.put_file("/profile", twice["p1"]))
        assert any("lists disposition 'd1' 2 times" in w and "counts 2 times" in w
                   for w in answer["warnings"])
        assert any("quiet" in w for w in answer["warnings"])
        a.expect(a.put_file("/status", twice["s1"]))
        answer = a.expect(a.put_file("/context", twice["context"]))
        assert answer["active"]["active"] is not None
        assert any("2 times" in w for w in answer["warnings"])
        # robot-b has nothing yet: its refusal names it.
        refused = a.expect(a.http().post("/negotiations", json={"peer": "robot-b"}))
        assert refused["reason"] == "refused"
        assert refused["refusal"].startswith("robot robot-b is not ready")
        assert "robot robot-b is not ready" in refused["explanation"]
        for route, key in (("/profile", "p2"), ("/status", "s2"), ("/context", "context")):
            b.expect(b.put_file(route, twice[key]))
        record = a.expect(a.http().post("/negotiations", json={"peer": "robot-b"}))
        assert record["reason"] != "refused"
        assert any("2 times" in w for w in record["warnings"])
        listed = a.expect(a.http().get("/negotiations"))
        assert any("2 times" in w for r in listed["negotiations"] for w in r["warnings"])


@pytest.mark.network
def test_the_app_names_its_robot_when_not_ready_and_shows_the_warnings_of_what_it_saved():
    from bounds_support import connector

    with connector("noted") as served:
        browser, csrf = served.paired()
        try:
            # Not ready yet: the refusal names the robot.
            refused = browser.post("/app/negotiations", data={"csrf": csrf, "peer": "robot-b"})
            assert refused.status_code == 422
            assert "Before your robot (noted) can negotiate for you it needs" in refused.text
            profile = json.dumps({"airport": {"d1": 3, "d99": 2}}).encode()
            answer = browser.post("/app/profile/import", data={"csrf": csrf},
                                  files={"file": ("mine.json", profile, "application/json")})
            assert answer.status_code == 303, answer.text
            page = browser.get(answer.headers["location"]).text
            notices = page.split('class="notices"', 1)[1].split("</div>", 1)[0]
            assert "Saved." in notices
            assert "Note from the robot:" in notices and "d99" in notices
            assert "counts for nothing" in notices
        finally:
            browser.close()
