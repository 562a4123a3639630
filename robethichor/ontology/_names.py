"""How outputs name terms: the prefixes of the loaded files, and the user's own label.

One home for turning IRIs into ``prefix:name`` and back. The prefixes are
those the loaded ontology files declare (an author's ``@prefix campus:``
included, and the empty prefix ``:`` for a namespace no named prefix
covers), on top of the project's own (``_namespaces.PREFIXES``: ``re:``,
``paper:``, ``air:``, ``hos:``, ``rules:``, ...), held in an rdflib
``NamespaceManager``. ``Names.extended`` adds a loaded document's prefixes,
so a message about a profile names its grades as the profile writes them. So a table
prints ``campus:d_exam`` exactly as it prints ``air:takeElevator``, and
``--tasks campus:useLift`` resolves with the same table that printed it
(``Domain.resolve_task`` expands prefixed names with ``names_of``).

Also here: where each task comes from (the file that declares it), so that
explanations can say why a task is contended, and the name a party goes by
(the user's ``rdfs:label``, else the file name).
"""

from __future__ import annotations

import re as _re
import weakref
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from functools import lru_cache
from pathlib import Path
from typing import Protocol

from rdflib import Graph, URIRef
from rdflib.namespace import NamespaceManager

from ._catalog import bundled_ontology_paths
from ._namespaces import PREFIXES, RDF, RDFS, RE, english_text
from ._parse import file_format, ontology_graph
from ._report import Violation

__all__ = ["Names", "names_of", "party_label", "project_names", "shortened", "task_origins",
           "typed_otherwise"]

# A local name that reads back as a prefixed name (no spaces, brackets, ...).
_LOCAL = _re.compile(r"[\w.\-]*[\w\-]")
_IRI = _re.compile(r"(?<![<\w])(?:https?|urn|file):[^\s,;()<>\"']+")


class Names:
    """Prefixes for output and input: ``short(iri)``, ``text(s)``, ``expand(curie)``."""

    def __init__(self, namespaces: Iterable[tuple[str, str]] = ()) -> None:
        self._given = tuple((str(p), str(ns)) for p, ns in namespaces)
        self.manager = NamespaceManager(Graph(bind_namespaces="none"), bind_namespaces="none")
        taken: set[str] = set()
        bound: set[str] = set()
        given = [(p, str(ns)) for p, ns in PREFIXES] + list(self._given)
        # The first binding of a prefix or a namespace wins: the project's own
        # prefixes cannot be redefined by a file. Named prefixes come before
        # the empty one, so ``:`` only names a namespace nothing else names.
        for prefix, namespace in [*(x for x in given if x[0]), *(x for x in given if not x[0])]:
            if prefix in taken or namespace in bound or not namespace:
                continue
            self.manager.bind(prefix, URIRef(namespace), override=False, replace=False)
            taken.add(prefix)
            bound.add(namespace)
        self._sorted = sorted(
            ((str(ns), p) for p, ns in self.manager.namespaces()), key=lambda x: -len(x[0])
        )

    def extended(self, namespaces: Iterable[tuple[str, str]]) -> Names:
        """These names with ``namespaces`` (a loaded document's) in front.

        For a result about a document its own prefixes win over the domain
        files' (its ``:`` is its own namespace), never over the project's
        (``re:`` is always the core); the domain's fill in the rest.
        """
        return Names((*((str(p), str(ns)) for p, ns in namespaces), *self._given))

    @property
    def prefixes(self) -> Mapping[str, str]:
        """Prefix -> namespace IRI."""
        return {p: str(ns) for p, ns in self.manager.namespaces()}

    def short(self, iri: str | None) -> str:
        """``campus:d_exam`` for a term of a bound namespace, the IRI otherwise.

        Not rdflib's ``NamespaceManager.curie``: that one keeps every IRI and
        every namespace it is asked about in the manager, which lives as long as
        the domain, and messages name a fresh document IRI each time; and it
        writes a namespace's own IRI as ``prefix:``, which reads back as nothing.
        """
        if iri is None:
            return ""
        for namespace, prefix in self._sorted:
            if iri.startswith(namespace) and len(iri) > len(namespace):
                local = iri[len(namespace):]
                if "/" not in local and "#" not in local and _LOCAL.fullmatch(local):
                    return f"{prefix}:{local}"
        return iri

    def text(self, message: str) -> str:
        """``message`` with every IRI in it shortened (reasons and explanations)."""
        def shorten(match: _re.Match[str]) -> str:
            iri = match.group(0)
            tail = len(iri) - len(iri.rstrip(".:?!"))  # a sentence's end is not the IRI's
            return self.short(iri[: len(iri) - tail]) + iri[len(iri) - tail:]

        return _IRI.sub(shorten, message)

    def expand(self, name: str) -> str | None:
        """The IRI of ``prefix:name`` when the prefix is bound, else None (rdflib's
        ``expand_curie``; an IRI such as ``https://...`` is no prefixed name)."""
        if name.startswith(("http:", "https:", "urn:", "file:")):
            return None
        try:
            return str(self.manager.expand_curie(name))
        except ValueError:  # no colon, or a prefix no file binds
            return None


class LoadedDomain(Protocol):
    """What ``names_of`` and ``task_origins`` read of a ``Domain``.

    ``_domain`` imports this module (its ``resolve_task`` expands prefixed
    names here), so this side names the three attributes it reads instead
    of importing ``Domain`` back.
    """

    @property
    def graph(self) -> Graph: ...
    @property
    def sources(self) -> tuple[str, ...]: ...
    @property
    def tasks(self) -> frozenset[str]: ...


_CACHE: weakref.WeakKeyDictionary[LoadedDomain, Names] = weakref.WeakKeyDictionary()


@lru_cache(maxsize=1)
def project_names() -> Names:
    """The project's own prefixes only (for messages made without a domain at hand)."""
    return Names()


def _source_graph(path: Path) -> Graph | None:
    if not path.is_file() or file_format(path) == "json":
        return None
    try:
        return ontology_graph(path)
    except Exception:  # an unreadable source was reported when the domain was loaded
        return None


def _sources(domain: LoadedDomain) -> list[Path]:
    paths = [Path(s) for s in domain.sources]
    return [*paths, *(p for p in bundled_ontology_paths() if p not in paths)]


def names_of(domain: LoadedDomain) -> Names:
    """The names of ``domain``: the project's prefixes, then those of its files (cached)."""
    found_names = _CACHE.get(domain)
    if found_names is not None:
        return found_names
    found: list[tuple[str, str]] = []
    for path in _sources(domain):
        graph = _source_graph(path)
        if graph is not None:
            found.extend((p, str(ns)) for p, ns in graph.namespaces())
    found.extend((p, str(ns)) for p, ns in domain.graph.namespaces())
    names = _CACHE[domain] = Names(found)
    return names


def task_origins(domain: LoadedDomain) -> dict[str, str]:
    """Task IRI -> the file that declares it (or ``"domain"`` when no file does, e.g. JSON)."""
    out: dict[str, str] = {}
    tasks = domain.tasks
    for path in _sources(domain):
        graph = _source_graph(path)
        if graph is None:
            continue
        for task in graph.subjects(RDF.type, RE.Task):
            if str(task) in tasks:
                out.setdefault(str(task), str(path))
    for source in domain.sources:
        if source.endswith(".json"):
            for name in tasks:
                out.setdefault(name, source)
    return {task: out.get(task, "domain") for task in sorted(tasks)}


def party_label(user: str | None, graphs: Iterable[Graph]) -> str | None:
    """The ``rdfs:label`` of ``user`` in the first of ``graphs`` that gives one (English first)."""
    if user is None:
        return None
    node = URIRef(user)
    for graph in graphs:
        label = english_text(graph.objects(node, RDFS.label))
        if label is not None:
            return label
    return None


def shortened(violations: Iterable[Violation], documents: Sequence[tuple[Graph, str]],
              names: Names) -> list[Violation]:
    """``violations`` written with the prefixes of the loaded files (``museum:``, ``:``).

    A result about a document's term uses ``names`` extended with that
    document's own prefixes (the first document that describes, else
    mentions, its focus), so a grade reads ``:g-quiet`` as its profile
    writes it; the message gets the same names, and ``focus_short`` and
    ``value_short`` are set. Results are otherwise unchanged.
    """
    violations = list(violations)
    if not violations:
        return violations
    wanted = {v.focus for v in violations}
    owner: dict[str, int] = {}
    for describing in (True, False):  # the document describing it, else mentioning it
        for index, (graph, _) in enumerate(documents):
            for node in graph.subjects() if describing else graph.objects():
                if str(node) in wanted:
                    owner.setdefault(str(node), index)
    by_document: dict[int, Names] = {}
    out = []
    for v in violations:
        at = owner.get(v.focus)
        if at is None:
            local = names
        elif at not in by_document:
            local = by_document[at] = names.extended(documents[at][0].namespaces())
        else:
            local = by_document[at]
        out.append(replace(v, message=local.text(v.message), focus_short=local.short(v.focus),
                           value_short=None if v.value is None else local.short(v.value)))
    return out


def typed_otherwise(graph: Graph) -> str:
    """A context file's typed nodes, none of a context class, by their names (``_loading``).

    A misspelt class is the closed world's to report; this is the declared class
    that is no context class (a condition, or a class its author forgot to put
    under re:Context), which otherwise left "no context found" unexplained.
    """
    manager = graph.namespace_manager
    typed = sorted({(s.n3(manager), o.n3(manager)) for s, o in graph.subject_objects(RDF.type)
                    if isinstance(s, URIRef) and isinstance(o, URIRef)})
    if not typed:
        return ""
    named = ", ".join(f"{s} a {o}" for s, o in typed[:3]) + (", ..." if len(typed) > 3 else "")
    classes = ", ".join(sorted({o for _, o in typed[:3]}))
    return (f": {named}, but no loaded ontology makes {classes} a context class (expected "
            "a subclass of re:Context; is the domain given with --domain?)")
