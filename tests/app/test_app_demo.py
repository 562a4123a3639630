"""``robethichor demo --app``: two robots with their apps, two pairing URLs, Ctrl-C stops both."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from agent_support import READY_S

pytestmark = [pytest.mark.slow, pytest.mark.network]


def test_demo_app_prints_two_working_pairing_urls_and_stops_on_ctrl_c():
    process = subprocess.Popen(
        [sys.executable, "-m", "robethichor", "demo", "--app"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, text=True,
        start_new_session=True)  # its own process group: the finally can stop the robots too
    try:
        urls: dict[str, str] = {}
        fresh: dict[str, tuple[str, str]] = {}
        printed = []
        deadline = time.monotonic() + READY_S
        assert process.stdout is not None
        while len(fresh) < 2 and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            printed.append(line)
            found = re.match(r"(Alice|Bob) \((robot-[ab])\): (http://127\.0\.0\.1:\d+/app/pair"
                             r"\?code=\S+)$", line.strip())
            if found:
                urls[found.group(1)] = found.group(3)
            how = re.match(r'a fresh link for (Alice|Bob): curl -s -H "Authorization: Bearer '
                           r'\$\(cat (\S+)\)" (http://127\.0\.0\.1:\d+)/pairing$', line.strip())
            if how:
                fresh[how.group(1)] = (how.group(2), how.group(3))
        assert set(urls) == {"Alice", "Bob"}, urls
        assert set(fresh) == {"Alice", "Bob"}, printed
        assert any("at the airport with Alice's and Bob's profiles" in p for p in printed)
        assert urls["Alice"].split("/app/")[0] != urls["Bob"].split("/app/")[0]
        for url in urls.values():  # each link pairs a browser with its robot
            base, code = url.split("/app/pair?code=")
            with httpx.Client(base_url=base, timeout=10) as client:
                assert client.post("/app/pair", data={"code": code}).status_code == 303
                home = client.get("/app/")
                assert home.status_code == 200 and "Your robot" in home.text
        # The printed way to a fresh link works (a used link does not), and the
        # personas' data is loaded: Alice's robot negotiates with Bob's at once.
        token_file, base = fresh["Alice"]
        token = Path(token_file).read_text().strip()
        with httpx.Client(base_url=base, timeout=30,
                          headers={"Authorization": f"Bearer {token}"}) as api:
            link = api.get("/pairing").json()["url"]
            assert link != urls["Alice"] and link.startswith(base + "/app/pair?code=")
            active = api.get("/profile/active").json()
            assert active["missing"] == [] and active["active"]["context_profile"]
            record = api.post("/negotiations", json={"peer": "robot-b"}).json()
            assert record["reason"] != "refused" and record["refusal"] is None, record
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=30) == 0
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)  # the demo and both of its agents
            process.wait(timeout=10)
