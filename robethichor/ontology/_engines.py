"""The libraries' internals the ontology package relies on, behind one door (issue 19).

rdflib and pyshacl are used through their documented surface everywhere
else. The few places that rely on more -- a private attribute, a log
message's wording, a class deep inside a package -- are here, and only here,
so an upgrade is checked in one file: ``tests/ontology/test_engines_contract.py``
holds each of them to what this module relies on, and ``pyproject.toml``
caps both libraries below the next version that could change them.

rdflib (``<8``):

* ``notation3.BadSyntax`` carries the reason, the text and the 0-based line
  only in private attributes (``_why``, ``_str``, ``lines``): ``syntax_problem``
  reads them, so a Turtle error names ``file:line``; an unbound prefix is
  told by the reason's wording (``UNBOUND_PREFIX``), so ``_parse`` can
  suggest the declared prefix it is close to;
* an ill-typed literal (``"1e400"^^xsd:integer``) is logged on the
  ``rdflib.term`` logger with a traceback, and a boolean such as ``"maybe"``
  warns (``UserWarning``): ``ILL_TYPED_LOGGER``, ``ILL_TYPED_MESSAGE`` and
  ``WEIRD_BOOLEAN`` name the record and the warning ``_parse`` silences (it
  refuses such literals itself, by name);
* the memory store (``plugins.stores.memory.Memory``), which every parser
  fills through ``Store.add`` one triple at a time (``addN`` too, by
  default): ``MemoryStore`` is the base of ``_limits.CappedStore``, which
  stops a parse at the triples cap;
* every write to a graph reaches its store's ``add`` or ``remove``
  (``addN``, ``+=``, ``set`` and the parsers included): ``CountedStore``,
  the context-free memory store (``SimpleMemory``) stamped by each write,
  tells the query store (``_sparql``) that a graph changed without counting
  it (rdflib's memory stores count by walking every triple);
* every read of a graph reaches its store's ``triples``, ``triples_choices``,
  ``__len__``, ``contexts``, ``query`` or ``update`` (``Graph.__iter__``,
  ``__contains__``, ``subjects``, the serializers and SPARQL included):
  ``PendingStore`` keeps a converted document's triples as a list and fills
  rdflib's indexes from it at the first such call, or at the first write.

pyshacl (``<0.41``):

* ``graph_abstraction.DataGraph.from_oxigraph_store`` (pyshacl 0.40's data
  graph over an oxigraph store, so SPARQL constraints run natively);
* ``Validator.shacl_graph`` replaced by a ``ShapesGraph`` read once per
  shapes digest (pyshacl reads every shape anew on each run otherwise).

pyshacl is imported where a run starts or shapes are read, never when
``robethichor.ontology`` loads: an agent validates only when a document is
uploaded (issue 20). This module imports nothing of ``robethichor``.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Generator, Iterable, Iterator, Mapping
from dataclasses import dataclass
from itertools import count
from typing import TYPE_CHECKING, Any, cast

import pyoxigraph as ox
from rdflib import Graph
from rdflib.plugins.parsers.notation3 import BadSyntax
from rdflib.plugins.stores.memory import Memory, SimpleMemory
from rdflib.term import Node

if TYPE_CHECKING:
    from pyshacl import ShapesGraph

__all__ = [
    "CountedStore",
    "PendingStore",
    "ILL_TYPED_LOGGER",
    "ILL_TYPED_MESSAGE",
    "WEIRD_BOOLEAN",
    "MemoryStore",
    "pending_triples",
    "UNBOUND_PREFIX",
    "SyntaxProblem",
    "read_shapes",
    "syntax_problem",
    "validate_store",
    "version_of",
]

#: The logger rdflib reports an ill-typed literal on, and how that record starts.
ILL_TYPED_LOGGER = "rdflib.term"
ILL_TYPED_MESSAGE = "Failed to convert Literal lexical form"
#: How the ``UserWarning`` rdflib gives for an xsd:boolean it cannot read starts.
WEIRD_BOOLEAN = "Parsing weird boolean"

#: How the reason of a ``BadSyntax`` for an undeclared prefix reads (group 1: the prefix).
UNBOUND_PREFIX = re.compile(r'Prefix "([^"]*):" not bound')

#: rdflib's memory store; ``Graph.add`` and ``Graph.addN`` reach its ``add`` per triple.
MemoryStore = Memory

#: A stamp every write to a ``CountedStore`` takes (``next`` on a count is atomic in CPython).
_WRITES = count()


class CountedStore(SimpleMemory):
    """rdflib's context-free memory store, stamped afresh by every write.

    The query store asks, before each query, whether a graph changed since
    it was copied. rdflib's memory stores answer ``len`` by walking every
    triple (a 1,200-triple status per query of a robot's context update,
    issue 20); a graph on this store answers by its ``version`` instead,
    which every ``add`` and ``remove`` (``addN``, ``+=``, ``parse`` and
    ``set`` all reach them) replaces, after writing, with a value never
    used before: a copy stamped before it read the triples can never match
    a write made after.
    """

    def __init__(self) -> None:
        super().__init__()
        self.version = next(_WRITES)

    def add(self, triple: tuple[Node, Node, Node], context: Graph,
            quoted: bool = False) -> None:
        super().add(triple, context, quoted)
        self.version = next(_WRITES)

    def addN(self, quads: Iterable[tuple[Node, Node, Node, Graph]]) -> None:  # noqa: N802
        """Every quad through the memory store's own ``add`` (no frame of ours per triple)."""
        add = super().add
        try:
            for s, p, o, c in quads:
                add((s, p, o), c)
        finally:
            self.version = next(_WRITES)

    def remove(self, triple_pattern: tuple[Node | None, Node | None, Node | None],
               context: Graph | None = None) -> None:
        super().remove(triple_pattern, context)
        self.version = next(_WRITES)


_Triple = tuple[Node, Node, Node]


class PendingStore(CountedStore):
    """A converted document's store: its triples held as a list until rdflib needs them.

    The paper's JSON is converted into a list of triples, and what a load
    does with a document -- its copy for the queries, its SHACL run, the
    closed world's pass, the caps -- reads that list (``pending_triples``),
    so rdflib's three indexes (two fifths of converting a 1,800-triple
    status, issue 20) are filled only when something reads or writes the
    graph through rdflib, once, from the list. ``defer`` is a write (a new
    version); filling the indexes is none: the content stays what it was.
    """

    def __init__(self) -> None:
        super().__init__()
        self._pending: list[_Triple] | None = None
        self._fill = threading.Lock()
        #: What other modules derive from the pending list (its N-Triples text), theirs to key.
        self.derived: dict[str, object] = {}

    def defer(self, triples: Iterable[_Triple]) -> None:
        """Hold ``triples`` (with those already added) as the graph's content, once each."""
        self._filled()
        held = dict.fromkeys(t for t, _ in SimpleMemory.triples(self, (None, None, None)))
        SimpleMemory.remove(self, (None, None, None))  # (a dict's keys: distinct, as the store's)
        held.update(dict.fromkeys(triples))
        self._pending = list(held)
        self.derived = {}
        self.version = next(_WRITES)

    def pending(self) -> list[_Triple] | None:
        """Every triple, distinct, while rdflib's indexes are unfilled (None once filled)."""
        return self._pending

    def _filled(self) -> None:
        if self._pending is None:
            return
        with self._fill:
            pending = self._pending
            if pending is not None:
                add = SimpleMemory.add
                for triple in pending:
                    add(self, triple, None)  # type: ignore[arg-type]  # context-free store
                self.derived = {}
                self._pending = None

    def add(self, triple: _Triple, context: Graph, quoted: bool = False) -> None:
        self._filled()
        super().add(triple, context, quoted)

    def addN(self, quads: Iterable[tuple[Node, Node, Node, Graph]]) -> None:  # noqa: N802
        self._filled()
        super().addN(quads)

    def remove(self, triple_pattern: tuple[Node | None, Node | None, Node | None],
               context: Graph | None = None) -> None:
        self._filled()
        super().remove(triple_pattern, context)

    def triples(self, triple_pattern: Any, context: Any = None) -> Iterator[Any]:  # noqa: D102
        self._filled()  # (Any: rdflib's own signature, patterns with paths included)
        return super().triples(triple_pattern, context)

    def triples_choices(self, triple: Any, context: Any = None
                        ) -> Generator[Any, None, None]:  # noqa: D102
        self._filled()
        yield from super().triples_choices(triple, context)

    def __len__(self, context: Graph | None = None) -> int:
        if self._pending is not None:
            return len(self._pending)
        return super().__len__(context)

    def contexts(self, triple: Any = None) -> Generator[Any, None, None]:  # noqa: D102
        self._filled()
        yield from super().contexts(triple)

    def query(self, *args: Any, **kwargs: Any) -> Any:  # noqa: D102
        self._filled()
        return super().query(*args, **kwargs)

    def update(self, *args: Any, **kwargs: Any) -> Any:  # noqa: D102
        self._filled()
        return super().update(*args, **kwargs)


def pending_triples(graph: Graph) -> list[_Triple] | None:
    """A converted document's distinct triples, while rdflib has not read them (else None)."""
    store = graph.store
    return store.pending() if isinstance(store, PendingStore) else None


def version_of(graph: Graph) -> int | None:
    """The version of ``graph``'s store when it is a ``CountedStore`` (None for any other)."""
    store = graph.store
    return store.version if isinstance(store, CountedStore) else None


@dataclass(frozen=True, slots=True)
class SyntaxProblem:
    """What rdflib's Turtle parser said: the reason, the text it read, the 1-based line."""

    why: str
    text: str
    line: int | None


def syntax_problem(error: Exception) -> SyntaxProblem | None:
    """The reason, text and line of a Turtle/N3 ``BadSyntax``; None for any other error."""
    if not isinstance(error, BadSyntax):
        return None
    why = getattr(error, "_why", "") or "syntax error"
    raw = getattr(error, "_str", b"")
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else str(raw)
    line = getattr(error, "lines", None)
    return SyntaxProblem(str(why), text, line + 1 if isinstance(line, int) else None)


def read_shapes(shapes: Graph) -> ShapesGraph:
    """pyshacl's reading of ``shapes`` (its ``ShapesGraph``), to hand to many runs."""
    from pyshacl import ShapesGraph

    return ShapesGraph(shapes)


def validate_store(store: ox.Store, shapes: Graph, harvested: ShapesGraph | None,
                   options: Mapping[str, object]) -> Graph:
    """pyshacl over the oxigraph ``store`` with ``shapes`` (read once as ``harvested``).

    Returns pyshacl's report graph. The store is validated in place: shapes
    with rules write into it.
    """
    from pyshacl import Validator
    from pyshacl.graph_abstraction import DataGraph

    validator = Validator(DataGraph.from_oxigraph_store(store), shacl_graph=shapes,
                          options=dict(options))
    if harvested is not None:
        validator.shacl_graph = harvested  # the same shapes, already read
    _conforms, results, _text = validator.run()  # type: ignore[no-untyped-call]  # unannotated
    return cast(Graph, results)  # pyshacl's report graph (its third value is the text)
