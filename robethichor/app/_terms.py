"""What the screens need to know about the robot's domain, read from its ontologies.

Every label, definition, hierarchy, scale and attribute the app shows comes
from the loaded ``Domain`` (its graph and its cached facts): nothing here is
a second copy of the ontology. The app addresses terms in its forms by
their position in these lists, so no IRI ever appears in a page unless the
user asks for the terms.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

from rdflib import RDF, RDFS, SKOS, XSD, Literal, URIRef

from robethichor.ontology import RE

if TYPE_CHECKING:
    from robethichor.ontology import Domain

__all__ = ["Attribute", "DomainTerms", "Node", "natural_key"]


def natural_key(iri: str) -> tuple[str, int, str]:
    """``d2`` before ``d10``: the local name with its trailing number compared as a number."""
    local = re.split(r"[#/]", iri)[-1]
    match = re.match(r"^(.*?)(\d+)$", local)
    if match:
        return (match.group(1), int(match.group(2)), local)
    return (local, -1, local)


@dataclass(frozen=True)
class Node:
    """One term in a hierarchy, with its depth (0 for a root) and its direct parent."""

    iri: str
    depth: int
    parent: str | None


@dataclass(frozen=True)
class Attribute:
    """A context attribute the trip screen asks for, typed by its ``rdfs:range``."""

    iri: str
    range: str | None
    owner: str | None  # its rdfs:domain: the context class it belongs to

    @property
    def input_type(self) -> str:
        """The HTML input type for the range (a checkbox for booleans, text otherwise)."""
        return {
            str(XSD.dateTime): "datetime-local",
            str(XSD.date): "date",
            str(XSD.boolean): "checkbox",
            str(XSD.integer): "number",
            str(XSD.nonNegativeInteger): "number",
            str(XSD.decimal): "number",
            str(XSD.double): "number",
        }.get(self.range or "", "text")


class DomainTerms:
    """Labels, definitions and hierarchies of one domain, per language, cached."""

    def __init__(self, domain: Domain) -> None:
        self.domain = domain
        self.graph = domain.graph

    # -- words -------------------------------------------------------------------------

    def _text(self, iri: str, predicate: URIRef, lang: str) -> str | None:
        found: dict[str | None, str] = {}
        for value in self.graph.objects(URIRef(iri), predicate):
            if isinstance(value, Literal):
                found.setdefault(value.language, str(value))
        return found.get(lang) or found.get("en") or found.get(None)

    def label(self, iri: str, lang: str = "en") -> str:
        """The term's label in ``lang`` (English, else its local name made readable)."""
        text = self._text(iri, RDFS.label, lang)
        if text:
            return text
        local = re.split(r"[#/]", iri)[-1]
        return local.replace("_", " ")

    def definition(self, iri: str, lang: str = "en") -> str:
        return self._text(iri, SKOS.definition, lang) or ""

    def description(self, iri: str, lang: str = "en") -> str:
        """A disposition's ``re:description`` (what it asks of the robot), else its definition."""
        return self._text(iri, RE.description, lang) or self.definition(iri, lang)

    # -- the grade scale and the dispositions -----------------------------------------

    @cached_property
    def scale(self) -> tuple[int, int]:
        """The domain's grade scale ``(min, max)``; with several, the widest they span."""
        lows, highs = [], []
        for scale in self.graph.subjects(RDF.type, RE.GradeScale):
            low = self.graph.value(scale, RE.minGrade)
            high = self.graph.value(scale, RE.maxGrade)
            if low is not None and high is not None:
                lows.append(int(str(low)))  # a node is a str: int() reads it as written
                highs.append(int(str(high)))
        return (min(lows), max(highs)) if lows else (0, 5)

    @cached_property
    def dispositions(self) -> tuple[str, ...]:
        return tuple(sorted(self.domain.dispositions, key=natural_key))

    # -- hierarchies -------------------------------------------------------------------

    @cached_property
    def context_classes(self) -> tuple[Node, ...]:
        """Every context class, depth first from ``re:Context``, siblings by label."""
        children: dict[str, list[str]] = {}
        for sub, _, sup in self.domain.context_hierarchy.triples((None, RDFS.subClassOf, None)):
            if str(sub) != str(sup):
                children.setdefault(str(sup), []).append(str(sub))
        return tuple(self._walk(str(RE.Context), children))

    def _walk(self, root: str, children: dict[str, list[str]]) -> Iterable[Node]:
        out: list[Node] = []
        seen: set[str] = set()

        def visit(iri: str, depth: int, parent: str | None) -> None:
            if iri in seen:
                return
            seen.add(iri)
            out.append(Node(iri, depth, parent))
            for child in sorted(set(children.get(iri, ())), key=lambda c: self.label(c)):
                visit(child, depth + 1, iri)

        visit(root, 0, None)
        return out

    def context_parents(self, iri: str) -> list[str]:
        """The direct broader context classes of ``iri``."""
        graph = self.domain.context_hierarchy
        return sorted(str(o) for o in graph.objects(URIRef(iri), RDFS.subClassOf)
                      if str(o) != iri)

    def is_below(self, cls: str | None, ancestor: str) -> bool:
        """Whether context class ``cls`` is ``ancestor`` or one of its subclasses."""
        seen: set[str] = set()
        todo = [cls] if cls else []
        while todo:
            current = todo.pop()
            if current == ancestor:
                return True
            if current not in seen:
                seen.add(current)
                todo.extend(self.context_parents(current))
        return False

    @cached_property
    def conditions(self) -> tuple[Node, ...]:
        """Every status condition, grouped under its broader condition, depth first."""
        broader = self.domain.broader
        children: dict[str, list[str]] = {}
        roots: list[str] = []
        for cond in self.domain.conditions:
            parents = broader.get(cond, frozenset({cond})) - {cond}
            if not parents:
                roots.append(cond)
                continue
            # The direct parent is the deepest broader condition (the one with most ancestors).
            parent = max(parents, key=lambda p: (len(broader.get(p, ())), p))
            children.setdefault(parent, []).append(cond)
        out: list[Node] = []
        for root in sorted(roots, key=lambda c: self.label(c)):
            out.extend(self._walk(root, children))
        return tuple(out)

    # -- the trip ----------------------------------------------------------------------

    @cached_property
    def attributes(self) -> tuple[Attribute, ...]:
        """The context attributes a user can state: all but the robot's clock, re:observedAt."""
        out = []
        for iri in self.domain.context_attributes:
            if iri == str(RE.observedAt):
                continue
            rng = self.domain.attribute_range(URIRef(iri))
            owner = self.graph.value(URIRef(iri), RDFS.domain)
            out.append(Attribute(iri, None if rng is None else str(rng),
                                 None if owner is None else str(owner)))
        return tuple(sorted(out, key=lambda a: (self.label(a.owner or ""), self.label(a.iri))))
