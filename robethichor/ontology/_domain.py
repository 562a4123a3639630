"""A loaded domain: core plus domain ontologies, with the facts selection needs, cached.

Profiles, statuses and situations are evaluated against a domain many times
(50 profiles and 250 statuses in the scalability experiment), so everything
that depends on the domain alone is computed once, by SPARQL, on first use:
the condition classes and their labels, the broader conditions of each
condition, the context class hierarchy, the terms by RobEthiChor-ROS name, the
tasks, and what each task implicates. The bundled ontologies are parsed once
per process.
"""

from __future__ import annotations

import hashlib
import uuid
from collections.abc import Iterable, Mapping, Sequence
from functools import cached_property, lru_cache
from pathlib import Path

from rdflib import Graph, URIRef
from rdflib.term import Node

from robethichor._errors import InputError, InvalidInputError
from robethichor._limits import regular_file

from ._catalog import bundled_ontology_paths, resolve_imports
from ._legacy import (
    activations_to_rdf,
    domain_to_rdf,
    implications_to_rdf,
    json_kind,
    legacy_sort_key,
    read_json,
)
from ._names import names_of, shortened
from ._namespaces import OWL, RDF, RE, bind_all, english_text
from ._parse import file_format, ontology_graph, read_bounded
from ._report import ValidationReport, Violation, sort_key
from ._sparql import Row, construct, scratch, select
from ._validation import Shapes, load_shapes
from ._validation import validate as shacl_validate
from ._vocabulary import closed_world

__all__ = ["Domain", "check_domain", "load_domain", "sign_of"]


def sign_of(polarity: object) -> int:
    """+1 for ``re:PositiveImpact`` (and an absent polarity), -1 for ``re:NegativeImpact``."""
    return -1 if polarity == RE.NegativeImpact else 1


class Domain:
    """Core plus domain ontologies, as one rdflib graph, with cached derived facts.

    Treat ``graph`` as read-only: the cached facts are not recomputed if it
    changes. ``sources`` names the files it was loaded from.
    """

    def __init__(
        self, graph: Graph, *, sources: Sequence[str] = (), shapes: Iterable[str | Path] = (),
        digest: str | None = None,
    ) -> None:
        self.graph = graph
        self.sources = tuple(sources)
        self.shape_files = tuple(Path(p) for p in shapes)
        #: Identifies this domain's content in the report cache (the graph is read-only):
        #: the loaders give the digest of the files' bytes, else it is unique to the object.
        self.digest = digest or uuid.uuid4().hex
        #: Whether ``digest`` names the files' content, so reports may outlive the process.
        self.digest_is_content = digest is not None
        #: Warnings about the domain files that SHACL cannot see (a JSON list entry twice).
        self.notes: tuple[Violation, ...] = ()
        #: The SHACL warnings of the domain files (kept by ``load_domain``'s check), so
        #: every command that loads the domain can report them, not only ``validate``.
        self.shacl_warnings: tuple[Violation, ...] = ()
        #: The files the warnings are about, as the user named them (for messages).
        self.named_files = "the bundled ontologies"
        #: Whether a legacy JSON context name the domain does not know mints a
        #: new context class (RobEthiChor-ROS does) instead of being an error.
        self.free_context_names = False
        self._implications: dict[URIRef, tuple[tuple[URIRef, int], ...]] = {}

    @property
    def warnings(self) -> tuple[Violation, ...]:
        """Every warning about the domain files: SHACL's (``sh:Warning``), then ``notes``."""
        return tuple(self.shacl_warnings) + tuple(self.notes)

    @property
    def shapes(self) -> Shapes:
        """The shapes every document is validated with: the bundled ones plus ``shape_files``."""
        return load_shapes(self.shape_files)

    def with_shapes(
        self, shapes: Iterable[str | Path], *, free_context_names: bool | None = None
    ) -> Domain:
        """The same domain (graph and cached facts shared) validating with added ``shapes``.

        ``free_context_names`` (when given) says whether an unknown legacy
        context name mints a context class instead of being an error.
        """
        other = Domain.__new__(Domain)
        other.__dict__.update(self.__dict__)
        other.shape_files = tuple(Path(p) for p in shapes)
        if free_context_names is not None:
            other.free_context_names = free_context_names
        if other.shape_files:
            other.shapes  # noqa: B018 (read now: a missing or malformed file fails here)
        return other

    def __repr__(self) -> str:
        return f"Domain({len(self.graph)} triples from {', '.join(self.sources) or 'memory'})"

    def _select(self, name: str, **bindings: Node) -> list[Row]:
        return select(name, self.graph, bindings)

    @cached_property
    def ontology_versions(self) -> tuple[str, ...]:
        """The loaded ontologies, each as its ``owl:versionIRI`` or else its own IRI, sorted.

        What a robot states of its vocabulary in a co-signed outcome: two
        robots that weighed the same offer under different versions can say so.
        """
        return tuple(sorted({version or ontology for ontology, version in self.ontologies}))

    # -- terms -----------------------------------------------------------------

    @cached_property
    def _conditions(self) -> tuple[tuple[str, ...], dict[str, str]]:
        found: dict[str, list[object]] = {}
        for row in self._select("domain_conditions"):
            found.setdefault(str(row.cond), []).append(row.label)
        labels = {term: english_text(values) or "" for term, values in found.items()}
        terms = tuple(sorted(labels, key=_iri_sort_key))
        return terms, {t: lab for t, lab in labels.items() if lab}

    @property
    def conditions(self) -> tuple[str, ...]:
        """Every status condition class (IRIs), in a stable order."""
        return self._conditions[0]

    @property
    def labels(self) -> Mapping[str, str]:
        """Condition IRI -> label, for tables and explanations."""
        return self._conditions[1]

    @cached_property
    def broader(self) -> Mapping[str, frozenset[str]]:
        """Condition IRI -> itself and all its broader conditions."""
        known = set(self.conditions)
        out: dict[str, set[str]] = {c: {c} for c in known}
        for row in self._select("condition_broader"):
            if str(row.broader) in known:
                out.setdefault(str(row.cond), {str(row.cond)}).add(str(row.broader))
        return {c: frozenset(s) for c, s in out.items()}

    @cached_property
    def ontologies(self) -> tuple[tuple[str, str], ...]:
        """(ontology IRI, version IRI or "") of every loaded ontology, sorted.

        What a robot names in its signed handshake and its records
        (docs/interop.md): which vocabularies, in which versions, met.
        """
        found: dict[str, str] = {}
        for row in self._select("ontology_versions"):
            version = "" if row.version is None else str(row.version)
            found[str(row.ontology)] = max(found.get(str(row.ontology), ""), version)
        return tuple(sorted(found.items()))

    @cached_property
    def _legacy(self) -> dict[tuple[str, str], URIRef]:
        out: dict[tuple[str, str], URIRef] = {}
        for row in self._select("legacy_names"):
            out.setdefault((str(row.kind), str(row.name)), row.term)
        return out

    def legacy_term(self, kind: str, name: str) -> URIRef | None:
        """The term of ``kind`` (disposition, condition, context, attribute, task) called ``name``.

        ``name`` is the term's ``re:legacyName``."""
        return self._legacy.get((kind, name))

    def legacy_names(self, kind: str) -> tuple[str, ...]:
        """Every RobEthiChor-ROS name of ``kind`` the domain knows, sorted."""
        return tuple(sorted(name for k, name in self._legacy if k == kind))

    def legacy_name(self, term: str) -> str | None:
        """The RobEthiChor-ROS name of ``term``, if it has one."""
        value = self.graph.value(URIRef(term), RE.legacyName)
        return None if value is None else str(value)

    @cached_property
    def _ranges(self) -> dict[URIRef, URIRef | None]:
        return {row.prop: row.range for row in self._select("attribute_ranges")}

    def attribute_range(self, prop: URIRef) -> URIRef | None:
        """The declared datatype of the context attribute ``prop`` (None when undeclared)."""
        return self._ranges.get(prop)

    @cached_property
    def context_attributes(self) -> frozenset[str]:
        """Every context attribute property (sub-properties of re:contextAttribute)."""
        return frozenset(str(p) for p in self._ranges)

    @cached_property
    def context_hierarchy(self) -> Graph:
        """The ``rdfs:subClassOf`` edges among context classes, as a small graph."""
        graph = scratch()
        for triple in construct("context_class_hierarchy", self.graph):
            graph.add(triple)
        return graph

    @cached_property
    def context_classes(self) -> frozenset[str]:
        """Every class below re:Context, and re:Context itself."""
        return frozenset(str(s) for s in self.context_hierarchy.subjects()) | {str(RE.Context)}

    @cached_property
    def _tasks(self) -> tuple[dict[str, str], frozenset[str]]:
        found: dict[str, list[object]] = {}
        default: set[str] = set()
        for row in self._select("tasks"):
            found.setdefault(str(row.task), []).append(row.label)
            if row.default is not None and row.default.toPython() is True:
                default.add(str(row.task))
        labels = {task: english_text(values) or "" for task, values in found.items()}
        return labels, frozenset(default)

    @property
    def tasks(self) -> frozenset[str]:
        """Every task IRI."""
        return frozenset(self._tasks[0])

    @property
    def default_tasks(self) -> frozenset[str]:
        """The tasks marked ``re:isDefaultContendedTask true``."""
        return self._tasks[1]

    def implications(self, task: str) -> tuple[tuple[URIRef, int], ...]:
        """(disposition, sign) for each implication of ``task``, cached.

        A disposition two implications name appears twice: the weights count
        both, so whatever reads this (the legacy export) must too.
        """
        key = URIRef(task)
        if key not in self._implications:
            rows = self._select("task_implications", task=key)
            self._implications[key] = tuple(
                sorted(((r.d, sign_of(r.polarity)) for r in rows), key=lambda x: str(x[0]))
            )
        return self._implications[key]

    @cached_property
    def activation_paths(self) -> Mapping[str, tuple[tuple[str, str, str, int], ...]]:
        """Task IRI -> (condition, implication, disposition, sign) for every activation.

        The domain half of every graded set, computed once per domain
        (``activation_paths.rq``).
        """
        out: dict[str, set[tuple[str, str, str, int]]] = {}
        for row in self._select("activation_paths"):
            out.setdefault(str(row.task), set()).add(
                (str(row.cond), str(row.impl), str(row.d), int(row.sign))
            )
        return {task: tuple(sorted(rows)) for task, rows in out.items()}

    @cached_property
    def dispositions(self) -> Mapping[str, tuple[str, str]]:
        """Disposition IRI -> (label, description)."""
        labels: dict[str, list[object]] = {}
        descriptions: dict[str, list[object]] = {}
        for row in self._select("dispositions"):
            labels.setdefault(str(row.d), []).append(row.label)
            descriptions.setdefault(str(row.d), []).append(row.description)
        return {d: (english_text(labels[d]) or "", english_text(descriptions[d]) or "")
                for d in labels}

    def resolve_task(self, name: str) -> str:
        """A task given on a command line: a full IRI, ``prefix:local``, a local or legacy name."""
        tasks = self.tasks
        if name in tasks:
            return name
        if ":" in name and not name.startswith("http"):
            # The prefixes of the loaded files, an author's included (one table: _names).
            expanded = names_of(self).expand(name)
            if expanded is not None and expanded in tasks:
                return expanded
        legacy = self.legacy_term("task", name)
        if legacy is not None:
            return str(legacy)
        matches = sorted(t for t in tasks if _local(t) == name)
        if len(matches) == 1:
            return matches[0]
        if len(matches) > 1:
            raise InputError(f"task {name!r} is ambiguous: {', '.join(matches)}", term=name)
        known = ", ".join(sorted(_local(t) for t in tasks)) or "none"
        raise InputError(f"unknown task {name!r} (known tasks: {known})", term=name)


def _local(iri: str) -> str:
    for sep in ("#", "/"):
        if sep in iri:
            return iri.rsplit(sep, 1)[1]
    return iri


def _iri_sort_key(iri: str) -> tuple[str, tuple[str, int, str]]:
    local = _local(iri)
    return (iri[: len(iri) - len(local)], legacy_sort_key(local))


class _NoNames:
    """A resolver that knows no legacy names (for JSON domain files on their own)."""

    def __init__(self, domain: Domain | None) -> None:
        self._domain = domain
        #: Domain files declare no contexts; the converters never ask (LegacyNames).
        self.free_context_names = True

    def legacy_term(self, kind: str, name: str) -> URIRef | None:
        return None if self._domain is None else self._domain.legacy_term(kind, name)

    def legacy_names(self, kind: str) -> tuple[str, ...]:
        return () if self._domain is None else self._domain.legacy_names(kind)

    def attribute_range(self, prop: URIRef) -> URIRef | None:
        return None


@lru_cache(maxsize=1)
def _bundled_domain() -> Domain:
    paths = bundled_ontology_paths()
    graph = bind_all(scratch())
    for path in paths:
        graph += ontology_graph(path)
    return Domain(graph, sources=[str(p) for p in paths], digest=_files_digest(paths))


def _files_digest(paths: Sequence[Path]) -> str:
    """The content digest of a domain read from ``paths``, in that order (issue 20).

    Each file's place counts with its bytes: relative IRIs and the nodes minted for
    a JSON domain file derive from where the file is.
    """
    digest = hashlib.sha256(b"domain\0")
    for path in paths:
        digest.update(str(path.resolve()).encode("utf-8", "surrogatepass") + b"\0")
        digest.update(read_bounded(path))
        digest.update(b"\0")
    return digest.hexdigest()


def load_domain(
    paths: Iterable[str | Path] | None = None,
    *,
    validate: bool = True,
    shapes: Iterable[str | Path] = (),
    free_context_names: bool | None = None,
) -> Domain:
    """Load core plus the bundled ontologies (``paths=None``) or plus ``paths``.

    ``paths`` are Turtle/JSON-LD ontologies or the RobEthiChor-ROS pair
    ``disposition_activation.json`` + ``ethical_implications.json`` (mixing is
    allowed). Their ``owl:imports`` are followed, transitively and offline,
    through the catalog (``_catalog``): a bundled IRI such as
    ``https://w3id.org/robethichor/paper`` loads the bundled file, an entry of
    a ``catalog-v001.xml`` beside the importing file loads what it names, and
    a relative import loads the file beside it; anything else is an
    ``InputError`` naming the import. A domain given by paths is checked
    with the domain shapes (``validate=False`` skips it); the bundled one is
    tested instead and is loaded once per process. ``shapes`` adds shapes
    files to the bundled shapes, for the domain's own check and for every
    profile, status, context and observations validated against it.
    ``free_context_names`` lets a legacy JSON context name the domain does
    not know mint a context class; by default only a domain made of the
    RobEthiChor-ROS JSON pair allows it (that format cannot declare contexts).
    """
    shapes = tuple(shapes)
    if paths is None or not (paths := [Path(p) for p in paths]):
        bundled = _bundled_domain()
        if shapes or free_context_names:
            return bundled.with_shapes(shapes, free_context_names=free_context_names)
        return bundled
    paths = _once(paths)
    core = bundled_ontology_paths()[0]
    graph = bind_all(scratch())
    graph += ontology_graph(core)
    json_paths: list[Path] = []
    rdf_paths: list[Path] = []
    for path in paths:
        regular_file(path)  # missing, a directory, a FIFO: refused before it is opened
        if file_format(path) == "json":
            json_paths.append(path)
        else:
            rdf_paths.append(path)
            parsed = ontology_graph(path)
            _refuse_a_user_file(parsed, path)
            graph += parsed
    # owl:imports, through the offline catalog (bundled IRIs, catalog-v001.xml, local files)
    imported = [p for p in resolve_imports(rdf_paths) if p != core.resolve()]
    for path in imported:
        graph += ontology_graph(path)
    notes: list[Violation] = []
    if json_paths:
        names = _NoNames(Domain(graph) if len(graph) > len(ontology_graph(core)) else None)
        for path in json_paths:
            data = read_json(path)
            kind = json_kind(data, path)
            assert isinstance(data, Mapping)  # json_kind refuses anything but an object
            if kind == "activations":
                activations_to_rdf(graph, data, path, domain=names)
            elif kind == "implications":
                notes += implications_to_rdf(graph, data, path, domain=names)
            else:
                raise InputError(
                    f"a domain file must be disposition activations or ethical implications, "
                    f"but this looks like a {kind}",
                    source=path,
                )
        domain_to_rdf(graph)
    read = [core, *paths, *imported]
    domain = Domain(graph, sources=[str(p) for p in read], shapes=shapes,
                    digest=_files_digest(read))
    domain.notes = tuple(notes)
    domain.named_files = ", ".join(str(p) for p in paths)
    # The ROS format cannot declare contexts: a JSON-only domain takes context
    # names as they come, as RobEthiChor-ROS does (``free_context_names``).
    domain.free_context_names = (not rdf_paths) if free_context_names is None \
        else free_context_names
    if validate:
        _check_domain(domain, paths)
    return domain


def _once(paths: Sequence[Path]) -> list[Path]:
    """``paths`` with each file once (the first spelling kept).

    The same file named twice (``--domain a.ttl --domain ./a.ttl``) is one
    file: loaded, validated and listed once, and a legacy JSON file's notes
    are not doubled.
    """
    seen: set[Path] = set()
    kept = []
    for path in paths:
        key = path.resolve() if path.exists() else path
        if key not in seen:
            seen.add(key)
            kept.append(path)
    return kept


#: What a user's file declares, for a file given as a domain ontology by mistake.
_USER_FILES = ((RE.EthicalProfile, "an ethical profile (re:EthicalProfile)", "--profile FILE"),
               (RE.UserStatus, "a user status (re:UserStatus)", "--status FILE"))


def _refuse_a_user_file(graph: Graph, path: Path) -> None:
    """Refuse a profile or a status given as a domain ontology, saying what it is.

    Loaded as an ontology, a profile only produces violations about its
    grades and context profiles, which read as a broken domain; a file that
    declares no ``owl:Ontology`` but a profile or a status is one of those.
    """
    if any(True for _ in graph.subjects(RDF.type, OWL.Ontology)):
        return
    for cls, what, option in _USER_FILES:
        if any(True for _ in graph.subjects(RDF.type, cls)):
            raise InputError(
                f"given as a domain ontology (--domain), but this file is {what}, not an "
                f"ontology (it declares no owl:Ontology): give it with {option} (negotiate: "
                "--user PROFILE STATUS)", source=path)


def check_domain(domain: Domain) -> ValidationReport:
    """The domain's own check: its shapes, then the closed world over its own files.

    Every term of a closed namespace the domain files use (the disposition
    a condition activates, the broader class of a class, a predicate of the
    author's namespace) must be declared by one of them (``_vocabulary``);
    messages are written with the files' prefixes, ``:`` included.
    """
    shapes = domain.shapes
    report = shacl_validate(domain.graph, shapes=shapes, persist=domain.digest_is_content,
                            key=("domain", domain.digest, shapes.digest))
    results = closed_world(report.violations, [domain.graph], domain.graph)
    results = shortened(sorted(results, key=sort_key), [], names_of(domain))
    return ValidationReport(conforms=not any(v.severity == "Violation" for v in results),
                            violations=tuple(results))


def _check_domain(domain: Domain, paths: Sequence[Path]) -> None:
    report = check_domain(domain)
    if not report.conforms:
        source = ", ".join(str(p) for p in paths)
        raise InvalidInputError(
            f"domain does not conform:\n{report.text(source=source)}", report=report
        )
    domain.shacl_warnings = report.warnings
