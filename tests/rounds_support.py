"""Helpers for the k-party round tests: a router and a resource's controller on loopback."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from agent_support import free_port

from robethichor.fleet import ResourceNode, open_router
from robethichor.negotiation import GrantConfig
from robethichor.transport import Identity, TrustStore


@contextlib.contextmanager
def router() -> Iterator[str]:
    """A Zenoh router on a free loopback port; yields its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = open_router([endpoint])
    try:
        yield endpoint
    finally:
        session.close()


@contextlib.contextmanager
def loopback_resource(name: str, key: Path, trust: Path, endpoint: str, *,
                      window: float = 0.4, lease: float = 2.0, decide: float = 5.0,
                      ) -> Iterator[ResourceNode]:
    """``robethichor resource``'s controller in this process, its state next to its key.

    A fresh state file: it grants at once (without one it would wait a lease).
    """
    config = GrantConfig(window=window, lease=lease, decide=decide)
    node = ResourceNode(name, Identity.load(key, name=name), TrustStore.load(trust),
                        [endpoint], config=config, state=key.parent / f"{name}.sqlite")
    with node:
        yield node
