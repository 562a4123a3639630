"""k-party negotiation for one contended resource: pairwise negotiations, one ranked order.

The paper negotiates between two robots. With k robots at one elevator every
pair of them runs exactly the paper's bilateral protocol (``Negotiator``),
and a documented policy combines the k(k-1)/2 pairwise outcomes into one total
order of access (docs/multilateral.md):

* **Precedence.** In each pair, the winner of an agreement precedes the loser
  (an *ethical* edge). Without agreement the hard-ethics fallback, first come
  first served, decides the pair: the earlier arrival precedes, ties broken by
  name (a *first-come* edge). So every pair has exactly one edge: the result
  is a tournament.
* **Ranked pairs** (Tideman) with two tiers: the ethical edges are locked
  first, then the first-come ones; within a tier, edges are taken in the order
  of the winner's arrival, then its name, then the loser's arrival and name.
  An edge that would close a cycle with the edges already locked is
  *overruled* (not locked), and the reason names the path that overrules it.
  On a tournament the locked edges always imply a unique total order.
* For k = 2 this is the bilateral outcome itself: the one pair's
  ``NegotiationResult`` (winner, rounds, transcript) is kept unchanged, and the
  order is winner then loser, or first come first served without agreement.

Why ranked pairs rather than a queue: pairwise results need not be
transitive (A beats B, B beats C, C beats A). A queue cannot express that;
ranked pairs resolves it with the outcome bits alone, so resolving a cycle
discloses nothing beyond the pairwise negotiations. The price of the design
is elsewhere: each robot negotiates with k-1 peers and may disclose its
conditions to each of them (``disclosures``).

Everything here is pure and deterministic: the starter of each pair is an
input (a ``starters`` rule, or ``rng`` for the fair draw), arrival times are
inputs, and ``rank`` is a pure function of the outcome bits, the arrival
times and the names, so every robot that holds the same pairwise outcomes
computes the same order.

Privacy: each pairwise negotiation is the bilateral machine, which forgets
the peer's terms when it ends; the ranked order and its reasons use only who
won each pair, how (agreement or first come) and in how many rounds, never a
condition. ``explanation`` adds the bilateral explanations of each pair, which
exist only in-process, where both parties are local (as with ``negotiate``).
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from functools import cached_property
from itertools import combinations

from robethichor._errors import InputError
from robethichor._json import JsonObject

from ._explain import ordinal
from ._messages import Kind
from ._negotiate import NegotiationResult, negotiate
from ._party import Party
from ._strategies import Strategy

__all__ = [
    "STARTER_RULES",
    "Basis",
    "MultilateralResult",
    "PairOutcome",
    "Place",
    "negotiate_multilateral",
    "pair_bound",
    "places_for",
    "rank",
]

#: How the starter of each pair is chosen: the earlier arrival, the later one, a fair draw.
STARTER_RULES = ("first", "last", "random")


class Basis(StrEnum):
    """Why one robot precedes another in a pair."""

    AGREEMENT = "agreement"
    FIRST_COME = "first-come"


@dataclass(frozen=True, slots=True)
class PairOutcome:
    """The outcome bits of one pair, all that ``rank`` needs and all a robot shares.

    ``first`` precedes ``second``; ``basis`` says whether by agreement (the
    loser accepted ``first``'s offer) or by first come first served.
    """

    first: str
    second: str
    basis: Basis
    rounds: int
    starter: str

    def as_json(self) -> JsonObject:
        return {"first": self.first, "second": self.second, "basis": str(self.basis),
                "rounds": self.rounds, "starter": self.starter}


@dataclass(frozen=True, slots=True)
class Place:
    """One place of the order: who, and why there."""

    position: int
    name: str
    reason: str

    def as_json(self) -> JsonObject:
        return {"position": self.position, "name": self.name, "reason": self.reason}


def _key(arrivals: Mapping[str, float], name: str) -> tuple[float, str]:
    return (arrivals[name], name)


def _reaches(graph: dict[str, set[str]], source: str, target: str) -> list[str] | None:
    """A path source -> ... -> target in ``graph`` (deterministic DFS), or ``None``."""
    stack: list[tuple[str, list[str]]] = [(source, [source])]
    seen = {source}
    while stack:
        node, path = stack.pop()
        if node == target:
            return path
        for nxt in sorted(graph[node], reverse=True):
            if nxt not in seen:
                seen.add(nxt)
                stack.append((nxt, [*path, nxt]))
    return None


def rank(
    members: Iterable[str],
    arrivals: Mapping[str, float],
    outcomes: Iterable[PairOutcome],
) -> tuple[tuple[str, ...], tuple[tuple[PairOutcome, tuple[str, ...]], ...]]:
    """The total order of ``members`` by tiered ranked pairs, and the overruled edges.

    ``outcomes`` must hold exactly one ``PairOutcome`` per pair of members
    (others are ignored, so a robot can rank the live members only). Returns
    the order and, for each overruled edge, the locked path that overruled it.
    Pure: the same inputs give the same order on every robot.
    """
    names = sorted(set(members), key=lambda n: _key(arrivals, n))
    present = set(names)
    edges: dict[frozenset[str], PairOutcome] = {}
    for outcome in outcomes:
        if outcome.first in present and outcome.second in present:
            pair = frozenset((outcome.first, outcome.second))
            if len(pair) != 2 or pair in edges:
                raise InputError(f"two outcomes for the pair {sorted(pair)}")
            edges[pair] = outcome
    missing = [(a, b) for a, b in combinations(names, 2) if frozenset((a, b)) not in edges]
    if missing:
        raise InputError(f"no outcome for the pair {missing[0][0]}-{missing[0][1]}")
    tier = {Basis.AGREEMENT: 0, Basis.FIRST_COME: 1}
    ordered = sorted(edges.values(), key=lambda e: (
        tier[e.basis], _key(arrivals, e.first), _key(arrivals, e.second)))
    graph: dict[str, set[str]] = {n: set() for n in names}
    overruled: list[tuple[PairOutcome, tuple[str, ...]]] = []
    for edge in ordered:
        path = _reaches(graph, edge.second, edge.first)
        if path is None:
            graph[edge.first].add(edge.second)
        else:
            overruled.append((edge, tuple(path)))
    # Topological order; on a tournament it is unique, the tie-break only makes that explicit.
    indegree = {n: 0 for n in names}
    for node in names:
        for nxt in graph[node]:
            indegree[nxt] += 1
    order: list[str] = []
    ready = [n for n in names if indegree[n] == 0]
    while ready:
        ready.sort(key=lambda n: _key(arrivals, n))
        node = ready.pop(0)
        order.append(node)
        for nxt in graph[node]:
            indegree[nxt] -= 1
            if indegree[nxt] == 0:
                ready.append(nxt)
    return tuple(order), tuple(overruled)


def pair_bound(a: Party, b: Party, strategy: Strategy | str | None = None) -> int:
    """Most turns one pairwise negotiation can take: 2 * max(|O_a|, |O_b|) + 2 (SEMANTICS.md).

    The whole k-party negotiation therefore ends within the sum of this bound
    over its k(k-1)/2 pairs, and ``rank`` adds no turn.
    """
    from ._strategies import plan_for, resolve_strategy

    chosen = resolve_strategy(strategy)
    return 2 * max(len(plan_for(chosen, a)), len(plan_for(chosen, b))) + 2


@dataclass(frozen=True)
class MultilateralResult:
    """How k robots were ordered for one resource, and why.

    ``order`` lists the names first to last; ``places`` gives the reason for
    each place; ``outcomes`` the outcome bits of every pair; ``overruled`` the
    edges a cycle overruled, each with the path that overruled it; ``pairs``
    the full bilateral result of each pair (in-process only: it holds both
    transcripts). ``disclosures[name]`` is how many conditions that robot
    disclosed, summed over its peers.
    """

    names: tuple[str, ...]
    arrivals: tuple[float, ...]
    order: tuple[str, ...]
    places: tuple[Place, ...]
    outcomes: tuple[PairOutcome, ...]
    overruled: tuple[tuple[PairOutcome, tuple[str, ...]], ...]
    pairs: tuple[tuple[tuple[int, int], NegotiationResult], ...]
    policy: str = "ranked-pairs"

    @property
    def cyclic(self) -> bool:
        """Whether the pairwise results contain a cycle (some edge was overruled)."""
        return bool(self.overruled)

    @property
    def rounds(self) -> int:
        """Turns over all pairwise negotiations."""
        return sum(result.rounds for _, result in self.pairs)

    @cached_property
    def disclosures(self) -> dict[str, int]:
        """Conditions each robot disclosed, summed over its k-1 pairwise negotiations."""
        counts = dict.fromkeys(self.names, 0)
        for (i, j), result in self.pairs:
            for index, name in ((i, self.names[i]), (j, self.names[j])):
                own = result.names[0 if index == i else 1]
                sizes = [e.offer_size for e in result.transcript
                         if e.sender == own and e.kind is Kind.OFFER]
                counts[name] += max(sizes, default=0)
        return counts

    @cached_property
    def explanation(self) -> str:
        """The order's reasons, then each pair's bilateral explanation (both are local)."""
        lines = [f"{ordinal(p.position)}: {p.name}: {p.reason}" for p in self.places]
        for (i, j), result in self.pairs:
            lines.append(f"{self.names[i]} vs {self.names[j]}: {result.explanation}")
        return "\n".join(lines)

    def as_json(self) -> JsonObject:
        return {
            "policy": self.policy,
            "parties": list(self.names),
            "arrivals": list(self.arrivals),
            "order": list(self.order),
            "places": [p.as_json() for p in self.places],
            "cyclic": self.cyclic,
            "overruled": [{"edge": e.as_json(), "by": list(path)} for e, path in self.overruled],
            "rounds": self.rounds,
            "disclosures": self.disclosures,
            "pairs": [{"parties": [self.names[i], self.names[j]], **result.as_json()}
                      for (i, j), result in self.pairs],
            "explanation": self.explanation,
        }


def _starter_of(rule: str | Mapping[tuple[int, int], int], i: int, j: int,
                arrivals: Sequence[float], names: Sequence[str], rng: random.Random) -> int:
    """The index (i or j) of the robot that sends the first offer in pair (i, j)."""
    if isinstance(rule, Mapping):
        chosen = rule.get((i, j))
        if chosen not in (i, j):
            raise InputError(f"starters must name {i} or {j} for the pair ({i}, {j}), "
                             f"got {chosen!r}")
        return chosen
    earlier = i if (arrivals[i], names[i]) < (arrivals[j], names[j]) else j
    if rule == "first":
        return earlier
    if rule == "last":
        return j if earlier == i else i
    return rng.choice((i, j))


def _rounds(n: int) -> str:
    return "1 round" if n == 1 else f"{n} rounds"


def places_for(
    order: Sequence[str], outcomes: Iterable[PairOutcome],
    overruled: Sequence[tuple[PairOutcome, tuple[str, ...]]],
) -> tuple[Place, ...]:
    """The reason for each place, from the outcome bits only (no condition is named)."""
    outcomes = list(outcomes)
    lost = {(e.first, e.second): path for e, path in overruled}
    places = []
    for position, name in enumerate(order, start=1):
        bits: list[str] = []
        for basis, how in ((Basis.AGREEMENT, "by agreement"),
                           (Basis.FIRST_COME, "by first come (no agreement)")):
            beaten = [f"{e.second} ({_rounds(e.rounds)})" for e in outcomes
                      if e.first == name and e.basis is basis and (e.first, e.second) not in lost]
            if beaten:
                bits.append(f"precedes {', '.join(beaten)} {how}")
        for basis, how in ((Basis.AGREEMENT, "by agreement"), (Basis.FIRST_COME, "by first come")):
            above = [e.first for e in outcomes
                     if e.second == name and e.basis is basis and (e.first, e.second) not in lost]
            if above:
                bits.append(f"follows {', '.join(above)} {how}")
        for e, path in overruled:
            cycle = " > ".join(path)
            if e.first == name:
                bits.append(f"its {e.basis} over {e.second} is overruled by the stronger "
                            f"chain {cycle}")
            elif e.second == name:
                bits.append(f"goes before {e.first} despite {e.first}'s {e.basis}, by the "
                            f"stronger chain {cycle}")
        if not bits:
            bits.append("the only robot")
        places.append(Place(position, name, "; ".join(bits) + "."))
    return tuple(places)


def negotiate_multilateral(
    parties: Sequence[Party],
    *,
    arrivals: Sequence[float] | None = None,
    starters: str | Mapping[tuple[int, int], int] = "first",
    strategy: Strategy | str | None = None,
    rng: random.Random | None = None,
) -> MultilateralResult:
    """Order ``parties`` (k >= 2, all local) for one resource; see the module docstring.

    ``arrivals`` are the robots' arrival times (default: the order given, the
    first party arrived first). ``starters`` is ``first`` (the earlier arrival
    of each pair sends the first offer), ``last``, ``random`` (a fair draw with
    ``rng``) or a mapping from a pair of indices (i, j), i < j, to the index of
    its starter. For k = 2, ``{(0, 1): 0}`` is ``negotiate(..., starter=1)``.
    """
    k = len(parties)
    if k < 2:
        raise InputError(f"a multilateral negotiation needs at least 2 parties, got {k}")
    if isinstance(starters, str) and starters not in STARTER_RULES:
        raise InputError(f"starters must be one of {', '.join(STARTER_RULES)}, "
                         f"got {starters!r}", term=starters)
    names = [p.name for p in parties]
    if len(set(names)) != k:
        names = [f"{n} ({i})" for i, n in enumerate(names, start=1)]
    if arrivals is None:
        times = tuple(float(i) for i in range(k))
    else:
        times = tuple(float(a) for a in arrivals)
        if len(times) != k:
            raise InputError(f"arrivals must hold {k} times, got {len(times)}")
    rng = rng if rng is not None else random.Random()
    arrival_of = dict(zip(names, times, strict=True))
    pairs: list[tuple[tuple[int, int], NegotiationResult]] = []
    outcomes: list[PairOutcome] = []
    for i, j in combinations(range(k), 2):
        s = _starter_of(starters, i, j, times, names, rng)
        result = negotiate(parties[i], parties[j], starter=1 if s == i else 2, strategy=strategy)
        pairs.append(((i, j), result))
        if result.winner is not None:
            winner, loser = (names[i], names[j]) if result.winner == 1 else (names[j], names[i])
            basis = Basis.AGREEMENT
        else:
            winner, loser = sorted((names[i], names[j]), key=lambda n: _key(arrival_of, n))
            basis = Basis.FIRST_COME
        outcomes.append(PairOutcome(winner, loser, basis, result.rounds, names[s]))
    order, overruled = rank(names, arrival_of, outcomes)
    return MultilateralResult(
        names=tuple(names),
        arrivals=times,
        order=order,
        places=places_for(order, outcomes, overruled),
        outcomes=tuple(outcomes),
        overruled=overruled,
        pairs=tuple(pairs),
    )
