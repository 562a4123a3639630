"""The shapes are the single source of truth: the project's verdict is plain pyshacl's.

Every shape example of ``test_shapes`` and every replication persona file
validates the same through robethichor (loaders, background marks, batch,
report cache) as through plain pyshacl over the full data (document plus
every loaded ontology, no marks). Added shapes (``--shapes``) change the
project's verdict exactly as they change pyshacl's, including shapes that
read predicates the bundled shapes never use (``owl:deprecated``,
``rdfs:comment``). The closed-vocabulary results (``_vocabulary``), which
are generated from the ontologies rather than written as shapes, are the
only results pyshacl does not produce, and are left out of the comparison.
"""

from __future__ import annotations

from pathlib import Path

import pyshacl
import pytest
from rdflib import Graph
from rdflib.namespace import RDF, SH
from test_shapes import CASES, parse

from robethichor._errors import InvalidInputError
from robethichor.cli import main
from robethichor.ontology import (
    load_domain,
    load_profile,
    load_profiles,
    load_shapes,
    load_statuses,
    validate,
)
from robethichor.ontology._vocabulary import CONSTRAINT as CLOSED

ROOT = Path(__file__).resolve().parents[2]
SHAPES = ROOT / "tests" / "data" / "shapes"
PERSONAS = ROOT / "examples" / "replication" / "personas"


def _plain(data: Graph, ontology: Graph, shapes: Graph) -> set[tuple[str, str, str]]:
    full = Graph()
    full += data
    full += ontology
    _, results, _ = pyshacl.validate(full, shacl_graph=shapes, inference="none",
                                     advanced=True, allow_warnings=True)
    found = set()
    for result in results.subjects(RDF.type, SH.ValidationResult):
        component = str(results.value(result, SH.sourceConstraintComponent))
        found.add((str(results.value(result, SH.focusNode)), component.rsplit("#", 1)[-1],
                   str(results.value(result, SH.resultSeverity)).rsplit("#", 1)[-1]))
    return found


def _ours(violations) -> set[tuple[str, str, str]]:
    return {(v.focus, v.constraint, v.severity) for v in violations if v.constraint != CLOSED}


@pytest.fixture(scope="module")
def domain():
    return load_domain()


def _namespaced(text: str, index: int) -> str:
    """A case's snippet with its own namespace, so every case fits in one graph."""
    return text.replace("ex:", f"ex{index}:")


@pytest.mark.slow  # seconds of pyshacl
def test_every_shape_example_validates_as_plain_pyshacl_says(domain):
    """All good and bad examples in one data graph: one project run, one plain run."""
    prefixes = "".join(f"@prefix ex{i}: <http://example.org/case{i}#> .\n"
                       for i in range(2 * len(CASES)))
    body = "".join(_namespaced(c.good, 2 * i) + _namespaced(c.bad, 2 * i + 1)
                   for i, c in enumerate(CASES))
    data = parse(prefixes + body)
    ours = _ours(validate(data, ontology=domain.graph).violations)
    plain = _plain(data, domain.graph, load_shapes())
    assert ours == plain
    assert len(plain) >= len(CASES)  # every bad example is reported


def _loaded(kind: str, paths: list[Path], domain) -> set[tuple[str, str, str]]:
    loader = load_profiles if kind == "profile" else load_statuses
    try:
        return _ours(v for doc in loader(paths, domain=domain) for v in doc.warnings)
    except InvalidInputError as error:
        return _ours(error.report.violations)


FILES = {
    "profile": [PERSONAS / p / "ethic_profiles.ttl" for p in ("A", "B", "C")]
    + [SHAPES / "profile_hospital_without_d1.ttl"],
    "status": [PERSONAS / p / "user_status_hospital.ttl" for p in ("A", "B", "C")],
}


@pytest.mark.slow  # seconds of pyshacl
@pytest.mark.parametrize(
    ("extra", "domain_files"),
    [
        ([], []),
        (["hospital_grades_d1.ttl"], []),
        (["no_deprecated_condition.ttl"], ["deprecate_injured.ttl"]),
        (["profile_has_comment.ttl"], []),
    ],
    ids=["bundled", "hospital-grades-d1", "owl-deprecated", "rdfs-comment"],
)
def test_added_shapes_change_the_verdict_exactly_as_pyshacl(extra, domain_files):
    shapes_files = [SHAPES / name for name in extra]
    domain = load_domain([SHAPES / d for d in domain_files] or None, shapes=shapes_files)
    shapes = load_shapes(shapes_files)
    changed = 0
    for kind, paths in FILES.items():
        ours = _loaded(kind, paths, domain)
        data = Graph()
        for path in paths:
            data.parse(path, format="turtle")
        assert ours == _plain(data, domain.graph, shapes), kind
        changed += len({focus for focus, _, severity in ours if severity == "Violation"})
    # the bundled shapes accept every file; each added shape refuses some
    assert (changed == 0) is (not extra)


def test_added_shapes_take_effect_on_the_command_line(capsys):
    profile = PERSONAS / "A" / "ethic_profiles.ttl"
    assert main(["validate", "--profile", str(profile)]) == 0
    capsys.readouterr()
    code = main(["validate", "--shapes", str(SHAPES / "profile_has_comment.ttl"),
                 "--profile", str(profile)])
    out = capsys.readouterr().out
    assert code == 1 and "no rdfs:comment" in out and str(profile) in out


def test_an_edited_shape_takes_effect_at_once(tmp_path, domain):
    """The report cache is keyed by the shapes' content: an edit is never answered from it."""
    shape = tmp_path / "rule.ttl"
    text = (SHAPES / "profile_has_comment.ttl").read_text()
    shape.write_text(text)
    profile = PERSONAS / "A" / "ethic_profiles.ttl"
    strict = load_domain(shapes=[shape])
    with pytest.raises(InvalidInputError):
        load_profile(profile, domain=strict)
    shape.write_text(text.replace("sh:minCount 1", "sh:minCount 0"))
    assert load_profile(profile, domain=load_domain(shapes=[shape])).warnings == ()
