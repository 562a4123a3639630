"""The RobEthiChor-ROS JSON files, to RDF and back.

The ROS system keeps profiles, statuses, contexts and its domain as small JSON
objects keyed by free strings. We convert them into the same RDF a Turtle
author would write (docs/architecture.md, "The paper's JSON files"), adding
triples directly rather than serializing and re-parsing, so that JSON input
takes the one SHACL and SPARQL path. Minted nodes get IRIs derived from the
file (or a given base) so loading a file twice never duplicates a grade or an
assertion; an in-memory document (``path`` a name, not a ``Path``) gets them
from its name or the given base. The other direction (``legacy_*``) lets the
reasoner feed an unmodified ROS robot.
"""

from __future__ import annotations

import json
import re as _re
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple, Protocol, cast
from urllib.parse import quote

from rdflib import Graph, Literal, Namespace, URIRef

from robethichor._errors import InputError

from ._engines import PendingStore
from ._json import load_json
from ._limits import check_legacy
from ._namespaces import LEGACY, OWL, PAPER, RDF, RDFS, RE, SKOS, XSD, bind_all
from ._parse import read_bounded
from ._report import Violation
from ._sparql import Triple

__all__ = [
    "JSON_KINDS",
    "LegacyDocument",
    "LegacyNames",
    "activations_to_rdf",
    "context_to_rdf",
    "convert_legacy",
    "domain_to_rdf",
    "implications_to_rdf",
    "json_kind",
    "legacy_sort_key",
    "profile_to_rdf",
    "read_json",
    "safe_local_name",
    "status_to_rdf",
]

JSON_KINDS = ("profile", "status", "context", "activations", "implications")


class LegacyNames(Protocol):
    """What the converters need from a domain: terms by their ``re:legacyName``.

    ``free_context_names`` says whether a context name the domain does not
    know mints a new context class (RobEthiChor-ROS behaviour) or is an error;
    ``legacy_names`` lists the names of a kind the domain knows (for the message).
    """

    free_context_names: bool

    def legacy_term(self, kind: str, name: str) -> URIRef | None: ...

    def legacy_names(self, kind: str) -> tuple[str, ...]: ...

    def attribute_range(self, prop: URIRef) -> URIRef | None: ...


#: Grade values that mean "no grade" (the paper's tables write N/A).
NO_GRADE = ("N/A", None)


def read_json(path: Path | str, *, text: str | None = None) -> object:
    """Parse ``path`` (or ``text``, named ``path``) as JSON, reporting file and line of errors.

    The file is read with the loaders' size limit; duplicate keys, integers
    beyond 4,300 digits and nesting deeper than ``MAX_DEPTH`` are errors
    (``_json.load_json``): the ROS files are hand-edited and a repeated
    condition would lose data.
    """
    if text is None:
        raw = read_bounded(Path(path))
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as error:
            raise InputError(f"cannot read file: not UTF-8 ({error.reason})",
                             source=path) from None
    elif not text.strip():
        raise InputError("the document is empty", source=path)
    return load_json(text, path)


def json_kind(data: object, path: Path | str) -> str:
    """Tell which RobEthiChor-ROS file ``data`` is, by its shape (and name when shapes agree).

    A status maps names to booleans, a profile maps context names to objects,
    a context has a string ``location``; activations and implications both map
    names to lists, so the file name decides between them (``activation`` or
    ``implication`` in it) and otherwise the kind is ambiguous.
    """
    if not isinstance(data, dict) or not data:
        raise InputError("expected a non-empty JSON object", source=path)
    values = list(data.values())
    if isinstance(data.get("location"), str):
        return "context"
    if all(isinstance(v, dict) for v in values):
        return "profile"
    if all(isinstance(v, list) for v in values):
        name = (path.name if isinstance(path, Path) else path).lower()
        if "implication" in name:
            return "implications"
        if "activation" in name:
            return "activations"
        raise InputError(
            "a JSON object of lists is either disposition activations or ethical "
            "implications; name the file *activation*.json or *implication*.json",
            source=path,
        )
    if all(isinstance(v, bool) for v in values):
        return "status"
    if any(isinstance(v, bool) for v in values):
        # Mostly booleans: a status with a bad value; say which one.
        for key, value in data.items():
            if not isinstance(value, bool):
                raise InputError(
                    f"status condition {key!r} has value {json.dumps(value)}; "
                    "expected true or false",
                    source=path,
                    term=key,
                )
    raise InputError(
        "not a RobEthiChor-ROS file: expected a profile {context: {disposition: grade}}, "
        "a status {condition: true|false}, a context {\"location\": name, ...} or a domain "
        "file {name: [dispositions]}",
        source=path,
    )


def _document_graph() -> Graph:
    """The graph a converted document gets: rdflib's context-free store, filled on demand.

    A document's own graph never needs named graphs, and the context-free
    store adds and finds triples in about half the time; a profile's or
    status's triples are held as a list (``_engines.PendingStore``) that the
    query store, the SHACL run and the load's checks read, so the store is
    filled only when rdflib itself reads the graph. Its version tells the
    query store a change without counting the triples. Only the core
    prefixes and the project's are bound, not rdflib's thirty defaults (0.6
    ms per document; a document uses none of them).
    """
    return bind_all(Graph(store=PendingStore(), bind_namespaces="core"))


_BOOLEANS = {True: Literal(True), False: Literal(False)}


@lru_cache(maxsize=1024)
def _integer(value: int) -> Literal:
    """``value`` as an ``xsd:integer`` literal, made once: grades and orders repeat a few values."""
    return Literal(value, datatype=XSD.integer)


def _filled(graph: Graph, triples: list[Triple]) -> Graph:
    """``graph`` holding ``triples`` (and the few it holds already) as its pending list.

    A profile or status is built as a list that every later step reads
    (issue 20: "JSON converts straight into the store"): the query store and
    the validating store load its N-Triples text, and rdflib's indexes are
    filled only when something reads the graph through rdflib.
    """
    cast(PendingStore, graph.store).defer(triples)
    return graph


def _base(path: Path | str, base: str | None) -> str:
    """The namespace of minted nodes: ``base``, else the file's URI or the document's name."""
    if base is not None:
        return base if base[-1:] in "#/" else base + "#"
    if isinstance(path, str):  # an in-memory document's source
        return f"urn:robethichor:document:{quote(path, safe='')}#"
    return path.resolve().as_uri() + "#"


def _slug(key: str) -> str:
    return quote(key, safe="")


#: Characters a key may hold that an IRI's local name may not (whitespace, <>"{}|\^`).
_UNSAFE = _re.compile(r"[\s<>\"{}|\\^`]+")


def safe_local_name(key: str) -> str:
    """The local name minted for legacy key ``key``: itself, percent-encoded where needed.

    The originals name conditions freely ("accompanied by a baby" in the
    self-negotiation fork): each run of whitespace or of a character an IRI
    cannot hold becomes one ``_`` (``accompanied_by_a_baby``), the rest is
    percent-encoded, so keys the converters always accepted keep their IRIs.
    The key itself stays the term's ``rdfs:label`` and ``re:legacyName``,
    which lookups and exports use.
    """
    return _slug(_UNSAFE.sub("_", key).strip("_") or "_")


def _term(kind: str, key: str, domain: LegacyNames, path: Path | str,
          namespace: Namespace = PAPER) -> URIRef:
    known = domain.legacy_term(kind, key)
    if known is not None:
        return known
    if not key.strip():
        raise InputError(f"{key!r} cannot name a {kind}: the name is empty", source=path,
                         term=key)
    return namespace[safe_local_name(key)]


def _claim(graph: Graph, term: URIRef, key: str, kind: str, path: Path | str) -> None:
    """Refuse two keys of one file minted to one term ("a b" and "a_b" are both ``a_b``)."""
    for other in graph.objects(term, RE.legacyName):
        if str(other) != key:
            raise InputError(f"{kind}s {str(other)!r} and {key!r} would both be named "
                             f"{term}; rename one of them", source=path, term=key)


def _known_contexts(domain: LegacyNames) -> str:
    return ", ".join(sorted(domain.legacy_names("context"))) or "none"


def _mint_context_class(graph: Graph, name: str, domain: LegacyNames, path: Path | str) -> URIRef:
    """The context class named ``name``: the one with that legacy name, else a new paper: class."""
    known = domain.legacy_term("context", name)
    if known is not None:
        return known
    if not domain.free_context_names:
        raise InputError(
            f"context {name!r} is not a context of the loaded ontologies (known: "
            f"{_known_contexts(domain)}); to mint a new context class for it, as "
            "RobEthiChor-ROS does, pass --free-contexts",
            source=path,
            term=name,
        )
    cls = _term("context", name, domain, path)
    _claim(graph, cls, name, "context", path)
    graph.add((cls, RDF.type, OWL.Class))
    graph.add((cls, RDFS.subClassOf, RE.Context))
    graph.add((cls, RDFS.label, Literal(name)))
    graph.add((cls, RE.legacyName, Literal(name)))
    return cls


def profile_to_rdf(
    data: Mapping[str, object], path: Path | str, *, domain: LegacyNames, base: str | None = None
) -> tuple[Graph, URIRef, URIRef]:
    """Convert an ``ethic_profiles.json`` object; returns (graph, profile, user).

    A grade that is not an integer ("high", 2.5, true) cannot be read and is
    an InputError naming context and disposition; an integer outside the
    scale is left to SHACL, which names the scale. ``"N/A"`` and ``null``
    mean "no grade" (the paper's notation): no grade node is made. A
    disposition the domain does not name is minted under ``legacy:``, which
    SHACL reports as a warning (the grade counts for nothing, as in
    RobEthiChor-ROS).
    """
    if not data:
        raise InputError("the profile is empty: expected {context: {disposition: grade}}",
                         source=path)
    ns = _base(path, base)
    graph = _document_graph()
    profile, user = URIRef(ns + "profile"), URIRef(ns + "user")
    a, has_grade, graded, grade_value = RDF.type, RE.hasGrade, RE.gradedDisposition, RE.gradeValue
    grade_class = RE.Grade
    triples: list[Triple] = [(profile, a, RE.EthicalProfile), (profile, RE.profileOf, user),
                             (user, a, RE.User)]
    for ctx_name, grades in data.items():
        if not isinstance(grades, dict):
            raise InputError(
                f"context {ctx_name!r} must map dispositions to grades, not {grades!r}",
                source=path,
                term=ctx_name,
            )
        cls = _mint_context_class(graph, ctx_name, domain, path)
        cp_name = f"{ns}cp-{_slug(ctx_name)}"
        cp = URIRef(cp_name)
        triples += ((profile, RE.hasContextProfile, cp), (cp, a, RE.ContextProfile),
                    (cp, RE.forContextClass, cls))
        for d_key, value in grades.items():
            if value in NO_GRADE:
                continue
            if isinstance(value, bool) or not isinstance(value, int):
                raise InputError(
                    f"grade of {d_key!r} in context {ctx_name!r} is {json.dumps(value)}; "
                    "expected a non-negative integer",
                    source=path,
                    term=f"{ctx_name}.{d_key}",
                )
            grade = URIRef(f"{cp_name}-{_slug(d_key)}")
            triples += ((cp, has_grade, grade), (grade, a, grade_class),
                        (grade, graded, _term("disposition", d_key, domain, path, LEGACY)),
                        (grade, grade_value, _integer(value)))
    return _filled(graph, triples), profile, user


def status_to_rdf(
    data: Mapping[str, object], path: Path | str, *, domain: LegacyNames, base: str | None = None
) -> tuple[Graph, URIRef, URIRef, list[tuple[str, str, bool, int | None]]]:
    """Convert a ``user_status*.json`` object; returns (graph, status, user, assertions).

    ``assertions`` lists (assertion IRI, condition IRI, holds, order) as
    converted, so the loader need not query them back.

    The key order is the disclosure order of the true conditions (1 first);
    false values become ``re:holds false`` so the user's "no" survives and
    beats any rule that would infer the condition. ``{}`` is a status with no
    conditions. A key the domain does not know is minted under ``legacy:``,
    which SHACL reports as a warning (RobEthiChor-ROS ignores it; it weighs 0).
    """
    ns = _base(path, base)
    graph = _document_graph()
    status, user = URIRef(ns + "status"), URIRef(ns + "user")
    a, has_assertion, condition, holds = RDF.type, RE.hasAssertion, RE.condition, RE.holds
    assertion_class, disclosed = RE.ConditionAssertion, RE.disclosureOrder
    triples: list[Triple] = [(status, a, RE.UserStatus), (status, RE.statusOf, user),
                             (user, a, RE.User)]
    order = 0
    assertions: list[tuple[str, str, bool, int | None]] = []
    for key, value in data.items():
        if not isinstance(value, bool):
            raise InputError(
                f"status condition {key!r} has value {json.dumps(value)}; "
                "expected true or false",
                source=path,
                term=key,
            )
        name = f"{ns}a-{_slug(key)}"
        assertion = URIRef(name)
        cond = _term("condition", key, domain, path, LEGACY)
        triples += ((status, has_assertion, assertion), (assertion, a, assertion_class),
                    (assertion, condition, cond), (assertion, holds, _BOOLEANS[value]))
        if value:
            order += 1
            triples.append((assertion, disclosed, _integer(order)))
        assertions.append((name, str(cond), value, order if value else None))
    return _filled(graph, triples), status, user, assertions


def _literal(value: object, rng: URIRef | None, key: str, path: Path | str) -> Literal:
    if isinstance(value, bool):
        return Literal(value)
    if isinstance(value, int | float):
        if rng is not None:
            return Literal(str(value), datatype=rng)
        return Literal(value)
    if isinstance(value, str):
        if rng is not None and rng != XSD.string:
            return Literal(value, datatype=rng)
        return Literal(value)
    raise InputError(
        f"context attribute {key!r} has value {value!r}; expected a string, number or boolean",
        source=path,
        term=key,
    )


def context_to_rdf(
    data: Mapping[str, object], path: Path | str, *, domain: LegacyNames, base: str | None = None
) -> tuple[Graph, URIRef]:
    """Convert a ``context.json`` object; returns (graph, context).

    ``location`` names the context class; every other key is an attribute:
    the property with that legacy name, else a new ``paper:<key>`` attribute.
    Values are typed by the property's declared range, so SHACL can say when
    a value does not fit it.
    """
    ns = _base(path, base)
    graph = _document_graph()
    ctx = URIRef(ns + "context")
    location = data.get("location")
    if not isinstance(location, str):
        raise InputError('a context needs a "location" string', source=path, term="location")
    graph.add((ctx, RDF.type, _mint_context_class(graph, location, domain, path)))
    for key, value in data.items():
        if key == "location":
            continue
        prop = domain.legacy_term("attribute", key)
        if prop is None:
            prop = _term("attribute", key, domain, path)
            _claim(graph, prop, key, "attribute", path)
            graph.add((prop, RDF.type, OWL.DatatypeProperty))
            graph.add((prop, RDFS.subPropertyOf, RE.contextAttribute))
            graph.add((prop, RDFS.label, Literal(key)))
            graph.add((prop, RE.legacyName, Literal(key)))
        graph.add((ctx, prop, _literal(value, domain.attribute_range(prop), key, path)))
    return graph, ctx


def _name_lists(data: Mapping[str, object], path: Path, what: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for key, value in data.items():
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise InputError(
                f"{what} {key!r} must map to a list of disposition names, not {value!r}",
                source=path,
                term=key,
            )
        out[key] = value
    return out


def _disposition(graph: Graph, key: str, path: Path, domain: LegacyNames) -> URIRef:
    d = _term("disposition", key, domain, path)
    _claim(graph, d, key, "disposition", path)
    if (d, RDF.type, RE.Disposition) not in graph:
        graph.add((d, RDF.type, RE.Disposition))
        graph.add((d, RDF.type, OWL.NamedIndividual))
        graph.add((d, RDFS.label, Literal(key)))
        graph.add((d, RE.description, Literal(f"Disposition {key} of a RobEthiChor-ROS domain")))
        graph.add((d, RE.legacyName, Literal(key)))
    return d


def activations_to_rdf(
    graph: Graph, data: Mapping[str, object], path: Path, *, domain: LegacyNames
) -> None:
    """Add the conditions of ``disposition_activation.json`` to ``graph``."""
    for key, dispositions in _name_lists(data, path, "condition").items():
        cond = _term("condition", key, domain, path)
        _claim(graph, cond, key, "condition", path)
        graph.add((cond, RDF.type, OWL.Class))
        graph.add((cond, RDFS.subClassOf, RE.StatusCondition))
        graph.add((cond, RDFS.label, Literal(key)))
        graph.add((cond, SKOS.definition, Literal(f"Status condition {key} of {path.name}")))
        graph.add((cond, RE.legacyName, Literal(key)))
        for d_key in dispositions:
            graph.add((cond, RE.activates, _disposition(graph, d_key, path, domain)))


def implications_to_rdf(
    graph: Graph, data: Mapping[str, object], path: Path, *, domain: LegacyNames
) -> list[Violation]:
    """Add the tasks of ``ethical_implications.json``: positive, default contended.

    Returns a warning for every disposition a task lists more than once. The
    original RobEthiChor-ROS sums over the list, so such a disposition counts
    once per entry; so does this reading: each entry becomes an implication
    of its own (``<task>-<d>``, ``<task>-<d>/2``, ...), and the warning says so
    (docs/semantics.md, "A disposition listed twice").
    """
    notes: list[Violation] = []
    for key, dispositions in _name_lists(data, path, "task").items():
        for d_key in sorted({d for d in dispositions if dispositions.count(d) > 1}):
            times = dispositions.count(d_key)
            notes.append(Violation(
                focus=str(_term("task", key, domain, path)), path=None, value=d_key,
                constraint="DuplicateImplicationEntry",
                message=(f"task {key!r} lists disposition {d_key!r} {times} times in {path}: "
                         f"it counts {times} times, as in the original RobEthiChor-ROS (each "
                         f"entry is an implication of its own; list it once to count it "
                         f"once)"),
                shape=None, severity="Warning",
            ))
        task = _term("task", key, domain, path)
        _claim(graph, task, key, "task", path)
        graph.add((task, RDF.type, RE.Task))
        graph.add((task, RDF.type, OWL.NamedIndividual))
        graph.add((task, RDFS.label, Literal(key)))
        graph.add((task, RE.legacyName, Literal(key)))
        graph.add((task, RE.isDefaultContendedTask, Literal(True)))
        seen: dict[str, int] = {}
        for d_key in dispositions:
            d = _disposition(graph, d_key, path, domain)
            seen[d_key] = seen.get(d_key, 0) + 1  # the n-th entry is an implication of its own
            repeat = "" if seen[d_key] == 1 else f"/{seen[d_key]}"  # "/": never in a slug
            impl = URIRef(f"{task}-{_slug(d_key)}{repeat}")
            graph.add((task, RE.hasImplication, impl))
            graph.add((impl, RDF.type, RE.EthicalImplication))
            graph.add((impl, RE.implicates, d))
            graph.add((impl, RE.polarity, RE.PositiveImpact))
    return notes


def domain_to_rdf(graph: Graph) -> None:
    """Add the 0..5 grade scale every JSON domain uses (RobEthiChor-ROS grades)."""
    scale = PAPER.scale
    if (scale, RDF.type, RE.GradeScale) not in graph:
        graph.add((scale, RDF.type, RE.GradeScale))
        graph.add((scale, RDFS.label, Literal("grade scale 0..5")))
        graph.add((scale, RE.minGrade, Literal(0, datatype=XSD.integer)))
        graph.add((scale, RE.maxGrade, Literal(5, datatype=XSD.integer)))


def legacy_sort_key(name: str) -> tuple[str, int, str]:
    """Sort ``d2`` before ``d10``: the order the ROS files list dispositions in."""
    match = _re.fullmatch(r"(\D*)(\d+)(.*)", name)
    if match:
        return (match.group(1), int(match.group(2)), match.group(3))
    return (name, -1, "")



class LegacyDocument(NamedTuple):
    """One RobEthiChor-ROS JSON file as RDF: what it is, its graph, and what it warns of.

    ``rows`` lists a status's assertions as converted (assertion IRI, condition
    IRI, holds, order), so the loader need not query them back; it is empty
    for the other kinds. ``notes`` are the converter's warnings (a duplicated
    implication entry), as ``Violation`` values of severity Warning.
    """

    kind: str
    graph: Graph
    rows: tuple[tuple[str, str, bool, int | None], ...] = ()
    notes: tuple[Violation, ...] = ()


def convert_legacy(
    data: object, path: Path | str, *, domain: LegacyNames, base: str | None = None,
    kind: str | None = None,
) -> LegacyDocument:
    """Convert one parsed RobEthiChor-ROS JSON object to RDF: the one dispatch on its kind.

    ``kind`` is what the caller expects (the loaders know it); without it the
    kind is told from the object's shape (``json_kind``), as ``import`` does.
    The domain files (activations, implications) also get the 0..5 scale.
    """
    found = kind or json_kind(data, path)
    if not isinstance(data, Mapping):
        raise InputError(f"expected a JSON object for a {found}", source=path)
    check_legacy(found, data, path)  # the caps, before converting costs anything
    if found == "profile":
        return LegacyDocument(found, profile_to_rdf(data, path, domain=domain, base=base)[0])
    if found == "status":
        graph, _, _, rows = status_to_rdf(data, path, domain=domain, base=base)
        return LegacyDocument(found, graph, tuple(rows))
    if found == "context":
        return LegacyDocument(found, context_to_rdf(data, path, domain=domain, base=base)[0])
    if found not in ("activations", "implications"):
        raise InputError(f"unknown kind of JSON file {found!r}", source=path)
    graph = _document_graph()
    file = Path(path)
    if found == "activations":
        activations_to_rdf(graph, data, file, domain=domain)
        notes: list[Violation] = []
    else:
        notes = implications_to_rdf(graph, data, file, domain=domain)
    domain_to_rdf(graph)
    return LegacyDocument(found, graph, notes=tuple(notes))
