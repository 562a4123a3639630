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

Plain pyshacl's verdicts are recorded (``tests/oracle_support.py``,
``tests/data/oracle/test_shapes_truth.json``), keyed by a digest of the
graphs it is given and of the pyshacl and rdflib versions: each comparison
is with the record, and one whose data, ontology or shapes changed (or after
an upgrade) runs plain pyshacl live. The ``slow`` sample test runs plain
pyshacl live on one recorded comparison each run (rotating by day) and
requires the record. ``ROBETHICHOR_ORACLE=live`` runs plain pyshacl on
every one, ``ROBETHICHOR_ORACLE=refresh`` rewrites the record
(docs/testing.md).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from oracle_support import Oracle
from rdflib import Graph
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


def _ours(violations) -> set[tuple[str, str, str]]:
    return {(v.focus, v.constraint, v.severity) for v in violations if v.constraint != CLOSED}


@pytest.fixture(scope="module")
def domain():
    return load_domain()


#: The added shapes (tests/data/shapes) and domain files of each case of the last test.
ADDED = {
    "bundled": ([], []),
    "hospital-grades-d1": (["hospital_grades_d1.ttl"], []),
    "owl-deprecated": (["no_deprecated_condition.ttl"], ["deprecate_injured.ttl"]),
    "rdfs-comment": (["profile_has_comment.ttl"], []),
}
#: Every comparison with plain pyshacl, by the name its record goes under.
COMPARED = ["examples", *(f"{case}/{kind}" for case in ADDED for kind in ("profile", "status"))]


@pytest.fixture(scope="module")
def oracle():
    oracle = Oracle("test_shapes_truth", COMPARED, sample_size=1)
    yield oracle
    oracle.close()


def _namespaced(text: str, index: int) -> str:
    """A case's snippet with its own namespace, so every case fits in one graph."""
    return text.replace("ex:", f"ex{index}:")


def _examples() -> Graph:
    """All good and bad examples in one data graph."""
    prefixes = "".join(f"@prefix ex{i}: <http://example.org/case{i}#> .\n"
                       for i in range(2 * len(CASES)))
    body = "".join(_namespaced(c.good, 2 * i) + _namespaced(c.bad, 2 * i + 1)
                   for i, c in enumerate(CASES))
    return parse(prefixes + body)


def test_every_shape_example_validates_as_plain_pyshacl_says(domain, oracle):
    """All good and bad examples in one data graph: one project run, one plain run."""
    data = _examples()
    ours = _ours(validate(data, ontology=domain.graph).violations)
    plain = oracle.verdict("examples", data, domain.graph, load_shapes())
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


def _added(case: str):  # noqa: ANN202 (the domain, its shapes graph, each kind's data)
    extra, domain_files = ADDED[case]
    shapes_files = [SHAPES / name for name in extra]
    domain = load_domain([SHAPES / d for d in domain_files] or None, shapes=shapes_files)
    data = {}
    for kind, paths in FILES.items():
        data[kind] = Graph()
        for path in paths:
            data[kind].parse(path, format="turtle")
    return domain, load_shapes(shapes_files), data


@pytest.mark.parametrize("case", sorted(ADDED))
def test_added_shapes_change_the_verdict_exactly_as_pyshacl(case, oracle):
    domain, shapes, data = _added(case)
    changed = 0
    for kind, paths in FILES.items():
        ours = _loaded(kind, paths, domain)
        assert ours == oracle.verdict(f"{case}/{kind}", data[kind], domain.graph, shapes), kind
        changed += len({focus for focus, _, severity in ours if severity == "Violation"})
    # the bundled shapes accept every file; each added shape refuses some
    assert (changed == 0) is (case == "bundled")


@pytest.mark.slow  # plain pyshacl, live, on the sample (3 to 13 s)
def test_the_recorded_verdicts_are_plain_pyshacls_on_a_rotating_sample(domain, oracle):
    sample = oracle.sample_or_skip()
    assert len(sample) == 1, sample

    def inputs(name: str) -> tuple[str, Graph, Graph, Graph]:
        if name == "examples":
            return name, _examples(), domain.graph, load_shapes()
        case, kind = name.split("/")
        added, shapes, data = _added(case)
        return name, data[kind], added.graph, shapes

    if not oracle.check_sample(inputs(name) for name in sample):
        pytest.skip(f"no current record for {sample}")  # validated live by its own test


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
