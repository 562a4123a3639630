"""A closed world where users make typos, and ``validate --domain`` without Java.

Real files: ``tests/data/bad`` (typos, wrong kinds, empty files), the
campus-like domain of ``tests/data/catalog`` and the replication personas.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from robethichor._errors import InputError, InvalidInputError
from robethichor.cli import main
from robethichor.ontology import load_context, load_domain, load_profile

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "data" / "bad"
SIM = ROOT / "tests" / "data" / "replication" / "simulation"
MALL = ROOT / "tests" / "data" / "catalog" / "protege" / "mall.ttl"


def _run(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out + out.err


@pytest.mark.parametrize(("name", "typo", "known"), [
    ("profile_typo_hasContextProfil.ttl", "re:hasContextProfil", "re:hasContextProfile"),
    ("profile_typo_class.ttl", "hos:Hospitl", "hos:Hospital"),
    ("profile_typo_gradeValue.ttl", "re:gradeValu", "re:gradeValue"),
])
def test_an_undeclared_term_is_a_violation_naming_the_closest_known_one(name, typo, known):
    with pytest.raises(InvalidInputError) as caught:
        load_profile(BAD / name, domain=load_domain())
    message = str(caught.value)
    assert typo in message and "is not a" in message
    assert f"did you mean {known}?" in str(caught.value)


def test_known_terms_come_from_the_loaded_ontologies_not_a_list(tmp_path):
    """A term declared by an added ontology is known; the same term without it is not."""
    profile = tmp_path / "mall_profile.ttl"
    profile.write_text(
        "@prefix re: <https://w3id.org/robethichor/core#> .\n"
        "@prefix paper: <https://w3id.org/robethichor/paper#> .\n"
        "<urn:p> a re:EthicalProfile ; re:hasContextProfile <urn:cp> .\n"
        "<urn:cp> a re:ContextProfile ; re:forContextClass paper:Mall .\n")
    with pytest.raises(InvalidInputError,
                       match="paper:Mall, which a context profile is bound to .* not a context"):
        load_profile(profile, domain=load_domain())
    extra = tmp_path / "mall.ttl"
    extra.write_text(
        "@prefix re: <https://w3id.org/robethichor/core#> .\n"
        "@prefix paper: <https://w3id.org/robethichor/paper#> .\n"
        "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
        "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
        "<urn:mall> a owl:Ontology ; owl:imports <https://w3id.org/robethichor/paper> .\n"
        "paper:Mall a owl:Class ; rdfs:subClassOf re:Context .\n")
    assert load_profile(profile, domain=load_domain([extra])).iri == "urn:p"


@pytest.mark.parametrize(("role", "name", "expected"), [
    ("profile", "profile_is_a_status.ttl", "no re:EthicalProfile"),
    ("status", "status_is_a_profile.ttl", "no re:UserStatus"),
    ("profile", "profile_empty.ttl", "empty"),
    ("status", "status_empty.json", "empty"),
])
def test_a_file_that_holds_no_document_of_its_kind_is_an_error(capsys, role, name, expected):
    code, text = _run(capsys, "validate", f"--{role}", BAD / name)
    assert code in (1, 2) and expected in text and str(BAD / name) in text
    assert "does not conform" in text or "error:" in text


def test_an_unknown_legacy_context_name_lists_the_known_ones_unless_free(capsys, tmp_path):
    with pytest.raises(InputError) as caught:
        load_context(BAD / "context_typo_location.json", domain=load_domain())
    assert "'airprot'" in str(caught.value) and "airport, hospital" in str(caught.value)
    code, text = _run(capsys, "validate", "--context", BAD / "context_typo_location.json")
    assert code == 2 and "--free-contexts" in text
    mall = tmp_path / "context.json"
    mall.write_text(json.dumps({"location": "mall"}))
    code, text = _run(capsys, "validate", "--free-contexts", "--context", mall)
    assert code == 0, text


def test_validate_domain_without_java_shows_shacl_and_skips_owl_naming_no_reasoner(
        capsys, tmp_path, monkeypatch):
    # A domain with a SHACL violation: a grade scale whose minimum exceeds its maximum.
    broken = tmp_path / "broken.ttl"
    broken.write_text(MALL.read_text().replace(
        "mall:useEscalator a re:Task ;",
        "mall:scale a re:GradeScale ; re:minGrade 7 ; re:maxGrade 3 .\n"
        "mall:useEscalator a re:Task ;").replace(", <https://example.org/mall/places>", ""))
    monkeypatch.setenv("PATH", str(tmp_path))  # no java on this PATH
    code, text = _run(capsys, "validate", "--domain", broken)
    assert code == 1  # from SHACL
    assert "minGrade 7" in text and "--no-reasoner" in text and "OWL check skipped" in text
    code, text = _run(capsys, "validate", "--domain", MALL)
    assert code == 0 and "--no-reasoner" in text
    code, text = _run(capsys, "validate", "--reasoner", "--domain", MALL)
    assert code == 3 and "Java" in text
    assert os.environ["PATH"] == str(tmp_path)
