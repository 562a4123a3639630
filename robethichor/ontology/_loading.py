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

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from rdflib import Graph, Literal, URIRef

from robethichor._errors import InputError, InvalidInputError
from robethichor._resources import data_dir

from ._domain import Domain
from ._legacy import context_to_rdf, json_kind, profile_to_rdf, read_json, status_to_rdf
from ._namespaces import RE, bind_all
from ._parse import Document, document_text, file_format, parse_document, parse_rdf
from ._sparql import prepared, scratch, union

__all__ = [
    "Assertion",
    "Context",
    "Document",
    "Observations",
    "Profile",
    "Status",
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
    value = node.toPython() if hasattr(node, "toPython") else node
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
    _cache: dict = field(default_factory=dict, repr=False)


@dataclass(frozen=True, eq=False)
class Status:
    """A loaded user status: its graph, its ``re:UserStatus`` node, user and file."""

    graph: Graph
    iri: str
    user: str | None
    source: str
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def assertions(self) -> tuple[Assertion, ...]:
        """Every assertion, true and false, ordered by disclosure order (unordered last)."""
        if "assertions" not in self._cache:
            rows = self.graph.query(
                prepared("status_assertions"), initBindings={"status": URIRef(self.iri)}
            )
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
        return self._cache["assertions"]


@dataclass(frozen=True, eq=False)
class Context:
    """A loaded context: its graph, its context node and its file."""

    graph: Graph
    iri: str
    source: str


@dataclass(frozen=True, eq=False)
class Observations:
    """Raw observations about the situation's context and user (ages, times, places)."""

    graph: Graph
    source: str
    _cache: dict = field(default_factory=dict, repr=False)


#: What a loader reads: a file (by path) or an in-memory document.
Input = str | Path | Document


def _input(item: Input) -> Path | Document:
    return item if isinstance(item, Document) else Path(item)


def _source(item: Path | Document) -> str:
    """The name messages give ``item``: the file, or the document's ``source``."""
    return item.source if isinstance(item, Document) else str(item)


def _read(
    item: Path | Document, kind: str, *, domain: Domain, base: str | None
) -> tuple[Graph, dict]:
    """Parse or convert ``item``; returns the graph and what is already known of it.

    An in-memory document is named by its ``source`` in errors and in the
    IRIs minted for the paper's JSON (unless ``base`` is given), so two
    documents with different sources never share a node.
    """
    memory = isinstance(item, Document)
    fmt = item.format if memory else file_format(item)
    if fmt != "json":
        if memory:
            return bind_all(parse_document(item, base=base)), {}
        return bind_all(parse_rdf(item, fmt)), {}
    path: Path | str = item.source if memory else item
    if kind == "observations":
        raise InputError("observations must be Turtle or JSON-LD", source=path)
    data = read_json(path, text=document_text(item) if memory else None)
    try:
        found = json_kind(data, path)
    except InputError:
        if not isinstance(data, dict) or not data:
            raise
        # The shape fits no kind well (e.g. a status whose only value is
        # "yes"): convert it as what the caller expects, so the error names
        # the key at fault rather than the file as a whole.
        found = kind
    if found != kind:
        raise InputError(f"expected a {kind} file, but this looks like a {found}", source=path)
    if kind == "profile":
        return profile_to_rdf(data, path, domain=domain, base=base)[0], {}  # type: ignore[arg-type]
    if kind == "status":
        graph, _, _, rows = status_to_rdf(data, path, domain=domain, base=base)  # type: ignore[arg-type]
        known = tuple(Assertion(iri, c, holds, order, True, None) for iri, c, holds, order in rows)
        return graph, {"assertions": _sorted(known)}
    return context_to_rdf(data, path, domain=domain, base=base)[0], {}  # type: ignore[arg-type]


def _sorted(assertions: Iterable[Assertion]) -> tuple[Assertion, ...]:
    return tuple(sorted(assertions, key=lambda a: (a.order is None, a.order or 0, a.iri)))


def _single(rows: Sequence[tuple], what: str, source: str) -> tuple:
    nodes = {row[0]: row for row in rows}
    if not nodes:
        raise InvalidInputError(f"{source}: no {what} found")
    if len(nodes) > 1:
        names = ", ".join(sorted(str(n) for n in nodes))
        raise InvalidInputError(f"{source}: expected one {what}, found {len(nodes)}: {names}")
    return next(iter(nodes.values()))


def _opt(node: object) -> str | None:
    return None if node is None else str(node)


def _build(kind: str, graph: Graph, source: str, domain: Domain, known: dict):  # type: ignore[no-untyped-def]
    if kind == "profile":
        row = _single(list(graph.query(prepared("find_profiles"))), "re:EthicalProfile", source)
        return Profile(graph=graph, iri=str(row[0]), user=_opt(row[1]), source=source)
    if kind == "status":
        row = _single(list(graph.query(prepared("find_statuses"))), "re:UserStatus", source)
        return Status(graph=graph, iri=str(row[0]), user=_opt(row[1]), source=source, _cache=known)
    if kind == "context":
        view = union([graph, domain.context_hierarchy])
        rows = [(r[0],) for r in view.query(prepared("find_contexts"))]
        what = "context (a node typed with a context class or located somewhere)"
        row = _single(rows, what, source)
        return Context(graph=graph, iri=str(row[0]), source=source)
    return Observations(graph=graph, source=source)


def _load_many(kind: str, paths: Iterable[Input], domain: Domain, base: str | None,
               validate: bool) -> list:
    items = [_input(p) for p in paths]
    read = [_read(p, kind, domain=domain, base=base) for p in items]
    sources = [_source(p) for p in items]
    if validate:
        documents = [(g, s) for (g, _), s in zip(read, sources, strict=True)]
        if kind == "observations":  # the context's class may come from the context
            from ._observations import as_validated

            documents = [(as_validated(g, domain.graph), s) for g, s in documents]
        validate_graphs(documents, domain=domain)
    return [_build(kind, g, s, domain, k) for (g, k), s in zip(read, sources, strict=True)]


@lru_cache(maxsize=1)
def document_shapes() -> Graph:
    """The bundled shapes without those of domain ontologies (``shapes/domain.ttl``).

    A loaded domain was checked when it was loaded (the bundled one by its
    tests), so checking every disposition and implication again with each
    profile or status would only cost time: 40% of a profile's validation
    at n = 300.
    """
    from ._validation import load_shapes

    folder = data_dir("shapes")
    files = sorted(p for p in folder.glob("*.ttl") if p.name != "domain.ttl")
    if len(files) == len(list(folder.glob("*.ttl"))):
        return load_shapes()
    graph = Graph()
    for path in files:
        graph.parse(path, format="turtle")
    return graph


def validate_graphs(documents: Sequence[tuple[Graph, str]], *, domain: Domain) -> None:
    """Validate ``(graph, source)`` pairs as one graph; raise naming each file at fault.

    The documents are screened first (``_validation.screen_state``), in one
    pass without copying them: a clean batch never reaches pyshacl. Otherwise
    pyshacl validates the documents that need it -- those the screen found
    an offender in, and every document sharing a node with them -- or all of
    them when the screen cannot model the batch; a document left out is
    clean and independent of the others, so the report is the one a run over
    the whole batch gives. Each violation is attributed to the document whose
    graph has its focus node as a subject (minted IRIs carry the file, so they
    never collide); violations of the domain itself are reported as the
    domain's.
    """
    from ._screen import CLEAN, UNKNOWN, screen_state
    from ._validation import ValidationReport, _run_pyshacl

    ontology = domain.document_validation_graph
    graphs = [graph for graph, _ in documents]
    state, _ = screen_state(graphs, ontology=ontology)
    if state == CLEAN:
        return
    if state != UNKNOWN and len(graphs) > 1:
        graphs = _needing_validation(graphs, ontology)
    if len(graphs) == 1:
        data = graphs[0]
    else:
        data = scratch()
        for graph in graphs:
            data += graph
    report = _run_pyshacl(data, ontology=ontology, shapes=document_shapes())  # screened above
    if report.conforms:
        return
    owners: dict[str, str] = {}
    for graph, source in documents:
        for subject in set(graph.subjects()):
            owners.setdefault(str(subject), source)
    by_source: dict[str, list] = {}
    for violation in report.violations:
        owner = owners.get(violation.focus, "domain " + ", ".join(domain.sources[1:]))
        by_source.setdefault(owner, []).append(violation)
    parts = [
        ValidationReport(
            conforms=not any(v.severity == "Violation" for v in found),
            violations=tuple(found),
        ).text(source=source)
        for source, found in by_source.items()
    ]
    files = ", ".join(s for s in by_source)
    raise InvalidInputError(f"{files}: does not conform:\n" + "\n".join(parts), report=report)


def _needing_validation(graphs: list[Graph], ontology: Graph) -> list[Graph]:
    """The documents of a screened batch that pyshacl must see (see ``validate_graphs``).

    A document is left out when the screen finds it clean on its own and it
    touches no other document: no node it mentions is one another document
    says something about, unless both say exactly the same about it (every
    JSON profile declares the same new context class). Any doubt keeps all.
    """
    from ._screen import CLEAN, UNKNOWN, screen_state

    indexes = []
    keep = []
    for graph in graphs:
        state, index = screen_state(graph, ontology=ontology)
        if state == UNKNOWN:
            return graphs
        indexes.append(index)
        keep.append(state != CLEAN)
    if all(keep):
        return graphs
    mentioned = []
    for index in indexes:
        nodes = set(index)
        for props in index.values():
            for objects in props.values():
                nodes.update(o for o in objects if not isinstance(o, Literal))
        mentioned.append(nodes)
    said: dict[object, list[int]] = {}
    for i, index in enumerate(indexes):
        for subject in index:
            said.setdefault(subject, []).append(i)

    for i in range(len(graphs)):
        for node in mentioned[i]:
            for j in said.get(node, ()):
                if j != i and indexes[i].get(node) != indexes[j][node]:
                    keep[i] = keep[j] = True
    if not any(keep):
        return graphs
    return [graph for graph, k in zip(graphs, keep, strict=True) if k]


def load_profile(
    path: Input, *, domain: Domain, base: str | None = None, validate: bool = True
) -> Profile:
    """Load an ethical profile (Turtle, JSON-LD or ``ethic_profiles.json``) and validate it.

    ``path`` is a file or an in-memory ``Document``; ``base`` is the namespace
    of the nodes minted for the paper's JSON (and, for a document, the base of
    its relative IRIs). Without it they derive from the file or the
    document's ``source``.
    """
    return _load_many("profile", [path], domain, base, validate)[0]


def load_status(
    path: Input, *, domain: Domain, base: str | None = None, validate: bool = True
) -> Status:
    """Load a user status (Turtle, JSON-LD or ``user_status*.json``) and validate it.

    ``path`` and ``base`` as for ``load_profile``.
    """
    return _load_many("status", [path], domain, base, validate)[0]


def load_context(
    path: Input, *, domain: Domain, base: str | None = None, validate: bool = True
) -> Context:
    """Load a context (Turtle, JSON-LD or ``context.json``) and validate it.

    ``path`` and ``base`` as for ``load_profile``.
    """
    return _load_many("context", [path], domain, base, validate)[0]


def load_observations(
    path: Input, *, domain: Domain, base: str | None = None, validate: bool = True
) -> Observations:
    """Load observations (Turtle or JSON-LD) about the situation's context and user.

    ``path`` is a file or an in-memory ``Document``; for a document, ``base``
    (else its ``source``) decides what its relative IRIs resolve to.
    """
    return _load_many("observations", [path], domain, base, validate)[0]


def load_profiles(
    paths: Iterable[Input], *, domain: Domain, validate: bool = True
) -> list[Profile]:
    """Load many profiles with one SHACL run (violations name their file or source)."""
    return _load_many("profile", paths, domain, None, validate)


def load_statuses(
    paths: Iterable[Input], *, domain: Domain, validate: bool = True
) -> list[Status]:
    """Load many statuses with one SHACL run (violations name their file or source)."""
    return _load_many("status", paths, domain, None, validate)
