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
  it (rdflib's memory stores count by walking every triple).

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
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from itertools import count
from typing import TYPE_CHECKING, cast

import pyoxigraph as ox
from rdflib import Graph
from rdflib.plugins.parsers.notation3 import BadSyntax
from rdflib.plugins.stores.memory import Memory, SimpleMemory
from rdflib.term import Node

if TYPE_CHECKING:
    from pyshacl import ShapesGraph

__all__ = [
    "CountedStore",
    "ILL_TYPED_LOGGER",
    "ILL_TYPED_MESSAGE",
    "WEIRD_BOOLEAN",
    "MemoryStore",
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
