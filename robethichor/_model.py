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

__all__ = ["Contribution", "GradedSet", "StatusCondition", "local_name"]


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

    def weight(self, term: str) -> int:
        """Weight of ``term``; 0 for a condition these ontologies do not know."""
        return self.weights.get(term, 0)

    def knows(self, term: str) -> bool:
        return term in self.weights

    def label(self, term: str) -> str:
        return self.labels.get(term) or local_name(term)
