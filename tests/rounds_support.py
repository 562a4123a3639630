"""Helpers for the k-party round tests: a router, a resource's controller, fleet hosts."""

from __future__ import annotations

import contextlib
import json
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

from agent_support import REPLICATION, free_port

from robethichor.fleet import ResourceNode, open_router
from robethichor.negotiation import GrantConfig, Party, negotiate_multilateral
from robethichor.ontology import Situation, load_context, load_domain, load_profile, load_status
from robethichor.transport import Identity, TrustStore, new_identity


@contextlib.contextmanager
def keys(names: list[str]) -> Iterator[tuple[Path, dict[str, Path]]]:
    """A key per name (``robethichor identity new``) and a trust folder of all of them."""
    folder = Path(tempfile.mkdtemp(prefix="robethichor-rounds-"))
    try:
        trust = folder / "trust"
        trust.mkdir()
        found = {}
        for name in names:
            key, public = new_identity(name, folder / "keys")
            shutil.copy(public, trust / public.name)
            found[name] = key
        yield trust, found
    finally:
        shutil.rmtree(folder, ignore_errors=True)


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


LIFT = "lift-1"


def robot(letter: str) -> str:
    return f"robot-{letter.lower()}"


def persona_documents(letter: str, context: str = "airport") -> dict[str, str]:
    """A bundled persona's documents, as a fleet spec names them."""
    persona = REPLICATION / "personas" / letter
    return {"profile": str(persona / "ethic_profiles.ttl"),
            "status": str(persona / f"user_status_{context}.ttl"),
            "context": str(REPLICATION / context / "context.ttl")}


def multilateral_order(names: list[str], letters: dict[str, str]) -> list[str]:
    """``robethichor negotiate``'s order for these robots' airport personas, in this arrival
    order (the same loading and ``negotiate_multilateral`` the command runs)."""
    domain = load_domain(None)
    context = load_context(REPLICATION / "airport" / "context.ttl", domain=domain)
    parties = []
    for name in names:
        persona = REPLICATION / "personas" / letters[name]
        situation = Situation(
            domain, profile=load_profile(persona / "ethic_profiles.ttl", domain=domain),
            status=load_status(persona / "user_status_airport.ttl", domain=domain),
            context=context)
        parties.append(Party(name, situation.graded_set(), situation.conditions))
    return list(negotiate_multilateral(parties, starters="first").order)


def overlaps(intervals: list[tuple[float, float]]) -> int:
    """How many intervals start before the one before them ended."""
    ordered = sorted(intervals)
    return sum(1 for a, b in zip(ordered, ordered[1:], strict=False) if b[0] < a[1])


class Fleet:
    """A ``robethichor fleet SPEC --start-on-stdin`` subprocess (stopped by ``stop``)."""

    def __init__(self, spec: Path, endpoints: list[str], *, timeout: float, out: Path) -> None:
        self.out = out
        self.process = subprocess.Popen(
            [sys.executable, "-m", "robethichor", "fleet", str(spec),
             *[p for e in endpoints for p in ("--connect", e)], "--timeout", str(timeout),
             "--out", str(out), "--start-on-stdin"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.errors: list[str] = []
        self._ready = threading.Event()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self.errors.append(line)
            if line.startswith("fleet ready"):
                self._ready.set()
        self._ready.set()  # it ended: wait_ready says so

    def wait_ready(self, timeout: float) -> None:
        if not self._ready.wait(timeout) or self.process.poll() is not None:
            raise AssertionError("fleet not ready:\n" + "".join(self.errors[-30:]))

    def go(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write("\n")
        self.process.stdin.flush()

    def result(self, timeout: float) -> dict:
        self.process.wait(timeout)
        assert self.process.returncode == 0, "".join(self.errors[-30:])
        return json.loads(self.out.read_text())

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)


def write_spec(path: Path, trust: Path, robots: list[dict]) -> Path:
    path.write_text(json.dumps({"trust": str(trust), "robots": robots}))
    return path
