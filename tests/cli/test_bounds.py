"""Bounded work for every input (issue 18, part 6), one test per bound with its figure.

* Non-finite numbers: ``arrival`` NaN, ``Infinity`` or ``-Infinity`` in ``POST
  /negotiations`` answered 500 with an ASGI traceback (measured on main
  1e89d72); now 422 naming the field, on a real server. Every float option of
  the command line, and every JSON document, refuses them with exit 2.
* ``"1e400"^^xsd:integer`` printed rdflib's traceback on stderr; now one line
  naming the file, the term and the value (checked on a real process's stderr).
* ``validate`` on a FIFO with no writer never returned; now exit 2 at once
  (the subprocess is bounded by a timeout, which is a bound, not a speed target).
* A 119 KB legacy profile of 10,000 grades cost 11.7 s of CPU through the CLI
  and 15.4 s through ``/app/profile/import``; now refused by the grades cap
  (default 500, about 0.7 s of CPU when loaded) before it is converted, naming
  the cap and how to raise it, on the CLI, over REST and through the app.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from bounds_support import connector

from robethichor._errors import InputError
from robethichor._limits import ENVIRONMENT, Limits
from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "data" / "bad"
SIM = ROOT / "tests" / "data" / "replication" / "simulation"
PROFILE_A = SIM / "personas" / "A" / "ethic_profiles.json"


def _cli(capsys, *args: object) -> tuple[int, str]:
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def _robethichor(*args: object, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """The console script in a fresh process: what a user sees on the terminal."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "robethichor", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env, check=False)


# -- non-finite numbers -------------------------------------------------------------------


@pytest.mark.network
def test_non_finite_numbers_in_post_negotiations_are_422_naming_the_field():
    with connector() as served, served.api() as api:
        for field in ("arrival", "timeout", "use_for"):
            for number in ("NaN", "Infinity", "-Infinity", "1e400"):
                body = f'{{"peer": "robot-b", "{field}": {number}}}'
                answer = api.post("/negotiations", content=body,
                                  headers={"Content-Type": "application/json"})
                assert answer.status_code == 422, (field, number, answer.text)
                error = answer.json()
                assert field in error["error"] and "finite" in error["error"], error
                assert [d["loc"][-1] for d in error["detail"]] == [field]
        # The server is still there and answers a well-formed request as before.
        assert api.get("/health").json()["status"] == "ok"


def _float_options(command, path=()):
    from robethichor.cli._common import is_float_option

    for param in getattr(command, "params", ()):
        if is_float_option(param):
            yield (*path, param.opts[0])
    for name, sub in getattr(command, "commands", {}).items():
        yield from _float_options(sub, (*path, name))


def test_every_float_option_refuses_nan_and_infinity_with_exit_2(capsys):
    from robethichor.cli import _command

    options = list(_float_options(_command()))
    assert ("agent", "--timeout") in options and len(options) >= 3
    for *command, option in options:
        for number in ("nan", "inf", "-inf", "1e400"):
            code, text = _cli(capsys, *command, option, number)
            assert code == 2, (command, option, number, text)
            assert f"{number!r} is not a finite number" in text, text
            assert "Traceback" not in text


@pytest.mark.parametrize("name", ["profile_grade_nan.json", "profile_grade_minus_infinity.json",
                                  "profile_grade_1e400.json", "context_attribute_infinity.json"])
def test_a_json_document_with_a_non_finite_number_exits_2_naming_it(capsys, name):
    role = name.split("_", 1)[0]
    code, text = _cli(capsys, "validate", f"--{role}", BAD / name)
    assert code == 2, text
    assert str(BAD / name) in text and "is not a finite number" in text, text


# -- rdflib's literals --------------------------------------------------------------------


@pytest.mark.slow  # four fresh processes
def test_an_ill_typed_literal_gives_one_line_naming_file_and_term_and_no_traceback():
    cases = {"profile_grade_1e400.ttl": ("'1e400' is not a valid xsd:integer", "gradeValue"),
             "status_order_1e400.ttl": ("'1e400' is not a valid xsd:integer", "disclosureOrder"),
             "context_attribute_bad_datetime.ttl": ("is not a valid xsd:dateTime",
                                                    "flightDepartureTime"),
             # rdflib warns of this one (a UserWarning), and rewrites it as "false"
             "status_holds_maybe.ttl": ("an xsd:boolean other than true, false, 1 or 0",
                                        "holds")}
    for name, (message, term) in cases.items():
        done = _robethichor("validate", f"--{name.split('_', 1)[0]}", BAD / name)
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stderr and "Failed to convert" not in done.stderr
        assert "Warning" not in done.stderr
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert len(lines) == 1, done.stderr
        assert str(BAD / name) in lines[0] and message in lines[0] and term in lines[0]


# -- files that are not regular files -----------------------------------------------------


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_fifo_with_no_writer_is_refused_at_once(tmp_path):
    fifo = tmp_path / "profile.ttl"
    os.mkfifo(fifo)
    # A bound, not a speed target: before, this never returned.
    done = _robethichor("validate", "--profile", fifo, timeout=60)
    assert done.returncode == 2, done.stderr
    assert f"{fifo}: expected a regular file, got a named pipe (FIFO)" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_fifos_as_domain_rules_status_and_context_are_refused(tmp_path, capsys):
    fifo = tmp_path / "pipe.ttl"
    os.mkfifo(fifo)
    rules = tmp_path / "rules"
    rules.mkdir()
    os.mkfifo(rules / "rule.rq")
    for args in (("validate", "--status", fifo), ("validate", "--context", fifo),
                 ("validate", "--domain", fifo),
                 ("explain", "--profile", PROFILE_A, "--rules", rules,
                  "--status", SIM / "personas" / "A" / "user_status_airport.json",
                  "--context", SIM / "airport" / "context.json")):
        code, text = _cli(capsys, *args)
        assert code == 2, (args, text)
        assert "named pipe (FIFO)" in text, (args, text)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_fifo_or_device_as_rules_or_shapes_is_named_not_ignored(tmp_path, capsys):
    """Seen by f18: ``--rules FIFO`` was silently ignored (a folder with no .rq files)
    and ``--shapes FIFO`` said "no such shapes file" of a file that exists."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    explain = ("explain", "--profile", PROFILE_A,
               "--status", SIM / "personas" / "A" / "user_status_airport.json",
               "--context", SIM / "airport" / "context.json")
    for option, path, what in (("--rules", fifo, "named pipe (FIFO)"),
                               ("--rules", "/dev/null", "character device"),
                               ("--shapes", fifo, "named pipe (FIFO)"),
                               ("--shapes", "/dev/zero", "character device"),
                               ("--shapes", tmp_path, "got a folder")):
        code, text = _cli(capsys, *explain, option, path)
        assert code == 2, (option, path, text)
        assert what in text and "Traceback" not in text, (option, path, text)


# -- caps on the terms of one upload ------------------------------------------------------


def test_the_10000_grade_profile_of_the_issue_is_refused_naming_the_cap(capsys):
    big = BAD / "profile_10000_grades.json"
    assert 110_000 < big.stat().st_size < 125_000  # the issue's 119 KB
    assert sum(len(v) for v in json.loads(big.read_text()).values()) == 10_000
    code, text = _cli(capsys, "validate", "--profile", big)
    assert code == 2, text
    assert (f"{big}: 10000 grades in one profile, more than the cap of {Limits().grades} "
            "grades") in text
    assert "robethichor --max-grades N" in text and "ROBETHICHOR_MAX_GRADES=N" in text


def _profile(count: int) -> str:
    return json.dumps({"airport": {f"d{i}": i % 6 for i in range(1, count + 1)}})


def test_the_cap_is_what_refuses_and_the_option_raises_it(tmp_path, capsys):
    over = tmp_path / "ethic_profiles.json"
    over.write_text(_profile(Limits().grades + 1), encoding="utf-8")
    code, text = _cli(capsys, "validate", "--profile", over)
    assert code == 2 and "--max-grades" in text, text
    code, text = _cli(capsys, "--max-grades", Limits().grades + 1, "validate", "--profile", over)
    assert "--max-grades" not in text, text  # read and validated (unknown d501... warn)
    assert ENVIRONMENT["grades"] not in os.environ  # the option held for that command only


def test_a_bad_cap_in_the_environment_is_an_input_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(ENVIRONMENT["grades"], "lots")
    code, text = _cli(capsys, "validate", "--profile", PROFILE_A)
    assert code == 2 and "ROBETHICHOR_MAX_GRADES must be a positive whole number" in text


@pytest.mark.parametrize(("name", "cap"), [("status_10000_conditions.json", "conditions"),
                                           ("context_1000_attributes.json", "attributes"),
                                           ("profile_6000_triples.ttl", "triples")])
def test_each_cap_names_itself(capsys, name, cap):
    code, text = _cli(capsys, "validate", f"--{name.split('_', 1)[0]}", BAD / name)
    assert code == 2, text
    assert f"more than the cap of {getattr(Limits(), cap)} {cap}" in text
    assert f"--max-{cap} N" in text


def test_a_turtle_profile_over_the_grades_cap_is_refused(tmp_path, capsys):
    lines = ["@prefix re: <https://w3id.org/robethichor/core#> .",
             "@prefix air: <https://w3id.org/robethichor/airport#> .",
             "<urn:p> a re:EthicalProfile ; re:hasContextProfile <urn:cp> .",
             "<urn:cp> a re:ContextProfile ; re:forContextClass air:Airport ."]
    lines += [f"<urn:cp> re:hasGrade <urn:g{i}> . <urn:g{i}> re:gradeValue 1 ."
              for i in range(Limits().grades + 1)]
    profile = tmp_path / "profile.ttl"
    profile.write_text("\n".join(lines), encoding="utf-8")
    code, text = _cli(capsys, "validate", "--profile", profile)
    assert code == 2 and f"{Limits().grades + 1} grades in one profile" in text, text


@pytest.mark.network
@pytest.mark.slow  # pairs a browser session with a real server
def test_rest_and_the_app_import_refuse_the_10000_grade_profile_naming_the_cap():
    big = (BAD / "profile_10000_grades.json").read_bytes()
    with connector() as served:
        with served.api() as api:
            answer = api.put("/profile", content=big,
                             headers={"Content-Type": "application/json"})
            assert answer.status_code == 400, answer.text
            assert "--max-grades" in answer.json()["error"]
            assert answer.json()["term"] == "--max-grades"
        browser, csrf = served.paired()
        try:
            answer = browser.post("/app/profile/import", data={"csrf": csrf},
                                  files={"file": ("ethic_profiles.json", big,
                                                  "application/json")})
            assert answer.status_code == 422, answer.text[:500]
            assert "ethic_profiles.json" in answer.text and "--max-grades" in answer.text
        finally:
            browser.close()
        assert served.agent.ethics_manager.profile is None  # nothing changed


def test_a_party_with_infinity_is_an_input_error():
    from robethichor.agent import party_from_json

    for number in ("Infinity", "-Infinity", "NaN"):
        with pytest.raises(InputError, match="not a party document"):
            party_from_json(f'{{"weights": {{"d1": {number}}}, "conditions": []}}'.encode(),
                            name="x")
