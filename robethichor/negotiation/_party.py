"""A negotiating party: who it is, how it weighs conditions, and what holds for its user.

A party knows only its own graded set and its own status; the other party's
conditions reach it only inside offers. The values a negotiation needs from the
party (the impact of its own full status, its disclosable conditions in
declared order, each strategy's offer plan) are derived once per party and
cached, as the graded set itself is derived once per context change: a
negotiation then costs dictionary look-ups only.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from operator import attrgetter

from robethichor._errors import InputError
from robethichor._model import GradedSet, StatusCondition

#: An offer plan: the increments a party discloses, in order (each a tuple of IRIs).
#: Here, beside the party that caches its plans, so ``_strategies`` imports this
#: module and never the other way round.
Plan = tuple[tuple[str, ...], ...]

__all__ = ["Party"]


@dataclass(frozen=True)
class Party:
    """One side of a negotiation.

    ``conditions`` are the user's true conditions, private ones
    (``disclosable=False``) included: they count in the party's own full
    status but no strategy discloses them. A term may appear only once.
    """

    name: str
    graded: GradedSet
    conditions: Sequence[StatusCondition]
    # Memo of strategy -> offer plan, filled by robethichor.negotiation._strategies
    # (keyed by the strategy object, which this module need not know the type of).
    _plans: dict[Hashable, tuple[Plan, tuple[int, ...]]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        conditions = tuple(self.conditions)
        try:
            distinct = len({c.term for c in conditions})
        except AttributeError:
            bad = next(c for c in conditions if not isinstance(c, StatusCondition))
            raise InputError(
                f"party {self.name!r}: conditions must be StatusCondition values, got {bad!r}"
            ) from None
        if distinct != len(conditions):
            seen: set[str] = set()
            for condition in conditions:
                if condition.term in seen:
                    raise InputError(
                        f"party {self.name!r}: condition {condition.term!r} appears twice",
                        term=condition.term,
                    )
                seen.add(condition.term)
        object.__setattr__(self, "conditions", conditions)

    @cached_property
    def own_impact(self) -> int:
        """Impact of the full status (every true condition, private ones too) for this party."""
        weights = self.graded.weights
        return sum(weights.get(c.term, 0) for c in self.conditions)

    @cached_property
    def disclosable(self) -> tuple[StatusCondition, ...]:
        """The conditions a strategy may disclose, in declared order (stable on ties)."""
        return tuple(sorted([c for c in self.conditions if c.disclosable], key=_ORDER))

    @cached_property
    def disclosable_terms(self) -> frozenset[str]:
        return frozenset(c.term for c in self.disclosable)


_ORDER = attrgetter("order")
