"""The connector of a real agent under a flood of idle connections.

Two helper processes open 1,500 TCP connections each to the agent's HTTP port
and send nothing: six times the 512 idle connections the connector keeps
(it closes the oldest), so the suite stays quick. A real client still gets its
answer, and the flood writes almost nothing to the log. (With 2 x 10,000
connections, the same check took 25 s to open them on the loaded 2-core test
machine and the health request was then answered in 22 ms.)
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
from agent_support import single_agent

pytestmark = [pytest.mark.network, pytest.mark.slow]

HOLDER = textwrap.dedent("""
    import socket, sys
    port, count = int(sys.argv[1]), int(sys.argv[2])
    held = []
    for _ in range(count):
        s = socket.socket()
        s.setblocking(False)
        try:
            s.connect(("127.0.0.1", port))
        except BlockingIOError:
            pass
        held.append(s)
    print("holding", len(held), flush=True)
    sys.stdin.read()
""")


CONNECTIONS = 1500


def test_thousands_of_idle_connections_leave_the_connector_reachable():
    with single_agent("robot-load") as agent:
        port = int(agent.url.rsplit(":", 1)[1])
        log_before = len(agent.log_text())
        holders = [subprocess.Popen([sys.executable, "-c", HOLDER, str(port), str(CONNECTIONS)],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                   for _ in range(2)]
        try:
            for holder in holders:
                assert holder.stdout.readline().startswith(f"holding {CONNECTIONS}")
            health = agent.expect(agent.http().get("/health"))
            assert health["status"] == "ok" and health["authenticated"] is True
            assert agent.expect(agent.http().get("/negotiations"))["negotiations"] == []
        finally:
            for holder in holders:
                holder.stdin.close()
                try:
                    holder.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    holder.kill()
                    holder.wait(timeout=10)
        assert agent.alive()
        assert len(agent.log_text()) - log_before < 20_000  # no line per connection
