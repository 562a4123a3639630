"""The native store changes no verdict: every result is plain pyshacl's on rdflib's store.

``test_shapes_truth`` holds the shape examples and the bundled personas to
plain pyshacl. This holds the rest of what issue 20 names: every file of the
adversarial corpus (``tests/data/bad``) that reaches SHACL, and the
documents of the domains the shapes were not written against (the campus
and service examples, the self-negotiation fork's JSON domain, and the
replication's JSON domains), each through robethichor's run (oxigraph
store, reused background, marks) and through ``pyshacl.validate`` over the
document plus the domain on rdflib's memory store, with no marks.

Plain pyshacl's verdicts are recorded (``tests/oracle_support.py``,
``tests/data/oracle/test_native_verdicts.json``), keyed by a digest of the
graphs it is given and of the pyshacl and rdflib versions: every document
is compared with its record, and one whose content, domain or shapes
changed (or after an upgrade) is validated by plain pyshacl live. The
``slow`` sample test runs plain pyshacl live on two recorded documents each
run (rotating by day) and requires the record. Plain pyshacl on every
document, as before: ``ROBETHICHOR_ORACLE=live``; rewriting the record:
``ROBETHICHOR_ORACLE=refresh`` (docs/testing.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from oracle_support import Oracle
from rdflib import Graph

from robethichor._errors import InputError
from robethichor._resources import data_dir
from robethichor.ontology import Domain, load_domain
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


def _ours(data: Graph, domain) -> set[tuple[str, str, str]]:  # noqa: ANN001 (a Domain)
    report = run_pyshacl([data], ontology=domain.graph, shapes=domain.shapes,
                         background=domain.digest)
    return {(v.focus, v.constraint, v.severity) for v in report.violations
            if v.constraint != CLOSED}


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


#: Every document the module validates, by the name its record goes under:
#: (domain, path, kind); "bundled" is the bundled domain.
DOCUMENTS = {f"bad/{name}": ("bundled", BAD / name, name.split("_", 1)[0]) for name in CORPUS}
DOCUMENTS |= {f"{domain}/{path.relative_to(ROOT)}": (domain, path, kind)
              for domain, (_, found) in HELD_OUT.items() for path, kind in found}


class _Inputs:
    """(data graph, domain) of each document, read once, each domain loaded when first needed.

    (The scalability domain alone takes seconds to load: the fast part does not.)
    """

    def __init__(self) -> None:
        self.domains: dict[str, Domain] = {}
        self.read: dict[str, tuple[Graph, Domain] | None] = {}

    def domain(self, name: str) -> Domain:
        if name not in self.domains:
            self.domains[name] = load_domain(None if name == "bundled" else HELD_OUT[name][0])
        return self.domains[name]

    def __call__(self, name: str) -> tuple[Graph, Domain] | None:
        """None for a document refused before SHACL (parse, bounds, JSON shape)."""
        if name not in self.read:
            domain_name, path, kind = DOCUMENTS[name]
            domain = self.domain(domain_name)
            try:
                self.read[name] = (_read(path, kind, domain=domain, base=None)[0], domain)
            except InputError:
                self.read[name] = None
        return self.read[name]


@pytest.fixture(scope="module")
def inputs() -> _Inputs:
    return _Inputs()


@pytest.fixture(scope="module")
def oracle():
    oracle = Oracle("test_native_verdicts", list(DOCUMENTS), sample_size=2)
    yield oracle
    oracle.close()


def _compare(name: str, found: tuple[Graph, Domain], oracle: Oracle) -> set[tuple[str, str, str]]:
    data, domain = found
    ours = _ours(data, domain)
    plain = oracle.verdict(name, data, domain.graph, domain.shapes)
    assert ours == plain, (f"{name}\nnative only: {sorted(ours - plain)}\n"
                           f"plain pyshacl only: {sorted(plain - ours)}")
    return ours


def test_every_corpus_file_that_reaches_shacl_gets_plain_pyshacls_verdict(inputs, oracle):
    compared, refused = 0, 0
    for name in sorted(n for n in DOCUMENTS if n.startswith("bad/")):
        found = inputs(name)
        if found is None:
            continue
        ours = _compare(name, found, oracle)
        compared += 1
        refused += any(severity == "Violation" for _, _, severity in ours)
    assert compared >= 20 and refused >= 10, (compared, refused)


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "scalability"
                                  else n for n in sorted(HELD_OUT)])  # (its domain: 3 s)
def test_every_document_of_a_held_out_domain_gets_plain_pyshacls_verdict(name, inputs,
                                                                         oracle):
    documents = HELD_OUT[name][1]
    assert len(documents) >= 3, documents
    for path, _kind in documents:
        document = f"{name}/{path.relative_to(ROOT)}"
        found = inputs(document)
        assert found is not None, f"{document} was refused before SHACL"
        _compare(document, found, oracle)


@pytest.mark.slow  # plain pyshacl, live, on the sample (2 to 13 s a document)
def test_the_recorded_verdicts_are_plain_pyshacls_on_a_rotating_sample(inputs, oracle):
    sample = oracle.sample_or_skip()
    assert len(sample) == 2, sample
    found = [(name, pair) for name in sample if (pair := inputs(name)) is not None]
    checked = oracle.check_sample((name, data, domain.graph, domain.shapes)
                                  for name, (data, domain) in found)
    if not checked:  # validated live by their own tests, against nothing recorded
        pytest.skip(f"no current record for {sample}")
