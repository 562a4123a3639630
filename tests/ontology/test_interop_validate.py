"""``robethichor validate --mapping``: each mistake a mapping set can hold, named with its line.

Exit codes: 0 when the set conforms (warnings printed), 1 with errors (or
warnings and --strict), 2 when a file cannot be read.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
INTEROP = ROOT / "examples" / "interop"
BOTH = ["--domain", str(INTEROP / "hospital-v1.ttl"), "--domain", str(INTEROP / "hospital-v2.ttl")]
HEAD = """@prefix hx1:  <https://example.org/interop/hospital/v1#> .
@prefix hx2:  <https://example.org/interop/hospital/v2#> .
@prefix ex:   <https://example.org/elsewhere#> .
@prefix skos: <http://www.w3.org/2004/02/skos/core#> .
"""


def _validate(capsys: pytest.CaptureFixture[str], tmp_path: Path, body: str,
              *extra: str, name: str = "m.ttl") -> tuple[int, dict]:
    path = tmp_path / name
    path.write_text(body, encoding="utf-8")
    code = main(["validate", "--mapping", str(path), *BOTH, "--json", *extra])
    out = capsys.readouterr()
    return code, (json.loads(out.out) if out.out.strip() else {"err": out.err})


def test_the_worked_examples_conform(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "--mapping", str(INTEROP / "hospital-v1-v2.ttl"), *BOTH]) == 0
    assert "5 mapping(s), 0 error(s), 0 warning(s): conforms" in capsys.readouterr().out
    code = main(["validate", "--mapping", str(INTEROP / "acme-robethichor.sssom.tsv"),
                 "--domain", str(INTEROP / "acme-airport.ttl")])
    out = capsys.readouterr().out
    assert code == 0
    assert "acme-robethichor.sssom.tsv:15: warning (skipped)" in out
    assert "skos:closeMatch: a loose match" in out
    # --strict turns the warning into a failure
    assert main(["validate", "--mapping", str(INTEROP / "acme-robethichor.sssom.tsv"),
                 "--domain", str(INTEROP / "acme-airport.ttl"), "--strict"]) == 1


def test_a_missing_class_is_named_with_a_suggestion(capsys, tmp_path: Path) -> None:  # noqa: ANN001
    code, report = _validate(capsys, tmp_path, HEAD + "\nhx1:fracture skos:exactMatch "
                             "hx2:bone_fractur .\n")
    assert code == 1 and report["conforms"] is False
    (error,) = report["errors"]
    assert error["kind"] == "missing-class" and error["where"].endswith("m.ttl:6")
    assert "hospital/v2#bone_fractur is not declared" in error["message"]
    assert "did you mean https://example.org/interop/hospital/v2#bone_fracture?" \
        in error["message"]


def test_a_row_no_robot_can_use(capsys, tmp_path: Path) -> None:  # noqa: ANN001
    code, report = _validate(capsys, tmp_path, HEAD + "ex:a skos:exactMatch ex:b .\n")
    assert code == 1
    assert [e["kind"] for e in report["errors"]] == ["unknown-terms"]
    assert "neither https://example.org/elsewhere#a nor" in report["errors"][0]["message"]


def test_a_cycle_of_narrower_matches(capsys, tmp_path: Path) -> None:  # noqa: ANN001
    code, report = _validate(capsys, tmp_path, HEAD + (
        "hx2:airborne_infection skos:broadMatch hx1:respiratory_infection .\n"
        "hx1:respiratory_infection skos:broadMatch hx2:airborne_infection .\n"))
    assert code == 1
    (error,) = report["errors"]
    assert error["kind"] == "cycle"
    assert "say so with skos:exactMatch" in error["message"]


def test_a_cycle_through_narrow_match_and_an_exact_match(capsys, tmp_path: Path) -> None:  # noqa: ANN001
    code, report = _validate(capsys, tmp_path, HEAD + (
        "hx1:fracture skos:exactMatch hx2:bone_fracture .\n"
        "hx1:fracture skos:narrowMatch hx2:bone_fracture .\n"))
    assert code == 1 and [e["kind"] for e in report["errors"]] == ["cycle"]


def test_conflicting_exact_matches(capsys, tmp_path: Path) -> None:  # noqa: ANN001
    code, report = _validate(capsys, tmp_path, HEAD + (
        "hx1:fracture skos:exactMatch hx2:bone_fracture .\n"
        "hx1:fracture skos:exactMatch hx2:recovering .\n"))
    assert code == 1
    (error,) = report["errors"]
    assert error["kind"] == "conflict"
    assert "v2#bone_fracture and https://example.org/interop/hospital/v2#recovering" \
        in error["message"]


def test_an_unreadable_sssom_file_is_exit_2(capsys, tmp_path: Path) -> None:  # noqa: ANN001
    body = ("# curie_map:\n#   hx1: https://example.org/interop/hospital/v1#\n"
            "subject_id\tpredicate_id\tobject_id\n"
            "hx1:fracture\tskos:exactMatch\thx9:bone_fracture\n")
    code, report = _validate(capsys, tmp_path, body, name="m.sssom.tsv")
    assert code == 2
    assert "m.sssom.tsv:4: 'hx9:bone_fracture': prefix 'hx9' is not in the curie_map" \
        in report["err"]
    code, report = _validate(capsys, tmp_path, "subject_id\tobject_id\na\tb\n",
                             name="m.sssom.tsv")
    assert code == 2
    assert "m.sssom.tsv:1: the mapping table lacks column(s) predicate_id" in report["err"]
    assert "Traceback" not in report["err"]


def test_a_negated_sssom_row_is_not_used(capsys, tmp_path: Path) -> None:  # noqa: ANN001
    body = ("# curie_map:\n#   hx1: https://example.org/interop/hospital/v1#\n"
            "#   hx2: https://example.org/interop/hospital/v2#\n"
            "subject_id\tpredicate_modifier\tpredicate_id\tobject_id\n"
            "hx1:fracture\tNot\tskos:exactMatch\thx2:recovering\n")
    code, report = _validate(capsys, tmp_path, body, name="m.sssom.tsv")
    assert code == 0 and report["rows"] == 0
    assert report["warnings"][0]["where"].endswith("m.sssom.tsv:5")
    assert "negated" in report["warnings"][0]["message"]
