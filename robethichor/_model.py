"""Plain, RDF-free values that cross the boundary from reasoning to negotiation.

The ontology layer (``robethichor.ontology``) derives these from the graphs
whenever the context, the status or the profile changes; the negotiation engine
(``robethichor.negotiation``) consumes them and never touches RDF, so a
negotiation costs dictionary look-ups, not SPARQL. Terms are IRIs (``str``):
what crosses the wire between robots is ontology terms, never local names.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = [
    "NOT_UNDERSTOOD", "Contribution", "GradedSet", "StatusCondition", "Understanding", "local_name",
]

#: The ``via`` of a term a receiver could not read in its own vocabulary (it weighs 0).
NOT_UNDERSTOOD = "not understood"


def local_name(iri: str) -> str:
    """The part of ``iri`` after the last ``#`` or ``/``: for messages and tables."""
    for sep in ("#", "/", ":"):
        if sep in iri:
            iri = iri.rsplit(sep, 1)[1]
            break
    return iri


@dataclass(frozen=True, slots=True)
class StatusCondition:
    """One true condition of a user's status.

    ``order`` is the disclosure order the user declared (1 first); a condition
    with ``disclosable=False`` counts in its owner's full status but no
    strategy ever puts it in an offer. ``inferred_by`` names the rule that
    inferred it, ``None`` when the user asserted it.
    """

    term: str
    order: int
    disclosable: bool = True
    inferred_by: str | None = None


@dataclass(frozen=True, slots=True)
class Contribution:
    """One activation behind a weight: ``sign * grade`` of ``disposition`` through ``task``.

    ``grade`` is ``None`` when the active profile does not grade the
    disposition (N/A): it then contributes 0, and explanations say so.
    """

    task: str
    disposition: str
    grade: int | None
    sign: int

    @property
    def value(self) -> int:
        return 0 if self.grade is None else self.sign * self.grade


@dataclass(frozen=True, slots=True)
class Understanding:
    """How a receiver read a term of another vocabulary (docs/interop.md).

    ``understood_as`` is the receiver's own term, ``None`` when it did not
    understand ``offered`` (the term then weighs 0). ``via`` names the
    relation that decided (``"sssom:exactMatch"``, ``"skos:broadMatch"``,
    ``"owl:equivalentClass"``, ...; ``"not understood"``), ``source`` the
    file and line that asserted it, and ``note`` why a term was not
    understood when a mapping mentioned it. ``kind`` is ``"condition"`` or
    ``"task"``.
    """

    offered: str
    understood_as: str | None
    via: str
    source: str | None = None
    note: str | None = None
    kind: str = "condition"

    def as_json(self) -> dict[str, str | None]:
        out: dict[str, str | None] = {"offered": self.offered,
                                      "understood_as": self.understood_as, "via": self.via,
                                      "source": self.source, "kind": self.kind}
        if self.note:
            out["note"] = self.note
        return out


@dataclass(frozen=True)
class GradedSet:
    """The weight of every status condition known to one party, under its active profile.

    Derived by SPARQL for a set of contended ``tasks`` and one active context
    profile, with the semantics of the published runs: every activation
    counts, polarity signs the grade, N/A counts 0, and a condition also
    activates what its broader conditions activate. ``weights`` holds every
    condition the party's ontologies know, so the receiver of an offer can tell
    a known condition of weight 0 from an unknown one (``knows``).
    """

    weights: Mapping[str, int]
    tasks: frozenset[str] = frozenset()
    profile: str | None = None
    context_class: str | None = None
    contributions: Mapping[str, tuple[Contribution, ...]] = field(default_factory=dict)
    labels: Mapping[str, str] = field(default_factory=dict)
    #: Terms of other vocabularies this party reads through its mappings
    #: (``robethichor.ontology.Translator``): each has the weight of what it is
    #: understood as in ``weights``, and how it was understood here.
    translations: Mapping[str, Understanding] = field(default_factory=dict)

    def weight(self, term: str) -> int:
        """Weight of ``term``; 0 for a condition these ontologies do not know."""
        return self.weights.get(term, 0)

    def knows(self, term: str) -> bool:
        return term in self.weights

    def label(self, term: str) -> str:
        return self.labels.get(term) or local_name(term)
