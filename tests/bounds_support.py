"""A real connector for the bounds tests: uvicorn on 127.0.0.1 in a thread, the app mounted.

The agent has no network (``NoNetwork``); the server is the connector as
``robethichor agent`` serves it (``create_app`` with RobEthiApp mounted, the
connector's ``server_limits``), so deadlines, caps and error answers are the
real ones.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import httpx
import uvicorn
from agent_support import READY_S, NoNetwork

TOKEN = "b" * 32


@dataclass
class Served:
    url: str
    port: int
    agent: Any
    app: Any = None  # the connector (create_app's answer), for its open-body count

    def api(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=30,
                            headers={"Authorization": "Bearer " + TOKEN})

    def paired(self) -> tuple[httpx.Client, str]:
        """A browser-like client paired through ``GET /pairing``, and its CSRF token."""
        with self.api() as api:
            link = api.get("/pairing").json()["url"]
        code = link.rsplit("code=", 1)[1]
        browser = httpx.Client(base_url=self.url, timeout=30)
        answer = browser.post("/app/pair", data={"code": code})
        assert answer.status_code == 303, answer.text
        page = browser.get("/app/profile").text
        csrf = re.search(r'name="csrf" value="([^"]+)"', page)
        assert csrf is not None, page[:500]
        return browser, csrf.group(1)


@contextmanager
def connector(name: str = "bounds", **config: Any) -> Iterator[Served]:
    from robethichor.agent import Agent, create_app
    from robethichor.agent._connector import server_limits
    from robethichor.app import include_app
    from robethichor.ontology import load_domain

    agent = Agent(name=name, domain=load_domain(), transport=NoNetwork())
    app = create_app(agent, token=TOKEN, mounts=[include_app])
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning",
                                           lifespan="off", **server_limits(), **config))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + READY_S
        while not server.started:
            assert time.monotonic() < deadline and thread.is_alive(), "server did not start"
            time.sleep(0.01)
        port = server.servers[0].sockets[0].getsockname()[1]
        yield Served(f"http://127.0.0.1:{port}", port, agent, app)
    finally:
        server.should_exit = True
        thread.join(10)
        agent.close()
