"""The caps of ``robethichor._limits`` applied to RDF: a store that stops parsing at the
triples cap, and the count of grades, conditions and attribute values of a document.

See ``robethichor._limits`` for the caps, their defaults and how to raise them.
"""

from __future__ import annotations

from rdflib import Graph, Literal
from rdflib.term import Node

from robethichor._limits import Limits, current_limits, over_cap

from ._engines import MemoryStore, pending_triples
from ._namespaces import RDFS, RE, SKOS

__all__ = ["CappedStore", "check_legacy", "check_terms"]

_GRADE, _ASSERTION = RE.hasGrade, RE.hasAssertion
#: Literals that name or describe a term rather than give a value.
_ANNOTATIONS = frozenset((RDFS.label, RDFS.comment, RE.legacyName, RE.description,
                          SKOS.definition))


class CappedStore(MemoryStore):
    """rdflib's memory store that refuses more than ``cap`` triples while ``cap`` is set.

    A document is parsed into it, so a 16 MiB file of junk stops after the cap
    instead of being parsed whole; the loader clears ``cap`` once parsed.
    """

    def __init__(self, cap: int | None, source: object) -> None:
        super().__init__()
        self.cap = cap
        self.source = source
        self.count = 0

    def add(self, triple: tuple[Node, Node, Node], context: Graph, quoted: bool = False) -> None:
        if self.cap is not None:
            self.count += 1
            if self.count > self.cap:
                raise over_cap(self.source, f"{self.cap + 1} or more", "triples", "triples",
                               self.cap, "document")
        super().add(triple, context, quoted)


#: What each kind of document is capped in: (cap, words for what is counted).
_CAPPED = {"profile": ("grades", "grades"), "status": ("conditions", "conditions"),
           "context": ("attributes", "attribute values"),
           "observations": ("attributes", "attribute values")}


def _check(kind: str, count: int, size: int | None, source: object, limits: Limits) -> None:
    if kind in _CAPPED:
        cap, what = _CAPPED[kind]
        limit = getattr(limits, cap)
        if count > limit:
            raise over_cap(source, count, what, cap, limit, kind)
    if size is not None and size > limits.triples:
        raise over_cap(source, size, "triples", "triples", limits.triples, "document")


def check_terms(kind: str, graph: Graph, source: object, limits: Limits | None = None) -> None:
    """Refuse an RDF document of ``kind`` holding more terms than the caps (exit 2, 400)."""
    limits = limits or current_limits()
    pending = pending_triples(graph)  # a converted document: its list, rdflib's store unfilled
    if kind in ("profile", "status"):
        counted = _GRADE if kind == "profile" else _ASSERTION
        only = frozenset((counted,))  # (a set's look-up: no rdflib ``__eq__`` per triple)
        count = (sum(1 for _ in graph.triples((None, counted, None))) if pending is None
                 else sum(1 for _, p, _ in pending if p in only))
    else:
        count = sum(1 for _, p, o in (graph if pending is None else pending)
                    if isinstance(o, Literal) and p not in _ANNOTATIONS)
    _check(kind, count, len(graph), source, limits)


def check_legacy(kind: str, data: object, source: object, limits: Limits | None = None) -> None:
    """Refuse a parsed RobEthiChor-ROS JSON object over the caps, before it is converted.

    Converting costs about 0.1 ms a term, so 10,000 of them are refused here
    rather than after a second of conversion.
    """
    if not isinstance(data, dict):
        return
    limits = limits or current_limits()
    if kind == "profile":
        count = sum(len(v) for v in data.values() if isinstance(v, dict))
    else:  # a context's "location" names its class: not an attribute value
        count = len(data) - (kind == "context" and "location" in data)
    _check(kind, count, None, source, limits)
