"""SHACL validation of profiles, statuses, contexts and domain ontologies.

Every load validates what it read, and the experiments validate whole
directories of profiles in one call, so a clean profile or status never
reaches pyshacl: ``screen`` checks it against the bundled shapes with set
look-ups (see the comment above it) and only data it cannot vouch for goes to
pyshacl, which keeps to its fast path: no inference (the shapes walk
``rdfs:subClassOf*`` themselves), the bundled shapes parsed once, and one
combined data graph per call. The result
is turned into plain frozen values (``Violation``, ``ValidationReport``) that
the command line prints and ``InvalidInputError`` carries, so no caller has to
read a SHACL results graph.
"""

from __future__ import annotations

import hashlib
import re
import weakref
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from functools import lru_cache

import pyshacl
from rdflib import Graph, Literal, Namespace, URIRef
from rdflib.namespace import RDF, SH
from rdflib.plugins.sparql import prepareQuery
from rdflib.term import Node

from robethichor._resources import data_dir
from robethichor.ontology._namespaces import AIR, HOS, OWL, PAPER, RDFS, RE, SKOS, XSD

__all__ = [
    "CLEAN",
    "OFFENDER",
    "UNKNOWN",
    "ValidationReport",
    "Violation",
    "load_shapes",
    "screen",
    "screen_state",
    "validate",
]

RSH = Namespace("https://w3id.org/robethichor/shapes#")
_TRUE = Literal(True)

_SEVERITY_ORDER = {"Violation": 0, "Warning": 1, "Info": 2}

# Namespaces compacted in messages and in the readable report, longest first
# so that no prefix swallows a longer one.
_COMPACT = sorted(
    (
        (str(RE), "re:"),
        (str(PAPER), "paper:"),
        (str(AIR), "air:"),
        (str(HOS), "hos:"),
        (str(XSD), "xsd:"),
        (str(RDFS), "rdfs:"),
        (str(RDF), "rdf:"),
    ),
    key=lambda pair: -len(pair[0]),
)
_COUNT_WORDS = {
    "MaxCountConstraintComponent": "more than one value",
    "MinCountConstraintComponent": "no value",
}
_PLACEHOLDER = re.compile(r"\{[?$](this|value|path)\}")


@dataclass(frozen=True)
class Violation:
    """One SHACL result: the offending ``focus`` term, what was wrong and where.

    ``constraint`` is the local name of the SHACL constraint component
    (``"DatatypeConstraintComponent"``, ``"SPARQLConstraintComponent"``, ...);
    ``message`` names the term and what was expected; ``severity`` is
    ``"Violation"``, ``"Warning"`` or ``"Info"``.
    """

    focus: str
    path: str | None
    value: str | None
    constraint: str
    message: str
    shape: str | None
    severity: str


@dataclass(frozen=True)
class ValidationReport:
    """The outcome of one validation: ``conforms`` is false iff some result is a Violation."""

    conforms: bool
    violations: tuple[Violation, ...]

    def text(self, *, source: str | None = None) -> str:
        """A readable report, one line per result: ``[source: ]term — constraint — message``."""
        if not self.violations:
            return f"{source}: conforms" if source else "conforms"
        prefix = f"{source}: " if source else ""
        lines = []
        for v in self.violations:
            marker = "" if v.severity == "Violation" else f"[{v.severity.lower()}] "
            lines.append(f"{prefix}{marker}{_compact(v.focus)} — {v.constraint} — {v.message}")
        return "\n".join(lines)

    def as_json(self) -> dict:
        """A JSON-ready object: ``{"conforms": bool, "violations": [{...}, ...]}``."""
        return {"conforms": self.conforms, "violations": [asdict(v) for v in self.violations]}


@lru_cache(maxsize=1024)
def _prepared(text: str):  # type: ignore[no-untyped-def]
    return prepareQuery(text)


class _PreparedQueryGraph(Graph):
    """A graph that parses each SPARQL text once per process.

    pyshacl runs a SPARQL-based constraint once per focus node, passing the
    same query text each time; rdflib parses the text on every call (5-40 ms),
    which dominated validation (seconds for one profile). Evaluating a
    prepared query with the focus node bound takes well under a millisecond.
    """

    def query(  # type: ignore[no-untyped-def,override]
        self,
        query_object,
        processor="sparql",
        result="sparql",
        initNs=None,  # noqa: N803 (rdflib's name)
        initBindings=None,  # noqa: N803 (rdflib's name)
        use_store_provided=True,
        **kwargs,
    ):
        if isinstance(query_object, str) and not initNs and processor == "sparql":
            query_object = _prepared(query_object)
        return super().query(
            query_object, processor, result, initNs, initBindings, use_store_provided, **kwargs
        )


@lru_cache(maxsize=1)
def _bundled_shapes() -> Graph:
    graph = Graph()
    folder = data_dir("shapes")
    for path in sorted(folder.glob("*.ttl")):
        graph.parse(path, format="turtle")
    return graph


def load_shapes() -> Graph:
    """The bundled shapes (every ``shapes/*.ttl``), parsed once and cached.

    The same graph object is returned on every call: treat it as read-only.
    """
    return _bundled_shapes()


def validate(
    data: Graph,
    *,
    ontology: Graph | None = None,
    shapes: Graph | None = None,
) -> ValidationReport:
    """Validate ``data`` (profiles, statuses, contexts, domains, any mix) against ``shapes``.

    ``ontology`` holds the loaded core and domain ontologies: the shapes ask
    whether a disposition, condition or context class is *known*, which they
    answer from the ontology, so it is merged with ``data`` for the run (into
    a new graph: ``data`` is never modified). The ontology is background
    knowledge, validated when it was loaded: the domain shapes check only the
    terms ``data`` itself describes (its subjects), because re-validating a
    300-condition domain on every profile load would cost seconds. To
    validate a domain, pass it as ``data``. ``shapes`` defaults to the bundled
    shapes. Results are sorted by severity, focus term, constraint, path,
    value and message, so two runs print the same report.

    With the bundled shapes, ``screen`` looks at the data first: when it can
    vouch that pyshacl would report nothing (a clean profile or status), the
    empty report is returned without running pyshacl; anything else, and any
    data at fault, goes to pyshacl, which writes every report. The screen
    caches what it knows of ``ontology`` by graph identity (and size): treat
    a graph passed as ``ontology`` as read-only.
    """
    shapes_graph = load_shapes() if shapes is None else shapes
    # (empty data against an ontology: the domain shapes would see no foreground
    # mark and check the whole ontology, which the screen does not model)
    if _screened(shapes_graph) and (ontology is None or len(data) > 0):
        background = _EMPTY if ontology is None else ontology
        if screen_state(data, ontology=background)[0] == CLEAN:
            return ValidationReport(conforms=True, violations=())
    return _run_pyshacl(data, ontology=ontology, shapes=shapes_graph)


_EMPTY = Graph(bind_namespaces="none")


def _screened(shapes: Graph) -> bool:
    """Whether ``shapes`` are the bundled shapes (all, or the document shapes) unchanged."""
    if shapes is load_shapes():
        return True
    from ._loading import document_shapes

    return shapes is document_shapes()


def _run_pyshacl(data: Graph, *, ontology: Graph | None, shapes: Graph) -> ValidationReport:
    """``validate`` without the screen: pyshacl on a copy of data + ontology."""
    combined = _PreparedQueryGraph()
    for prefix, namespace in data.namespaces():
        combined.bind(prefix, namespace, override=False)
    combined += data
    if ontology is not None:
        combined += ontology
        # Mark what ``data`` describes: the domain shapes then check only
        # those nodes (see shapes/domain.ttl), not the whole background domain.
        combined.addN((node, RSH.foreground, _TRUE, combined) for node in set(data.subjects()))
    _conforms, results, _text = pyshacl.validate(
        combined,
        shacl_graph=shapes,
        inference="none",
        advanced=True,
        inplace=True,
        allow_warnings=True,
        allow_infos=True,
        abort_on_first=False,
    )
    violations = tuple(sorted(_violations(results), key=_sort_key))
    conforms = not any(v.severity == "Violation" for v in violations)
    return ValidationReport(conforms=conforms, violations=violations)


def _violations(results: Graph) -> list[Violation]:
    found: set[Violation] = set()
    for result in results.subjects(RDF.type, SH.ValidationResult):
        focus = results.value(result, SH.focusNode)
        path = results.value(result, SH.resultPath)
        value = results.value(result, SH.value)
        component = results.value(result, SH.sourceConstraintComponent)
        shape = results.value(result, SH.sourceShape)
        severity = results.value(result, SH.resultSeverity)
        messages = sorted(str(m) for m in results.objects(result, SH.resultMessage))
        focus_text = _term(focus) or ""
        path_text = _term(path) if isinstance(path, URIRef) else None
        value_text = _term(value)
        constraint = _local(component) if component is not None else ""
        message = "; ".join(messages) or f"{focus_text} does not conform to {_term(shape)}"
        message = _fill(
            message, this=focus_text, value=value, path=path_text, constraint=constraint
        )
        found.add(
            Violation(
                focus=focus_text,
                path=path_text,
                value=value_text,
                constraint=constraint,
                message=message,
                shape=str(shape) if isinstance(shape, URIRef) else None,
                severity=_local(severity) if severity is not None else "Violation",
            )
        )
    return list(found)


def _fill(
    message: str, *, this: str, value: Node | None, path: str | None, constraint: str
) -> str:
    """Substitute ``{$this}``/``{$value}``/``{$path}`` (pyshacl does so only for SPARQL results).

    A literal value is shown quoted, as the user wrote it; a count constraint
    has no value node, so ``{$value}`` says what was counted instead.
    """
    if value is None:
        shown = _COUNT_WORDS.get(constraint, "no value")
    elif isinstance(value, Literal):
        shown = f'"{value}"'
    else:
        shown = str(value)
    values = {"this": this, "value": shown, "path": path or ""}
    filled = _PLACEHOLDER.sub(lambda m: values[m.group(1)], message)
    return _compact(filled)


def _compact(text: str) -> str:
    for namespace, prefix in _COMPACT:
        text = text.replace(namespace, prefix)
    return text


def _term(node: Node | None) -> str | None:
    """An IRI as written, a literal by its lexical form (what a user typed)."""
    return None if node is None else str(node)


def _local(node: Node) -> str:
    text = str(node)
    for sep in ("#", "/"):
        if sep in text:
            return text.rsplit(sep, 1)[1]
    return text


def _sort_key(v: Violation) -> tuple:
    return (
        _SEVERITY_ORDER.get(v.severity, 3),
        v.focus,
        v.constraint,
        v.path or "",
        v.value or "",
        v.message,
    )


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
_SCREENED_SHAPES_SHA256 = "90fb79b9ed6fbccc0177407187e855400b9ecc611302e464ceddea9a759ce42e"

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
