"""``experiment replicate|scalability --transport zenoh``: two agent processes, same results.

Each experiment runs twice through the real command line, in memory and over
Zenoh (two ``robethichor agent`` subprocesses started by the runner), and the
outcomes and round counts of every run must be equal, run by run and starter
by starter. Nothing is running before and the runner stops its agents.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from robethichor.cli._pair_runner import pair_runner
from robethichor.experiments import (
    MemoryRunner,
    find_scalability,
    runner_for_transport,
    scalability,
)

pytestmark = [pytest.mark.network, pytest.mark.slow]  # agent processes over Zenoh

SCALABILITY = Path(__file__).parent.parent / "data" / "replication" / "scalability"


def _experiments(*commands: tuple[str, ...], timeout: float = 600) -> list[dict]:
    """Run the commands at the same time; their JSON outputs, in order.

    ``timeout`` bounds a hang; the agents' own start is bounded at 120 s (spawn_pair).
    """
    processes = [
        subprocess.Popen([sys.executable, "-m", "robethichor", "experiment", *args, "--json"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for args in commands
    ]
    outputs = []
    try:
        for process in processes:
            out, err = process.communicate(timeout=timeout)
            assert process.returncode == 0, err[-3000:]
            outputs.append(json.loads(out))
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait(timeout=10)
    return outputs


def _key(run: dict) -> tuple:
    return (tuple(run["users"]), run["starter"], run["winner"], run.get("winner_party"),
            run["rounds"])


def test_replicate_over_zenoh_equals_the_in_memory_run():
    memory, zenoh = _experiments(("replicate", "--context", "airport"),
                                 ("replicate", "--context", "airport", "--transport", "zenoh"))
    assert len(memory["runs"]) == len(zenoh["runs"]) == 90  # 45 pairs, both starters
    assert [_key(r) for r in zenoh["runs"]] == [_key(r) for r in memory["runs"]]
    assert zenoh["summary"]["agreements"] == memory["summary"]["agreements"]
    # Both starters really ran over the wire: each pair appears once per starter.
    starters = {(tuple(r["users"]), r["starter"]) for r in zenoh["runs"]}
    assert len(starters) == 90
    assert all(r["seconds"] > 0 for r in zenoh["runs"])


class _Both:
    """Runs every experiment run in memory and over Zenoh, on the very same parties."""

    def __init__(self, zenoh_runner) -> None:
        self.memory = MemoryRunner()
        self.zenoh = zenoh_runner
        self.pairs: list[tuple] = []

    def __call__(self, party_x, party_y, starter):
        memory = self.memory(party_x, party_y, starter)
        zenoh = self.zenoh(party_x, party_y, starter)
        self.pairs.append((memory, zenoh))
        return zenoh


def test_scalability_configuration_over_zenoh_equals_the_in_memory_run():
    # The same runner ``experiment scalability --transport zenoh`` uses, driven through
    # the experiment itself, so the grid's files are loaded once for both transports.
    domain = find_scalability(SCALABILITY).domain  # the agents check parties against it
    with runner_for_transport("zenoh", pair_runner=pair_runner, domain=domain) as zenoh_runner:
        both = _Both(zenoh_runner)
        result = scalability(SCALABILITY, dispositions=[25], percents=[50], runner=both)
    assert len(both.pairs) == len(result.runs) == 100  # 10 x 10 ordered pairs
    for memory, zenoh in both.pairs:
        assert (zenoh.winner, zenoh.rounds) == (memory.winner, memory.rounds)
    assert all(run.seconds > 0 for run in result.runs)
