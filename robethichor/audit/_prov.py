"""A records file as W3C PROV-O, for auditors whose tools speak provenance, not robethichor.

Each negotiation record becomes a ``prov:Activity`` associated with both
robots (``prov:wasAssociatedWith``, each a ``prov:SoftwareAgent``); it
``prov:used`` the profile and the status the robot negotiated with, each a
``prov:Entity`` named only by its salted digest (``aud:digest``: a version,
never the content), and the ontology versions the robot loaded. A co-signed
outcome is a ``prov:Entity`` ``prov:wasGeneratedBy`` the activity, carrying the
statement's canonical JSON (``aud:statement``, ``rdf:JSON``) and one
``aud:signature`` per robot (signer and hex value), so the export alone lets a
third party check both signatures. Conditions never appear: the export reads
only the audit part of each record and the outcome statements.

``shapes/audit/prov.ttl`` is the SHACL shape of this structure
(``tests/audit/test_audit_agents.py`` and ``test_audit_store.py`` validate
exports with it). The ``aud:`` terms are few and are declared once, in that shape file's namespace.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime

from rdflib import RDF, XSD, Graph, Literal, Namespace, URIRef
from rdflib.namespace import PROV

from ._chain import Link, canonical

__all__ = ["AUD", "prov_graph"]

AUD = Namespace("https://w3id.org/robethichor/audit#")


def _robot(name: str) -> URIRef:
    return URIRef(f"urn:robethichor:robot:{name}")


def _when(seconds: float) -> Literal:
    moment = datetime.fromtimestamp(seconds, tz=UTC).isoformat()
    return Literal(moment, datatype=XSD.dateTime)


def prov_graph(robot: str, links: Iterable[Link]) -> Graph:
    """The PROV-O graph of ``robot``'s records (see the module docstring)."""
    graph = Graph()
    graph.bind("prov", PROV)
    graph.bind("aud", AUD)
    me = _robot(robot)
    graph.add((me, RDF.type, PROV.SoftwareAgent))
    for link in links:
        if link.kind == "negotiation":
            _negotiation(graph, me, link)
        elif link.kind == "outcome":
            _outcome(graph, link)
    return graph


def _activity(session: str) -> URIRef:
    return URIRef(f"urn:robethichor:negotiation:{session}")


def _negotiation(graph: Graph, me: URIRef, link: Link) -> None:
    data = link.data()
    record, audit = data.get("record", {}), data.get("audit", {})
    activity = _activity(str(link.session))
    graph.add((activity, RDF.type, PROV.Activity))
    graph.add((activity, AUD.session, Literal(str(link.session))))
    graph.add((activity, PROV.endedAtTime, _when(link.recorded_at)))
    graph.add((activity, AUD.record, Literal(link.seq)))
    graph.add((activity, AUD.recordHash, Literal(link.hash)))
    graph.add((activity, PROV.wasAssociatedWith, me))
    peer = _robot(str(record.get("peer")))
    graph.add((peer, RDF.type, PROV.SoftwareAgent))
    graph.add((activity, PROV.wasAssociatedWith, peer))
    for kind in ("profile", "status"):
        digest = audit.get(kind)
        if isinstance(digest, str):
            used = URIRef(f"urn:robethichor:{kind}:sha256:{digest}")
            graph.add((used, RDF.type, PROV.Entity))
            graph.add((used, RDF.type, AUD.Profile if kind == "profile" else AUD.Status))
            graph.add((used, AUD.digest, Literal(digest)))
            graph.add((activity, PROV.used, used))
    for version in audit.get("ontologies", ()):
        ontology = URIRef(str(version))
        graph.add((ontology, RDF.type, PROV.Entity))
        graph.add((activity, PROV.used, ontology))


def _outcome(graph: Graph, link: Link) -> None:
    proof = link.data().get("proof", {})
    statement = proof.get("statement", {})
    session = str(link.session)
    entity = URIRef(f"urn:robethichor:outcome:{session}")
    graph.add((entity, RDF.type, PROV.Entity))
    graph.add((entity, RDF.type, AUD.Outcome))
    graph.add((entity, PROV.wasGeneratedBy, _activity(session)))
    graph.add((entity, AUD.statement, Literal(canonical(statement), datatype=RDF.JSON)))
    graph.add((entity, AUD.transcriptDigest, Literal(str(statement.get("transcript")))))
    for robot in (statement.get("initiator"), statement.get("responder")):
        graph.add((entity, PROV.wasAttributedTo, _robot(str(robot))))
    for signer, value in sorted(proof.get("signatures", {}).items()):
        node = URIRef(f"urn:robethichor:outcome:{session}:signature:{signer}")
        graph.add((entity, AUD.signature, node))
        graph.add((node, RDF.type, AUD.Signature))
        graph.add((node, AUD.signer, _robot(signer)))
        graph.add((node, AUD.value, Literal(str(value))))
