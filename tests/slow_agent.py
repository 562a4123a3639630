"""``python tests/slow_agent.py DELAY agent ...``: the ``robethichor`` CLI with a slow engine.

Test scaffolding for the fault tests (``test_agent_faults.py``), kept out of
the package: each message this process's negotiation engine receives waits
``DELAY`` seconds before it is handled. That simulates a slow robot, and makes
a negotiation between two parties of 100 conditions last a few seconds, long
enough to kill or freeze a peer at a known turn. Only this subprocess is
patched; the agents it is compared with run the real CLI.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from robethichor.cli import run
from robethichor.negotiation import Negotiator


def slow_engine(delay: float) -> None:
    """Make every ``Negotiator.receive`` in this process wait ``delay`` seconds first."""
    receive = Negotiator.receive

    def slow_receive(self: Negotiator, message: Any) -> Any:
        time.sleep(delay)
        return receive(self, message)

    Negotiator.receive = slow_receive  # type: ignore[method-assign]


if __name__ == "__main__":
    slow_engine(float(sys.argv[1]))
    sys.argv = ["robethichor", *sys.argv[2:]]
    run()
