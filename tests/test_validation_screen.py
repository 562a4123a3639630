"""The validation screen: it may vouch for clean data only, and never hides a result.

``_screen.screen`` lets a clean profile or status skip pyshacl. It is only
correct if, whenever it says "clean", pyshacl on the same data and ontology
reports nothing at all. These tests compare it with pyshacl on every example
of ``test_shapes`` and on hundreds of mutations of real scalability files,
and check that the batch loaders re-validate only the files that need it
while reporting what a run over the whole batch reports.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
from rdflib import BNode, Graph, Literal, URIRef
from test_shapes import CASES, parse

from robethichor._errors import InvalidInputError
from robethichor._resources import data_dir
from robethichor.ontology import (
    load_domain,
    load_profile,
    load_profiles,
    load_status,
    load_statuses,
)
from robethichor.ontology._loading import document_shapes
from robethichor.ontology._namespaces import PAPER, RDF, RDFS, RE, XSD
from robethichor.ontology._screen import (
    CLEAN,
    OFFENDER,
    UNKNOWN,
    _screen_enabled,
    screen,
    screen_state,
)
from robethichor.ontology._validation import _run_pyshacl, load_shapes, validate

ROOT = Path(__file__).resolve().parent.parent
SCALABILITY = ROOT / "tests" / "data" / "replication" / "scalability"


@pytest.fixture(scope="module")
def ontology() -> Graph:
    graph = Graph()
    for name in ("core", "paper", "airport", "hospital"):
        graph.parse(data_dir("ontologies") / f"{name}.ttl", format="turtle")
    return graph


@pytest.fixture(scope="module")
def domain25(tmp_path_factory):
    """The scalability domain cut to 25 conditions (pyshacl stays quick on it)."""
    folder = tmp_path_factory.mktemp("domain25")
    activations = json.loads((SCALABILITY / "disposition_activation.json").read_text())
    implications = json.loads((SCALABILITY / "ethical_implications.json").read_text())
    keep = {f"d{i}" for i in range(1, 26)}
    (folder / "disposition_activation.json").write_text(
        json.dumps({k: v for k, v in activations.items() if set(v) <= keep})
    )
    (folder / "ethical_implications.json").write_text(
        json.dumps({t: [d for d in ds if d in keep] for t, ds in implications.items()})
    )
    return load_domain(
        [folder / "disposition_activation.json", folder / "ethical_implications.json"]
    )


def test_screen_is_on_for_the_bundled_shapes() -> None:
    """Fails when a shapes file changed: review ``screen`` against it, then update
    ``_SCREENED_SHAPES_SHA256`` (until then every load runs pyshacl)."""
    assert _screen_enabled()


def _agrees(data: Graph, ontology: Graph | None) -> str:
    """The screen's state, after checking that "clean" means pyshacl reports nothing."""
    state, _ = screen_state(data, ontology=Graph() if ontology is None else ontology)
    if state == CLEAN:
        for shapes in (load_shapes(), document_shapes()):
            report = _run_pyshacl(data, ontology=ontology, shapes=shapes)
            assert report.violations == (), report.text()
    return state


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_screen_agrees_with_pyshacl_on_every_shape_example(case, ontology) -> None:
    _agrees(parse(case.good), ontology)
    assert _agrees(parse(case.bad), ontology) != CLEAN


def test_screen_vouches_for_the_clean_profile_and_status_examples(ontology) -> None:
    """Most good profile and status examples are screened (else the screen is useless)."""
    screened = [
        c.name for c in CASES if _agrees(parse(c.good), ontology) == CLEAN
    ]
    assert len(screened) >= 20, screened


def test_screen_without_ontology_knows_nothing() -> None:
    data = parse(
        "ex:p a re:EthicalProfile ; re:hasContextProfile ex:cp .\n"
        "ex:cp a re:ContextProfile ; re:forContextClass air:Airport ; re:hasGrade ex:g .\n"
        "ex:g a re:Grade ; re:gradedDisposition paper:d1 ; re:gradeValue 3 .\n"
    )
    assert _agrees(data, None) == OFFENDER
    assert not validate(data).conforms


def _mutations(graph: Graph, rng: random.Random, count: int):
    """Small edits of a loaded document, each yielding a new graph."""
    triples = sorted(graph, key=lambda t: (str(t[0]), str(t[1]), str(t[2])))
    subjects = sorted({s for s, _, _ in triples}, key=str)
    odd_values = [
        Literal("yes"), Literal("2", datatype=XSD.integer), Literal(0), Literal(-1),
        Literal(6), Literal(99), Literal("x", datatype=XSD.integer), Literal(True),
        Literal("true", datatype=XSD.boolean), Literal("1", datatype=XSD.boolean),
        Literal(3.0), Literal("3", datatype=XSD.int), PAPER.d1, PAPER.d99, PAPER.levitating,
        PAPER.s1, RE.Context, RE.StatusCondition, URIRef("urn:x:unknown"), BNode(),
    ]
    odd_types = [
        RE.Grade, RE.ConditionAssertion, RE.ContextProfile, RE.UserStatus,
        RE.EthicalProfile, RE.Disposition, RE.GradeScale, RE.Context, PAPER.sim,
    ]
    predicates = sorted({p for _, p, _ in triples}, key=str) + [RE.locatedAt, RE.minGrade]
    for _ in range(count):
        mutated = Graph()
        for t in triples:
            mutated.add(t)
        for _ in range(rng.choice((1, 1, 1, 2))):
            kind = rng.randrange(6)
            s, p, o = rng.choice(triples)
            if kind == 0:
                mutated.remove((s, p, o))
            elif kind == 1:
                mutated.remove((s, p, o))
                mutated.add((s, p, rng.choice(odd_values)))
            elif kind == 2:
                mutated.add((s, p, rng.choice(odd_values)))
            elif kind == 3:
                mutated.add((rng.choice(subjects), RDF.type, rng.choice(odd_types)))
            elif kind == 4:
                mutated.add((rng.choice(subjects), rng.choice(predicates), rng.choice(subjects)))
            else:
                mutated.add((rng.choice(subjects), RDFS.subClassOf, rng.choice(odd_types)))
        yield mutated


@pytest.mark.parametrize("kind", ["status", "profile"])
def test_screen_agrees_with_pyshacl_on_mutated_files(kind, domain25) -> None:
    """Clean files are screened; a mutation the screen calls clean, pyshacl passes too."""
    if kind == "status":
        path = SCALABILITY / "25" / "statuses" / "25" / "user_status_25_25-1.json"
        graph = load_status(path, domain=domain25, validate=False).graph
    else:
        path = SCALABILITY / "25" / "profiles" / "ethic_profiles_25-1.json"
        graph = load_profile(path, domain=domain25, validate=False).graph
    ontology = domain25.document_validation_graph
    assert _agrees(graph, ontology) == CLEAN
    states = {CLEAN: 0, OFFENDER: 0, UNKNOWN: 0}
    for mutated in _mutations(graph, random.Random(f"screen-{kind}"), 150):
        state = _agrees(mutated, ontology)
        states[state] += 1
        if state != CLEAN:
            continue
        full = _run_pyshacl(mutated, ontology=domain25.validation_graph, shapes=document_shapes())
        assert full.violations == (), full.text()
    assert all(states.values()), states  # every outcome was exercised


def test_document_graph_gives_the_reports_of_the_full_domain(domain25, tmp_path) -> None:
    """The slim domain graph hides nothing the document shapes look at."""
    bad = tmp_path / "s.json"
    bad.write_text(json.dumps({"s1": True, "levitating": True}))
    graph = load_status(bad, domain=domain25, validate=False).graph
    slim = _run_pyshacl(graph, ontology=domain25.document_validation_graph,
                        shapes=document_shapes())
    full = _run_pyshacl(graph, ontology=domain25.graph, shapes=document_shapes())
    assert not slim.conforms
    assert slim == full


def test_batch_revalidates_only_the_file_at_fault_with_the_same_report(domain25, tmp_path):
    files = sorted((SCALABILITY / "25" / "statuses" / "25").glob("*.json"))[:4]
    bad = tmp_path / "bad.json"
    data = json.loads(files[0].read_text())
    data["levitating"] = True
    bad.write_text(json.dumps(data))
    with pytest.raises(InvalidInputError) as err:
        load_statuses([*files, bad], domain=domain25)
    assert str(bad) in str(err.value)
    assert not any(str(f) in str(err.value) for f in files)
    graphs = [load_status(p, domain=domain25, validate=False).graph for p in [*files, bad]]
    merged = Graph()
    for g in graphs:
        merged += g
    whole = _run_pyshacl(merged, ontology=domain25.document_validation_graph,
                         shapes=document_shapes())
    assert err.value.report == whole


def test_batch_sees_conflicts_between_files_that_are_clean_alone(domain25, tmp_path):
    """Two Turtle profiles each fine alone, but binding one context profile twice."""
    head = (
        "@prefix re: <https://w3id.org/robethichor/core#> .\n"
        "@prefix paper: <https://w3id.org/robethichor/paper#> .\n"
        "@prefix ex: <http://example.org/test#> .\n"
        "ex:cp a re:ContextProfile ; re:forContextClass {cls} ; re:hasGrade ex:g{i} .\n"
        "ex:g{i} a re:Grade ; re:gradedDisposition paper:d{i} ; re:gradeValue 3 .\n"
        "ex:p{i} a re:EthicalProfile ; re:hasContextProfile ex:cp .\n"
    )
    (tmp_path / "p1.json").write_text(json.dumps({"sim": {"d1": 3}}))
    one, two = tmp_path / "a.ttl", tmp_path / "b.ttl"
    one.write_text(head.replace("{cls}", "re:TransportHub").replace("{i}", "1"))
    two.write_text(head.replace("{cls}", "re:PublicSpace").replace("{i}", "2"))
    for path in (one, two):
        graph = Graph().parse(path, format="turtle")
        assert screen(graph, ontology=domain25.document_validation_graph), path
    with pytest.raises(InvalidInputError, match="MaxCountConstraintComponent"):
        load_profiles([one, two, tmp_path / "p1.json"], domain=domain25)


def _replication_batches():
    """Every profile and status of the replication package, one batch per domain size."""
    simulation = ROOT / "tests" / "data" / "replication" / "simulation"
    personas = sorted((simulation / "personas").iterdir())
    yield (
        None,
        [p / "ethic_profiles.json" for p in personas],
        [s for p in personas for s in sorted(p.glob("user_status_*.json"))],
    )
    for n in (25, 50, 100, 200, 300):
        root = SCALABILITY / str(n)
        yield (
            [SCALABILITY / name for name in ("disposition_activation.json",
                                             "ethical_implications.json")],
            sorted((root / "profiles").glob("*.json")),
            sorted((root / "statuses").glob("*/*.json")),
        )


def test_pyshacl_accepts_every_replication_file_the_screen_vouches_for() -> None:
    """The experiments and the published-run tests load these files through the screen;
    here pyshacl itself validates every one of them (50 profiles and 250 statuses of the
    scalability cases, the ten personas), so the published results rest on real SHACL."""
    checked = 0
    for domain_files, profiles, statuses in _replication_batches():
        domain = load_domain(domain_files)
        graphs = [p.graph for p in load_profiles(profiles, domain=domain, validate=False)]
        graphs += [s.graph for s in load_statuses(statuses, domain=domain, validate=False)]
        ontology = domain.document_validation_graph
        assert screen_state(graphs, ontology=ontology)[0] == CLEAN
        batch = Graph()
        for graph in graphs:
            batch += graph
        report = _run_pyshacl(batch, ontology=ontology, shapes=document_shapes())
        assert report.conforms, report.text()
        checked += len(graphs)
    assert checked == 10 + 20 + 5 * (10 + 50)
