"""The negotiation protocol as a pure, deterministic state machine.

* ``Party`` — one side: its name, its ``GradedSet`` and its true conditions;
* ``Strategy`` / ``strategy_from_name`` — how offers are built (declared,
  minimal, maximal, batch:K, deadline:R);
* ``Negotiator`` — one party's state machine: ``start``, ``receive``,
  ``expects``; no I/O, threads, clock or randomness inside;
* ``negotiate`` — two local parties in one call, with an in-memory transport,
  returning a ``NegotiationResult`` with transcript and explanation;
* ``run_pair`` / ``InMemoryChannel`` / ``run_channel`` — the in-memory
  transport itself, reusable by fault-injection tests.
"""

from ._explain import explain, ordinal
from ._memory import InMemoryChannel, Tamper, run_channel, run_pair
from ._messages import Decision, Kind, Message, Outcome, Role
from ._negotiate import NegotiationResult, negotiate
from ._party import Party
from ._protocol import Negotiator, ProtocolError, TranscriptEntry
from ._strategies import (
    STRATEGY_NAMES,
    BatchStrategy,
    DeadlineStrategy,
    DeclaredStrategy,
    MaximalStrategy,
    MinimalStrategy,
    Strategy,
    plan_for,
    strategy_from_name,
)

__all__ = [
    "STRATEGY_NAMES",
    "BatchStrategy",
    "DeadlineStrategy",
    "DeclaredStrategy",
    "Decision",
    "InMemoryChannel",
    "Kind",
    "MaximalStrategy",
    "Message",
    "MinimalStrategy",
    "NegotiationResult",
    "Negotiator",
    "Outcome",
    "Party",
    "ProtocolError",
    "Role",
    "Strategy",
    "Tamper",
    "TranscriptEntry",
    "explain",
    "negotiate",
    "ordinal",
    "plan_for",
    "run_channel",
    "run_pair",
    "strategy_from_name",
]
