"""A domain's author's typical mistakes, each refused (or, in the paper's JSON, warned) with a hint.

``tests/data/authoring/museum`` is a domain written from scratch on the core
ontology (a museum's gallery lift, Theo and Carla); ``mistakes/`` holds one
file per mistake and ``cases.json`` says, for each, the exit code, the term
the output must name and the suggestion it must make. Each case runs the real
command line (``robethichor validate``, and ``negotiate`` where a wrong file
could change who wins) with the mistaken file in place of the museum's own.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
AUTHORING = ROOT / "tests" / "data" / "authoring"
MUSEUM = AUTHORING / "museum"
CASES = json.loads((AUTHORING / "cases.json").read_text(encoding="utf-8"))["cases"]
GOOD = {
    "domain": MUSEUM / "museum.ttl",
    "context": MUSEUM / "context.ttl",
    "profile": MUSEUM / "users" / "theo_profile.ttl",
    "status": MUSEUM / "users" / "theo_status.ttl",
}
CARLA = (MUSEUM / "users" / "carla_profile.ttl", MUSEUM / "users" / "carla_status.ttl")


def _run(capsys, *args: object) -> tuple[int, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out + out.err


def _files(case: dict) -> dict[str, Path | None]:
    files: dict[str, Path | None] = dict(GOOD)
    if "domain" in case and case["domain"] is None:
        files["domain"] = None  # the bundled ontologies (the paper's JSON)
    files[case["role"]] = AUTHORING / case["file"]
    return files


def _check(case: dict, command: str, code: int, text: str) -> None:
    where = f"{command} {case['file']}:\n{text}"
    assert code == case["exit"], where
    assert "Traceback" not in text, where
    assert case["file"].split("/")[-1] in text, where
    assert case["term"] in text, where
    assert case["suggestion"] in text, where


def test_the_museum_domain_is_its_own_and_has_every_kind_of_mistake():
    assert len(CASES) >= 15
    assert {c["role"] for c in CASES} == {"domain", "profile", "status", "context"}
    domain = (MUSEUM / "museum.ttl").read_text(encoding="utf-8")
    # Written on the core alone: no bundled domain module is imported or named.
    assert "owl:imports <https://w3id.org/robethichor/core>" in domain
    for bundled in ("paper", "airport", "hospital", "replication"):
        assert f"robethichor/{bundled}" not in domain
    assert {p.name for p in (AUTHORING / "mistakes").iterdir()} == {
        c["file"].split("/")[-1] for c in CASES}


def test_the_museum_files_conform_and_theo_wins(capsys):
    code, text = _run(capsys, "validate", "--no-reasoner", "--domain", GOOD["domain"],
                      "--profile", GOOD["profile"], "--status", GOOD["status"],
                      "--profile", CARLA[0], "--status", CARLA[1], "--context", GOOD["context"])
    assert code == 0, text
    assert "conforms: 6 of 6 files conform" in text
    code, text = _run(capsys, "negotiate", "--json", "--first", "1", "--domain", GOOD["domain"],
                      "--context", GOOD["context"], "--user", GOOD["profile"], GOOD["status"],
                      "--user", *CARLA)
    assert code == 0, text
    assert json.loads(text)["winner"] == 1  # Theo: what a typo in his files must not change


@pytest.mark.parametrize("case", CASES, ids=[c["file"].split("/")[-1] for c in CASES])
def test_each_mistake_gives_its_exit_code_file_term_and_suggestion(capsys, case):
    files = _files(case)
    args: list[object] = ["validate", "--no-reasoner"]
    if files["domain"] is not None:
        args += ["--domain", files["domain"]]
    args += [f"--{case['role']}", files[case["role"]]] if case["role"] != "domain" else []
    _check(case, "validate", *_run(capsys, *args))
    if not case.get("negotiate"):
        return
    code, text = _run(capsys, "negotiate", "--first", "1", "--domain", files["domain"],
                      "--context", files["context"], "--user", files["profile"], files["status"],
                      "--user", *CARLA)
    _check(case, "negotiate", code, text)
    assert "wins" not in text  # refused, never a winner computed from a typo
