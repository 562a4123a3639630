"""Legacy JSON names as the originals write them: spaces and other characters in keys.

The self-negotiation fork of RobEthiChor-ROS (tests/data/self_negotiation, with
its licence) names conditions "accompanied by a baby" or "wheelchair user".
Its validation inputs must load and negotiate unchanged: each such key gets a
safe local name (``paper:accompanied_by_a_baby``), the key itself stays the
term's ``rdfs:label`` and ``re:legacyName``, and ``export legacy`` writes it
back. The fork logged every pair of its ten users (the "current" user, then
the "interrupting" one, who sends the first offer); each logged run is
replayed here from the fork's files.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from rdflib import Literal, Namespace, URIRef
from rdflib.namespace import RDFS

from robethichor.cli import main
from robethichor.negotiation import Kind, Party, negotiate
from robethichor.ontology import (
    Situation,
    load_context,
    load_domain,
    load_profile,
    load_status,
)

FORK = Path(__file__).parent.parent / "data" / "self_negotiation"
DOMAIN = (FORK / "disposition_activation.json", FORK / "ethical_implications.json")
USERS = "ABCDEFGHIJ"
PAPER = Namespace("https://w3id.org/robethichor/paper#")
LOG = re.compile(r"Users: (\w)(\w)\..* Negotiation rounds: (\d+)\..* Result: ([\w-]+)")


@pytest.fixture(scope="module")
def fork():
    domain = load_domain(list(DOMAIN))
    loaded = {u: (load_profile(FORK / u / "ethic_profiles.json", domain=domain),
                  load_status(FORK / u / "user_status.json", domain=domain),
                  load_context(FORK / u / "context.json", domain=domain)) for u in USERS}
    return domain, loaded


def test_a_key_with_spaces_names_a_minted_term_labelled_with_the_key(fork):
    domain, loaded = fork
    originals = json.loads(DOMAIN[0].read_text())
    for key in originals:
        term = domain.legacy_term("condition", key)
        assert term is not None, key
        assert " " not in term and term.startswith(str(PAPER))
        assert (term, RDFS.label, Literal(key)) in domain.graph
        assert domain.legacy_name(term) == key
    assert domain.legacy_term("condition", "accompanied by a baby") == URIRef(
        PAPER + "accompanied_by_a_baby")
    # The statuses name the domain's terms by the same keys: nothing is unknown.
    for _, status, _ in loaded.values():
        assert status.warnings == ()
        assert {a.condition for a in status.assertions} <= {
            str(domain.legacy_term("condition", k)) for k in originals}


def _party(loaded, domain, user: str, context_of: str) -> Party:
    profile, status, _ = loaded[user]
    situation = Situation(domain, profile=profile, status=status,
                          context=loaded[context_of][2])
    return Party(user, situation.graded_set(), situation.conditions)


def _fork_rounds(result) -> int:
    """The rounds as the fork counts them.

    Once a user has no new offer, the fork's engine stops switching
    (``negotiation_engine.py``: ``switch = False``): the other user sends its
    remaining offers without the first one's repeated empty turns, which the
    paper's protocol (and ours) counts as turns. So every empty turn of a
    sender after its first is one round fewer in the fork's log.
    """
    empties: dict[str, int] = {}
    for entry in result.transcript:
        if entry.kind is Kind.EMPTY:
            empties[entry.sender] = empties.get(entry.sender, 0) + 1
    return result.rounds - sum(max(0, n - 1) for n in empties.values())


def test_every_run_the_fork_logged_is_reproduced_from_its_files(fork):
    domain, loaded = fork
    runs = [LOG.match(line) for line in
            (FORK / "validation-without_gazebo.log").read_text().splitlines()]
    assert len(runs) == 90 and all(runs)
    outcome = {None: "no-agreement", 1: "current", 2: "interrupting"}
    for run in runs:
        current, interrupting, rounds, logged = run.groups()
        result = negotiate(_party(loaded, domain, current, current),
                           _party(loaded, domain, interrupting, current), starter=2)
        assert outcome[result.winner] == logged, run.group(0)
        assert _fork_rounds(result) == int(rounds), run.group(0)


def _cli(capsys, *args: object) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_the_command_line_negotiates_the_fork_files_and_exports_the_original_keys(
        capsys, tmp_path):
    user = FORK / "A"
    code, out, err = _cli(capsys, "negotiate", "--domain", DOMAIN[0], "--domain", DOMAIN[1],
                          "--context", user / "context.json",
                          "--user", user / "ethic_profiles.json", user / "user_status.json",
                          "--user", FORK / "B" / "ethic_profiles.json",
                          FORK / "B" / "user_status.json", "--first", "2", "--json")
    assert code == 0, err
    answer = json.loads(out)
    assert (answer["winner"], answer["rounds"]) == (1, 4)  # the fork's log: AB, 4, current
    code, _, err = _cli(capsys, "export", "legacy", "--domain", DOMAIN[0], "--domain",
                        DOMAIN[1], "--status", user / "user_status.json",
                        "--out", tmp_path / "out")
    assert code == 0, err
    for name in ("disposition_activation.json", "user_status.json"):
        original = json.loads(((user if name == "user_status.json" else FORK) / name)
                              .read_text())
        exported = json.loads((tmp_path / "out" / name).read_text())
        assert exported == original, name


def test_two_keys_minted_to_one_name_are_refused_naming_both(capsys, tmp_path):
    activations = tmp_path / "disposition_activation.json"
    activations.write_text(json.dumps({"in urgency": ["d1"], "in_urgency": ["d2"]}))
    implications = tmp_path / "ethical_implications.json"
    implications.write_text(json.dumps({"t1": ["d1", "d2"]}))
    code, _, err = _cli(capsys, "validate", "--domain", activations, "--domain", implications)
    assert code == 2, err
    assert "'in urgency' and 'in_urgency'" in err and "Traceback" not in err


def test_an_empty_key_still_names_nothing(capsys, tmp_path):
    status = tmp_path / "user_status.json"
    status.write_text(json.dumps({"  ": True}))
    code, _, err = _cli(capsys, "validate", "--status", status)
    assert code == 2 and "the name is empty" in err, err
