"""``robethichor negotiate``: output shapes, options, and clear errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor.cli import main

SIMULATION = Path(__file__).parent.parent / "data" / "replication" / "simulation"
DOMAIN = ["--domain", str(SIMULATION / "disposition_activation.json"),
          "--domain", str(SIMULATION / "ethical_implications.json")]


def _user(persona: str, context: str) -> list[str]:
    folder = SIMULATION / "personas" / persona
    return ["--user", str(folder / "ethic_profiles.json"),
            str(folder / f"user_status_{context}.json")]


def _argv(x: str = "A", y: str = "B", context: str = "hospital") -> list[str]:
    return ["negotiate", *DOMAIN, "--context", str(SIMULATION / context / "context.json"),
            *_user(x, context), *_user(y, context)]


def _run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _true_conditions(persona: str, context: str) -> list[str]:
    status = json.loads((SIMULATION / "personas" / persona /
                         f"user_status_{context}.json").read_text())
    return [key for key, value in status.items() if value is True]


def test_json_output_has_the_documented_fields(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, [*_argv(), "--first", "2", "--json"])
    assert code == 0
    result = json.loads(out)
    assert isinstance(result["agreement"], bool)
    assert result["winner"] in (1, 2, None)
    assert result["agreement"] == (result["winner"] is not None)
    assert result["starter"] == 2
    assert isinstance(result["rounds"], int) and result["rounds"] > 0
    assert isinstance(result["transcript"], list) and result["transcript"]
    assert result["transcript"][0]["turn"] == 1
    assert isinstance(result["explanation"], str) and result["explanation"]
    assert [u["name"] for u in result["users"]] == ["A", "B"]


def test_offers_disclose_the_declared_conditions_in_order(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = _run(capsys, [*_argv("A", "C", "airport"), "--first", "1", "--json"])
    assert code == 0
    transcript = json.loads(out)["transcript"]
    disclosed_by_a = [t.rsplit("#", 1)[-1] for entry in transcript
                      if entry["sender"] == "A" and entry["kind"] == "offer"
                      for t in entry["disclosed"]]
    declared = _true_conditions("A", "airport")
    assert disclosed_by_a == declared[: len(disclosed_by_a)]
    assert disclosed_by_a


def test_maximal_strategy_discloses_everything_in_the_first_offer(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = _run(capsys, [*_argv("A", "B", "airport"), "--first", "1",
                                 "--strategy", "maximal", "--json"])
    assert code == 0
    result = json.loads(out)
    assert result["strategy"] == "maximal"
    first = result["transcript"][0]
    assert first["offer_size"] == len(_true_conditions("A", "airport"))


@pytest.mark.slow  # seconds
def test_random_first_is_reproducible_with_a_seed_and_fair(
    capsys: pytest.CaptureFixture[str],
) -> None:
    starters = []
    for seed in range(8):
        code, out, _ = _run(capsys, [*_argv(), "--first", "random", "--seed", str(seed),
                                     "--json"])
        assert code == 0
        starters.append(json.loads(out)["starter"])
    code, out, _ = _run(capsys, [*_argv(), "--seed", "3", "--json"])
    assert json.loads(out)["starter"] == starters[3]
    assert set(starters) == {1, 2}


def test_named_task_gives_the_default_result(capsys: pytest.CaptureFixture[str]) -> None:
    _, default, _ = _run(capsys, [*_argv(), "--first", "1", "--json"])
    code, named, _ = _run(capsys, [*_argv(), "--first", "1", "--tasks", "t1", "--json"])
    assert code == 0
    assert json.loads(named)["transcript"] == json.loads(default)["transcript"]


def test_human_output_shows_transcript_and_explanation(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = _run(capsys, [*_argv("A", "B", "airport"), "--first", "1"])
    assert code == 0
    assert "turn" in out and "decision" in out
    assert "no agreement" in out
    code, json_out, _ = _run(capsys, [*_argv("A", "B", "airport"), "--first", "1", "--json"])
    explanation = json.loads(json_out)["explanation"]
    assert " ".join(explanation.split()[:4]) in " ".join(out.split())


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda argv: argv[: argv.index("--user", argv.index("--user") + 1)], "--user"),
        (lambda argv: [*argv[:-1]], "--user"),
        (lambda argv: [*argv, "--first", "3"], "--first"),
        (lambda argv: [*argv, "--strategy", "greedy"], "greedy"),
        (lambda argv: [*argv, "--strategy", "batch:0"], "batch:0"),
        (lambda argv: [*argv, "--tasks", "no_such_task"], "no_such_task"),
        (lambda argv: [a.replace("context.json", "nowhere.json") for a in argv], "nowhere.json"),
    ],
    ids=["one-user", "one-value", "bad-first", "bad-strategy", "bad-batch", "bad-task",
         "missing-file"],
)
def test_bad_usage_exits_2_naming_the_culprit(
    capsys: pytest.CaptureFixture[str], change, needle: str
) -> None:
    code, out, err = _run(capsys, [*change(_argv()), "--json"])
    assert code == 2
    assert needle in err
    assert "Traceback" not in err and out == ""


def test_malformed_status_exits_2_naming_the_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    broken = tmp_path / "user_status_hospital.json"
    broken.write_text('{"injured": true,')
    argv = _argv()
    argv[argv.index(str(SIMULATION / "personas" / "B" / "user_status_hospital.json"))] = \
        str(broken)
    code, _, err = _run(capsys, argv)
    assert code == 2
    assert str(broken) in err
    assert "Traceback" not in err


def test_non_conforming_profile_exits_1_naming_the_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    profile = json.loads((SIMULATION / "personas" / "A" / "ethic_profiles.json").read_text())
    profile["hospital"]["d1"] = 9  # outside the paper's 0..5 grade scale
    bad = tmp_path / "ethic_profiles.json"
    bad.write_text(json.dumps(profile))
    argv = _argv()
    argv[argv.index(str(SIMULATION / "personas" / "A" / "ethic_profiles.json"))] = str(bad)
    code, _, err = _run(capsys, argv)
    assert code == 1
    assert str(bad) in err
    assert "Traceback" not in err


def test_one_user_s_profile_with_another_s_status_is_said(
        capsys: pytest.CaptureFixture[str]) -> None:
    # --user PROFILE STATUS with Alice's profile and Bob's status negotiated for
    # neither of them, without a word.
    personas = Path(__file__).parent.parent.parent / "examples" / "replication" / "personas"
    context = ["--context", str(personas.parent / "airport" / "context.ttl")]
    alice, bob = (personas / "A" / "ethic_profiles.ttl", personas / "B" / "ethic_profiles.ttl")
    mixed = ["negotiate", "--json", *context,
             "--user", str(alice), str(personas / "B" / "user_status_airport.ttl"),
             "--user", str(bob), str(personas / "A" / "user_status_airport.ttl")]
    code, out, err = _run(capsys, mixed)
    assert code == 0, err
    said = [w for w in json.loads(out)["warnings"] if "two different users" in w]
    assert len(said) == 2, out
    assert said[0].startswith(f"{alice} is the profile of ") and "A#user" in said[0]
    assert "B#user" in said[0] and "user_status_airport.ttl is the status of" in said[0]
    code, out, err = _run(capsys, [a for a in mixed if a != "--json"])
    assert code == 0 and err.count("two different users") == 2, err
    # Each user's own pair says nothing of the kind; nor does the paper's JSON,
    # which names every file's user after the file.
    own = ["negotiate", "--json", *context,
           "--user", str(alice), str(personas / "A" / "user_status_airport.ttl"),
           "--user", str(bob), str(personas / "B" / "user_status_airport.ttl")]
    for argv in (own, [*_argv("A", "B"), "--json"]):
        code, out, err = _run(capsys, argv)
        assert code == 0 and "two different users" not in out + err, out + err


def test_a_bad_value_in_the_paper_s_json_is_shown_as_json(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # The messages showed Python's reprs of JSON values: True, None, 'yes'.
    profile = json.loads((SIMULATION / "personas" / "A" / "ethic_profiles.json").read_text())
    profile["airport"]["d1"] = True
    (tmp_path / "ethic_profiles.json").write_text(json.dumps(profile))
    status = tmp_path / "user_status_airport.json"
    status.write_text('{"injured": true, "lost": null}')
    code, _, err = _run(capsys, ["validate", *DOMAIN, "--profile",
                                 str(tmp_path / "ethic_profiles.json")])
    assert code == 2 and "grade of 'd1' in context 'airport' is true;" in err, err
    code, _, err = _run(capsys, ["validate", *DOMAIN, "--status", str(status)])
    assert code == 2 and "status condition 'lost' has value null;" in err, err
    status.write_text('{"injured": true, "lost": "yes"}')
    code, _, err = _run(capsys, ["validate", *DOMAIN, "--status", str(status)])
    assert code == 2 and "status condition 'lost' has value \"yes\";" in err, err
