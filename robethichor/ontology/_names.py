"""How outputs name terms: the prefixes of the loaded files, and the user's own label.

One home for turning IRIs into ``prefix:name`` and back. The prefixes are
those the loaded ontology files declare (an author's ``@prefix campus:``
included), on top of the project's own (``re:``, ``paper:``, ``air:``,
``hos:``, ``rules:``), held in an rdflib ``NamespaceManager``. So a table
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
from collections.abc import Iterable, Mapping
from functools import lru_cache
from pathlib import Path

from rdflib import Graph, URIRef
from rdflib.namespace import NamespaceManager

from ._catalog import bundled_ontology_paths
from ._namespaces import AIR, HOS, OWL, PAPER, RDF, RDFS, RE, SKOS, XSD
from ._parse import file_format, ontology_graph

__all__ = ["Names", "names_of", "party_label", "project_names", "task_origins"]

_PROJECT = (
    ("re", str(RE)), ("paper", str(PAPER)), ("air", str(AIR)), ("hos", str(HOS)),
    ("rules", "https://w3id.org/robethichor/rules#"), ("rdf", str(RDF)), ("rdfs", str(RDFS)),
    ("owl", str(OWL)), ("xsd", str(XSD)), ("skos", str(SKOS)),
)
_IRI = _re.compile(r"(?<![<\w])(?:https?|urn|file):[^\s,;()<>\"']+")


class Names:
    """Prefixes for output and input: ``short(iri)``, ``text(s)``, ``expand(curie)``."""

    def __init__(self, namespaces: Iterable[tuple[str, str]] = ()) -> None:
        self.manager = NamespaceManager(Graph(bind_namespaces="none"), bind_namespaces="none")
        taken: set[str] = set()
        for prefix, namespace in (*_PROJECT, *namespaces):
            # The first binding of a prefix or a namespace wins: the project's
            # own prefixes cannot be redefined by a file.
            if not prefix or prefix in taken or namespace in self._by_namespace():
                continue
            self.manager.bind(prefix, URIRef(namespace), override=False, replace=False)
            taken.add(prefix)
        self._sorted = sorted(
            ((str(ns), p) for p, ns in self.manager.namespaces()), key=lambda x: -len(x[0])
        )

    def _by_namespace(self) -> set[str]:
        return {str(ns) for _, ns in self.manager.namespaces()}

    @property
    def prefixes(self) -> Mapping[str, str]:
        """Prefix -> namespace IRI."""
        return {p: str(ns) for p, ns in self.manager.namespaces()}

    def short(self, iri: str | None) -> str:
        """``campus:d_exam`` for a term of a bound namespace, the IRI otherwise."""
        if iri is None:
            return ""
        for namespace, prefix in self._sorted:
            if iri.startswith(namespace) and len(iri) > len(namespace):
                local = iri[len(namespace):]
                if "/" not in local and "#" not in local:
                    return f"{prefix}:{local}"
        return iri

    def text(self, message: str) -> str:
        """``message`` with every IRI in it shortened (reasons and explanations)."""
        return _IRI.sub(lambda m: self.short(m.group(0)), message)

    def expand(self, name: str) -> str | None:
        """The IRI of ``prefix:name`` when the prefix is bound, else None."""
        if ":" not in name or name.startswith(("http:", "https:", "urn:", "file:")):
            return None
        prefix, local = name.split(":", 1)
        namespace = self.prefixes.get(prefix)
        return None if namespace is None else namespace + local


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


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


def _sources(domain) -> list[Path]:  # type: ignore[no-untyped-def]
    paths = [Path(s) for s in getattr(domain, "sources", ())]
    return [*paths, *(p for p in bundled_ontology_paths() if p not in paths)]


def names_of(domain) -> Names:  # type: ignore[no-untyped-def]
    """The names of ``domain``: the project's prefixes, then those of its files (cached)."""
    try:
        return _CACHE[domain]
    except (KeyError, TypeError):
        pass
    found: list[tuple[str, str]] = []
    for path in _sources(domain):
        graph = _source_graph(path)
        if graph is not None:
            found.extend((p, str(ns)) for p, ns in graph.namespaces())
    found.extend((p, str(ns)) for p, ns in domain.graph.namespaces())
    names = Names(found)
    try:
        _CACHE[domain] = names
    except TypeError:
        pass
    return names


def task_origins(domain) -> dict[str, str]:  # type: ignore[no-untyped-def]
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
    for path in getattr(domain, "sources", ()):
        if str(path).endswith(".json"):
            for task in tasks:
                out.setdefault(task, str(path))
    return {task: out.get(task, "domain") for task in sorted(tasks)}


def party_label(user: str | None, graphs: Iterable[Graph]) -> str | None:
    """The ``rdfs:label`` of ``user`` in the first of ``graphs`` that gives one (English first)."""
    if user is None:
        return None
    node = URIRef(user)
    for graph in graphs:
        labels = list(graph.objects(node, RDFS.label))
        if labels:
            english = [lab for lab in labels if getattr(lab, "language", None) in ("en", None)]
            return str(sorted(english or labels, key=str)[0])
    return None
