"""Agent processes on loopback: spawning them and talking to them over HTTP.

``AgentProcess`` starts ``python -m robethichor agent`` as a subprocess on
127.0.0.1 with free ports, waits (bounded) for its readiness line, and stops
it (SIGTERM, then SIGKILL after a grace period). ``spawn_pair`` starts two
agents, the second connected to the first over Zenoh, with throwaway
identities that trust each other (made in a private temporary folder that
goes with the agents).

Ctrl-C: creating an agent (its folder and its process) and stopping it are
done with SIGINT deferred, and an agent that fails half-way through its start
is stopped before the error propagates, so an interrupt at any moment leaves
neither a process nor a folder behind. The CLI's demo and Zenoh experiments
(``cli/_demo``, ``cli/_pair_runner``), the app's demo and the tests use them:
this is the client of the agent's own process (``_process``), so it ships with
the agent. ``load_persona`` gives a running robot a bundled persona, as the
companion app would.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import httpx

from robethichor._errors import RuntimeFailure
from robethichor._resources import data_dir
from robethichor.transport import new_identity

__all__ = [
    "PROGRAM", "AgentProcess", "free_port", "interrupts_deferred", "load_persona", "spawn_pair",
    "throwaway_identities", "wait_peers",
]



def free_port() -> int:
    """A TCP port that was free on 127.0.0.1 a moment ago (the kernel's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


_DEFERRING = threading.local()


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold SIGINT back for the block, then raise ``KeyboardInterrupt`` if one came.

    Nested blocks hold it until the outermost ends. Only in the main thread
    (where Python handles signals); elsewhere a no-op.
    """
    if threading.current_thread() is not threading.main_thread() or getattr(
        _DEFERRING, "active", False
    ):
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    _DEFERRING.active = True
    try:
        yield
    finally:
        _DEFERRING.active = False
        signal.signal(signal.SIGINT, previous)
    if caught and previous is not signal.SIG_IGN:
        raise KeyboardInterrupt


def throwaway_identities(names: Sequence[str]) -> tuple[Path, dict[str, Path]]:
    """A private folder with a key for each name and a ``trust`` folder of all of them."""
    folder = Path(tempfile.mkdtemp(prefix="robethichor-keys-"))
    try:
        trust = folder / "trust"
        trust.mkdir()
        keys = {}
        for name in names:
            key, public = new_identity(name, folder / name)
            shutil.copy(public, trust / public.name)
            keys[name] = key
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return trust, keys


#: How an agent subprocess runs the command line: this interpreter, ``-m robethichor``.
PROGRAM = (sys.executable, "-m", "robethichor")


class AgentProcess:
    """One ``robethichor agent`` subprocess on loopback, and an HTTP client for it.

    ``identity``/``trust`` are passed on as ``--identity``/``--trust``; without
    them (and without ``insecure``) the agent gets a throwaway identity that
    trusts only itself. ``program`` is the command that runs the CLI (default
    ``python -m robethichor``; the fault tests pass a wrapper that slows the
    engine down, which is why such scaffolding need not ship in the agent).
    """

    def __init__(
        self,
        name: str,
        *,
        connect: Sequence[str] = (),
        args: Sequence[str] = (),
        ready_timeout: float | None = 120.0,
        workdir: Path | None = None,
        keep_files: bool = False,
        identity: Path | None = None,
        trust: Path | None = None,
        insecure: bool = False,
        program: Sequence[str] = PROGRAM,
    ) -> None:
        """Start the agent; wait for it unless ``ready_timeout`` is None (then ``wait_ready``)."""
        self.name = name
        self.program = tuple(program)
        self._keep = keep_files or workdir is not None
        self.process: subprocess.Popen[bytes] | None = None
        self.client: httpx.Client | None = None
        self._log: Any = None
        self._dir: Path | None = None
        self._also_remove: list[Path] = []
        try:
            with interrupts_deferred():
                self._launch(name, connect=connect, args=args, workdir=workdir,
                             identity=identity, trust=trust, insecure=insecure)
            if ready_timeout is not None:
                self.wait_ready(ready_timeout)
        except BaseException:
            self.stop()
            raise

    def _launch(self, name: str, *, connect: Sequence[str], args: Sequence[str],
                workdir: Path | None, identity: Path | None, trust: Path | None,
                insecure: bool) -> None:
        self._dir = Path(workdir or tempfile.mkdtemp(prefix=f"robethichor-{name}-"))
        if identity is None and not insecure:
            # Outside the agent's TMPDIR, which tests inspect for stray files.
            trust, keys = throwaway_identities([name])
            self._also_remove.append(trust.parent)
            identity = keys[name]
        self.identity, self.trust = identity, trust  # to restart this robot as itself
        security = ["--insecure"] if insecure else [
            "--identity", str(identity), "--trust", str(trust)]
        self.token = secrets.token_urlsafe(24)
        self.token_file = self._dir / f"{name}.token"
        fd = os.open(self.token_file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            out.write(self.token)
        self.zenoh_port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.zenoh_port}"
        self.log_path = self._dir / f"{name}.log"
        command = [
            *self.program, "agent",
            "--name", name,
            "--http", "127.0.0.1:0",
            "--listen", self.endpoint,
            "--token-file", str(self.token_file),
            *security,
            *[part for peer in connect for part in ("--connect", peer)],
            *args,
        ]
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in stop()
        # The agent's own temporary files go to our folder, which stop() removes even
        # when the agent could not clean up (killed).
        env = {**os.environ, "TMPDIR": str(self._dir)}
        self.process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=self._log, stdin=subprocess.DEVNULL, env=env,
        )
        self.ready: dict[str, Any] = {}
        self.url = ""

    def wait_ready(self, timeout: float) -> None:
        """Wait (bounded) for the readiness line; stop the agent and raise if it does not come."""
        try:
            self._wait_ready(timeout)
        except BaseException:
            self.stop()
            raise

    def _wait_ready(self, timeout: float) -> None:
        lines: queue.Queue[bytes] = queue.Queue()
        process = self._running()
        stdout = process.stdout
        assert stdout is not None  # Popen(stdout=PIPE) in _launch

        def pump() -> None:
            for line in stdout:
                lines.put(line)
            lines.put(b"")

        threading.Thread(target=pump, name=f"stdout-{self.name}", daemon=True).start()
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise RuntimeFailure(f"agent {self.name} not ready after {timeout:g} s"
                                     f"{self._tail()}")
            try:
                line = lines.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            if not line:
                process.wait(timeout=5)
                raise RuntimeFailure(
                    f"agent {self.name} exited with code {process.returncode} before it "
                    f"was ready{self._tail()}"
                )
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if isinstance(event, dict) and event.get("event") == "ready":
                self.ready = event
                self.url = str(event["http"])
                self.client = httpx.Client(
                    base_url=self.url, timeout=httpx.Timeout(60.0, connect=5.0),
                    headers={"Authorization": f"Bearer {self.token}"},
                )
                return

    def _tail(self, size: int = 2000) -> str:
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return f"; its log ends with:\n{text[-size:]}" if text else ""

    def _running(self) -> subprocess.Popen[bytes]:
        if self.process is None:
            raise RuntimeFailure(f"agent {self.name} was never started")
        return self.process

    @property
    def pid(self) -> int:
        return self._running().pid

    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    # -- HTTP -----------------------------------------------------------------------------

    def http(self) -> httpx.Client:
        if self.client is None:
            raise RuntimeFailure(f"agent {self.name} is not running")
        return self.client

    def put_file(self, route: str, path: Path | str) -> httpx.Response:
        """``PUT`` (``POST`` for observations) a document with the media type of its suffix."""
        path = Path(path)
        media = {".ttl": "text/turtle", ".jsonld": "application/ld+json",
                 ".json": "application/json"}.get(path.suffix.lower(), "text/turtle")
        method = "POST" if route.strip("/") == "observations" else "PUT"
        return self.http().request(method, route, content=path.read_bytes(),
                                   headers={"Content-Type": media})

    def log_text(self) -> str:
        """The agent's stderr so far (its log)."""
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def expect(self, response: httpx.Response, status: int = 200,
               ) -> dict[str, Any]:  # Any: response.json(), which its callers index by key
        """The JSON body of ``response``; ``RuntimeFailure`` when its status is not ``status``."""
        if response.status_code != status:
            tail = self._tail() if response.status_code >= 500 else ""
            raise RuntimeFailure(
                f"agent {self.name}: {response.request.method} {response.request.url.path} "
                f"answered {response.status_code}: {response.text[:2000]}{tail}"
            )
        body: dict[str, Any] = response.json()
        return body

    # -- stopping -------------------------------------------------------------------------

    def stop(self, *, grace: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after ``grace`` seconds; returns the exit code.

        Safe to call more than once and on a half-started agent; SIGINT waits
        until it is done.
        """
        with interrupts_deferred():
            return self._stop(grace)

    def _stop(self, grace: float) -> int | None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.process is not None and self.process.poll() is None:
            try:
                os.kill(self.process.pid, signal.SIGCONT)  # a frozen agent cannot stop itself
                self.process.terminate()
                self.process.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=grace)
            except ProcessLookupError:
                pass
        if self._log is not None and not self._log.closed:
            self._log.close()
        if not self._keep and self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
        for extra in self._also_remove:
            shutil.rmtree(extra, ignore_errors=True)
        return None if self.process is None else self.process.returncode


def spawn_pair(
    names: tuple[str, str] = ("robot-a", "robot-b"),
    *,
    args: Sequence[str] = (),
    ready_timeout: float = 120.0,
    insecure: bool = False,
    program: Sequence[str] = PROGRAM,
    second_args: Sequence[str] | None = None,
) -> tuple[AgentProcess, AgentProcess]:
    """Two agents on loopback, the second connected to the first over Zenoh.

    ``second_args`` (default: ``args``) lets the second robot differ, such as
    robots that speak different vocabularies (docs/interop.md).

    Both start at once (the first one's endpoint is chosen before it starts);
    returns when both are ready and see each other's liveliness. Unless
    ``insecure``, each gets a throwaway identity and trusts the other's; the
    keys' folder is removed when the first agent stops. ``ready_timeout`` bounds the
    wait for a hung start, not a slow one: an agent loading a domain took about 10 s
    on a 2-core machine at load 10-17, and 30 s failed the experiments' Zenoh runner
    there, so the default is 120 s.
    """
    first: AgentProcess | None = None
    second: AgentProcess | None = None
    keys_folder: Path | None = None
    try:
        with interrupts_deferred():
            if insecure:
                trust, keys = None, dict[str, Path]()
            else:
                trust, keys = throwaway_identities(names)
                keys_folder = trust.parent
        first = AgentProcess(names[0], args=args, ready_timeout=None, identity=keys.get(names[0]),
                             trust=trust, insecure=insecure, program=program)
        if keys_folder is not None:
            first._also_remove.append(keys_folder)
            keys_folder = None
        second = AgentProcess(names[1], connect=[first.endpoint],
                              args=args if second_args is None else second_args,
                              ready_timeout=None, identity=keys.get(names[1]), trust=trust,
                              insecure=insecure, program=program)
        first.wait_ready(ready_timeout)
        second.wait_ready(ready_timeout)
        wait_peers(first, second, timeout=ready_timeout)
    except BaseException:
        with interrupts_deferred():
            for agent in (first, second):
                if agent is not None:
                    agent.stop()
            if keys_folder is not None:
                shutil.rmtree(keys_folder, ignore_errors=True)
        raise
    return first, second


def wait_peers(a: AgentProcess, b: AgentProcess, *, timeout: float = 10.0) -> None:
    """Wait (bounded) until each agent sees the other on Zenoh, per ``GET /health``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(
            other.name in agent.http().get("/health").json().get("peers", [])
            for agent, other in ((a, b), (b, a))
        ):
            return
        time.sleep(0.05)
    raise RuntimeFailure(f"agents {a.name} and {b.name} did not see each other in {timeout} s"
                         f"\n{a.name}{a._tail()}\n{b.name}{b._tail()}")


def load_persona(agent: AgentProcess, persona: str, context: str) -> None:
    """Give a running robot a bundled persona's profile and status, and a context.

    ``persona`` is a replication persona (``A`` is Alice, ``B`` Bob) and
    ``context`` a scenario folder (``airport``, ``hospital``): what ``demo
    --app`` starts the two robots with, so "Negotiate now" works at once.
    """
    replication = data_dir("examples") / "replication"
    folder = replication / "personas" / persona
    agent.expect(agent.put_file("/profile", folder / "ethic_profiles.ttl"))
    agent.expect(agent.put_file("/status", folder / f"user_status_{context}.ttl"))
    agent.expect(agent.put_file("/context", replication / context / "context.ttl"))
