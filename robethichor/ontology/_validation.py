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

import re
from dataclasses import asdict, dataclass
from functools import lru_cache

import pyshacl
from rdflib import Graph, Literal, Namespace, URIRef
from rdflib.namespace import RDF, SH
from rdflib.plugins.sparql import prepareQuery
from rdflib.term import Node

from robethichor._resources import data_dir
from robethichor.ontology._namespaces import AIR, HOS, PAPER, RDFS, RE, XSD
from robethichor.ontology._screen import CLEAN, screen_state

__all__ = ["ValidationReport", "Violation", "load_shapes", "validate"]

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
