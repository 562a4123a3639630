"""The native store changes no verdict: every result is plain pyshacl's on rdflib's store.

``test_shapes_truth`` holds the shape examples and the bundled personas to
plain pyshacl. This holds the rest of what issue 20 names: every file of the
adversarial corpus (``tests/data/bad``) that reaches SHACL, and the
documents of the domains the shapes were not written against (the campus
and service examples, the self-negotiation fork's JSON domain, and the
replication's JSON domains), each through robethichor's run (oxigraph
store, reused background, marks) and through ``pyshacl.validate`` over the
document plus the domain on rdflib's memory store, with no marks.
"""

from __future__ import annotations

import json
from pathlib import Path

import pyshacl
import pytest
from rdflib import Graph
from rdflib.namespace import RDF, SH

from robethichor._errors import InputError
from robethichor._resources import data_dir
from robethichor.ontology import load_domain
from robethichor.ontology._loading import _read
from robethichor.ontology._validation import run_pyshacl
from robethichor.ontology._vocabulary import CONSTRAINT as CLOSED

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "data" / "bad"
CORPUS = sorted(json.loads((BAD / "culprits.json").read_text(encoding="utf-8")))
EXAMPLES = ROOT / "examples"
FORK = ROOT / "tests" / "data" / "self_negotiation"
SIM = ROOT / "tests" / "data" / "replication" / "simulation"
SCALE = ROOT / "tests" / "data" / "replication" / "scalability"
PAPER_TTL = data_dir("ontologies") / "paper.ttl"


def _plain(data: Graph, ontology: Graph, shapes: Graph) -> set[tuple[str, str, str]]:
    full = Graph()
    full += data
    full += ontology
    _, results, _ = pyshacl.validate(full, shacl_graph=shapes, inference="none",
                                     advanced=True, allow_warnings=True)
    return {(str(results.value(r, SH.focusNode)),
             str(results.value(r, SH.sourceConstraintComponent)).rsplit("#", 1)[-1],
             str(results.value(r, SH.resultSeverity)).rsplit("#", 1)[-1])
            for r in results.subjects(RDF.type, SH.ValidationResult)}


def _ours(data: Graph, domain) -> set[tuple[str, str, str]]:  # noqa: ANN001 (a Domain)
    report = run_pyshacl([data], ontology=domain.graph, shapes=domain.shapes,
                         background=domain.digest)
    return {(v.focus, v.constraint, v.severity) for v in report.violations
            if v.constraint != CLOSED}


@pytest.fixture(scope="module")
def bundled():
    return load_domain()


@pytest.mark.slow  # seconds of plain pyshacl
def test_every_corpus_file_that_reaches_shacl_gets_plain_pyshacls_verdict(bundled):
    compared, refused = 0, 0
    for name in CORPUS:
        kind = name.split("_", 1)[0]
        try:
            data, _known = _read(BAD / name, kind, domain=bundled, base=None)
        except InputError:
            continue  # refused before SHACL (parse, bounds, JSON shape)
        ours = _ours(data, bundled)
        assert ours == _plain(data, bundled.graph, bundled.shapes), name
        compared += 1
        refused += any(severity == "Violation" for _, _, severity in ours)
    assert compared >= 20 and refused >= 10, (compared, refused)


def _documents(*patterns: tuple[Path, str]) -> list[tuple[Path, str]]:
    found = []
    for folder, pattern in patterns:
        for path in sorted(folder.glob(pattern)):
            name = path.name
            kind = ("profile" if "profile" in name else "status" if "status" in name
                    else "context")
            found.append((path, kind))
    return found


HELD_OUT = {
    "campus": ([PAPER_TTL, EXAMPLES / "campus" / "campus.ttl"],
               _documents((EXAMPLES / "campus" / "users", "*.ttl"),
                          (EXAMPLES / "campus", "context.ttl"))),
    "service": ([EXAMPLES / "service" / "service.ttl"],
                _documents((EXAMPLES / "service" / "users", "*/*.ttl"),
                           (EXAMPLES / "service", "context.ttl"))),
    "self-negotiation": ([FORK / "disposition_activation.json",
                          FORK / "ethical_implications.json"],
                         _documents((FORK, "[AB]/*.json"))),
    "simulation": ([SIM / "disposition_activation.json", SIM / "ethical_implications.json"],
                   _documents((SIM / "personas", "A/*.json"), (SIM / "airport", "*.json"))),
    "scalability": ([SCALE / "disposition_activation.json",
                     SCALE / "ethical_implications.json"],
                    _documents((SCALE / "25" / "profiles", "*-1.json"),
                               (SCALE / "25" / "statuses", "*/*_25_100-1.json"),
                               (SCALE, "context.json"))),
}


@pytest.mark.slow  # seconds of plain pyshacl
@pytest.mark.parametrize("name", sorted(HELD_OUT))
def test_every_document_of_a_held_out_domain_gets_plain_pyshacls_verdict(name):
    files, documents = HELD_OUT[name]
    domain = load_domain(files)
    assert len(documents) >= 3, documents
    for path, kind in documents:
        data, _known = _read(path, kind, domain=domain, base=None)
        assert _ours(data, domain) == _plain(data, domain.graph, domain.shapes), path
