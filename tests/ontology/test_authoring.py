"""The authoring-time OWL check: HermiT over core + domain finds what SHACL cannot."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from agent_support import READY_S
from rdflib import Graph

from robethichor._errors import InputError, RuntimeFailure
from robethichor._resources import data_dir
from robethichor.ontology._authoring import AuthoringReport, check_consistency
from robethichor.ontology._validation import validate

DATA = Path(__file__).parent.parent / "data" / "authoring"
ONTOLOGIES = data_dir("ontologies")


@pytest.mark.slow  # seconds of OWL reasoning
def test_bundled_domains_are_consistent() -> None:
    report = check_consistency([ONTOLOGIES / "airport.ttl", ONTOLOGIES / "hospital.ttl"])
    assert report == AuthoringReport(
        consistent=True, unsatisfiable=(), message="consistent: every class is satisfiable"
    )
    assert report.ok


@pytest.mark.slow  # seconds of OWL reasoning
def test_class_under_two_disjoint_conditions_is_reported_unsatisfiable() -> None:
    path = DATA / "unsatisfiable_domain.ttl"
    # SHACL cannot see the problem: the broken domain is well-shaped ...
    graph = Graph().parse(path, format="turtle")
    for name in ("core", "paper"):
        graph.parse(ONTOLOGIES / f"{name}.ttl", format="turtle")
    assert validate(graph).conforms
    # ... but HermiT can.
    report = check_consistency(path)
    assert report.consistent
    assert report.unsatisfiable == ("http://example.org/broken#sleepy_insomniac",)
    assert not report.ok
    assert "http://example.org/broken#sleepy_insomniac" in report.message


@pytest.mark.slow  # seconds of OWL reasoning
def test_individual_in_two_disjoint_classes_is_inconsistent() -> None:
    report = check_consistency(DATA / "inconsistent_domain.ttl")
    assert not report.consistent
    assert not report.ok
    assert "inconsistent" in report.message


def test_missing_java_is_a_runtime_failure_naming_java(tmp_path: Path) -> None:
    missing = str(tmp_path / "no-java-here")
    with pytest.raises(RuntimeFailure, match="needs Java") as caught:
        check_consistency(DATA / "unsatisfiable_domain.ttl", java=missing)
    assert missing in str(caught.value)
    assert caught.value.exit_code == 3


def test_unreadable_domain_is_an_input_error_naming_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "broken.ttl"
    bad.write_text("@prefix ex: <http://example.org/> .\nex:a ex:b \n", encoding="utf-8")
    with pytest.raises(InputError) as caught:
        check_consistency(bad)
    assert str(bad) in str(caught.value)
    assert caught.value.source == str(bad)
    assert caught.value.exit_code == 2
    with pytest.raises(InputError, match="no such file"):
        check_consistency(tmp_path / "absent.ttl")


@pytest.mark.network  # starts a Python process
def test_run_time_modules_do_not_import_owlready2() -> None:
    """Validation (the run-time path) must work without owlready2 or Java."""
    import subprocess

    code = (
        "import sys\n"
        "import robethichor.ontology._validation\n"
        "import robethichor.ontology._authoring\n"
        "print('owlready2' in sys.modules)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        timeout=READY_S,
    )
    assert result.stdout.strip() == "False"
