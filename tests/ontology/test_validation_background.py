"""The reused background (a loaded domain validated once) changes no verdict.

``run_pyshacl(..., background=digest)`` lays the documents over a graph of
the domain with its background marks built once, instead of copying the
domain per run (``_validation._Background``). These tests hold it to the
copying path: every shape example gets the same report both ways, the
background graph is left exactly as it was (a refused document leaves
nothing behind), a document that describes a domain node is checked by the
domain shapes, and a context document that breaks a context shape is still
refused through the ROS bridge's path at n = 300.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from rdflib import Graph
from test_shapes import CASES, parse

from robethichor._errors import InvalidInputError
from robethichor.ontology import Document, load_context
from robethichor.ontology._validation import (
    RSH,
    _background,
    clear_report_cache,
    load_shapes,
    run_pyshacl,
)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ontology() -> Graph:
    from robethichor._resources import data_dir

    graph = Graph()
    for name in ("core", "paper", "airport", "hospital"):
        graph.parse(data_dir("ontologies") / f"{name}.ttl", format="turtle")
    return graph


def _snapshot(store) -> set:  # noqa: ANN001 (the background's native store)
    return store.quads()


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_every_shape_example_gets_the_same_report_over_the_reused_background(
    case, ontology: Graph
) -> None:
    shapes = load_shapes()
    digest = f"test-background-{id(ontology)}"
    base = _background(digest, ontology).store
    before = _snapshot(base)
    for text in (case.good, case.bad):
        data = parse(text)
        copied = run_pyshacl([data], ontology=ontology, shapes=shapes)
        reused = run_pyshacl([data], ontology=ontology, shapes=shapes, background=digest)
        assert reused == copied, f"{case.name}\n{reused.text()}\n--- vs ---\n{copied.text()}"
        assert _snapshot(base) == before, "the run left quads in the background store"


@pytest.mark.slow  # four pyshacl runs for each refused shape example
def test_each_run_over_the_reused_background_answers_for_its_own_documents(
    ontology: Graph,
) -> None:
    """No answer of one run outlives it: bad, good, bad again over one background.

    (Replaces a test of the removed per-graph cache of SPARQL target rows:
    the behaviour it guarded is that a changed data graph is never answered
    from an earlier run.)
    """
    shapes = load_shapes()
    digest = f"test-runs-{id(ontology)}"
    refused = [c for c in CASES if c.severity == "Violation"]
    assert len(refused) >= 5
    for case in refused:
        bad, good = parse(case.bad), parse(case.good)
        first = run_pyshacl([bad], ontology=ontology, shapes=shapes, background=digest)
        clean = run_pyshacl([good], ontology=ontology, shapes=shapes, background=digest)
        again = run_pyshacl([bad], ontology=ontology, shapes=shapes, background=digest)
        assert not first.conforms and again == first, case.name
        assert clean.conforms, f"{case.name}: {clean.text()}"
        assert clean == run_pyshacl([good], ontology=ontology, shapes=shapes), case.name


def test_a_document_describing_a_domain_node_is_checked_by_the_domain_shapes(
    ontology: Graph,
) -> None:
    """A condition of the domain given a bad activation is refused, both ways."""
    shapes = load_shapes()
    digest = f"test-describe-{id(ontology)}"
    base = _background(digest, ontology).store
    before = _snapshot(base)
    condition = next(s for s in ontology.subjects() if str(s).endswith("#injured"))
    data = parse(f"<{condition}> <https://w3id.org/robethichor/core#activates> ex:nothing .")
    copied = run_pyshacl([data], ontology=ontology, shapes=shapes)
    reused = run_pyshacl([data], ontology=ontology, shapes=shapes, background=digest)
    assert not reused.conforms and reused == copied
    assert any("nothing" in v.message for v in reused.errors), reused.text()
    assert _snapshot(base) == before


def test_a_document_cannot_mark_itself_as_background(ontology: Graph) -> None:
    """Marks written in an input are dropped: a bad condition stays refused."""
    shapes = load_shapes()
    digest = f"test-marks-{id(ontology)}"
    data = parse(
        "ex:cx rdfs:subClassOf re:StatusCondition ; re:activates ex:nothing .\n"
        f"<{RSH.data}> <{RSH.background}> true .\n"
        f"ex:other <{RSH.checked}> true .\n"
    )
    for report in (run_pyshacl([data], ontology=None, shapes=shapes),
                   run_pyshacl([data], ontology=ontology, shapes=shapes),
                   run_pyshacl([data], ontology=ontology, shapes=shapes, background=digest)):
        assert not report.conforms
        assert any("nothing" in v.message for v in report.errors), report.text()


@pytest.mark.slow
def test_a_bad_context_is_refused_through_the_bridge_path_at_n_300(tmp_path: Path) -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from _scalability_data import trimmed_domain_files
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    from robethichor.ros import load_bridge_domain

    domain = load_bridge_domain(trimmed_domain_files(300, tmp_path))
    clear_report_cache()

    def context(body: dict | str, fmt: str = "json"):  # noqa: ANN202
        text = body if isinstance(body, str) else json.dumps(body)
        return load_context(Document(text, format=fmt, source="monitored_properties message"),
                            domain=domain, base="urn:test:context")

    assert context({"location": "sim", "reading": 1}) is not None
    bad = ("@prefix re: <https://w3id.org/robethichor/core#> .\n"
           "<urn:test:ctx> re:locatedAt <urn:test:nowhere> ; a <urn:test:Spaceport> .\n")
    for _ in range(2):  # refused each time, not only on a first, copying run
        with pytest.raises(InvalidInputError) as refused:
            context(bad, "turtle")
        assert "Spaceport" in str(refused.value)
        clear_report_cache()
    # a valid new context after the refusals still conforms (nothing was left behind)
    assert context({"location": "sim_b", "reading": 2}) is not None


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_both_starting_points_of_the_flag_give_the_same_report(case, ontology: Graph,
                                                               monkeypatch) -> None:
    """``rsh:fromMarks`` and ``rsh:fromDomain`` only order rdflib's work: same results."""
    from robethichor.ontology import _validation

    shapes = load_shapes()
    reports = {}
    for start in (RSH.fromMarks, RSH.fromDomain):
        monkeypatch.setattr(_validation, "_flag",
                            lambda marks, _onto, start=start: (RSH.data, RSH.background, start))
        reports[start] = [run_pyshacl([parse(t)], ontology=ontology, shapes=shapes)
                          for t in (case.good, case.bad)]
    assert reports[RSH.fromMarks] == reports[RSH.fromDomain]
    assert not reports[RSH.fromDomain][1].conforms or case.severity != "Violation"


def test_a_background_built_afresh_after_many_runs_gives_the_same_reports(
    ontology: Graph, monkeypatch
) -> None:
    """Oxigraph keeps removed quads: the background is rebuilt past a threshold, same reports.

    With the threshold at one quad every run rebuilds; each report still equals
    the copying path's, and the store the next run uses holds exactly the
    domain's quads and the flag (no document, no mark, nothing removed kept).
    """
    from robethichor.ontology import _validation

    monkeypatch.setattr(_validation, "_worn", lambda removed, size: removed > 0)
    shapes = load_shapes()
    digest = f"test-rebuild-{id(ontology)}"
    background = _background(digest, ontology)
    before = _snapshot(background.store)
    stores = {id(background.store)}
    for case in [c for c in CASES if c.severity == "Violation"][:3]:
        for text in (case.bad, case.good, case.bad):
            data = parse(text)
            reused = run_pyshacl([data], ontology=ontology, shapes=shapes, background=digest)
            assert reused == run_pyshacl([data], ontology=ontology, shapes=shapes), case.name
            assert _snapshot(background.store) == before, case.name
            stores.add(id(background.store))
    assert len(stores) > 1, "the store was never built afresh"


@pytest.mark.parametrize("worn", [False, True], ids=["laid-and-removed", "batch-rebuilt"])
def test_converted_json_laid_from_its_text_gets_the_report_of_its_triples(worn, monkeypatch):
    """A converted JSON document is laid over the background from its N-Triples text
    (``PendingStore``, rdflib's indexes unfilled): each report equals plain pyshacl's
    copying path over an ordinary graph holding the same triples, a refused grade and an
    unknown condition included, whether the run lays and removes the documents or wears the
    store out and rebuilds it; the store is left as it was, laying them gives the very
    quads (and ``rsh:checked`` marks) of their triples, and the lists stay unfilled."""
    from robethichor.ontology import _validation, load_domain
    from robethichor.ontology._engines import pending_triples
    from robethichor.ontology._legacy import convert_legacy

    if worn:
        monkeypatch.setattr(_validation, "_worn", lambda removed, size: removed >= 0)
    grid = ROOT / "tests" / "data" / "replication" / "scalability"
    domain = load_domain([grid / "disposition_activation.json", grid / "ethical_implications.json"])
    profile = json.loads((grid / "25" / "profiles" / "ethic_profiles_25-1.json").read_text())
    status = json.loads((grid / "25" / "statuses" / "10" / "user_status_25_10-1.json").read_text())
    documents = [
        ("profile", profile, "good-profile"), ("status", status, "good-status"),
        ("profile", {"sim": {**profile["sim"], "d2": 9}}, "grade-off-the-scale"),
        ("status", {**status, "no_such_condition": True}, "unknown-condition")]
    graphs = [convert_legacy(data, name, domain=domain, kind=kind).graph
              for kind, data, name in documents]
    plain = []
    for graph in graphs:
        copy = Graph()
        for triple in pending_triples(graph) or ():
            copy.add(triple)
        plain.append(copy)
    shapes = domain.shapes
    background = _background(domain.digest, domain.graph)
    before = _snapshot(background.store)
    clear_report_cache()
    for batch, copies in ((graphs[:1], plain[:1]), (graphs, plain), (graphs[2:3], plain[2:3])):
        laid = run_pyshacl(batch, ontology=domain.graph, shapes=shapes, background=domain.digest)
        assert laid == run_pyshacl(copies, ontology=domain.graph, shapes=shapes)
        assert _snapshot(_background(domain.digest, domain.graph).store) == before
    assert not laid.conforms
    from_text, from_terms = _validation.NativeStore(), _validation.NativeStore()
    marks = _validation._laid(from_text, graphs)
    assert marks == _validation._laid(from_terms, plain) > 0
    assert from_text.quads() == from_terms.quads()  # the same quads, marks included
    assert all(pending_triples(graph) is not None for graph in graphs)
