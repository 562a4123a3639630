"""The app's routes as the code declares them: module-level, and none open without a session.

Every route is read from the app's own ``APIRouter`` modules (each module
of the package with a ``router``), so a screen added later is checked
without being listed here, and each is asked for on a connector the app was
installed on, so a router left out of it fails too (404): only the pairing
page (``/app/pair``) answers a browser that is not paired; every other GET,
and every POST before its CSRF token is even read, answers with the 401
page. The routes are module-level functions of those modules, not closures
inside an install function (issue 19), so they can be read, imported and
tested on their own.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterator

import pytest
from agent_support import NoNetwork
from fastapi import APIRouter, FastAPI
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient

import robethichor.app
from robethichor.agent import Agent
from robethichor.app import include_app
from robethichor.ontology import load_domain

#: The pages a browser opens before it is paired: redeeming the pairing code.
OPEN = {"/app/pair"}


@pytest.fixture(scope="module")
def api() -> Iterator[FastAPI]:
    agent = Agent(name="robot-r", domain=load_domain(), transport=NoNetwork())
    served = FastAPI()
    try:
        include_app(served, agent, [])
        yield served
    finally:
        agent.close()


def _app_routes() -> list[tuple[str, APIRoute]]:
    """``(module, route)`` of every ``router`` in the app's modules (paths below ``/app``)."""
    found = []
    for info in pkgutil.iter_modules(robethichor.app.__path__):
        module = importlib.import_module(f"robethichor.app.{info.name}")
        router = getattr(module, "router", None)
        if isinstance(router, APIRouter):
            found += [(info.name, r) for r in router.routes if isinstance(r, APIRoute)]
    return found


def test_the_app_has_its_screens_as_routes() -> None:
    paths = {"/app" + r.path for _, r in _app_routes()}
    # A handful the user reaches from the menu: each is a route of some module.
    assert {"/app/", "/app/profile", "/app/status", "/app/trip", "/app/knows",
            "/app/negotiations", "/app/privacy", "/app/pair"} <= paths


def test_no_app_route_is_a_closure() -> None:
    closures = [f"{module}: {r.path} {r.endpoint.__qualname__}" for module, r in _app_routes()
                if "<locals>" in r.endpoint.__qualname__]
    assert closures == []


def test_every_app_route_but_pairing_answers_an_unpaired_browser_with_401(api: FastAPI) -> None:
    client = TestClient(api)
    answered = {}
    for _, route in _app_routes():
        path = "/app" + route.path
        if path in OPEN:
            continue
        for method in sorted(route.methods):
            answered[f"{method} {path}"] = client.request(method, path).status_code
    assert len(answered) >= 15  # every screen's GET and POST was tried
    assert {call: code for call, code in answered.items() if code != 401} == {}


def test_the_pairing_page_opens_without_a_session(api: FastAPI) -> None:
    # Not paired and no code: the page says the code is refused, with no 401.
    answer = TestClient(api).get("/app/pair")
    assert answer.status_code == 400
