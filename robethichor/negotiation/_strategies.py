"""Offer-generation strategies: which of its conditions a party discloses, and when.

A strategy turns a party into its offer set O = {o_1, ..., o_n}, written as the
conditions each offer *adds* to the previous one (so o_i is the union of the
first i increments and o_i is a strict subset of o_(i+1)). Every strategy draws
only on the party's true, disclosable conditions; ``plan_for`` checks that, so
a custom strategy cannot leak a private or a false condition (the built-in ones
are correct by construction and property-tested). Plans are cached
on the party: they change only when its status does.

Names (``strategy_from_name``):

* ``declared`` — one more condition per offer, in the user's declared order.
  The reference implementation's rule; it reproduces the published runs, so it
  is the default.
* ``minimal`` — the paper's prose: one more condition per offer, those that
  weigh most for the party's own profile first (ties in declared order).
* ``maximal`` — everything disclosable at once, in one offer.
* ``batch:K`` — K more conditions per offer in declared order (the paper's
  suggestion to cut the number of rounds); ``batch:1`` is ``declared``.
* ``deadline:R`` — time-dependent negotiation with time counted in turns (the
  engine has no clock): see ``DeadlineStrategy``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

from robethichor._errors import InputError

from ._party import Party, Plan

__all__ = [
    "BatchStrategy",
    "DEFAULT_STRATEGY",
    "DeadlineStrategy",
    "DeclaredStrategy",
    "MaximalStrategy",
    "MinimalStrategy",
    "STRATEGY_NAMES",
    "Strategy",
    "plan_for",
    "planned",
    "resolve_strategy",
    "strategy_from_name",
]

STRATEGY_NAMES = ("declared", "minimal", "maximal", "batch:K", "deadline:R")


class Strategy(ABC):
    """How a party builds its offers.

    Subclasses implement ``increments``. ``deadline`` is ``None`` unless the
    strategy is time-dependent; the negotiator then applies the deadline rule
    described in ``DeadlineStrategy``. Make strategies hashable values
    (frozen dataclasses): plans are then cached per strategy and party.
    """

    deadline: int | None = None

    @property
    @abstractmethod
    def name(self) -> str:
        """The name ``strategy_from_name`` reads back to an equal strategy."""

    @abstractmethod
    def increments(self, party: Party) -> Plan:
        """What each successive offer adds, drawn from ``party.disclosable`` only."""

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class DeclaredStrategy(Strategy):
    """One more condition per offer, in declared order (reproduces the published runs)."""

    @property
    def name(self) -> str:
        return "declared"

    def increments(self, party: Party) -> Plan:
        return tuple([(c.term,) for c in party.disclosable])


@dataclass(frozen=True)
class MinimalStrategy(Strategy):
    """One more condition per offer, those with the highest own weight first.

    The paper's "minimalist strategy": prioritise the conditions that activate
    the dispositions with the highest grades. Weight is the party's own
    (``party.graded.weight``); ties keep the declared order.
    """

    @property
    def name(self) -> str:
        return "minimal"

    def increments(self, party: Party) -> Plan:
        weight = party.graded.weight
        ranked = sorted(party.disclosable, key=lambda c: -weight(c.term))  # stable: declared
        return tuple((c.term,) for c in ranked)


@dataclass(frozen=True)
class MaximalStrategy(Strategy):
    """Everything disclosable in a single offer (no offer at all if nothing is)."""

    @property
    def name(self) -> str:
        return "maximal"

    def increments(self, party: Party) -> Plan:
        terms = tuple(c.term for c in party.disclosable)
        return (terms,) if terms else ()


@dataclass(frozen=True)
class BatchStrategy(Strategy):
    """``size`` more conditions per offer in declared order (the last batch may be smaller)."""

    size: int

    def __post_init__(self) -> None:
        if not isinstance(self.size, int) or isinstance(self.size, bool) or self.size < 1:
            raise InputError(f"batch size must be a positive integer, got {self.size!r}",
                             term=str(self.size))

    @property
    def name(self) -> str:
        return f"batch:{self.size}"

    def increments(self, party: Party) -> Plan:
        terms = [c.term for c in party.disclosable]
        k = self.size
        return tuple(tuple(terms[i : i + k]) for i in range(0, len(terms), k))


@dataclass(frozen=True)
class DeadlineStrategy(Strategy):
    """Time-dependent negotiation with a deadline of ``rounds`` turns (the paper's discussion).

    Time is the turn number, so the engine stays free of clocks and a run is
    reproducible. The exact rule, applied by the negotiator on each turn
    ``t`` at which this party has to send something:

    * ``t > rounds``: the deadline has passed, so it quits (it may still
      *accept* the offer it has just received: that offer came in time);
    * ``t + 2 > rounds`` (its last turn before the deadline, since turns
      alternate): it concedes and discloses everything it has left in one
      offer, as the maximal strategy would;
    * otherwise it offers like ``declared`` (one more condition per offer), and
      sends the empty offer or quits exactly as without a deadline.

    So both parties get one maximal offer in before the deadline, and a
    negotiation that reaches it ends with no agreement after ``rounds + 1``
    turns.
    """

    rounds: int

    def __post_init__(self) -> None:
        if not isinstance(self.rounds, int) or isinstance(self.rounds, bool) or self.rounds < 1:
            raise InputError(f"deadline must be a positive number of turns, got {self.rounds!r}",
                             term=str(self.rounds))

    @property
    def deadline(self) -> int:  # type: ignore[override]  # a read-only property over the base field
        return self.rounds

    @property
    def name(self) -> str:
        return f"deadline:{self.rounds}"

    def increments(self, party: Party) -> Plan:
        return tuple([(c.term,) for c in party.disclosable])


_BUILT_IN = frozenset({DeclaredStrategy, MinimalStrategy, MaximalStrategy, BatchStrategy,
                       DeadlineStrategy})

_SIMPLE: dict[str, Strategy] = {
    "declared": DeclaredStrategy(),
    "minimal": MinimalStrategy(),
    "maximal": MaximalStrategy(),
}


DEFAULT_STRATEGY: Strategy = _SIMPLE["declared"]
"""The strategy a party uses when none is named: ``declared`` reproduces the published runs."""


def resolve_strategy(strategy: Strategy | str | None) -> Strategy:
    """``strategy`` itself, the strategy it names, or ``DEFAULT_STRATEGY`` for ``None``.

    The one place that decides what "no strategy given" means, for the in-memory
    ``negotiate``, the ``Negotiator`` and every layer above them.
    """
    if strategy is None:
        return DEFAULT_STRATEGY
    return strategy_from_name(strategy)


def strategy_from_name(name: Strategy | str) -> Strategy:
    """The strategy called ``name``: declared | minimal | maximal | batch:K | deadline:R.

    Case and surrounding spaces do not matter; a ``Strategy`` is returned as it
    is. Raises ``InputError`` naming the value and the valid choices.
    """
    if isinstance(name, Strategy):
        return name
    if not isinstance(name, str):
        raise InputError(f"not a strategy: {name!r} (a Strategy or a strategy name)")
    key = name.strip().lower()
    if key in _SIMPLE:
        return _SIMPLE[key]
    head, sep, arg = key.partition(":")
    if sep and head in ("batch", "deadline"):
        try:
            value = int(arg)
        except ValueError:
            value = 0
        if value >= 1:
            return BatchStrategy(value) if head == "batch" else DeadlineStrategy(value)
        raise InputError(
            f"strategy {name!r}: {head}:N needs a positive integer N, got {arg!r}; "
            f"valid strategies: {', '.join(STRATEGY_NAMES)}",
            term=name,
        )
    raise InputError(
        f"unknown strategy {name!r}; valid strategies: {', '.join(STRATEGY_NAMES)} "
        "(K, R positive integers)",
        term=name,
    )


def plan_for(strategy: Strategy, party: Party) -> Plan:
    """``strategy``'s increments for ``party``, checked once and cached on the party.

    The check is what guarantees the privacy and superset properties for every
    strategy, custom ones included: each increment is non-empty, holds only
    true disclosable conditions of the party, and no condition is disclosed
    twice. Raises ``ValueError`` naming the strategy and the term at fault.
    """
    return planned(strategy, party)[0]


def planned(strategy: Strategy, party: Party) -> tuple[Plan, tuple[int, ...]]:
    """The checked plan and the cumulative offer sizes, cached on the party."""
    try:
        cached = party._plans.get(strategy)
    except TypeError:  # an unhashable custom strategy: derive each time, do not cache
        cached, cacheable = None, False
    else:
        cacheable = True
    if cached is not None:
        return cached
    if type(strategy) in _BUILT_IN:
        # Built from party.disclosable, each condition once, by construction (and
        # property-tested): the check would only cost time on a robot's status change.
        plan = strategy.increments(party)
    else:
        plan = tuple([i if type(i) is tuple else tuple(i) for i in strategy.increments(party)])
        flat = [term for increment in plan for term in increment]
        allowed = party.disclosable_terms
        if not all(plan) or not allowed.issuperset(flat) or len(set(flat)) != len(flat):
            _explain_bad_plan(strategy, party, plan)
    sizes = []
    total = 0
    for increment in plan:
        total += len(increment)
        sizes.append(total)
    cached = (plan, tuple(sizes))
    if cacheable:
        party._plans[strategy] = cached
    return cached


def _explain_bad_plan(strategy: Strategy, party: Party, plan: Plan) -> None:
    allowed = party.disclosable_terms
    seen: set[str] = set()
    for increment in plan:
        if not increment:
            raise ValueError(f"strategy {strategy.name!r} produced an empty increment")
        for term in increment:
            if term not in allowed:
                raise ValueError(
                    f"strategy {strategy.name!r} would disclose {term!r}, which is not a "
                    f"true disclosable condition of {party.name!r}"
                )
            if term in seen:
                raise ValueError(f"strategy {strategy.name!r} discloses {term!r} twice")
            seen.add(term)
