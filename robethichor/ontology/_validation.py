"""SHACL validation of profiles, statuses, contexts and domain ontologies, by pyshacl alone.

The shapes in ``shapes/`` (plus any a user adds with ``--shapes``) are the
only statement of what a valid document is: every load runs pyshacl over the
document and the loaded ontologies, on the full data, and reports what
pyshacl reports. Speed comes from the shapes and from how pyshacl is called,
never from a second validator:

* constraints over the many nodes of a large document are SHACL Core in
  top-level property shapes, evaluated once over all their focus nodes;
* a domain already validated at load is background: the run's data carries
  ``rsh:data rsh:background M`` and ``rsh:checked true`` on each subject
  the documents describe, and the domain shapes then target only checked
  nodes (a plain SHACL engine sees no flag and checks everything; marks in
  an input are dropped, so no file can hide itself);
* pyshacl validates a native (oxigraph) store (``_native``): its SPARQL
  constraints and targets run in oxigraph, not in rdflib's evaluator, and
  the store of a loaded domain is built once, each run laying the documents
  over it and taking them off again (``_Background``), so one small document
  costs a few milliseconds whatever the domain's size;
* pyshacl's reading of the shapes is kept per shapes digest (``_harvested``)
  and the shapes graph answers each lookup once (``Shapes``): a robot's
  context update pays for its own few nodes, not for re-reading 43 shapes;
* no inference (the shapes walk ``rdfs:subClassOf*`` themselves), many
  files validated in one run (``_loading.validate_graphs``), and a report
  kept per content digest of data, ontology and shapes, so validating the
  same bytes twice costs one run.

The result is turned into the plain frozen values of ``_report``
(``Violation``, ``ValidationReport``).

Why one module of this size: the flag, the background overlay, the harvested
shapes and the report cache are four parts of one promise (a run checks
exactly what plain pyshacl would, on every byte that changed), and each cache's
key is chosen against the others; kept together, that can be read in one place.
"""

from __future__ import annotations

import hashlib
import threading
import typing
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Sequence
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Generic, Self, TypeVar, cast

from rdflib import Graph, Literal, Namespace
from rdflib.namespace import SH
from rdflib.paths import Path as RdfPath
from rdflib.term import Node

from robethichor._errors import InputError
from robethichor._limits import regular_file
from robethichor._resources import data_dir

from ._engines import pending_triples
from ._kept_reports import keep_report, kept_report
from ._native import (
    NativeQuad,
    NativeStore,
    graph_quads,
    harvest,
    native_quads,
    report_violations,
    run_pyshacl_native,
    subject_marks,
)
from ._parse import parse_rdf, read_bounded
from ._report import ValidationReport, sort_key
from ._sparql import PathPattern, Quad, Triple, TriplePattern, pending_text

if TYPE_CHECKING:
    from pyshacl import ShapesGraph

_Source = TypeVar("_Source")
_Made = TypeVar("_Made")

__all__ = ["Shapes", "load_shapes", "run_pyshacl", "validate"]

RSH = Namespace("https://w3id.org/robethichor/shapes#")
_TRUE = Literal(True)



class _KeptAnswers(Graph):
    """A graph that keeps answers in ``_kept`` and forgets them all on any write through it.

    The shapes graph below keeps what pyshacl asks it again and again within
    a run (triple patterns of the shapes); a write means the shapes changed,
    so no kept answer may outlive it.
    """

    def __init__(self, bind_namespaces: typing.Literal["core", "rdflib", "none"] = "rdflib"
                 ) -> None:
        super().__init__(bind_namespaces=bind_namespaces)
        # a pattern's triples, or a (subject, predicate) pair's objects
        self._kept: dict[tuple[Node | RdfPath | None, ...],
                         tuple[Node, ...] | tuple[Triple, ...]] = {}

    def add(self, triple: Triple) -> Self:
        self._kept.clear()
        return super().add(triple)

    def addN(self, quads: Iterable[Quad]) -> Self:  # noqa: N802 (rdflib's name)
        self._kept.clear()
        return super().addN(quads)

    def remove(self, triple: TriplePattern) -> Self:
        self._kept.clear()
        return super().remove(triple)


class Shapes(_KeptAnswers):
    """A shapes graph with the digest of the files it was read from (bundled and added).

    ``digest`` identifies the shapes' content, so a cached report is never
    reused after a shape was edited; ``sources`` names the files.

    Each triple pattern's answer (and each ``objects`` look-up, pyshacl's
    most frequent) is kept until the graph changes: pyshacl looks up every
    shape's targets, parameters and prefixes again on every run (some 300
    lookups for the bundled shapes, a run's fixed cost beside the few nodes
    of a robot's context), and the answers depend on the shapes alone. Any
    write forgets them.

    Only the core prefixes (rdf, rdfs, owl, xsd, xml) and those the shapes
    files declare are bound, not rdflib's thirty defaults: pyshacl binds
    every prefix of the shapes graph into each run's report graph (some 5%
    of a robot's context validation went to it). A generic pyshacl message
    (a shape without ``sh:message``; every bundled shape has one) names a
    term by the prefixes its file declares, else by its full IRI.
    """

    digest: str = ""
    sources: tuple[str, ...] = ()

    def __init__(self) -> None:
        super().__init__(bind_namespaces="core")

    # (rdflib declares generators; these give an iterator over the kept answer, and nothing
    # sends into either)
    def triples(  # type: ignore[override]  # an iterator, not a generator (above)
        self, triple: PathPattern
    ) -> Iterator[Triple | tuple[Node, RdfPath, Node]]:
        if isinstance(triple[1], RdfPath):
            return super().triples(triple)
        key = tuple(triple)
        found = self._kept.get(key)
        if found is None:
            found = self._kept[key] = tuple(cast(Iterator[Triple], super().triples(triple)))
        return iter(cast(tuple[Triple, ...], found))

    def objects(  # type: ignore[override]  # an iterator, not a generator (above)
        self, subject: Node | list[Node] | None = None, predicate: Node | RdfPath | None = None,
        unique: bool = False,
    ) -> Iterator[Node]:
        if unique or isinstance(predicate, RdfPath) or isinstance(subject, list):
            return super().objects(subject, predicate, unique)
        key = (subject, predicate)  # a pair: never equal to a triple pattern
        found = self._kept.get(key)
        if found is None:
            found = self._kept[key] = tuple(
                o for _, _, o in self.triples((subject, predicate, None)))
        return iter(cast(tuple[Node, ...], found))


def _read_shapes(paths: Sequence[Path]) -> Shapes:
    graph = Shapes()
    digest = hashlib.sha256()
    for path in paths:
        digest.update(read_bounded(path))
        digest.update(b"\0")
        parse_rdf(path, "turtle" if path.suffix.lower() != ".jsonld" else "json-ld",
                  into=graph)
    graph.digest = digest.hexdigest()
    graph.sources = tuple(str(p) for p in paths)
    graph._kept.clear()  # whatever a parser looked up while the graph was being filled
    return graph


def bundled_shape_paths() -> list[Path]:
    """Every ``shapes/*.ttl``, in a stable order."""
    return sorted(data_dir("shapes").glob("*.ttl"))


@lru_cache(maxsize=1)
def _bundled_shapes() -> Shapes:
    return _read_shapes(bundled_shape_paths())


@lru_cache(maxsize=32)
def _shapes_with(extra: tuple[Path, ...], stamps: tuple[tuple[int, int], ...]) -> Shapes:
    del stamps  # part of the cache key only: an edited file is read again
    return _read_shapes([*bundled_shape_paths(), *extra])


def load_shapes(extra: Iterable[str | Path] = ()) -> Shapes:
    """The bundled shapes (every ``shapes/*.ttl``) plus the shapes files ``extra``.

    Added shapes add constraints: they are validated together with the
    bundled ones, so a user's shape (say, "every profile grades d1 in its
    Hospital context profile") takes effect on every command that validates.
    The result is cached per set of files and their modification; treat it
    as read-only.
    """
    paths = tuple(Path(p).resolve() for p in extra)
    if not paths:
        return _bundled_shapes()
    stamps = []
    for path in paths:
        if not path.exists():
            raise InputError("no such shapes file", source=path)
        if path.is_dir():
            raise InputError("expected a shapes file (.ttl), got a folder", source=path)
        regular_file(path)  # a FIFO is not "missing": say what it is
        info = path.stat()
        stamps.append((info.st_mtime_ns, info.st_size))
    return _shapes_with(paths, tuple(stamps))


def validate(
    data: Graph,
    *,
    ontology: Graph | None = None,
    shapes: Graph | None = None,
    key: tuple[str, ...] | None = None,
    persist: bool = False,
) -> ValidationReport:
    """Validate ``data`` (profiles, statuses, contexts, domains, any mix) against ``shapes``.

    ``ontology`` holds the loaded core and domain ontologies: the shapes ask
    whether a disposition, condition or context class is *known*, which they
    answer from the ontology, so it is merged with ``data`` for the run (into
    a new graph: ``data`` is never modified). The ontology is background
    knowledge, validated when it was loaded: the domain shapes check only the
    terms ``data`` itself describes (see ``shapes/domain.ttl``), because
    re-validating a 300-condition domain on every profile load would cost
    seconds. To validate a domain, pass it as ``data``. ``shapes`` defaults to
    the bundled shapes. Results are sorted by severity, focus term,
    constraint, path, value and message, so two runs print the same report.
    ``key`` and ``persist`` are ``run_pyshacl``'s.
    """
    return run_pyshacl([data], ontology=ontology,
                       shapes=load_shapes() if shapes is None else shapes, key=key,
                       persist=persist)


_REPORTS: dict[tuple[str, ...], ValidationReport] = {}
_MAX_REPORTS = 512


def clear_report_cache() -> None:
    """Forget every kept report (benchmarks measure validation itself, not the cache)."""
    _REPORTS.clear()


def run_pyshacl(
    graphs: Sequence[Graph],
    *,
    ontology: Graph | None,
    shapes: Graph,
    key: tuple[str, ...] | None = None,
    background: str | None = None,
    persist: bool = False,
) -> ValidationReport:
    """pyshacl over ``graphs`` + ``ontology`` (the ontology's own nodes as background).

    ``key``, when given, identifies the content of graphs, ontology and
    shapes (content digests): the report is kept under it and returned for
    the same key without a second run. ``background``, when given,
    identifies the content of ``ontology`` (a loaded domain's digest; the
    graph must then stay unchanged): the ontology with its marks is put in a
    native store once (``_Background``) and each run lays the documents over
    it, instead of copying a 300-condition domain per run. ``persist`` says
    that ``key`` names content alone (no object's identity): the report may
    then be kept on disk for later processes (``_kept_reports``, when the
    process asked for it), and one kept there is given without a run.
    """
    if key is not None and key in _REPORTS:
        return _REPORTS[key]
    if persist and key is not None:
        kept = kept_report(key)
        if kept is not None:
            _remember(key, kept)
            return kept
    if ontology is not None and background is not None and not _has_rules(shapes):
        results = _background(background, ontology).validate(graphs, shapes)
    else:
        # One store for the run: shapes with rules write into it (pyshacl in place).
        store = NativeStore()
        if ontology is not None:
            store.extend(_unmarked(ontology))
        marks = _laid(store, graphs, marked=ontology is not None)
        if ontology is not None:
            store.extend(native_quads([_flag(marks, ontology)]))
        results = _pyshacl(store, shapes)
    violations = tuple(sorted(report_violations(results), key=sort_key))
    conforms = not any(v.severity == "Violation" for v in violations)
    report = ValidationReport(conforms=conforms, violations=violations)
    if key is not None:
        _remember(key, report)
        if persist:
            keep_report(key, report)
    return report


def _remember(key: tuple[str, ...], report: ValidationReport) -> None:
    if len(_REPORTS) >= _MAX_REPORTS:
        _REPORTS.pop(next(iter(_REPORTS)))
    _REPORTS[key] = report


#: pyshacl's options for every run: no inference (the shapes walk ``rdfs:subClassOf*``
#: themselves), SHACL-AF (SPARQL targets), in place (the caller built the store for the run).
_OPTIONS = {"inference": "none", "advanced": True, "inplace": True, "allow_warnings": True,
            "allow_infos": True, "abort_on_first": False}


def _pyshacl(data: NativeStore, shapes: Graph) -> Graph:
    """pyshacl over ``data`` with ``shapes``: its report graph.

    pyshacl reads every shape out of the shapes graph on each run (a few
    milliseconds for the bundled 43, a good part of a robot's context update),
    and what it reads depends on the shapes alone: a ``Shapes`` graph is read
    once per content digest (``_harvested``), so an edited file is read anew.
    """
    return run_pyshacl_native(data, shapes, _harvested(shapes), _OPTIONS)


class _Kept(Generic[_Source, _Made]):
    """What was made from a graph, kept per content digest for the few graphs in use.

    An entry serves only the very graph object it was made from: an equal digest on
    another object (a graph rebuilt from an edited file that happens to collide, or one
    mutated in place) makes it anew, so a cache never outlives what it was made of.
    """

    def __init__(self, make: Callable[[_Source], _Made], size: int = 8) -> None:
        self._make = make
        self._size = size
        self._lock = threading.Lock()
        self._entries: OrderedDict[str, tuple[_Source, _Made]] = OrderedDict()

    def get(self, digest: str, source: _Source) -> _Made:
        with self._lock:
            found = self._entries.get(digest)
            if found is None or found[0] is not source:
                found = self._entries[digest] = (source, self._make(source))
                if len(self._entries) > self._size:
                    self._entries.popitem(last=False)
            else:
                self._entries.move_to_end(digest)
            return found[1]


_HARVESTED: _Kept[Graph, ShapesGraph] = _Kept(harvest)


def _harvested(shapes: Graph) -> ShapesGraph | None:
    """pyshacl's ``ShapesGraph`` for this very ``shapes`` object, kept per content digest.

    None for a graph that is not a ``Shapes`` (no digest): it is read per run.
    """
    digest = getattr(shapes, "digest", "")
    if not digest:
        return None
    return _HARVESTED.get(digest, shapes)


def _has_rules(shapes: Graph) -> bool:
    """Whether ``shapes`` hold SHACL rules, which would write into the data graph in place."""
    return any(True for _ in shapes.triples((None, SH.rule, None)))


_MARKS = (RSH.background, RSH.checked)


def _flag(marks: int, ontology: Graph) -> Triple:
    """The background flag: the same focus nodes either way, ``M`` names a starting point.

    Few marks (a robot's context over a large domain): from the marks; more
    marked nodes than a tenth of the domain's triples (a batch): from the domain.
    (The two branches of the domain shapes' targets were written for rdflib's
    join order; oxigraph plans either itself, and both give the same nodes.)
    """
    start = RSH.fromMarks if marks * 10 <= len(ontology) else RSH.fromDomain
    return (RSH.data, RSH.background, start)


def _unmarked(graph: Graph) -> list[NativeQuad]:
    """The native quads of ``graph`` without any mark it carries: no input can hide itself."""
    if not _has_marks(graph):
        return graph_quads(graph)  # converted once, shared with the queries' copy
    return native_quads(t for t in graph if t[1] not in _MARKS)


def _has_marks(graph: Graph) -> bool:
    pending = pending_triples(graph)  # a converted document: its list, not rdflib's indexes
    if pending is not None:
        marks = frozenset(_MARKS)
        return any(p in marks for _, p, _ in pending)
    return any(True for mark in _MARKS for _ in graph.triples((None, mark, None)))


def _laid(store: NativeStore, graphs: Sequence[Graph], *, marked: bool = True) -> int:
    """``graphs`` added to ``store``, with their marks unless not ``marked``: how many marks.

    A converted document (``_engines.PendingStore``) is loaded from its N-Triples
    text, in Rust, and so are its subjects' marks; any other as native quads.
    Either way the store gets the same quads.
    """
    documents: list[NativeQuad] = []
    subjects: dict[str, None] = {}
    for graph in graphs:
        written = None if _has_marks(graph) else pending_text(graph)
        if written is not None and store.load(written.text):
            subjects.update(dict.fromkeys(written.subjects))
        else:
            documents.extend(_unmarked(graph))
    store.extend(documents)
    if not marked:
        return 0
    marks = _checked(documents)
    store.extend(marks)
    if subjects:
        [mark] = native_quads([(RSH.checked, RSH.checked, _TRUE)])
        tail = f" {mark.predicate} {mark.object} .\n"
        store.load("".join(subject + tail for subject in subjects))  # (loaded above: valid)
    return len(subjects.keys() | {str(mark.subject) for mark in marks})


def _checked(documents: Iterable[NativeQuad]) -> list[NativeQuad]:
    """``rsh:checked true`` on every subject the documents' native quads describe."""
    return subject_marks(documents, RSH.checked, _TRUE)


class _Background:
    """An already-validated ontology as the background of document runs, built once.

    ``validate`` gives exactly the store ``run_pyshacl`` would build
    (documents + ontology + the background flag + ``rsh:checked`` on every
    subject the documents describe, see ``shapes/domain.ttl``) by adding the
    documents' quads and marks for the run, then removing what it added, so
    nothing of a document outlives its run. pyshacl runs with no inference
    and no rules, so it writes nothing into the store; the lock keeps two
    runs from overlaying each other.

    Oxigraph's in-memory store keeps a removed quad in its indexes (its
    versions serve readers that started before the removal): with some
    thousands of distinct quads removed, the target queries ran two to five
    times slower, and the store grew without end. Once the distinct quads
    removed since it was built outnumber the background's own (at least
    1,024, ``_worn``), the store is built afresh from the background's
    quads, kept for that (15 ms at n = 300: after each batch of the grid,
    once per thousands of a robot's contexts, never for one document again).
    """

    def __init__(self, ontology: Graph) -> None:
        self.ontology = ontology
        self.quads = [*_unmarked(ontology),
                      *native_quads([(RSH.data, RSH.background, RSH.fromMarks)])]
        self.store = self._built()
        self.removed: set[NativeQuad] = set()  # distinct quads removed since it was built
        self.lock = threading.Lock()

    def _built(self) -> NativeStore:
        store = NativeStore()
        store.extend(self.quads)
        return store

    def validate(self, graphs: Sequence[Graph], shapes: Graph) -> Graph:
        with self.lock:
            size = sum(len(p) for g in graphs if (p := pending_triples(g)) is not None)
            if _worn(len(self.removed) + size, len(self.quads)):
                return self._validate_then_rebuild(graphs, shapes)
            documents = [q for data in graphs for q in _unmarked(data)]
            if _worn(len(self.removed) + len(documents), len(self.quads)):
                return self._validate_then_rebuild(graphs, shapes)
            store = self.store
            added: set[NativeQuad] = set()
            try:
                added.update(q for q in documents if q not in store)
                added.update(_checked(documents))
                store.extend(list(added))
                return _pyshacl(store, shapes)
            finally:
                store.remove(added)
                self.removed |= added
                if _worn(len(self.removed), len(self.quads)):
                    self.store, self.removed = self._built(), set()

    def _validate_then_rebuild(self, graphs: Sequence[Graph], shapes: Graph) -> Graph:
        """A batch that wears the store out anyway: laid over it, then the store built afresh
        (a finally), so the grid's 60,000 status quads are never looked up or removed."""
        store = self.store
        try:
            _laid(store, graphs)
            return _pyshacl(store, shapes)
        finally:
            self.store, self.removed = self._built(), set()


def _worn(removed: int, size: int) -> bool:
    """Whether a background store of ``size`` quads is rebuilt once ``removed`` distinct
    quads were removed from it: when they outnumber its own (at least 1,024), so the
    rebuild costs at most about what adding and removing them did."""
    return removed > max(1024, size)


_BACKGROUNDS: _Kept[Graph, _Background] = _Kept(_Background)


def _background(digest: str, ontology: Graph) -> _Background:
    return _BACKGROUNDS.get(digest, ontology)
