"""Plain pyshacl's verdicts, recorded: the oracle of the native-verdict tests (issue 19).

Issue 20 holds robethichor's validation (oxigraph store, reused background,
marks) to plain ``pyshacl.validate`` over rdflib's memory store, on every
shape example, every corpus file that reaches SHACL and every document of
the held-out domains. Plain pyshacl is the slow part of that comparison (two
to thirteen seconds a document; 216 s for the two modules), and its answer
is a pure function of what it is given, so it is recorded in
``tests/data/oracle/<module>.json``, one entry per document:

* the entry's ``key`` is a SHA-256 over exactly what determines the verdict:
  the content digest (``graph_digest``: sorted N-Triples, or rdflib's
  canonical form when there are blank nodes) of the data graph, of the
  ontology graph and of the shapes graph pyshacl is given, the
  installed pyshacl and rdflib versions and pyshacl's options. A changed
  document, converter, ontology or shape, or an upgraded pyshacl or rdflib,
  is a new key, and a document whose key is not the recorded one is
  validated by plain pyshacl live: a stale record is never used.
* the checkout's own folder is left out of both (its ``file:`` IRI and path in
  any term read as ``urn:checkout`` and ``@checkout@``): the paper's
  JSON is converted into IRIs under its file's ``file:`` IRI, so without this
  no two clones would share a key. The verdict is taken not to depend on where
  the clone is (no shape reads the text of a ``file:`` IRI).
* ``results`` are what the tests compare: the set of (focus node, source
  constraint component, severity) of plain pyshacl's results. A verdict with
  a blank node as focus is never recorded (its label is one parse's), so
  such a document is always validated live.

The verdict tests compare the native verdict with ``Oracle.verdict`` for
every document. A module's ``slow`` sample test also runs plain pyshacl live
on a few of the recorded documents each run and requires the record
(``check_sample``), so the recording itself is checked continuously: which
documents is fixed by a seed, the UTC day unless ``ROBETHICHOR_ORACLE_SEED``
says otherwise, rotating through a fixed shuffle of the module's documents so
that every document is checked within a few days; a failure names the seed.

``ROBETHICHOR_ORACLE`` chooses the mode: unset, the record (live for what it
lacks, with a warning naming the documents and how to refresh); ``live``,
plain pyshacl on every document, and every recorded entry with the current
key must equal it (the full check of the record, the file untouched);
``refresh``, plain pyshacl on every document, and the module's file rewritten
at the end with every document it validated::

    ROBETHICHOR_ORACLE=refresh python3 -m pytest tests/ontology/test_native_verdicts.py \\
        tests/ontology/test_shapes_truth.py -n 0 -q
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path

import pyshacl
import pytest
import rdflib
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.compare import to_isomorphic
from rdflib.namespace import RDF, SH
from rdflib.term import Node

__all__ = ["MODE_VAR", "SEED_VAR", "Oracle", "graph_digest", "plain_pyshacl"]

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "tests" / "data" / "oracle"
MODE_VAR = "ROBETHICHOR_ORACLE"
SEED_VAR = "ROBETHICHOR_ORACLE_SEED"
#: The one way the tests run plain pyshacl (part of every key).
OPTIONS = {"inference": "none", "advanced": True, "allow_warnings": True}
#: The file's format; a change of it is a change of every key.
FORMAT = "robethichor-plain-pyshacl-2"

Result = tuple[str, str, str]
_CHECKOUT = ((ROOT.as_uri(), "urn:checkout"), (str(ROOT), "@checkout@"))


def _portable(text: str) -> str:
    for local, token in _CHECKOUT:
        text = text.replace(local, token)
    return text


def _local(text: str) -> str:
    for local, token in _CHECKOUT:
        text = text.replace(token, local)
    return text


def _term(term: Node) -> Node:
    if not isinstance(term, URIRef | Literal) or _portable(term) == term:
        return term  # (kept as it is: a literal's lexical form is never normalised)
    if isinstance(term, URIRef):
        return URIRef(_portable(term))
    if isinstance(term, Literal):
        return Literal(_portable(term), lang=term.language, datatype=term.datatype)
    return term


def graph_digest(graph: Graph) -> str:
    """The content digest of ``graph``, the checkout's folder written as a token (see above).

    A graph without blank nodes is digested as its sorted set of N-Triples
    lines (exact, and some fifty times cheaper); one with blank nodes by
    rdflib's canonical form (``rdflib.compare``), equal for isomorphic graphs.
    """
    triples = [(_term(s), _term(p), _term(o)) for s, p, o in graph]
    if not any(isinstance(term, BNode) for triple in triples for term in triple):
        lines = sorted({" ".join(term.n3() for term in triple) for triple in triples})
        return "ground " + hashlib.sha256("\n".join(lines).encode()).hexdigest()
    moved = Graph()
    for triple in triples:
        moved.add(triple)
    return f"canonical {to_isomorphic(moved).graph_digest():x}"


def _short(term: object) -> str:
    return str(term).rsplit("#", 1)[-1]


def plain_pyshacl(data: Graph, ontology: Graph, shapes: Graph) -> tuple[set[Result], bool]:
    """Plain pyshacl's results over ``data`` + ``ontology`` (memory store, no marks).

    Returns (focus, source constraint component, severity) for each result,
    and whether some focus is a blank node.
    """
    full = Graph()
    full += data
    full += ontology
    _, results, _ = pyshacl.validate(full, shacl_graph=shapes, **OPTIONS)
    found, blank = set(), False
    for result in results.subjects(RDF.type, SH.ValidationResult):
        focus = results.value(result, SH.focusNode)
        blank = blank or isinstance(focus, BNode)
        found.add((str(focus), _short(results.value(result, SH.sourceConstraintComponent)),
                   _short(results.value(result, SH.resultSeverity))))
    return found, blank


def mode() -> str:
    """``record`` (the default), ``live`` or ``refresh`` (see the module's docstring)."""
    chosen = os.environ.get(MODE_VAR, "") or "record"
    if chosen not in ("record", "live", "refresh"):
        raise ValueError(f"{MODE_VAR}={chosen!r}: expected live or refresh (or unset)")
    return chosen


def seed() -> int:
    """The sample's seed: ``ROBETHICHOR_ORACLE_SEED``, else today's UTC day number."""
    named = os.environ.get(SEED_VAR, "")
    if named:
        return int(named)
    return datetime.datetime.now(datetime.UTC).date().toordinal()


class Oracle:
    """One test module's recorded verdicts (``tests/data/oracle/<name>.json``).

    ``documents`` names every document the module may ask about (the sample
    is drawn from those of them the file records, so it is known before any
    test runs).
    """

    def __init__(self, name: str, documents: Sequence[str], *, folder: Path = FOLDER,
                 sample_size: int = 2) -> None:
        self.path = folder / f"{name}.json"
        self.documents = sorted(documents)
        self.sample_size = sample_size
        self.mode = mode()
        self.recorded: dict[str, dict[str, object]] = {}
        if self.path.exists():
            text = json.loads(self.path.read_text(encoding="utf-8"))
            if text.get("format") == FORMAT:
                self.recorded = text["entries"]
        self.fresh: dict[str, dict[str, object]] = {}
        self.live: list[str] = []  # documents validated by plain pyshacl in this process
        self.stale: list[str] = []  # asked for, but not recorded under the current key
        self._digests: dict[int, tuple[Graph, str]] = {}

    # -- keys ---------------------------------------------------------------------------
    def _digest(self, graph: Graph, *, keep: bool) -> str:
        kept = self._digests.get(id(graph))
        if kept is not None and kept[0] is graph:
            return kept[1]
        digest = graph_digest(graph)
        if keep:  # a domain's graphs are asked about again and again, and never change
            self._digests[id(graph)] = (graph, digest)
        return digest

    def key(self, data: Graph, ontology: Graph, shapes: Graph) -> str:
        """The digest of everything plain pyshacl's verdict on these graphs depends on."""
        parts = [FORMAT, f"pyshacl {pyshacl.__version__}", f"rdflib {rdflib.__version__}",
                 json.dumps(OPTIONS, sort_keys=True), self._digest(data, keep=False),
                 self._digest(ontology, keep=True), self._digest(shapes, keep=True)]
        return hashlib.sha256("\n".join(parts).encode()).hexdigest()

    def _entry(self, name: str, key: str) -> set[Result] | None:
        entry = self.recorded.get(name)
        if entry is None or entry["key"] != key:
            return None
        return {(_local(f), c, s) for f, c, s in entry["results"]}  # type: ignore[attr-defined]

    # -- verdicts -----------------------------------------------------------------------
    def _live(self, name: str, key: str, data: Graph, ontology: Graph,
              shapes: Graph) -> set[Result]:
        results, blank = plain_pyshacl(data, ontology, shapes)
        self.live.append(name)
        if not blank:
            self.fresh[name] = {"key": key, "results": sorted(
                (_portable(f), c, s) for f, c, s in results)}
        return results

    def verdict(self, name: str, data: Graph, ontology: Graph, shapes: Graph) -> set[Result]:
        """Plain pyshacl's results for document ``name``: recorded, or run live."""
        if name not in self.documents:
            raise KeyError(f"{name} is not one of the module's documents")
        key = self.key(data, ontology, shapes)
        recorded = self._entry(name, key)
        if self.mode == "record" and recorded is not None:
            return recorded
        if recorded is None and self.mode == "record":
            self.stale.append(name)
        results = self._live(name, key, data, ontology, shapes)
        if self.mode == "live" and recorded is not None:
            assert results == recorded, (
                f"the recorded plain-pyshacl verdict of {name} is not a live run's:\n"
                f"recorded only: {sorted(recorded - results)}\n"
                f"live only: {sorted(results - recorded)}\nrefresh: {MODE_VAR}=refresh")
        return results

    def sample(self, chosen: int | None = None) -> list[str]:
        """The documents checked live this run: a window of a fixed shuffle, by seed.

        Drawn from the recorded documents (those that reached SHACL when the
        record was made); none without a record.
        """
        order = sorted((n for n in self.documents if n in self.recorded),
                       key=lambda n: hashlib.sha256(n.encode()).hexdigest())
        if not order:
            return []
        size = max(1, min(self.sample_size, len(order)))
        windows = -(-len(order) // size)
        start = ((seed() if chosen is None else chosen) % windows) * size
        return order[start:start + size]

    def sample_or_skip(self) -> list[str]:
        """``sample()`` for a module's sample test, which skips when it has nothing to do:
        in ``live``/``refresh`` mode (every document is validated live by its own
        test) or with nothing recorded."""
        if self.mode != "record":
            pytest.skip(f"{self.mode}: every document is validated live by its own test")
        sample = self.sample()
        if not sample:
            pytest.skip(f"nothing recorded in {self.path}: validated live by their own tests")
        return sample

    def check_sample(self, inputs: Iterator[tuple[str, Graph, Graph, Graph]]) -> int:
        """Run plain pyshacl live on each sampled document and require its record.

        ``inputs`` gives (name, data, ontology, shapes) of the sampled
        documents. Returns how many had a current record (a document without
        one is validated live by its verdict test anyway).
        """
        compared = 0
        for name, data, ontology, shapes in inputs:
            key = self.key(data, ontology, shapes)
            recorded = self._entry(name, key)
            if recorded is None:
                continue
            results, _ = plain_pyshacl(data, ontology, shapes)
            assert results == recorded, (
                f"the recorded plain-pyshacl verdict of {name} is not a live run's "
                f"({SEED_VAR}={seed()} repeats this sample):\n"
                f"recorded only: {sorted(recorded - results)}\n"
                f"live only: {sorted(results - recorded)}\nrefresh: {MODE_VAR}=refresh")
            compared += 1
        return compared

    def close(self) -> None:
        """End of the module: write the file (``refresh``), or warn of what was run live."""
        if self.mode == "refresh" and self.fresh:
            entries = {**self.recorded, **self.fresh}
            entries = {n: e for n, e in entries.items() if n in self.documents}
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text(json.dumps({"format": FORMAT, "entries": entries},
                                            indent=1, sort_keys=True) + "\n", encoding="utf-8")
        elif self.stale:
            shown = self.path.relative_to(ROOT) if self.path.is_relative_to(ROOT) else self.path
            warnings.warn(
                f"{len(self.stale)} document(s) had no recorded plain-pyshacl verdict for "
                f"their content and were validated live ({', '.join(self.stale[:5])}...): "
                f"refresh {shown} with {MODE_VAR}=refresh "
                "(tests/oracle_support.py)", stacklevel=2)
