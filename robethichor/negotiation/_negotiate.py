"""``negotiate``: two local parties, one call, a result with transcript and explanation.

Both parties are in this process (experiments, tests, the CLI), so the result
may merge both parties' own records into the full transcript: who disclosed
what, and what the receiver made of it. The transcript and the explanation are
built on first access, not during the run, so timing a negotiation times the
protocol (the paper's "from the negotiation request to its outcome").
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from robethichor._errors import InputError
from robethichor._json import JsonObject

from ._explain import explain
from ._memory import run_pair
from ._messages import Kind, Message, Outcome, Reply
from ._party import Party
from ._protocol import REPLY_TO, Negotiator, Received, TranscriptEntry
from ._strategies import Strategy, resolve_strategy
from ._understood import understood

__all__ = ["NegotiationResult", "negotiate"]


@dataclass(frozen=True)
class NegotiationResult:
    """How a negotiation between party 1 and party 2 ended, and why.

    ``winner`` is 1 or 2 (the sender of the accepted offer) or ``None`` with no
    agreement, when the hard-ethics fallback decides. ``outcomes`` holds each
    party's own outcome. ``names`` are the parties' names as the transcript
    shows them (suffixed with their number when both have the same name).
    ``transcript`` and ``explanation`` are computed on first access.
    """

    agreement: bool
    winner: int | None
    rounds: int
    starter: int
    outcomes: tuple[Outcome, Outcome]
    names: tuple[str, str]
    strategies: tuple[str, str]
    _machines: tuple[Negotiator, Negotiator] = field(repr=False, compare=False)

    @property
    def parties(self) -> tuple[Party, Party]:
        return (self._machines[0].party, self._machines[1].party)

    @cached_property
    def transcript(self) -> tuple[TranscriptEntry, ...]:
        """Every turn, with the sender's disclosures and the receiver's utility and decision."""
        return merge_transcript(self._machines, self.names)

    @cached_property
    def explanation(self) -> str:
        m1, m2 = self._machines
        return explain(self, m1.party, m2.party)

    def as_json(self) -> dict[str, Any]:  # Any: its callers (CLI, app) index it by key
        return {
            "agreement": self.agreement,
            "winner": self.winner,
            "rounds": self.rounds,
            "starter": self.starter,
            "parties": list(self.names),
            "strategies": list(self.strategies),
            "outcomes": [str(o) for o in self.outcomes],
            "transcript": [entry.as_json() for entry in self.transcript],
            "explanation": self.explanation,
            "translations": self.translations,
        }

    @property
    def translations(self) -> list[JsonObject]:
        """Each term a party read in its own vocabulary or did not understand (docs/interop.md).

        ``robot`` is the receiver (1 or 2); ``understood_as`` is ``None`` for
        a term not understood (it weighed 0).
        """
        found = understood(self.transcript, self.parties, self.names)
        return [{"robot": r + 1, **u.as_json()} for r, u in found]


def negotiate(
    party1: Party,
    party2: Party,
    *,
    starter: int | None = None,
    strategy: Strategy | str | None = None,
    strategies: tuple[Strategy | str, Strategy | str] | None = None,
    rng: random.Random | None = None,
) -> NegotiationResult:
    """Negotiate ``party1`` against ``party2`` in memory.

    ``starter`` 1 or 2 fixes who sends the first offer; ``None`` draws it
    fairly with ``rng`` (a fresh ``random.Random()`` if ``None``), since the
    published system draws it and on some pairs it decides the outcome. One
    ``strategy`` applies to both parties; ``strategies`` gives each its own.
    """
    if strategy is not None and strategies is not None:
        raise InputError("give either strategy or strategies, not both")
    if strategies is not None:
        if len(strategies) != 2:
            raise InputError(f"strategies must hold two strategies, got {len(strategies)}")
        s1, s2 = resolve_strategy(strategies[0]), resolve_strategy(strategies[1])
    else:
        s1 = s2 = resolve_strategy(strategy)
    if starter is None:
        starter = (rng if rng is not None else random.Random()).choice((1, 2))
    elif starter not in (1, 2) or isinstance(starter, bool):
        raise InputError(f"starter must be 1 or 2, got {starter!r}", term=str(starter))
    names = (party1.name, party2.name)
    if names[0] == names[1]:
        names = (f"{names[0]} (1)", f"{names[1]} (2)")
    m1 = Negotiator(party1, strategy=s1, starts=starter == 1, peer=names[1])
    m2 = Negotiator(party2, strategy=s2, starts=starter == 2, peer=names[0])
    rounds = run_pair(m1, m2, starter=starter)
    o1, o2 = m1.outcome, m2.outcome
    assert o1 is not None and o2 is not None
    winner = 1 if o1 is Outcome.WINNER else 2 if o2 is Outcome.WINNER else None
    return NegotiationResult(
        agreement=winner is not None,
        winner=winner,
        rounds=rounds,
        starter=starter,
        outcomes=(o1, o2),
        names=names,
        strategies=(s1.name, s2.name),
        _machines=(m1, m2),
    )


def merge_transcript(
    machines: tuple[Negotiator, Negotiator], names: tuple[str, str]
) -> tuple[TranscriptEntry, ...]:
    """The full transcript from both parties' own records (both are local).

    Both logs hold one item per message in turn order (the sender's own
    ``Message``, the receiver's stripped record), so they line up index by
    index.
    """
    log1, log2 = machines[0].log, machines[1].log
    known = (machines[1].party.graded.weights, machines[0].party.graded.weights)
    last = min(len(log1), len(log2)) - 1
    entries = []
    for i in range(last + 1):
        item1, item2 = log1[i], log2[i]
        if isinstance(item1, Message) and isinstance(item2, Received):
            s, message, record = 0, item1, item2
        elif isinstance(item2, Message) and isinstance(item1, Received):
            s, message, record = 1, item2, item1
        else:
            raise AssertionError(f"the two logs do not line up at turn {i + 1}")
        if message.kind is Kind.ACCEPT:
            break
        decision = REPLY_TO[log1[i + 1].kind] if i < last else Reply.NONE
        weights = known[s]
        unknown = tuple(t for t in message.added if t not in weights)
        entries.append(TranscriptEntry(message.turn, names[s], message.kind, message.added,
                                       message.size, record.utility, decision, unknown))
    return tuple(entries)
