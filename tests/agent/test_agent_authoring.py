"""An agent as a domain author meets it: unreachable peers, stdout, the domain's own rules.

One real agent process on 127.0.0.1 with kernel-chosen ports, bounded in time
and stopped in ``finally``.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
from pathlib import Path

import httpx
import pytest
from agent_support import first_line, free_port

from robethichor._resources import data_dir

CAMPUS = data_dir("examples") / "campus"

pytestmark = [pytest.mark.network, pytest.mark.slow]



def test_unreachable_peer_rules_option_and_clean_stdout(tmp_path: Path) -> None:
    # The campus domain without its re:rules declaration: the rule comes from --rules.
    domain = tmp_path / "campus.ttl"
    domain.write_text((CAMPUS / "campus.ttl").read_text().replace(
        "skos:definition \"Robots that share", "rdfs:comment \"no rules declared\" ;\n"
        "    skos:definition \"Robots that share").replace("re:rules <rules/> .", "."))
    assert "re:rules" not in domain.read_text()
    token = secrets.token_urlsafe(24)
    token_file = tmp_path / "a.token"
    token_file.write_text(token)
    token_file.chmod(0o600)
    process = subprocess.Popen(
        [sys.executable, "-m", "robethichor", "agent", "--name", "robot-dana",
         "--http", "127.0.0.1:0", "--listen", f"tcp/127.0.0.1:{free_port()}",
         "--token-file", str(token_file), "--domain", str(domain),
         "--rules", str(CAMPUS / "rules"),
         "--insecure",  # one agent, no peer: the identity is not what this test is about
         "--timeout", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
        env={**os.environ, "TMPDIR": str(tmp_path)},
    )
    try:
        ready = json.loads(first_line(process, what="the agent"))
        assert ready["event"] == "ready"
        headers = {"Authorization": f"Bearer {token}"}
        with httpx.Client(base_url=ready["http"], headers=headers, timeout=30) as client:
            users = CAMPUS / "users"
            for route, path in (("/profile", users / "dana_profile.ttl"),
                                ("/status", users / "dana_status.ttl"),
                                ("/context", CAMPUS / "context.ttl")):
                response = client.put(route, content=path.read_bytes(),
                                      headers={"Content-Type": "text/turtle"})
                assert response.status_code == 200, response.text
            # The domain's own rule, given with --rules, runs in the agent.
            response = client.post("/observations",
                                   content=(CAMPUS / "observations.ttl").read_bytes(),
                                   headers={"Content-Type": "text/turtle"})
            assert any("late_for_exam" in i for i in response.json()["context"]["inferences"])
            response = client.post("/negotiations", json={"peer": "robot-nobody"})
            assert response.status_code == 504, response.text
            record = response.json()
            assert record["reason"] == "peer-unreachable"
            assert record["decision"] == "wait" and record["rounds"] == 0
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            out, err = process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            out, err = process.communicate(timeout=10)
    # stdout carried the ready line only: uvicorn's access log went to stderr.
    assert out.strip() == b""
    assert b"POST /negotiations" in err
