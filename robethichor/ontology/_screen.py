"""The screen: an exact, set-based pre-check of profiles and statuses before pyshacl.

pyshacl over rdflib costs about 300 ms for one status or profile at n = 300
(every property shape is evaluated once per focus node, on a copy of data and
ontology), which makes loading the paper's scalability cases take most of a
minute. The screen answers only one question -- "would pyshacl report nothing
at all for this data against the bundled shapes?" -- with set look-ups, and
declines (UNKNOWN) for anything it does not model. It never writes a report:
data at fault, and data it cannot vouch for, goes to pyshacl, whose report the
user sees. It is bound to a digest of the bundled shapes, so editing a shape
turns it off until it has been reviewed; tests/test_validation_screen.py
compares it with pyshacl on every shape example and on random edits of real
files, and on every file of the replication package.
"""

from __future__ import annotations

import hashlib
import weakref
from collections.abc import Iterable, Mapping
from functools import lru_cache

from rdflib import Graph, Literal, URIRef
from rdflib.namespace import RDF
from rdflib.term import Node

from robethichor._resources import data_dir
from robethichor.ontology._namespaces import OWL, RDFS, RE, SKOS, XSD

__all__ = ["CLEAN", "OFFENDER", "UNKNOWN", "screen", "screen_state"]

# -- the screen: a set-based pre-check of profiles and statuses ---------------
#
# pyshacl evaluates every property shape once per focus node: ~70 ms for the
# 300 condition assertions of one status at n = 300, on top of copying data and
# ontology into one graph, however clean the file. ``screen`` answers the one
# question a load asks of a clean file -- would the bundled shapes report
# anything at all? -- with one pass over the data and dictionary look-ups in
# facts of the ontology computed once per ontology graph. It is conservative:
# it answers True only when it has checked every constraint of
# shapes/profile.ttl and status.ttl and found nothing, and has seen that no
# node is a target of shapes/context.ttl or domain.ttl (so there is no
# violation, warning or info); it answers False when it finds an offender *or*
# meets anything it does not model (a context, a grade scale or a condition
# class in the data, a statement about an ontology term, an unexpected
# predicate or type, a literal it cannot read). False means "run pyshacl",
# which then produces the report: every report is pyshacl's, and no
# constraint is skipped. ``validate`` screens whenever it validates with the
# bundled shapes (all of them, or the document shapes the loaders use). The
# screen is bound to the exact text of the bundled shapes
# (_SCREENED_SHAPES_SHA256): editing them turns it off, so every load takes
# the pyshacl path, until the screen is reviewed and the digest updated
# (tests/test_validation_screen.py fails meanwhile).

# Terms as module constants: rdflib builds a new URIRef on every attribute access.
_OWL_Class = OWL.Class
_OWL_NamedIndividual = OWL.NamedIndividual
_RDF_type = RDF.type
_RDFS_Class = RDFS.Class
_RDFS_comment = RDFS.comment
_RDFS_label = RDFS.label
_RDFS_subClassOf = RDFS.subClassOf
_RDFS_subPropertyOf = RDFS.subPropertyOf
_RE_ConditionAssertion = RE.ConditionAssertion
_RE_Context = RE.Context
_RE_ContextProfile = RE.ContextProfile
_RE_Disposition = RE.Disposition
_RE_EthicalProfile = RE.EthicalProfile
_RE_Grade = RE.Grade
_RE_GradeScale = RE.GradeScale
_RE_StatusCondition = RE.StatusCondition
_RE_User = RE.User
_RE_UserStatus = RE.UserStatus
_RE_condition = RE.condition
_RE_contextAttribute = RE.contextAttribute
_RE_description = RE.description
_RE_disclosable = RE.disclosable
_RE_disclosureOrder = RE.disclosureOrder
_RE_forContextClass = RE.forContextClass
_RE_gradeValue = RE.gradeValue
_RE_gradedDisposition = RE.gradedDisposition
_RE_hasAssertion = RE.hasAssertion
_RE_hasContextProfile = RE.hasContextProfile
_RE_hasGrade = RE.hasGrade
_RE_holds = RE.holds
_RE_inferredBy = RE.inferredBy
_RE_legacyName = RE.legacyName
_RE_locatedAt = RE.locatedAt
_RE_maxGrade = RE.maxGrade
_RE_minGrade = RE.minGrade
_RE_profileOf = RE.profileOf
_RE_statusOf = RE.statusOf
_SKOS_definition = SKOS.definition
_SKOS_prefLabel = SKOS.prefLabel
_XSD_boolean = XSD.boolean
_XSD_integer = XSD.integer

_SCREENED_SHAPES = ("context.ttl", "domain.ttl", "prefixes.ttl", "profile.ttl", "status.ttl")
_SCREENED_SHAPES_SHA256 = "3ffc06a2b544678c435296f09aaf668c746746a8930bec441e761812336fd6a6"

# The types and predicates a screened document may use; anything else declines.
_DOCUMENT_TYPES = frozenset({
    _RE_UserStatus, _RE_ConditionAssertion, _RE_EthicalProfile, _RE_ContextProfile, _RE_Grade,
    _RE_User, _OWL_Class, _OWL_NamedIndividual, _RDFS_Class,
})
_DOCUMENT_PREDICATES = frozenset({
    _RDF_type, _RDFS_subClassOf, _RDFS_label, _RDFS_comment, _SKOS_definition, _SKOS_prefLabel,
    _RE_description, _RE_legacyName,
    _RE_statusOf, _RE_hasAssertion, _RE_condition, _RE_holds, _RE_disclosureOrder,
    _RE_disclosable, _RE_inferredBy,
    _RE_profileOf, _RE_hasContextProfile, _RE_forContextClass, _RE_hasGrade,
    _RE_gradedDisposition, _RE_gradeValue,
})
# Classes whose instances the document shapes target (or that make a node a
# context); the ontology must have none for the screen to apply.
_TARGET_CLASSES = frozenset({
    _RE_UserStatus, _RE_ConditionAssertion, _RE_EthicalProfile, _RE_ContextProfile, _RE_Grade,
    _RE_Context,
})
_OBJECT_TARGETS = (_RE_hasAssertion, _RE_hasContextProfile, _RE_hasGrade)


@lru_cache(maxsize=1)
def _screen_enabled() -> bool:
    """True iff the bundled shapes are exactly the text the screen was written for."""
    folder = data_dir("shapes")
    names = sorted(p.name for p in folder.glob("*.ttl"))
    if tuple(names) != _SCREENED_SHAPES:
        return False
    return _shapes_digest() == _SCREENED_SHAPES_SHA256


def _shapes_digest() -> str:
    folder = data_dir("shapes")
    digest = hashlib.sha256()
    for name in _SCREENED_SHAPES:
        digest.update(name.encode() + b"\0" + (folder / name).read_bytes() + b"\0")
    return digest.hexdigest()


class _OntologyFacts:
    """What the screen needs of one ontology graph, computed once (see ``_facts``)."""

    def __init__(self, graph: Graph) -> None:
        self.size = len(graph)
        self.parents: dict[Node, set[Node]] = {}
        self.nodes: set[Node] = set()
        types: dict[Node, set[Node]] = {}
        sub_properties: dict[Node, set[Node]] = {}
        predicates: set[Node] = set()
        for s, p, o in graph:
            self.nodes.add(s)
            if not isinstance(o, Literal):
                self.nodes.add(o)
            predicates.add(p)
            if p == _RDFS_subClassOf:
                self.parents.setdefault(s, set()).add(o)
            elif p == _RDF_type:
                types.setdefault(s, set()).add(o)
            elif p == _RDFS_subPropertyOf:
                sub_properties.setdefault(s, set()).add(o)
        self.types = types
        self._supers: dict[Node, frozenset[Node]] = {}
        # context attributes: rdfs:subPropertyOf* re:contextAttribute
        self.context_attributes = {
            prop for prop in set(sub_properties) | {_RE_contextAttribute}
            if _RE_contextAttribute in _closure(prop, sub_properties)
        }
        self.usable = self._inert(types, predicates) and self._read_scales(graph)

    def supers(self, node: Node) -> frozenset[Node]:
        """``node`` and every class above it (rdfs:subClassOf*), in the ontology alone."""
        found = self._supers.get(node)
        if found is None:
            if node not in self.nodes:
                return frozenset((node,))  # not memoized: data may name any term
            found = self._supers[node] = frozenset(_closure(node, self.parents))
        return found

    def _inert(self, types: dict[Node, set[Node]], predicates: set[Node]) -> bool:
        """The ontology itself holds nothing the document shapes would target."""
        if any(p in predicates for p in _OBJECT_TARGETS) or _RE_locatedAt in predicates:
            return False
        if predicates & self.context_attributes:
            return False
        for node_types in types.values():
            for t in node_types:
                if self.supers(t) & _TARGET_CLASSES:
                    return False
        return True

    def _read_scales(self, graph: Graph) -> bool:
        """The (min, max) pairs of every re:GradeScale, as the scale constraint pairs them."""
        self.scales: list[tuple[int, int]] = []
        for scale in graph.subjects(_RDF_type, _RE_GradeScale):
            for low in graph.objects(scale, _RE_minGrade):
                for high in graph.objects(scale, _RE_maxGrade):
                    lo, hi = _integer(low), _integer(high)
                    if lo is None or hi is None:
                        return False  # SPARQL would compare otherwise: leave it to pyshacl
                    self.scales.append((lo, hi))
        return True


def _closure(start: Node, edges: Mapping[Node, Iterable[Node]]) -> set[Node]:
    seen = {start}
    todo = [start]
    while todo:
        for nxt in edges.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def _integer(node: Node | None) -> int | None:
    """The value of a well-typed xsd:integer literal (what sh:datatype xsd:integer accepts)."""
    if (
        isinstance(node, Literal)
        and node.datatype == _XSD_integer
        and getattr(node, "ill_typed", None) is not True
        and isinstance(node.value, int)
    ):
        return int(node.value)
    return None


def _boolean(node: Node) -> bool:
    """True iff sh:datatype xsd:boolean accepts ``node``."""
    return (
        isinstance(node, Literal)
        and node.datatype == _XSD_boolean
        and getattr(node, "ill_typed", None) is not True
        and isinstance(node.value, bool)
    )


_FACTS: dict[int, tuple[weakref.ref[Graph], _OntologyFacts]] = {}


def _facts(ontology: Graph) -> _OntologyFacts:
    """The facts of ``ontology``, cached by graph identity (recomputed if its size changes)."""
    entry = _FACTS.get(id(ontology))
    if entry is not None and entry[0]() is ontology and entry[1].size == len(ontology):
        return entry[1]
    facts = _OntologyFacts(ontology)
    if len(_FACTS) >= 16:
        _FACTS.pop(next(iter(_FACTS)))
    _FACTS[id(ontology)] = (weakref.ref(ontology), facts)
    return facts


def screen(data: Graph | Iterable[Graph], *, ontology: Graph) -> bool:
    """True iff the document shapes would report nothing on ``data`` + ``ontology``.

    ``data`` is one graph or several, read as their union (no copy is made).
    False means "could not tell, or found an offender": validate with pyshacl.
    Only for the bundled document shapes (profile, status, context), which is
    what the loaders validate with; see the comment above for the contract.
    """
    return screen_state(data, ontology=ontology)[0] == CLEAN


CLEAN, OFFENDER, UNKNOWN = "clean", "offender", "unknown"


def screen_state(
    data: Graph | Iterable[Graph], *, ontology: Graph
) -> tuple[str, dict[Node, dict[Node, set[Node]]]]:
    """``screen`` with the reason and the data indexed by subject.

    ``CLEAN``: pyshacl would report nothing; ``OFFENDER``: the data is of the
    modelled kind (document types and predicates only, nothing said about
    ontology terms) and holds something pyshacl will report; ``UNKNOWN``: the
    data is not of that kind (or the screen is off), so nothing is claimed.
    For ``CLEAN`` and ``OFFENDER`` the index maps each subject to its
    predicates and objects; a violation then depends only on the triples
    about the nodes a document mentions, which ``validate_graphs`` uses to
    re-validate only the documents that need it.
    """
    values: dict[Node, dict[Node, set[Node]]] = {}
    if not _screen_enabled():
        return UNKNOWN, values
    facts = _facts(ontology)
    if not facts.usable:
        return UNKNOWN, values
    known = facts.nodes
    edges: dict[Node, set[Node]] = {}
    graphs = [data] if isinstance(data, Graph) else data
    for graph in graphs:
        for s, p, o in graph.triples((None, None, None)):
            if p not in _DOCUMENT_PREDICATES or p in facts.context_attributes or s in known:
                return UNKNOWN, values
            if p == _RDF_type:
                if o not in _DOCUMENT_TYPES:
                    return UNKNOWN, values
            elif p == _RDFS_subClassOf:
                # a context class the JSON converter declares: fresh, named, not a type
                if (
                    not isinstance(s, URIRef)
                    or not isinstance(o, URIRef)
                    or s in _DOCUMENT_TYPES
                ):
                    return UNKNOWN, values
                edges.setdefault(s, set()).add(o)
            values.setdefault(s, {}).setdefault(p, set()).add(o)
    return _Screen(facts, values, edges).state(), values


class _Screen:
    """One screening: the data indexed by subject, the ontology's facts, the merged hierarchy."""

    def __init__(
        self,
        facts: _OntologyFacts,
        values: dict[Node, dict[Node, set[Node]]],
        edges: dict[Node, set[Node]],
    ) -> None:
        self.facts = facts
        self.values = values
        self.edges = edges
        self._supers: dict[Node, frozenset[Node]] = {}

    def supers(self, node: Node) -> frozenset[Node]:
        """rdfs:subClassOf* in data + ontology (data adds edges only below fresh classes)."""
        if node not in self.edges:
            return self.facts.supers(node)
        found = self._supers.get(node)
        if found is None:
            out: set[Node] = set()
            seen = {node}
            todo = [node]
            while todo:
                current = todo.pop()
                if current not in self.edges:
                    out |= self.facts.supers(current)
                    continue
                out.add(current)
                for parent in self.edges[current]:
                    if parent not in seen:
                        seen.add(parent)
                        todo.append(parent)
            found = self._supers[node] = frozenset(out)
        return found

    def strict_supers(self, node: Node) -> set[Node]:
        """rdfs:subClassOf+ (at least one step)."""
        parents = self.edges.get(node, set()) | self.facts.parents.get(node, set())
        out: set[Node] = set()
        for parent in parents:
            out |= self.supers(parent)
        return out

    def get(self, node: Node, prop: Node) -> set[Node]:
        return self.values.get(node, {}).get(prop, set())

    def types(self, node: Node) -> set[Node]:
        if node in self.values:
            return self.get(node, _RDF_type)
        return self.facts.types.get(node, set())

    def is_a(self, node: Node, cls: Node) -> bool:
        """SHACL instance: rdf:type/rdfs:subClassOf* ``cls``."""
        return not isinstance(node, Literal) and any(
            cls in self.supers(t) for t in self.types(node)
        )

    def focus(self, cls: Node, objects_of: Node) -> set[Node] | None:
        """Targets: instances of ``cls`` and objects of ``objects_of``; None if not all data's."""
        found = {n for n in self.values if self.is_a(n, cls)}
        for props in self.values.values():
            found |= props.get(objects_of, set())
        if any(n not in self.values or isinstance(n, Literal) for n in found):
            return None  # an ontology term or a literal as focus: not modelled
        return found

    def state(self) -> str:
        # context.ttl: nothing is a context (typed with a context class; re:locatedAt
        # and context attributes were already refused with the predicates)
        for props in self.values.values():
            for t in props.get(_RDF_type, ()):
                if _RE_Context in self.supers(t):
                    return UNKNOWN
        # domain.ttl targets what the data describes (or all of it): status conditions,
        # and nodes typed re:Disposition, re:Task, re:EthicalImplication, re:GradeScale
        # or saying re:impliesContextClass, which the types and predicates already
        # refused; a class the data declares must not be a status condition
        for cls in self.edges:
            if _RE_StatusCondition in self.strict_supers(cls):
                return UNKNOWN
        return CLEAN if self._statuses() and self._profiles() else OFFENDER

    # -- status.ttl -------------------------------------------------------------

    def _statuses(self) -> bool:
        statuses = {n for n in self.values if self.is_a(n, _RE_UserStatus)}
        for status in statuses:
            if len(self.get(status, _RE_statusOf)) > 1:
                return False
            for assertion in self.get(status, _RE_hasAssertion):
                if not self.is_a(assertion, _RE_ConditionAssertion):
                    return False
                for condition in self.get(assertion, _RE_condition):
                    if not isinstance(condition, URIRef):
                        return False
                    if _RE_StatusCondition not in self.strict_supers(condition):
                        return False
        assertions = self.focus(_RE_ConditionAssertion, _RE_hasAssertion)
        if assertions is None:
            return False
        for assertion in assertions:
            if len(self.get(assertion, _RE_condition)) != 1:
                return False
            for prop in (_RE_holds, _RE_disclosable):
                found = self.get(assertion, prop)
                if len(found) > 1 or not all(_boolean(v) for v in found):
                    return False
            orders = self.get(assertion, _RE_disclosureOrder)
            if len(orders) > 1:
                return False
            for order in orders:
                value = _integer(order)
                if value is None or value < 1:
                    return False
        return True

    # -- profile.ttl ------------------------------------------------------------

    def _profiles(self) -> bool:
        for profile in (n for n in self.values if self.is_a(n, _RE_EthicalProfile)):
            if len(self.get(profile, _RE_profileOf)) > 1:
                return False
            classes: set[Node] = set()
            for cp in self.get(profile, _RE_hasContextProfile):
                if not self.is_a(cp, _RE_ContextProfile):
                    return False
                for cls in self.get(cp, _RE_forContextClass):
                    if cls in classes:
                        return False  # two context profiles for one class
                    classes.add(cls)
        context_profiles = self.focus(_RE_ContextProfile, _RE_hasContextProfile)
        grades = self.focus(_RE_Grade, _RE_hasGrade)
        if context_profiles is None or grades is None:
            return False
        scales = self.facts.scales
        for cp in context_profiles:
            classes = self.get(cp, _RE_forContextClass)
            if len(classes) != 1:
                return False
            (cls,) = classes
            if not isinstance(cls, URIRef) or _RE_Context not in self.supers(cls):
                return False
            graded: set[Node] = set()
            for grade in self.get(cp, _RE_hasGrade):
                if not self.is_a(grade, _RE_Grade):
                    return False
                for value in self.get(grade, _RE_gradeValue):
                    number = _integer(value)
                    if number is None:
                        return False
                    if scales and not all(lo <= number <= hi for lo, hi in scales):
                        return False
                    if not scales and number < 0:
                        return False
                for disposition in self.get(grade, _RE_gradedDisposition):
                    if disposition in graded:
                        return False  # two grades for one disposition
                    graded.add(disposition)
        for grade in grades:
            dispositions = self.get(grade, _RE_gradedDisposition)
            if len(dispositions) != 1 or not self.is_a(next(iter(dispositions)), _RE_Disposition):
                return False
            values = self.get(grade, _RE_gradeValue)
            if len(values) != 1 or _integer(next(iter(values))) is None:
                return False
        return True
