"""A k-party round in the records: the pair's co-signed outcome and the resource's signed grant.

Two ``robethichor agent`` processes (personas A and B at the airport) join a
``lift`` resource's round through a Zenoh router on 127.0.0.1 (the resource's
controller in this process). Afterwards each robot's records file holds the
pair's negotiation with its outcome co-signed by both robots, and a ``round``
record per hold carrying the resource's grant frame as it arrived, signed by
the resource; ``audit verify`` checks all of it, and a grant the robot itself
changed (re-signing its whole chain) fails it.
"""

from __future__ import annotations

import subprocess
import threading

import pytest
from agent_support import READY_S, configure, wait_for
from rounds_support import keys, loopback_resource, robot, router

from robethichor.agent import AgentProcess
from robethichor.audit import RecordStore, read_file
from robethichor.transport import Identity

pytestmark = [pytest.mark.network, pytest.mark.slow,
              pytest.mark.filterwarnings("ignore::DeprecationWarning")]

LIFT = "lift"


def verify(capsys: pytest.CaptureFixture[str], path, trust) -> subprocess.CompletedProcess[str]:
    """``robethichor audit verify``, the command's own code in this process (the records
    files are what is checked, not the command's process: no interpreter to start)."""
    from robethichor.cli import main  # here: collecting the module need not import the CLI

    argv = ["audit", "verify", str(path), "--trust", str(trust)]
    capsys.readouterr()
    code = main(argv)
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(argv, code, captured.out, captured.err)


def test_a_round_keeps_the_pairs_cosigned_outcome_and_the_resources_grant(tmp_path,
                                                                         capsys) -> None:
    letters = ["A", "B"]
    names = [robot(x) for x in letters]
    with keys([*names, LIFT]) as (trust, found), router() as endpoint, \
            loopback_resource(LIFT, found[LIFT], trust, endpoint, window=0.8, lease=60.0):
        agents = [AgentProcess(name, connect=[endpoint], identity=found[name], trust=trust,
                               ready_timeout=None, args=["--log-level", "warning"])
                  for name in names]
        try:
            for agent, letter in zip(agents, letters, strict=True):
                agent.wait_ready(READY_S)
                configure(agent, letter, "airport")
            answers: dict[str, dict] = {}

            def join(agent: AgentProcess) -> None:
                answers[agent.name] = agent.expect(agent.http().post(
                    "/negotiations", json={"resource": LIFT, "timeout": 30}))

            threads = [threading.Thread(target=join, args=(a,), daemon=True) for a in agents]
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join(60)
            order = answers[names[0]]["order"]
            by_name = {a.name: a for a in agents}
            for name in order:  # each in turn holds, then releases
                agent = by_name[name]
                wait_for(lambda a=agent: a.expect(a.http().get("/health"))["holding"],
                         timeout=20, what=f"{name}'s grant")
                agent.expect(agent.http().post(f"/resources/{LIFT}/release"))
            files = {a.name: found[a.name].parent / f"{a.name}.records.sqlite" for a in agents}

            def kinds(name: str) -> list[str]:
                return [link.kind for link in read_file(files[name])[1]]

            for name in names:
                wait_for(lambda n=name: "outcome" in kinds(n) and kinds(n).count("round") >= 2,
                         timeout=30, what=f"{name}'s co-signed pair and its holds")
                checked = verify(capsys, files[name], trust)
                assert checked.returncode == 0, checked.stderr + checked.stdout
            pair = [{link.session: link.body for link in read_file(files[n])[1]
                     if link.kind == "outcome"} for n in names]
            assert pair[0] == pair[1] and len(pair[0]) == 1  # the pair's one statement, twice
            holder = order[0]
            rounds = [link for link in read_file(files[holder])[1] if link.kind == "round"]
            assert all("grant" in link.data() for link in rounds)
        finally:
            for agent in agents:
                agent.stop(grace=10)
        # The holder itself, with its own key, rewrites its chain with a changed grant:
        # every link and its signatures verify, the resource's signature does not.
        rebuilt = RecordStore(tmp_path / "rebuilt.sqlite", robot=holder,
                              sign=Identity.load(found[holder], name=holder).sign)
        changed = None
        for link in read_file(files[holder])[1]:
            data = link.data()
            if link.kind == "round" and changed is None:
                grant = data["grant"]
                data["grant"] = grant[:-2] + ("00" if grant[-2:] != "00" else "01")
                changed = link.seq
            rebuilt.append(link.kind, data, session=link.session)
        rebuilt.close()
        checked = verify(capsys, tmp_path / "rebuilt.sqlite", trust)
        assert checked.returncode == 1
        assert f"record {changed}: the resource's grant does not verify" in checked.stderr
