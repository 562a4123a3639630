"""The negotiation protocol as a pure, deterministic state machine.

* ``Party`` — one side: its name, its ``GradedSet`` and its true conditions;
* ``Strategy`` / ``strategy_from_name`` — how offers are built (declared,
  minimal, maximal, batch:K, deadline:R); ``resolve_strategy`` and
  ``DEFAULT_STRATEGY`` (declared), the one meaning of "no strategy given";
* ``Negotiator`` — one party's state machine: ``start``, ``receive``,
  ``expects``, ``abort``; no I/O, threads, clock or randomness inside; it
  raises ``ProtocolError`` for a message it does not expect;
* ``Message`` / ``Kind`` / ``Outcome`` — what crosses the wire and how it
  ends; ``TranscriptEntry`` / ``Reply`` — one turn of a record and what its
  receiver did next; ``Decision`` — proceed or wait, the one definition the
  transport and agent layers use too;
* ``negotiate`` — two local parties in one call, with an in-memory transport,
  returning a ``NegotiationResult`` with transcript and explanation
  (``explain``); ``explain_one_side`` — a robot's one-sided explanation,
  written from its own transcript (the Negotiation Manager's records);
* ``negotiate_multilateral`` — k >= 2 local parties: every pair runs the
  bilateral protocol and tiered ranked pairs (``rank``) combines the outcomes
  into one order of access (docs/multilateral.md);
* ``ResourceController`` — the resource's pure controller: it fixes each
  round's roster, takes the losers' signed concessions, ranks the order and
  grants one holder at a time with a lease and a fencing number; ``Lessee``
  is the robot's side of it; ``Request`` / ``Roster`` / ``Accept`` /
  ``Agreement`` / ``Done`` / ``Order`` / ``Grant`` / ``Release`` are the statements
  (``robethichor.transport`` signs them; docs/fleet.md);
* ``run_pair`` / ``InMemoryChannel`` / ``run_channel`` — the in-memory
  transport itself, reusable by fault-injection tests.
"""

from ._explain import explain, explain_one_side, ordinal
from ._grants import (
    GRANT_TRANSITIONS,
    ROUND_TRANSITIONS,
    GrantConfig,
    GrantPhase,
    Lessee,
    Persist,
    ResourceController,
    RoundPhase,
    Send,
    decide_pairs,
)
from ._memory import InMemoryChannel, Tamper, run_channel, run_pair
from ._messages import Decision, Kind, Message, Outcome, Reply, Role
from ._multilateral import (
    STARTER_RULES,
    Basis,
    MultilateralResult,
    PairOutcome,
    Place,
    negotiate_multilateral,
    pair_bound,
    places_for,
    rank,
)
from ._negotiate import NegotiationResult, negotiate
from ._party import Party
from ._protocol import Negotiator, ProtocolError, TranscriptEntry
from ._statements import (
    Accept,
    Agreement,
    Done,
    Grant,
    Order,
    Release,
    Request,
    Roster,
    Statement,
    signers,
)
from ._strategies import (
    DEFAULT_STRATEGY,
    STRATEGY_NAMES,
    BatchStrategy,
    DeadlineStrategy,
    DeclaredStrategy,
    MaximalStrategy,
    MinimalStrategy,
    Strategy,
    plan_for,
    resolve_strategy,
    strategy_from_name,
)
from ._understood import understood_text

__all__ = [
    "GRANT_TRANSITIONS",
    "ROUND_TRANSITIONS",
    "Accept",
    "Agreement",
    "Done",
    "Grant",
    "GrantConfig",
    "GrantPhase",
    "Lessee",
    "Order",
    "Persist",
    "Release",
    "Request",
    "ResourceController",
    "Roster",
    "RoundPhase",
    "Send",
    "Statement",
    "decide_pairs",
    "places_for",
    "signers",
    "DEFAULT_STRATEGY",
    "STARTER_RULES",
    "STRATEGY_NAMES",
    "Basis",
    "BatchStrategy",
    "DeadlineStrategy",
    "DeclaredStrategy",
    "Decision",
    "InMemoryChannel",
    "Kind",
    "MaximalStrategy",
    "Message",
    "MultilateralResult",
    "MinimalStrategy",
    "NegotiationResult",
    "Negotiator",
    "Outcome",
    "PairOutcome",
    "Party",
    "Place",
    "ProtocolError",
    "Reply",
    "Role",
    "Strategy",
    "Tamper",
    "TranscriptEntry",
    "explain",
    "explain_one_side",
    "negotiate",
    "negotiate_multilateral",
    "ordinal",
    "pair_bound",
    "plan_for",
    "rank",
    "resolve_strategy",
    "run_channel",
    "run_pair",
    "strategy_from_name",
    "understood_text",
]
