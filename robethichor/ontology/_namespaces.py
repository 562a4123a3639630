"""The namespaces of the bundled ontologies and the project's prefix table (docs/architecture.md).

The one vocabulary module: ``RE`` is the core ontology as an rdflib
``DefinedNamespace`` (closed: an undeclared term fails where it is written),
the others are open ``Namespace`` values (terms are minted in them).
``PREFIXES`` is the one table of the project's own prefixes: ``bind_all``
binds it on graphs so serialized Turtle reads well, ``_report.compact``
writes it into messages made without a domain at hand, and ``_names.Names``
starts from it before adding the prefixes of the loaded files.
"""

from __future__ import annotations

from collections.abc import Iterable

from rdflib import Graph, Literal, Namespace, URIRef
from rdflib.namespace import OWL, RDF, RDFS, SH, SKOS, XSD, DefinedNamespace

__all__ = [
    "AIR", "HOS", "LEGACY", "OWL", "PAPER", "PREFIXES", "RDF", "RDFS", "RE", "RULES", "SH", "SKOS",
    "XSD", "bind_all", "english_text", "namespace_of",
]


class RE(DefinedNamespace):
    """The core vocabulary (``ontologies/core.ttl``), term by term.

    A closed namespace: a misspelt term (``RE.hasGrades``) fails where it is
    written instead of minting an IRI no file declares, and mypy sees every
    term. ``tests/ontology/test_bundled_ontologies.py`` holds this list to exactly
    the terms ``core.ttl`` declares, so it cannot drift from the ontology.
    """

    _NS = Namespace("https://w3id.org/robethichor/core#")
    _fail = True

    # classes
    ConditionAssertion: URIRef
    Context: URIRef
    ContextProfile: URIRef
    Disposition: URIRef
    EthicalImplication: URIRef
    EthicalProfile: URIRef
    Grade: URIRef
    GradeScale: URIRef
    HealthcareFacility: URIRef
    Location: URIRef
    NegativeImpact: URIRef
    Polarity: URIRef
    PositiveImpact: URIRef
    PublicSpace: URIRef
    Rule: URIRef
    StatusCondition: URIRef
    Task: URIRef
    TransportHub: URIRef
    User: URIRef
    UserStatus: URIRef
    # properties
    activates: URIRef
    age: URIRef
    condition: URIRef
    contextAttribute: URIRef
    description: URIRef
    disclosable: URIRef
    disclosureOrder: URIRef
    forContextClass: URIRef
    gradeValue: URIRef
    gradedDisposition: URIRef
    hasAssertion: URIRef
    hasContextProfile: URIRef
    hasGrade: URIRef
    hasImplication: URIRef
    holds: URIRef
    implicates: URIRef
    impliesContextClass: URIRef
    inferredBy: URIRef
    isDefaultContendedTask: URIRef
    legacyName: URIRef
    locatedAt: URIRef
    maxGrade: URIRef
    minGrade: URIRef
    observedAt: URIRef
    polarity: URIRef
    profileOf: URIRef
    rules: URIRef
    statusOf: URIRef

PAPER = Namespace("https://w3id.org/robethichor/paper#")
AIR = Namespace("https://w3id.org/robethichor/airport#")
HOS = Namespace("https://w3id.org/robethichor/hospital#")
#: The rules' IRIs (``re:inferredBy rules:late_for_exam``).
RULES = Namespace("https://w3id.org/robethichor/rules#")
#: Where a RobEthiChor-ROS name the domain does not know is minted (a status key
#: missing from the activation file, a grade for a disposition the domain does
#: not name). The leniency the paper's JSON needs is for this namespace only:
#: the shapes warn about its terms where they refuse any other unknown term.
LEGACY = Namespace("https://w3id.org/robethichor/legacy#")

#: The project's prefixes, in the order they win: a file cannot rebind them.
PREFIXES: tuple[tuple[str, Namespace], ...] = (
    ("re", Namespace(str(RE))), ("paper", PAPER), ("air", AIR), ("hos", HOS), ("rules", RULES),
    ("legacy", LEGACY), ("rdf", Namespace(str(RDF))), ("rdfs", Namespace(str(RDFS))),
    ("owl", Namespace(str(OWL))), ("xsd", Namespace(str(XSD))), ("skos", Namespace(str(SKOS))),
    ("sh", Namespace(str(SH))),
)


def bind_all(graph: Graph) -> Graph:
    """Bind the project's prefixes on ``graph`` so serialized Turtle reads well."""
    for prefix, ns in PREFIXES:
        graph.bind(prefix, ns)
    return graph


def namespace_of(iri: str) -> str:
    """The namespace of ``iri``: up to its last ``#``, else its last ``/`` (else ``iri``)."""
    for sep in ("#", "/"):
        cut = iri.rfind(sep)
        if cut >= 0 and cut < len(iri) - 1:
            return iri[: cut + 1]
    return iri


def english_text(values: Iterable[object]) -> str | None:
    """The English one of a term's texts (labels, definitions), else an untagged, else any.

    The bundled ontologies say every label and definition in English and
    Italian; the CLI, the exports and the explanations speak English, so
    they pick that one, and never one at random (rdflib's ``Graph.value``
    would). The companion app picks by the user's language itself.
    """
    texts = [v for v in values if v is not None]
    for wanted in ("en", None):
        found = sorted(str(v) for v in texts
                       if (v.language if isinstance(v, Literal) else None) == wanted)
        if found:
            return found[0]
    return min((str(v) for v in texts), default=None)
