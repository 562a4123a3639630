"""Authoring-time OWL consistency check: HermiT (through owlready2) over core + domain.

SHACL checks the shape of a domain; it cannot tell that two disjoint condition
classes share a subclass, so nothing could ever be in that condition. An OWL
reasoner can, and a domain author should learn it while writing the domain,
not when a negotiation behaves oddly. HermiT needs Java and a JVM start (about
a second), so this check belongs to authoring (``robethichor validate
--domain`` or a separate command), never to the run-time path: validate,
infer and select use rdflib and pyshacl only. owlready2 is imported inside
the functions for the same reason.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from rdflib import Graph, URIRef
from rdflib.namespace import OWL

from robethichor._errors import InputError, RuntimeFailure
from robethichor._resources import data_dir

from ._parse import file_format, parse_rdf

__all__ = ["AuthoringReport", "check_consistency", "java_available"]

# Ontology IRIs the bundled files provide: an import of one of these is read
# from the package instead of the web (owlready2 would try to download it).
_BUNDLED = {
    f"https://w3id.org/robethichor/{name}": name
    for name in ("core", "paper", "airport", "hospital")
}


@dataclass(frozen=True)
class AuthoringReport:
    """What HermiT found.

    ``consistent`` is false when the ontologies have no model at all (for
    example an individual in two disjoint classes); ``unsatisfiable`` lists
    the IRIs of classes that can have no member, sorted. ``ok`` is true when
    neither problem occurs. ``message`` says the same in words.
    """

    consistent: bool
    unsatisfiable: tuple[str, ...]
    message: str

    @property
    def ok(self) -> bool:
        return self.consistent and not self.unsatisfiable


def java_available(java: str | None = None) -> bool:
    """Whether the Java that HermiT would run is on this machine (owlready2's setting)."""
    import owlready2

    return shutil.which(java or owlready2.JAVA_EXE) is not None


def check_consistency(
    graph_or_paths: Graph | str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    *,
    include_core: bool = True,
    resolve_imports: bool = True,
    java: str | None = None,
) -> AuthoringReport:
    """Run HermiT over ``graph_or_paths`` (a graph, or Turtle/RDF files) plus the core.

    ``include_core`` adds the bundled core ontology; ``resolve_imports``
    adds the bundled module of every ``owl:imports`` of a bundled ontology
    (paper, airport, hospital), transitively. Other imports are ignored: the
    check never touches the network. ``java`` names the Java executable
    (default: owlready2's setting, normally ``java`` on the PATH).

    Raises ``InputError`` for a file that cannot be read or parsed and
    ``RuntimeFailure`` when Java is missing or HermiT fails for another reason.
    """
    graph = _collect(graph_or_paths)
    if include_core:
        _add_bundled(graph, "core")
    if resolve_imports:
        _resolve_bundled_imports(graph)
    return _run_hermit(graph, java=java)


def _collect(
    graph_or_paths: Graph | str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
) -> Graph:
    graph = Graph()
    if isinstance(graph_or_paths, Graph):
        graph += graph_or_paths
        return graph
    if isinstance(graph_or_paths, (str, os.PathLike)):
        paths = [Path(graph_or_paths)]
    else:
        paths = [Path(p) for p in graph_or_paths]
    for path in paths:
        _parse_into(graph, path)
    return graph


def _parse_into(graph: Graph, path: Path) -> None:
    fmt = file_format(path) if path.is_file() else "turtle"
    if fmt == "json":
        raise InputError(
            "the OWL check reads RDF (Turtle, RDF/XML, N-Triples, JSON-LD); load a JSON "
            "domain with load_domain() and pass its graph",
            source=path,
        )
    parse_rdf(path, fmt, into=graph)


def _add_bundled(graph: Graph, name: str) -> None:
    if (URIRef(f"https://w3id.org/robethichor/{name}"), None, None) in graph:
        return
    graph.parse(data_dir("ontologies") / f"{name}.ttl", format="turtle")


def _resolve_bundled_imports(graph: Graph) -> None:
    seen: set[str] = set()
    while True:
        pending = {
            str(o) for o in graph.objects(None, OWL.imports) if str(o) in _BUNDLED
        } - seen
        if not pending:
            return
        for iri in sorted(pending):
            seen.add(iri)
            _add_bundled(graph, _BUNDLED[iri])


def _run_hermit(graph: Graph, *, java: str | None) -> AuthoringReport:
    import owlready2  # authoring only: the run-time path never loads owlready2

    java_exe = java or owlready2.JAVA_EXE
    if shutil.which(java_exe) is None:
        raise RuntimeFailure(
            f"the OWL consistency check needs Java (HermiT runs on the JVM), but {java_exe!r} "
            "was not found: install Java 11 or later, or skip the authoring check; validating "
            "profiles, statuses and contexts does not need it"
        )
    # owlready2 would try to fetch every owl:imports from the web; the imports
    # that matter were resolved above, so they are dropped from the export.
    export = Graph()
    export += (t for t in graph if t[1] != OWL.imports)
    with tempfile.TemporaryDirectory(prefix="robethichor-hermit-") as tmp:
        path = Path(tmp) / "ontology.nt"
        export.serialize(destination=path, format="nt", encoding="utf-8")
        world = owlready2.World()
        previous_java = owlready2.JAVA_EXE
        owlready2.JAVA_EXE = java_exe
        try:
            world.get_ontology(path.as_uri()).load(format="ntriples")
            try:
                owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
            except owlready2.OwlReadyInconsistentOntologyError:
                return AuthoringReport(
                    consistent=False,
                    unsatisfiable=(),
                    message=(
                        "the ontologies are inconsistent: no interpretation satisfies them "
                        "(typically an individual asserted in two disjoint classes); HermiT "
                        "cannot list unsatisfiable classes until this is fixed"
                    ),
                )
            except owlready2.OwlReadyJavaError as error:
                raise RuntimeFailure(f"HermiT failed: {error}") from error
            unsatisfiable = tuple(
                sorted(
                    {
                        c.iri
                        for c in world.inconsistent_classes()
                        if not c.iri.startswith(str(OWL))
                    }
                )
            )
        finally:
            owlready2.JAVA_EXE = previous_java
            world.close()
    if unsatisfiable:
        listed = ", ".join(unsatisfiable)
        message = (
            f"{len(unsatisfiable)} unsatisfiable class(es): {listed}; no individual can belong "
            "to them (check their rdfs:subClassOf and owl:disjointWith axioms)"
        )
    else:
        message = "consistent: every class is satisfiable"
    return AuthoringReport(consistent=True, unsatisfiable=unsatisfiable, message=message)
