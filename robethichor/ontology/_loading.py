"""Loading profiles, statuses, contexts and observations, validated with SHACL.

Every loader accepts our Turtle, JSON-LD and the RobEthiChor-ROS JSON files
(converted by ``_legacy``), as a path or as an in-memory ``Document`` (an
upload, which then never touches the disk), then validates what it read
against the domain so that a bad grade or an unknown condition is reported
when the file is read, naming the file (or the document's ``source``), and
never surfaces later as a wrong weight. The batch loaders
validate many files in one pyshacl run (the scalability experiment loads
hundreds) and attribute each violation back to the file its focus node came
from.
"""

from __future__ import annotations

import hashlib
from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NotRequired, TypedDict, TypeVar, cast

from rdflib import Graph, Literal, URIRef

from robethichor._errors import InputError, InvalidInputError
from robethichor._limits import current_limits

from ._domain import Domain
from ._legacy import convert_legacy, json_kind, read_json
from ._limits import CappedStore, check_terms
from ._names import names_of, shortened, typed_otherwise
from ._namespaces import OWL, RDF, RE, bind_all
from ._observations import as_validated, one_user
from ._parse import Document, document_text, file_format, parse_bytes, parse_document, read_bounded
from ._report import ValidationReport, Violation, sort_key
from ._sparql import Row, select
from ._validation import run_pyshacl
from ._vocabulary import closed_world

__all__ = [
    "Assertion",
    "Context",
    "Document",
    "Observations",
    "Profile",
    "Status",
    "check_files",
    "load_context",
    "load_observations",
    "load_profile",
    "load_profiles",
    "load_status",
    "load_statuses",
]


_COND, _HOLDS, _ORDER = str(RE.condition), str(RE.holds), str(RE.disclosureOrder)
_DISCLOSABLE, _RULE = str(RE.disclosable), str(RE.inferredBy)


def _flag(node: object) -> bool:
    """A boolean that defaults to true when absent (re:holds, re:disclosable)."""
    if node is None:
        return True
    value = node.toPython() if isinstance(node, Literal) else node
    return value is not False and str(value).lower() not in {"false", "0"}


def _int(node: object) -> int | None:
    if node is None:
        return None
    try:
        return int(str(node))
    except ValueError:
        return None


@dataclass(frozen=True, slots=True)
class Assertion:
    """One condition assertion of a status, as read (RDF-free)."""

    iri: str
    condition: str
    holds: bool
    order: int | None
    disclosable: bool
    inferred_by: str | None


#: A document's memo: other modules fill it (selections, grades, weights, node roles),
#: each reading back its own key with the type it stored.
Memo = dict[Hashable, Any]  # Any: each key's value is the type its one writer stores


@dataclass(frozen=True, eq=False)
class Profile:
    """A loaded ethical profile: its graph, its ``re:EthicalProfile`` node and its file.

    Weights are cached on the profile per (context profile, task set), so a
    context change only re-runs the small active-profile selection.
    """

    graph: Graph
    iri: str
    user: str | None
    source: str
    warnings: tuple[Violation, ...] = ()
    _cache: Memo = field(default_factory=dict, repr=False)


@dataclass(frozen=True, eq=False)
class Status:
    """A loaded user status: its graph, its ``re:UserStatus`` node, user and file."""

    graph: Graph
    iri: str
    user: str | None
    source: str
    warnings: tuple[Violation, ...] = ()
    _cache: Memo = field(default_factory=dict, repr=False)

    @property
    def assertions(self) -> tuple[Assertion, ...]:
        """Every assertion, true and false, ordered by disclosure order (unordered last)."""
        if "assertions" not in self._cache:
            rows = select("status_assertions", self.graph, {"status": URIRef(self.iri)})
            facts: dict[str, dict[str, object]] = {}
            for a, p, o in rows:
                facts.setdefault(str(a), {}).setdefault(str(p), o)
            found = []
            for key, f in facts.items():
                if _COND not in f:
                    continue  # SHACL reports an assertion without a condition
                found.append(
                    Assertion(
                        iri=key,
                        condition=str(f[_COND]),
                        holds=_flag(f.get(_HOLDS)),
                        order=_int(f.get(_ORDER)),
                        disclosable=_flag(f.get(_DISCLOSABLE)),
                        inferred_by=None if f.get(_RULE) is None else str(f[_RULE]),
                    )
                )
            self._cache["assertions"] = _sorted(found)
        return cast(tuple[Assertion, ...], self._cache["assertions"])


@dataclass(frozen=True, eq=False)
class Context:
    """A loaded context: its graph, its context node and its file."""

    graph: Graph
    iri: str
    source: str
    warnings: tuple[Violation, ...] = ()


@dataclass(frozen=True, eq=False)
class Observations:
    """Raw observations about the situation's context and user (ages, times, places)."""

    graph: Graph
    source: str
    warnings: tuple[Violation, ...] = ()
    _cache: Memo = field(default_factory=dict, repr=False)


#: What a loader reads: a file (by path) or an in-memory document.
Input = str | Path | Document


def _input(item: Input) -> Path | Document:
    return item if isinstance(item, Document) else Path(item)


def _source(item: Path | Document) -> str:
    """The name messages give ``item``: the file, or the document's ``source``."""
    return item.source if isinstance(item, Document) else str(item)


class _Known(TypedDict):
    """What ``_read`` already knows of a document: its digest, a JSON status's assertions."""

    digest: str
    assertions: NotRequired[tuple[Assertion, ...]]


def _read(
    item: Path | Document, kind: str, *, domain: Domain, base: str | None
) -> tuple[Graph, _Known]:
    """Parse or convert ``item``; returns the graph and what is already known of it.

    ``known["digest"]`` identifies what was read (kind, format, base, name and
    bytes), the key of the report cache. An in-memory document is named by
    its ``source`` in errors and in the IRIs minted for the paper's JSON
    (unless ``base`` is given), so two documents with different sources never
    share a node.
    """
    if isinstance(item, Document):
        fmt, raw = item.format, item.data
    else:
        fmt, raw = file_format(item), read_bounded(item)
    if isinstance(raw, str):
        raw = raw.encode("utf-8", "surrogatepass")
    digest = hashlib.sha256(
        "\0".join((kind, fmt, base or "", _source(item), "")).encode() + raw
    ).hexdigest()
    limits = current_limits()
    if fmt != "json":
        # Parsed into a store that stops at the triples cap: a huge file costs no more.
        store = CappedStore(limits.triples, _source(item))
        graph = bind_all(Graph(store=store))
        if isinstance(item, Document):
            parse_document(item, base=base, into=graph)
        else:
            parse_bytes(raw, fmt, source=item, public=item.resolve().as_uri(), into=graph)
        store.cap = None
        check_terms(kind, graph, _source(item), limits)
        return graph, {"digest": digest}
    path: Path | str = item.source if isinstance(item, Document) else item
    if kind == "observations":
        raise InputError("observations must be Turtle or JSON-LD", source=path)
    text = document_text(item) if isinstance(item, Document) else _utf8(raw, path)
    data = read_json(path, text=text)
    try:
        found = "status" if data == {} and kind == "status" else json_kind(data, path)
    except InputError:
        if not isinstance(data, dict) or not data:
            raise
        # The shape fits no kind well (e.g. a status whose only value is
        # "yes"): convert it as what the caller expects, so the error names
        # the key at fault rather than the file as a whole.
        found = kind
    if found != kind:
        raise InputError(f"expected a {kind} file, but this looks like a {found}", source=path)
    converted = convert_legacy(data, path, domain=domain, base=base, kind=kind)
    check_terms(kind, converted.graph, path, limits)  # the triples its names minted too
    if kind == "status":
        known = tuple(Assertion(iri, c, holds, order, True, None)
                      for iri, c, holds, order in converted.rows)
        return converted.graph, {"assertions": _sorted(known), "digest": digest}
    return converted.graph, {"digest": digest}


def _utf8(raw: bytes, path: Path | str) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise InputError(f"cannot read file: not UTF-8 ({error.reason} at byte {error.start})",
                         source=path) from None


def _sorted(assertions: Iterable[Assertion]) -> tuple[Assertion, ...]:
    return tuple(sorted(assertions, key=lambda a: (a.order is None, a.order or 0, a.iri)))


#: Each kind of document: what a loader looks for, in the singular and the plural.
_NODES = {
    "profile": ("re:EthicalProfile", "re:EthicalProfile nodes"),
    "status": ("re:UserStatus", "re:UserStatus nodes"),
    "context": ("context (a node typed with a context class or located somewhere)",
                "contexts (nodes typed with a context class or located somewhere)"),
}


def _single(rows: Sequence[Row], kind: str, source: str, graph: Graph | None = None,
            domain: Domain | None = None) -> Row:
    """The one node of ``kind`` in ``rows``, or an error saying what was found instead.

    None found: the error says what the file is when it is another kind of
    document (a profile given as a context); several: it names them all.
    """
    one, many = _NODES[kind]
    nodes = {row[0]: row for row in rows}
    if not nodes:
        instead = _what_it_is(graph, kind, domain) if graph is not None else None
        tail = f": this file holds {instead}, not a {kind}" if instead else ""
        if not instead and kind == "context" and graph is not None:
            tail = typed_otherwise(graph)
        raise InvalidInputError(f"{source}: no {one} found{tail}")
    if len(nodes) > 1:
        names = ", ".join(sorted(str(n) for n in nodes))
        raise InvalidInputError(f"{source}: found {len(nodes)} {many}, expected one: {names}")
    return next(iter(nodes.values()))


def _what_it_is(graph: Graph, kind: str, domain: Domain | None) -> str | None:
    """What a document of the wrong kind holds (for messages), or None when unclear."""
    found = [(RE.EthicalProfile, "profile", "an ethical profile (re:EthicalProfile)"),
             (RE.UserStatus, "status", "a user status (re:UserStatus)")]
    for cls, other, what in found:
        if other != kind and any(True for _ in graph.subjects(RDF.type, cls)):
            return what
    if any(True for _ in graph.subjects(RDF.type, OWL.Ontology)):
        return "an ontology (owl:Ontology)"
    if kind != "context" and domain is not None and select(
            "find_contexts", [graph, domain.context_hierarchy]):
        return "a context"
    return None


def _opt(node: object) -> str | None:
    return None if node is None else str(node)


_Loaded = Profile | Status | Context | Observations
_Kind = TypeVar("_Kind", Profile, Status, Context, Observations)


def _build(kind: str, graph: Graph, source: str, domain: Domain, known: _Known,
           warnings: tuple[Violation, ...] = ()) -> _Loaded:
    cache: Memo = {}
    if "assertions" in known:
        cache["assertions"] = known["assertions"]
    if kind == "profile":
        row = _single(select("find_profiles", graph), kind, source, graph, domain)
        return Profile(graph=graph, iri=str(row[0]), user=_opt(row[1]), source=source,
                       warnings=warnings)
    if kind == "status":
        row = _single(select("find_statuses", graph), kind, source, graph, domain)
        return Status(graph=graph, iri=str(row[0]), user=_opt(row[1]), source=source,
                      warnings=warnings, _cache=cache)
    if kind == "context":
        row = _single(select("find_contexts", [graph, domain.context_hierarchy]), kind, source,
                      graph, domain)
        return Context(graph=graph, iri=str(row[0]), source=source, warnings=warnings)
    one_user(graph, domain.graph, source)
    return Observations(graph=graph, source=source, warnings=warnings)


def _load_many(kind: type[_Kind], paths: Iterable[Input], domain: Domain, base: str | None,
               validate: bool) -> list[_Kind]:
    """Read, validate in one run and build documents of ``kind`` (the loaders below)."""
    found = _load_kind(_KINDS[kind], paths, domain, base, validate)
    return [item for item in found if isinstance(item, kind)]


_KINDS: dict[type[_Loaded], str] = {
    Profile: "profile", Status: "status", Context: "context", Observations: "observations"}


def _load_kind(kind: str, paths: Iterable[Input], domain: Domain, base: str | None,
               validate: bool) -> list[_Loaded]:
    items = [_input(p) for p in paths]
    read = [_read(p, kind, domain=domain, base=base) for p in items]
    sources = [_source(p) for p in items]
    if validate:
        documents = [(g, s) for (g, _), s in zip(read, sources, strict=True)]
        if kind == "observations":  # the context's class may come from the context
            documents = [(as_validated(g, domain.graph), s) for g, s in documents]
        report = validate_graphs(documents, domain=domain,
                                 digests=[k["digest"] for _, k in read])
        found = attribute(report, documents, "domain")
    else:
        found = {}
    return [
        _build(kind, g, s, domain, k, tuple(found.get(s, ())))
        for (g, k), s in zip(read, sources, strict=True)
    ]


def owners_of(
    documents: Sequence[tuple[Graph, str]],
) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """Focus term -> the sources that describe it (subject), and -> those that mention it.

    A violation belongs to the documents that describe its focus node; a
    term no document describes (an unknown condition a status names, say)
    belongs to every document that mentions it.
    """
    described: dict[str, list[str]] = {}
    mentioned: dict[str, list[str]] = {}
    for graph, source in documents:
        for subject in set(graph.subjects()):
            described.setdefault(str(subject), []).append(source)
        for obj in set(graph.objects()):
            if not isinstance(obj, Literal):
                mentioned.setdefault(str(obj), []).append(source)
    return described, mentioned


def attribute(report: ValidationReport, documents: Sequence[tuple[Graph, str]],
              fallback: str) -> dict[str, list[Violation]]:
    """Source -> its results, in report order (``fallback`` names the domain's own)."""
    by_source: dict[str, list[Violation]] = {source: [] for _, source in documents}
    if not report.violations:
        return by_source
    described, mentioned = owners_of(documents)
    for violation in report.violations:
        owners = described.get(violation.focus) or mentioned.get(violation.focus) or [fallback]
        for owner in dict.fromkeys(owners):
            by_source.setdefault(owner, []).append(violation)
    return by_source


def validate_graphs(
    documents: Sequence[tuple[Graph, str]],
    *,
    domain: Domain,
    raise_on_error: bool = True,
    digests: Sequence[str] | None = None,
) -> ValidationReport:
    """Validate ``(graph, source)`` pairs in one pyshacl run; raise naming each file at fault.

    Every document is validated, on its full graph, with the domain's
    shapes (the bundled ones plus any added with ``--shapes``) and the full
    domain as background (``_validation.run_pyshacl``); then every term it
    uses in a vocabulary position must be declared (``_vocabulary``: the closed
    world, with "did you mean"), and messages are written with the loaded
    files' prefixes (``_names.shortened``). Each result is
    attributed to the documents that describe its focus node, or else that
    mention it (minted IRIs carry the file, so they never collide); results
    about the domain itself are the domain's. The report is kept per content
    digest of the documents (``digests``, as ``_read`` gives them), the domain
    and the shapes. Returns the report
    (warnings included) when nothing is a violation; otherwise raises
    ``InvalidInputError`` whose message lists every file at fault, unless
    ``raise_on_error`` is false.
    """
    graphs = [graph for graph, _ in documents]
    shapes = domain.shapes
    key = None if digests is None else ("documents", domain.digest, shapes.digest, *digests)
    report = run_pyshacl(graphs, ontology=domain.graph, shapes=shapes, key=key,
                         background=domain.digest, persist=domain.digest_is_content)
    merged = closed_world(report.violations, graphs, domain.graph)
    if merged != list(report.violations):
        report = ValidationReport(
            conforms=not any(v.severity == "Violation" for v in merged),
            violations=tuple(sorted(merged, key=sort_key)))
    if report.violations:  # written with the loaded files' prefixes, the author's included
        report = ValidationReport(conforms=report.conforms, violations=tuple(
            shortened(report.violations, documents, names_of(domain))))
    if report.conforms or not raise_on_error:
        return report
    fallback = "domain " + ", ".join(domain.sources[1:])
    by_source = attribute(report, documents, fallback)
    parts = []
    for source, found in by_source.items():
        if not found:
            continue
        part = ValidationReport(
            conforms=not any(v.severity == "Violation" for v in found), violations=tuple(found)
        )
        parts.append(part.text(source=source))
    at_fault = [s for s, found in by_source.items()
                if any(v.severity == "Violation" for v in found)]
    raise InvalidInputError(
        f"{', '.join(at_fault)}: does not conform:\n" + "\n".join(parts), report=report
    )


def check_files(
    inputs: Sequence[tuple[str, Input]], *, domain: Domain
) -> list[tuple[str, str, tuple[Violation, ...]]]:
    """Validate files of the given kinds in one run and return every file's results.

    ``inputs`` pairs a kind (``"profile"``, ``"status"``, ``"context"``,
    ``"observations"``) with a file or document. Unlike the loaders this
    never raises for a file that does not conform: each file gets its
    SHACL and closed-vocabulary results (warnings included), plus a
    ``DocumentKind`` violation when it holds no document of its kind (a
    status given as a profile, say), so ``validate`` can list precisely which
    files conform. A file that cannot be read still raises ``InputError``.
    Returns ``(source, kind, results)`` in the order given.
    """
    read = [(kind, _input(item)) for kind, item in inputs]
    loaded = [_read(item, kind, domain=domain, base=None) for kind, item in read]
    documents = []
    for (kind, item), (graph, _) in zip(read, loaded, strict=True):
        if kind == "observations":  # the context's class may come from the context
            graph = as_validated(graph, domain.graph)
        documents.append((graph, _source(item)))
    found: dict[str, list[Violation]] = {}
    if documents:
        report = validate_graphs(documents, domain=domain, raise_on_error=False,
                                 digests=[k["digest"] for _, k in loaded])
        found = attribute(report, documents, "domain")
    out = []
    for (kind, _item), (graph, source), (_, known) in zip(read, documents, loaded, strict=True):
        results = list(found.get(source, ()))
        try:  # every kind: no document of it, two of it, two users in observations
            _build(kind, graph, source, domain, known)
        except InvalidInputError as error:
            results.append(Violation(
                focus=source, path=None, value=None, constraint="DocumentKind",
                message=f"given as {kind}, but {error.message.split(': ', 1)[-1]}",
                shape=None, severity="Violation"))
        out.append((source, kind, tuple(results)))
    return out


def load_profile(
    path: Input, *, domain: Domain, base: str | None = None, validate: bool = True
) -> Profile:
    """Load an ethical profile (Turtle, JSON-LD or ``ethic_profiles.json``) and validate it.

    ``path`` is a file or an in-memory ``Document``; ``base`` is the namespace
    of the nodes minted for the paper's JSON (and, for a document, the base of
    its relative IRIs). Without it they derive from the file or the
    document's ``source``.
    """
    return _load_many(Profile, [path], domain, base, validate)[0]


def load_status(
    path: Input, *, domain: Domain, base: str | None = None, validate: bool = True
) -> Status:
    """Load a user status (Turtle, JSON-LD or ``user_status*.json``) and validate it.

    ``path`` and ``base`` as for ``load_profile``.
    """
    return _load_many(Status, [path], domain, base, validate)[0]


def load_context(
    path: Input, *, domain: Domain, base: str | None = None, validate: bool = True
) -> Context:
    """Load a context (Turtle, JSON-LD or ``context.json``) and validate it.

    ``path`` and ``base`` as for ``load_profile``.
    """
    return _load_many(Context, [path], domain, base, validate)[0]


def load_observations(
    path: Input, *, domain: Domain, base: str | None = None, validate: bool = True
) -> Observations:
    """Load observations (Turtle or JSON-LD) about the situation's context and user.

    ``path`` is a file or an in-memory ``Document``; for a document, ``base``
    (else its ``source``) decides what its relative IRIs resolve to.
    """
    return _load_many(Observations, [path], domain, base, validate)[0]


def load_profiles(
    paths: Iterable[Input], *, domain: Domain, validate: bool = True
) -> list[Profile]:
    """Load many profiles with one SHACL run (violations name their file or source)."""
    return _load_many(Profile, paths, domain, None, validate)


def load_statuses(
    paths: Iterable[Input], *, domain: Domain, validate: bool = True
) -> list[Status]:
    """Load many statuses with one SHACL run (violations name their file or source)."""
    return _load_many(Status, paths, domain, None, validate)
