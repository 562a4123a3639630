"""How one experiment run is carried out: the pluggable per-run function.

The experiments only decide *which* pairs negotiate and who starts; *how* two
parties negotiate is a ``Runner``: in memory here (both parties in this
process, the protocol's state machine driven directly), over Zenoh in
``robethichor.agent`` (two agents exchanging real messages). Either way a run
reports the winner, the rounds and the wall time from the negotiation request
to its outcome, which is what the paper measured: files are loaded and graded
sets derived before the clock starts, as a robot does at the context change.
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple, Protocol, runtime_checkable

from robethichor._errors import InputError
from robethichor.negotiation import Party, negotiate, strategy_from_name

__all__ = ["MemoryRunner", "RunOutcome", "Runner", "TRANSPORTS", "runner_for_transport"]

#: The values ``--transport`` accepts.
TRANSPORTS = ("memory", "zenoh")


class RunOutcome(NamedTuple):
    """What one run reports: winner 1 or 2 (``None``: no agreement), rounds, seconds."""

    winner: int | None
    rounds: int
    seconds: float


@runtime_checkable
class Runner(Protocol):
    """Negotiate ``party_x`` (party 1) against ``party_y`` (party 2), ``starter`` (1|2) first."""

    def __call__(self, party_x: Party, party_y: Party, starter: int) -> RunOutcome: ...


class MemoryRunner:
    """Both parties in this process: ``negotiate`` timed with ``time.perf_counter``.

    The strategy is resolved once, so a bad name fails before the first run,
    not in the middle of an experiment.
    """

    def __init__(self, *, strategy: str = "declared", seed: int | None = None) -> None:
        self._strategy = strategy_from_name(strategy)
        self._rng = random.Random(seed)

    def __call__(self, party_x: Party, party_y: Party, starter: int) -> RunOutcome:
        begin = time.perf_counter()
        result = negotiate(party_x, party_y, starter=starter, strategy=self._strategy,
                           rng=self._rng)
        seconds = time.perf_counter() - begin
        return RunOutcome(result.winner, result.rounds, seconds)


def runner_for_transport(
    transport: str,
    *,
    strategy: str = "declared",
    seed: int | None = None,
    pair_runner: Callable[..., Runner] | None = None,
    domain: Sequence[Path] | None = None,
) -> Runner:
    """The runner for ``--transport``: ``memory`` or ``zenoh``.

    ``zenoh`` asks ``pair_runner(strategy=..., seed=...)`` for a runner (it may
    also be a context manager, entered by the caller). The experiments sit
    beside the agent layer, not above it: the caller (the CLI) passes
    ``robethichor.cli._pair_runner.pair_runner``; without one, this says so instead of
    failing deep in an experiment. ``domain`` is the experiment's domain files
    (``None``: the bundled ontologies): the agents load it and check every
    party they are given against it.
    """
    if transport == "memory":
        return MemoryRunner(strategy=strategy, seed=seed)
    if transport == "zenoh":
        if pair_runner is None:
            raise InputError(
                "the zenoh transport is not available here (no agent pair runner was "
                "given); use --transport memory",
                term="zenoh",
            )
        strategy_from_name(strategy)  # a bad name fails here, before any agent starts
        return pair_runner(strategy=strategy, seed=seed, domain=tuple(domain or ()))
    raise InputError(f"unknown transport {transport!r}: choose one of {', '.join(TRANSPORTS)}",
                     term=transport)
