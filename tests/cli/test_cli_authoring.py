"""The command line as a domain author meets it: help, names, tasks, init, paths, --rules.

Runs ``robethichor.cli.main`` in-process on the bundled campus example and on
what ``init`` writes; the campus domain imports the bundled paper module
through the offline catalog.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from robethichor import __version__
from robethichor._resources import data_dir
from robethichor.cli import _command, main

CAMPUS = data_dir("examples") / "campus"
USERS = CAMPUS / "users"


def _options(command, path=()):
    for param in command.params:
        yield (*path, command.name), param
    for name, sub in getattr(command, "commands", {}).items():
        yield from _options(sub, (*path, name))


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"robethichor {__version__}"


def test_every_option_has_help_and_a_real_metavar():
    missing, typer_placeholders = [], []
    for where, param in _options(_command()):
        if param.hidden or param.param_type_name != "option":
            continue
        if not (param.help or "").strip():
            missing.append(f"{' '.join(where)} {param.opts[0]}")
        if param.metavar and ("<" in param.metavar or "{" in param.metavar):
            typer_placeholders.append(param.metavar)
    assert missing == []
    assert typer_placeholders == []


@pytest.mark.parametrize("argv", [["validate", "--help"], ["import", "--help"],
                                  ["export", "legacy", "--help"], ["explain", "--help"],
                                  ["agent", "--help"], ["init", "--help"]])
def test_help_shows_no_typer_type_placeholders(argv, capsys):
    assert main(argv) == 0
    out = capsys.readouterr().out
    for placeholder in ("<bool>", "<list[Path]>", "<path>", "<list[str]>", "{files}", "<str>"):
        assert placeholder not in out
    assert "FILE" in out or "DIR" in out or "NAME" in out


@pytest.mark.network  # starts a Python process
def test_shell_completion_as_typer_provides_it():
    env = {**os.environ, "_ROBETHICHOR_COMPLETE": "complete_bash", "COMP_WORDS": "robethichor ex",
           "COMP_CWORD": "1"}
    done = subprocess.run([sys.executable, "-c", "from robethichor.cli import run; run()"],
                          env=env, capture_output=True, text=True, timeout=120)
    assert set(done.stdout.split()) == {"explain", "export", "experiment"}


def test_one_wording_for_a_missing_file(tmp_path, capsys):
    missing = tmp_path / "nowhere.ttl"
    messages = set()
    for argv in (["validate", "--profile", str(missing)],
                 ["negotiate", "--context", str(missing), "--user", str(missing), str(missing),
                  "--user", str(missing), str(missing)],
                 ["explain", "--profile", str(missing), "--context", str(missing)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        messages.add(err.strip().replace(str(missing), "FILE"))
    assert messages == {"error: FILE: no such file"}


def test_piped_tables_do_not_wrap_mid_value(capsys):
    argv = ["explain", "--domain", str(CAMPUS / "campus.ttl"),
            "--profile", str(USERS / "dana_profile.ttl"),
            "--status", str(USERS / "dana_status.ttl"),
            "--context", str(CAMPUS / "context.ttl"), "--observations",
            str(CAMPUS / "observations.ttl")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    # Each activation cell is on one line, however long the row.
    assert re.search(r"late for an exam .*paper:d11: \+3, campus:d_exam: \+4", out)
    assert "https://example.org/campus#" not in out  # the author's prefix, as for bundled terms
    assert "inferred by rules:late_for_exam" in out
    assert "campus:useLift (default contended task, from " in out
    assert "Conditions of" in out


def test_explain_json_lists_contended_tasks_and_where_they_come_from(capsys):
    argv = ["explain", "--json", "--profile",
            str(data_dir("examples") / "replication/personas/A/ethic_profiles.ttl"),
            "--context", str(data_dir("examples") / "replication/airport/context.ttl"),
            "--tasks", "air:takeElevator"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["contended_tasks"] == [{
        "task": "https://w3id.org/robethichor/airport#takeElevator",
        "label": "take the elevator", "from": "the bundled airport.ttl",
        "why": "named with --tasks"}]
    assert main(argv[:-2]) == 0
    (t1,) = json.loads(capsys.readouterr().out)["contended_tasks"]
    assert t1["from"] == "the bundled replication.ttl" and t1["why"] == "default contended task"


def _negotiate(*extra: str) -> list[str]:
    return ["negotiate", "--domain", str(CAMPUS / "campus.ttl"), "--context",
            str(CAMPUS / "context.ttl"), "--user", str(USERS / "dana_profile.ttl"),
            str(USERS / "dana_status.ttl"), "--user", str(USERS / "eli_profile.ttl"),
            str(USERS / "eli_status.ttl"), "--first", "1", *extra]


def test_negotiate_names_parties_by_label_and_takes_the_author_s_prefix(capsys):
    assert main(_negotiate("--tasks", "campus:useLift", "--json")) == 0
    payload = json.loads(capsys.readouterr().out)
    assert [u["name"] for u in payload["users"]] == ["Dana", "Eli"]
    assert [t["task"] for t in payload["contended_tasks"]] == ["https://example.org/campus#useLift"]
    assert main(_negotiate("--tasks", "campus:noSuchTask")) == 2
    assert "unknown task 'campus:noSuchTask'" in capsys.readouterr().err


def test_rules_option_adds_a_rule_folder(tmp_path, capsys):
    # The campus rule, given with --rules to a copy of the domain that does
    # not declare it, infers late_for_exam as the declared one does.
    domain = tmp_path / "campus.ttl"
    domain.write_text((CAMPUS / "campus.ttl").read_text().replace("re:rules <rules/> .", "."
                      ).replace("""rdfs:label "campus domain"@en ;""", """rdfs:label "c"@en ;"""))
    argv = ["explain", "--json", "--domain", str(domain),
            "--profile", str(USERS / "dana_profile.ttl"),
            "--status", str(USERS / "dana_status.ttl"),
            "--context", str(CAMPUS / "context.ttl"), "--observations",
            str(CAMPUS / "observations.ttl")]
    assert main(argv) == 0
    inferred = {c["condition"] for c in json.loads(capsys.readouterr().out)["conditions"]
                if c["inferred_by"]}
    assert inferred == set()
    assert main([*argv, "--rules", str(CAMPUS / "rules")]) == 0
    inferred = {c["condition"] for c in json.loads(capsys.readouterr().out)["conditions"]
                if c["inferred_by"]}
    assert inferred == {"https://example.org/campus#late_for_exam"}
    assert main([*argv, "--rules", str(tmp_path / "none")]) == 2
    assert "no such rules folder" in capsys.readouterr().err


def test_paths_prints_the_bundled_folders(capsys):
    assert main(["paths", "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    for kind in ("ontologies", "shapes", "rules", "examples"):
        assert Path(found[kind]) == data_dir(kind)
    assert (Path(found["ontologies"]) / "paper.ttl").is_file()


def test_init_writes_a_skeleton_of_its_own_that_validates_and_negotiates_at_once(
        tmp_path, capsys):
    target = tmp_path / "mall"
    assert main(["init", str(target), "--name", "mall"]) == 0
    capsys.readouterr()
    written = sorted(p.relative_to(target).as_posix() for p in target.rglob("*") if p.is_file())
    assert written == ["context.ttl", "mall.ttl", "observations.ttl", "rules/in_a_hurry.rq",
                       "users/user_a_profile.ttl", "users/user_a_status.ttl",
                       "users/user_b_profile.ttl", "users/user_b_status.ttl"]
    texts = " ".join((target / p).read_text() for p in written).lower()
    for other in ("campus", "dana", "eli", "exam", "lift", "paper", "airport", "hospital"):
        assert not re.search(rf"\b{other}\b", texts.replace("example.org", "")), other
    assert "@" not in texts.replace("@prefix", "").replace("@en", "")  # no placeholder left
    text = (target / "mall.ttl").read_text()
    assert "mall:Place a owl:Class" in text and "rdfs:subClassOf re:Context" in text
    assert text.count("a re:Disposition") == 1 and text.count("re:StatusCondition") == 1
    users = target / "users"
    assert main(["validate", "--no-reasoner", "--domain", str(target / "mall.ttl"),
                 "--profile", str(users / "user_a_profile.ttl"),
                 "--status", str(users / "user_a_status.ttl"), "--status",
                 str(users / "user_b_status.ttl"), "--profile", str(users / "user_b_profile.ttl"),
                 "--context", str(target / "context.ttl"),
                 "--observations", str(target / "observations.ttl")]) == 0
    out = capsys.readouterr().out
    assert "conforms: 7 of 7 files conform" in out and "warning" not in out
    negotiate = ["negotiate", "--json", "--domain", str(target / "mall.ttl"), "--context",
                 str(target / "context.ttl"), "--user", str(users / "user_a_profile.ttl"),
                 str(users / "user_a_status.ttl"), "--user", str(users / "user_b_profile.ttl"),
                 str(users / "user_b_status.ttl"), "--first", "1"]
    assert main(negotiate) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["agreement"] and payload["winner"] == 1 and payload["warnings"] == []
    assert [t["task"] for t in payload["contended_tasks"]] == ["https://example.org/mall#useResource"]
    # The skeleton's rule works: with the observations, user B is in a hurry too.
    assert main([*negotiate, "--user-observations", "2", str(target / "observations.ttl")]) == 0
    assert not json.loads(capsys.readouterr().out)["agreement"]
    assert main(["init", str(target), "--name", "mall"]) == 2
    assert "init never overwrites" in capsys.readouterr().err
    assert main(["init", str(tmp_path / "x"), "--name", "9lives"]) == 2
    assert main(["init", str(tmp_path / "9lives")]) == 2
    assert "--name NAME" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["--name", "re"], ["--name", "owl"], ["--name", "paper"],
    ["--example", "campus", "--name", "paper"], []])
def test_init_refuses_a_name_that_is_one_of_the_project_s_own_prefixes(tmp_path, capsys, argv):
    # A domain named re would bind re: to its own namespace beside the core's:
    # the skeleton it wrote did not validate (re:Context became undeclared).
    target = tmp_path / "re"
    assert main(["init", str(target), *argv]) == 2
    err = capsys.readouterr().err
    named = argv[argv.index("--name") + 1] if "--name" in argv else "re"
    assert f"--name {named!r} is one of robethichor's own prefixes" in err
    assert "Traceback" not in err and not target.exists()


def test_init_example_campus_writes_the_campus_example(tmp_path, capsys):
    target = tmp_path / "campus"
    assert main(["init", str(target), "--example", "campus"]) == 0
    assert "wrote the campus domain" in capsys.readouterr().out
    assert (target / "campus.ttl").read_text() == (CAMPUS / "campus.ttl").read_text()
    renamed = tmp_path / "mall"
    assert main(["init", str(renamed), "--example", "campus", "--name", "mall"]) == 0
    text = (renamed / "mall.ttl").read_text()
    assert "mall:useLift" in text and "campus:" not in text
    assert main(["init", str(tmp_path / "y"), "--example", "moon"]) == 2
    assert "unknown example 'moon'" in capsys.readouterr().err


def test_a_k_party_negotiation_lists_its_contended_tasks_too(capsys):
    argv = _negotiate()
    argv = [*argv[: argv.index("--first")], "--user", str(USERS / "eli_profile.ttl"),
            str(USERS / "dana_status.ttl")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("contended tasks:\n  campus:useLift (default contended task, from ")
