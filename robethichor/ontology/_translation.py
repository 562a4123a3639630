"""Reading a peer's terms in the receiver's own vocabulary (docs/interop.md).

The receiver translates; the sender never does: it discloses its own terms,
as it always has, and nothing it sends depends on the receiver's mappings.
An offered condition (or a contended task) is read in this order:

1. the same IRI: a term of the receiver's own ontologies;
2. an exact alignment its ontologies or mapping files assert
   (``owl:equivalentClass``, ``owl:sameAs``, ``skos:exactMatch``, SSSOM
   ``skos:exactMatch``), followed through other exact alignments;
3. a narrower match into its own classes (``skos:broadMatch`` or
   ``rdfs:subClassOf`` from the offered term, ``skos:narrowMatch`` towards
   it, through exact alignments too): the term is read as the nearest own
   class it is narrower than, and takes that class's activations, as a
   narrower condition of the receiver's own ontology would (SEMANTICS.md);
   with several unrelated nearest classes it takes the one that weighs least
   for the receiver, so a translation never weighs more than one of them;
4. otherwise it is not understood: it weighs 0, and the negotiation's
   explanation and JSON say so. A term the mappings call *broader* than an
   own class is not understood either (a broader condition implies none of
   its narrower ones); the note says which classes it is broader than.

The alignment statements are found by SPARQL (``mapping_edges.rq``, one term
bound at a time) over the receiver's domain graph and its mapping graph; the
walk itself is a breadth-first search here. Translations are computed once per
robot (every term its mappings name), so a negotiation still costs one
dictionary look-up per offered term.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Protocol

from rdflib import URIRef

from robethichor._model import NOT_UNDERSTOOD, GradedSet, Understanding, local_name

from ._domain import Domain
from ._mapping import RELATIONS, MappingSet, Row
from ._namespaces import OWL, RDF, RDFS, SKOS
from ._sparql import select

__all__ = ["NOT_UNDERSTOOD", "Translator"]

#: How many translated graded sets a translator keeps (the same one is asked for often).
_KEPT = 64

_EXACT = frozenset({str(OWL.equivalentClass), str(OWL.sameAs), str(SKOS.exactMatch)})
_UP_FORWARD = frozenset({str(RDFS.subClassOf), str(SKOS.broadMatch)})  # subject ⊑ object
_UP_BACKWARD = frozenset({str(SKOS.narrowMatch)})  # object ⊑ subject


class Graded(Protocol):
    """What ``party_graded`` reads of a situation (``Situation`` sits above this module)."""

    def graded_set(self, tasks: Iterable[str] | None = None) -> GradedSet: ...


@dataclass(frozen=True)
class _Edge:
    """One alignment statement as the walk used it: from ``node`` to ``other``."""

    subject: str
    predicate: str
    object: str
    step: str  # "exact", "up" (towards broader) or "down"


@dataclass(frozen=True)
class _Reading:
    targets: tuple[str, ...]  # own terms it may be read as (nearest first by IRI)
    edge: _Edge | None
    note: str | None


class Translator:
    """How one robot reads other vocabularies: its domain plus its mapping sets.

    ``understand(term)`` says how one term is read; ``graded(g)`` gives the
    graded set ``g`` with every term the mappings name added at the weight
    of what it is read as; ``tasks(ts)`` reads contended tasks.
    """

    def __init__(self, domain: Domain, mappings: MappingSet | None = None) -> None:
        self.domain = domain
        self.mappings = mappings if mappings is not None else MappingSet()
        self._view = [domain.graph, self.mappings.graph]
        self._edges: dict[str, tuple[_Edge, ...]] = {}
        self._graded: dict[int, tuple[GradedSet, GradedSet]] = {}

    # -- the walk -------------------------------------------------------------------------

    def _edges_of(self, term: str) -> tuple[_Edge, ...]:
        found = self._edges.get(term)
        if found is None:
            rows = select("mapping_edges", self._view, {"term": URIRef(term)})
            edges = []
            for row in rows:
                p, other, forward = str(row.p), str(row.other), row.forward.toPython()
                if p in _EXACT:
                    step = "exact"
                elif (p in _UP_FORWARD) == bool(forward):
                    step = "up"
                else:
                    step = "down"
                s, o = (term, other) if forward else (other, term)
                edges.append((other, _Edge(s, p, o, step)))
            found = tuple(e for _, e in sorted(edges, key=lambda x: (x[0], x[1].predicate)))
            self._edges[term] = found
        return found

    @staticmethod
    def _far_end(term: str, edge: _Edge) -> str:
        return edge.object if edge.subject == term else edge.subject

    def _walk(self, start: str, own: frozenset[str], steps: frozenset[str]
              ) -> dict[str, _Edge | None]:
        """Own terms reachable from ``start`` by ``steps``, each with its decisive edge.

        The decisive edge is the first narrower step on the path (else the
        first exact one): it is what the explanation cites. The walk stops
        at own terms: the receiver's own hierarchy already says the rest.
        """
        reached: dict[str, _Edge | None] = {}
        seen = {start}
        frontier: list[tuple[str, _Edge | None]] = [(start, None)]
        while frontier:
            node, decisive = frontier.pop(0)
            for edge in self._edges_of(node):
                if edge.step not in steps:
                    continue
                other = self._far_end(node, edge)
                cited = decisive if decisive is not None and decisive.step == "up" else \
                    (edge if edge.step == "up" or decisive is None else decisive)
                if other in own:
                    reached.setdefault(other, cited)
                elif other not in seen:
                    seen.add(other)
                    frontier.append((other, cited))
        return reached

    def _nearest(self, classes: Iterable[str]) -> tuple[str, ...]:
        """Those of ``classes`` no other one of them is narrower than."""
        classes = set(classes)
        broader = self.domain.broader
        beaten = {b for c in classes for b in broader.get(c, ()) if b != c}
        return tuple(sorted(classes - beaten))

    def _read(self, term: str, own: frozenset[str]) -> _Reading | None:
        if term in own:
            return None
        exact = self._walk(term, own, frozenset({"exact"}))
        if exact:
            targets = tuple(sorted(exact))
            note = None
            if len(targets) > 1:
                note = (f"exactly matched to {len(targets)} terms ({', '.join(targets)}): "
                        "conflicting exact matches, read as the first")
            return _Reading(targets[:1], exact[targets[0]], note)
        narrower = self._walk(term, own, frozenset({"exact", "up"}))
        if narrower:
            targets = self._nearest(narrower)
            return _Reading(targets, narrower[targets[0]], None)
        below = sorted({self._far_end(term, e) for e in self._edges_of(term)
                        if e.step == "down" and self._far_end(term, e) in own})
        if below:
            names = ", ".join(self._label(t) for t in below)
            return _Reading((), None, f"broader than {names}: a broader term implies none of "
                            "its narrower ones")
        return _Reading((), None, None)

    # -- what callers use -----------------------------------------------------------------

    @cached_property
    def own_conditions(self) -> frozenset[str]:
        return frozenset(self.domain.conditions)

    @cached_property
    def _candidates(self) -> tuple[str, ...]:
        """Every IRI an alignment names that the receiver's own files do not describe."""
        typed = self.domain.graph
        out = []
        for row in select("mapped_terms", self._view):
            term = row.term
            if (term, RDF.type, None) in typed or (term, RDFS.subClassOf, None) in typed:
                continue  # the receiver's own vocabulary (or the core's)
            out.append(str(term))
        return tuple(sorted(set(out)))

    @cached_property
    def _conditions(self) -> dict[str, _Reading]:
        own = self.own_conditions
        readings = {}
        for term in self._candidates:
            reading = self._read(term, own)
            if reading is not None and (reading.targets or reading.note):
                readings[term] = reading
        return readings

    def understand(self, term: str, *, kind: str = "condition",
                   graded: GradedSet | None = None) -> Understanding | None:
        """How ``term`` reads here; ``None`` for an own term (the same IRI).

        For a condition read as several unrelated nearest classes, ``graded``
        picks the one that weighs least (without it: the first by IRI).
        """
        own = self.own_conditions if kind == "condition" else frozenset(self.domain.tasks)
        reading = self._conditions.get(term) if kind == "condition" else None
        if reading is None:
            reading = self._read(term, own)
        if reading is None:
            return None
        if not reading.targets:
            return Understanding(term, None, NOT_UNDERSTOOD, None, reading.note, kind)
        target = reading.targets[0]
        if graded is not None and len(reading.targets) > 1:
            target = min(reading.targets, key=lambda t: (graded.weight(t), t))
        note = reading.note
        if len(reading.targets) > 1:
            others = ", ".join(self._label(t) for t in reading.targets if t != target)
            note = f"also narrower than {others}; read as the one that weighs least"
        via, source = self._cite(reading.edge)
        return Understanding(term, target, via, source, note, kind)

    def _cite(self, edge: _Edge | None) -> tuple[str, str | None]:
        if edge is None:
            return NOT_UNDERSTOOD, None
        row: Row | None = self.mappings.row_for(edge.subject, edge.predicate, edge.object)
        if row is not None:
            return row.via, row.where
        return RELATIONS[URIRef(edge.predicate)], self._ontology_source(edge)

    def _ontology_source(self, edge: _Edge) -> str | None:
        """The loaded ontology file that asserts ``edge`` (for an alignment in an ontology)."""
        from pathlib import Path

        from ._mapping import load_mappings

        for source in self.domain.sources:
            path = Path(source)
            if not path.is_file() or path.suffix.lower() == ".json":
                continue
            row = load_mappings([path]).row_for(edge.subject, edge.predicate, edge.object)
            if row is not None:
                return row.where
        return None

    def _label(self, term: str) -> str:
        return self.domain.labels.get(term) or local_name(term)

    def graded(self, graded: GradedSet) -> GradedSet:
        """``graded`` plus every term the mappings name, at the weight of its reading.

        A term read as own class C gets C's weight and contributions; one not
        understood stays out of ``weights`` (it weighs 0, and transcripts list
        it as unknown) but keeps its note in ``translations``.
        """
        kept = self._graded.get(id(graded))
        if kept is not None and kept[0] is graded:
            return kept[1]
        if not self._conditions:
            return graded
        weights = dict(graded.weights)
        contributions = dict(graded.contributions)
        labels = dict(graded.labels)
        translations = dict(graded.translations)
        for term in self._conditions:
            understood = self.understand(term, graded=graded)
            assert understood is not None
            translations[term] = understood
            target = understood.understood_as
            if target is None:
                continue
            weights[term] = graded.weight(target)
            if target in graded.contributions:
                contributions[term] = graded.contributions[target]
            labels[term] = f"{local_name(term)} (read as {graded.label(target)})"
        result = replace(graded, weights=weights, contributions=contributions, labels=labels,
                         translations=translations)
        if len(self._graded) >= _KEPT:  # an agent derives one per context change: bounded
            self._graded.clear()
        self._graded[id(graded)] = (graded, result)
        return result

    def tasks(self, tasks: Iterable[str]) -> tuple[frozenset[str], tuple[Understanding, ...]]:
        """The contended ``tasks`` (a peer's IRIs) as own tasks, and how each foreign one read."""
        own: set[str] = set()
        read: list[Understanding] = []
        for task in sorted(set(tasks)):
            understood = self.understand(task, kind="task")
            if understood is None:
                own.add(task)
                continue
            read.append(understood)
            if understood.understood_as is not None:
                own.add(understood.understood_as)
        return frozenset(own), tuple(read)

    def party_graded(self, situation: Graded, tasks: Iterable[str] | None) -> GradedSet:
        """``situation``'s graded set for a peer's contended ``tasks``, read here.

        The tasks are read first (a task not understood contends nothing for
        this robot), then the conditions the mappings name are added. With no
        task understood every condition weighs 0, and the graded set says
        which tasks were not understood.
        """
        if tasks is None:
            graded = situation.graded_set(None)
            return self.graded(graded)
        own, read = self.tasks(tasks)
        if own:
            graded = self.graded(situation.graded_set(own))
        else:
            base = situation.graded_set(None)
            graded = self.graded(replace(base, weights=dict.fromkeys(base.weights, 0),
                                         contributions={}, tasks=frozenset()))
        if not read:
            return graded
        translations = dict(graded.translations)
        translations.update({u.offered: u for u in read})
        return replace(graded, translations=translations)
