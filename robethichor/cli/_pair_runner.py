"""The ``Runner`` of ``experiment replicate|scalability --transport zenoh``: two agents.

The harness where the experiments meet the agents, so it sits in the CLI, above
both (the experiments do not import agents, nor the agents the experiments):
each run is an ``experiments.RunOutcome``, the one type of a run's outcome,
measured on two ``robethichor agent`` processes (``agent.AgentProcess``):

* each run installs the two parties on the two agents (``PUT /party``; an
  agent started with ``--experiments`` accepts a precomputed party, since the
  experiments derive every graded set before the first run) — a party that is
  already installed is not sent again;
* the starter is drawn fairly by the handshake, which no side can steer. A run
  whose draw picked the other starter is discarded and repeated, so outcomes
  and rounds are those of the requested starter (each attempt succeeds with
  probability 1/2; at most ``MAX_DRAWS`` attempts);
* ``seconds`` is the initiator's time from the negotiation request to its
  outcome, handshake included, measured inside the agent (not the HTTP call).
"""

from __future__ import annotations

import atexit
import threading
from collections.abc import Sequence
from pathlib import Path

from robethichor._errors import RuntimeFailure
from robethichor.agent import AgentProcess, party_to_json, spawn_pair
from robethichor.experiments import RunOutcome
from robethichor.negotiation import Party

__all__ = ["MAX_DRAWS", "PairRunner", "pair_runner"]

#: Attempts before a run gives up getting the requested starter (2**-40 odds).
MAX_DRAWS = 40


class PairRunner:
    """The ``Runner`` for ``--transport zenoh``: two agent processes negotiate each run.

    A context manager: entering starts the two agent processes (so they boot
    while the experiment loads its files) and the first run waits for them;
    leaving stops them. Not entered, the agents start on the first run and stop
    at ``close()`` or at interpreter exit.

    Both agents load ``domain`` (the experiment's domain files; none: the
    bundled ontologies) and check every party installed over ``PUT /party``
    against it, so a party the experiment derived from another vocabulary is
    refused rather than negotiated.
    """

    names = ("party-x", "party-y")

    def __init__(self, *, strategy: str = "declared", seed: int | None = None,
                 timeout: float = 30.0, domain: Sequence[Path] = ()) -> None:
        self.strategy = strategy
        self.domain = tuple(domain)
        self.seed = seed  # the handshake draws the starter; see the module docstring
        self.timeout = timeout
        self._pair: tuple[AgentProcess, AgentProcess] | None = None
        self._booting: threading.Thread | None = None
        self._boot_error: BaseException | None = None
        self._installed: list[Party | None] = [None, None]
        atexit.register(self.close)

    def __enter__(self) -> PairRunner:
        def boot() -> None:
            try:
                self._agents()
            except BaseException as error:  # re-raised by the first run
                self._boot_error = error

        self._booting = threading.Thread(target=boot, name="pair-runner-boot", daemon=True)
        self._booting.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def close(self) -> None:
        if self._booting is not None:
            self._booting.join(60)
            self._booting = None
        pair, self._pair = self._pair, None
        if pair is not None:
            for agent in pair:
                agent.stop()

    def _agents(self) -> tuple[AgentProcess, AgentProcess]:
        if self._pair is None:
            self._pair = spawn_pair(
                self.names,
                args=["--experiments", "--strategy", self.strategy,
                      *[part for path in self.domain for part in ("--domain", str(path))],
                      "--timeout", str(self.timeout), "--log-level", "warning"],
            )
            self._installed = [None, None]
        return self._pair

    def _install(self, index: int, agent: AgentProcess, party: Party) -> None:
        if self._installed[index] is party:
            return
        agent.expect(agent.http().put("/party", content=party_to_json(party),
                                      headers={"Content-Type": "application/json"}))
        self._installed[index] = party

    def __call__(self, party_x: Party, party_y: Party, starter: int) -> RunOutcome:
        if starter not in (1, 2):
            raise ValueError(f"starter must be 1 or 2, got {starter!r}")
        if self._booting is not None:
            self._booting.join(60)
            self._booting = None
            if self._boot_error is not None:
                raise self._boot_error
        x, y = self._agents()
        self._install(0, x, party_x)
        self._install(1, y, party_y)
        wanted = self.names[starter - 1]
        for _ in range(MAX_DRAWS):
            record = x.expect(x.http().post("/negotiations", json={
                "peer": y.name, "strategy": self.strategy, "timeout": self.timeout,
            }))
            if record["outcome"] is None:
                raise RuntimeFailure(
                    f"zenoh run did not finish: {record['reason']} after {record['rounds']} rounds"
                )
            if record["starter"] != wanted:
                continue
            winner = {"winner": 1, "loser": 2}.get(record["outcome"])
            return RunOutcome(winner, int(record["rounds"]), float(record["seconds"]))
        raise RuntimeFailure(f"the handshake never drew {wanted} as starter in {MAX_DRAWS} tries")


def pair_runner(*, strategy: str = "declared", seed: int | None = None,
                domain: Sequence[Path] = ()) -> PairRunner:
    """The per-run callable ``(party_x, party_y, starter) -> RunOutcome`` over Zenoh."""
    return PairRunner(strategy=strategy, seed=seed, domain=domain)
