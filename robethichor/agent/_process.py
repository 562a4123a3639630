"""The agent process: one robot's ``Agent``, served over REST and Zenoh.

``run_agent`` opens the Zenoh transport, builds the ``Agent``, starts uvicorn
with the connector, prints one readiness line on stdout and serves until
SIGINT or SIGTERM. What the connector carries beyond the agent's own routes
(the companion web app) is mounted by the caller (``mounts``, ``announce``):
the CLI, which sits above both, injects RobEthiApp, so the agent layer never
imports the app.

The readiness line is one JSON object, so scripts and tests can wait for it::

    {"event": "ready", "name": "alice", "http": "http://127.0.0.1:8000",
     "zenoh": {"listen": ["tcp/127.0.0.1:7447"], "connect": []},
     "token_file": "/tmp/robethichor-xyz/alice.token", "pid": 1234}
"""

from __future__ import annotations

import contextlib
import copy
import json
import logging
import os
import secrets
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import uvicorn
import uvicorn.config
from starlette.types import ASGIApp

from robethichor._errors import InputError
from robethichor.negotiation import strategy_from_name
from robethichor.ontology import (
    Domain,
    Translator,
    domain_with_rules,
    load_domain,
    load_mappings,
    reports_kept_on_disk,
)
from robethichor.transport import (
    Identity,
    Provider,
    SessionConfig,
    SessionResult,
    TrustStore,
    ZenohTransport,
    readable_by_others,
    zenoh_options_file,
)

from ._agent import Agent, AgentTransport
from ._connector import DEFAULT_MAX_BODY, Mount, RedactedAccessLog, create_app, server_limits
from ._grant_link import ZenohStatementLink
from ._records import AgentRecords, records_at

__all__ = ["AgentConfig", "Announce", "parse_http", "read_token", "run_agent"]

_log = logging.getLogger(__name__)

#: Text for the operator once the server listens, from the agent and its base URL
#: (the CLI passes RobEthiApp's pairing URL and QR code); it goes to stderr.
Announce = Callable[[Agent, str], str]


@dataclass(frozen=True)
class AgentConfig:
    """Everything ``robethichor agent`` is told on its command line."""

    name: str
    http_host: str = "127.0.0.1"
    http_port: int = 8000
    listen: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    connect: tuple[str, ...] = ()
    token_file: Path | None = None
    domain: tuple[Path, ...] = ()
    rules: tuple[Path, ...] = ()  # --rules DIR: the domain's own rule folders
    shapes: tuple[Path, ...] = ()  # --shapes FILE: added to the bundled shapes
    #: --mapping FILE: mapping sets the robot reads other vocabularies with (docs/interop.md)
    mappings: tuple[Path, ...] = ()
    require_active_profile: bool = False  # refuse (422) a change leaving no active profile
    timeout: float = 10.0
    strategy: str = "declared"
    max_body: int = DEFAULT_MAX_BODY
    experiments: bool = False
    zenoh_config: Path | None = None
    log_level: str = "info"
    identity: Path | None = None
    trust: Path | None = None
    insecure: bool = False
    #: --ros-compat: negotiate in RobEthiChor-ROS's unauthenticated protocol instead
    #: (the CLI injects that transport, see ``run_agent``'s ``open_transport``).
    ros_compat: bool = False
    #: --margin: how long before a grant's lease ends the robot stops using the resource
    margin: float = 0.2
    #: --records FILE: the records file (default: beside the identity, ``records_path``)
    records: Path | None = None
    #: --keep-records DAYS: the retention period (None: keep every record)
    keep_records: float | None = None


class ServedTransport(AgentTransport, Protocol):
    """What the process does with its transport besides the agent: serve it and close it."""

    def serve(self, provider: Provider, *,
              on_result: Callable[[SessionResult], None] | None = None) -> None: ...

    def close(self) -> None: ...


class PendingTransport(ServedTransport, Protocol):
    """A transport whose answers wait for a pending contention (RobEthiChor-ROS's)."""

    def serve(self, provider: Provider, *,
              on_result: Callable[[SessionResult], None] | None = None,
              pending: Callable[[str], bool] | None = None, timeout: float = 60.0) -> None: ...


#: Opens the agent's transport from its configuration and loaded domain, in place of the
#: authenticated Zenoh transport (the CLI passes RobEthiChor-ROS's for --ros-compat).
OpenTransport = Callable[[AgentConfig, Domain], PendingTransport]


def parse_http(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for IPv6) as a pair; ``InputError`` when malformed."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise InputError(f"--http expects HOST:PORT, got {text!r}", term=text)
    return host.strip("[]"), int(port)


def read_token(path: Path | None, *, name: str) -> tuple[str, Path]:
    """The bearer token and the file it is in.

    With ``path`` the file must exist and hold a token (surrounding whitespace
    ignored). Without it a random token is generated and written to a new
    private file (mode 0600 in a 0700 folder), whose path the readiness line
    reports: the token itself is never printed.
    """
    if path is not None:
        try:
            token = path.read_text(encoding="utf-8").strip()
        except OSError as error:
            raise InputError(f"cannot read the token file: {error.strerror}", source=path) from None
        if len(token) < 16:
            raise InputError("the token file must hold a token of at least 16 characters",
                             source=path)
        return token, path
    folder = Path(tempfile.mkdtemp(prefix="robethichor-token-"))
    file = folder / f"{name}.token"
    token = secrets.token_urlsafe(32)
    fd = os.open(file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as out:
        out.write(token + "\n")
    return token, file


@contextlib.contextmanager
def _bearer_token(config: AgentConfig) -> Iterator[tuple[str, Path]]:
    """The agent's token while it runs; a token this agent made dies with it.

    A generated token's private folder is removed when the agent exits, however
    it exits: a stopped robot's bearer token has nothing left to open, and
    ``/tmp`` should not collect one folder per run. A ``--token-file`` is the
    operator's and stays.
    """
    token, path = read_token(config.token_file, name=config.name)
    try:
        yield token, path
    finally:
        if config.token_file is None:
            shutil.rmtree(path.parent, ignore_errors=True)


# -- the process ------------------------------------------------------------------------


def load_identity(config: AgentConfig) -> tuple[Identity | None, TrustStore | None]:
    """``(identity, trust store)`` from ``--identity``/``--trust``; ``(None, None)`` insecure.

    Without both, only ``--insecure`` lets the agent start. The identity must
    match the key the trust folder binds to this robot's name, if it has one,
    so a robot started with another robot's key fails at once, not at its
    first negotiation.
    """
    if config.ros_compat:
        if config.identity is not None or config.trust is not None or config.insecure:
            raise InputError("--ros-compat replaces the authenticated transport: it cannot be "
                             "combined with --identity, --trust or --insecure")
        return None, None
    if config.insecure:
        if config.identity is not None or config.trust is not None:
            raise InputError("--insecure cannot be combined with --identity or --trust")
        return None, None
    if config.identity is None or config.trust is None:
        raise InputError("the agent needs --identity FILE and --trust DIR (make them with "
                         "`robethichor identity new`), or --insecure to run unauthenticated")
    identity = Identity.load(config.identity, name=config.name)
    trust = TrustStore.load(config.trust)
    own = trust.keys(config.name)
    mine = identity.public.public_bytes_raw()
    if own and not any(key.public_bytes_raw() == mine for key in own):
        raise InputError(f"the trust folder binds another key to {config.name!r} than "
                         "the identity", source=config.identity)
    return identity, trust


def records_path(config: AgentConfig) -> Path | None:
    """Where the agent keeps its records: ``--records``, else its state folder.

    The state folder is the one holding the robot's identity (``NAME.key``,
    written 0700 by ``robethichor identity new``): the records go to
    ``NAME.records.sqlite`` beside it. An agent without an identity and
    without ``--records`` keeps them in memory only (``None``), and says so.
    """
    if config.records is not None:
        return config.records
    if config.identity is not None:
        return config.identity.parent / f"{config.name}.records.sqlite"
    return None


def open_records(config: AgentConfig, identity: Identity | None, trust: TrustStore | None,
                 transport: Any, domain: Domain) -> AgentRecords:
    """The agent's records file, and co-signing over ``transport`` when it has an identity."""
    return records_at(records_path(config), name=config.name,
                      ontologies=domain.ontology_versions, identity=identity, trust=trust,
                      transport=None if config.ros_compat else transport,
                      keep_days=config.keep_records)


def startup_warnings(config: AgentConfig, token_file: Path) -> list[str]:
    """What the operator must hear at start: insecure mode, exposed secrets."""
    found = []
    if config.ros_compat:
        found.append("--ros-compat: negotiating in RobEthiChor-ROS's protocol on "
                     "/negotiation_msgs, which is unauthenticated: any node on the ROS domain "
                     "can speak for a peer, and this robot proceeds when a peer accepts its offer "
                     "(the operator's choice; /health shows \"protocol\": \"ros-compat\")")
        if config.http_host not in ("127.0.0.1", "::1", "localhost"):
            found.append(f"--ros-compat with the connector on {config.http_host}, not loopback")
    if config.insecure:
        found.append("--insecure: sessions are not authenticated; anyone on the network can "
                     "speak in any robot's name and make both robots proceed")
        if config.http_host not in ("127.0.0.1", "::1", "localhost"):
            found.append(f"--insecure with the connector on {config.http_host}, not loopback")
    if readable_by_others(token_file):
        found.append(f"the token file {token_file} is readable by other users (chmod 600 it)")
    if config.identity is not None and readable_by_others(config.identity):
        found.append(f"the identity {config.identity} is readable by other users "
                     "(chmod 600 it)")
    records = records_path(config)
    if records is None:
        found.append("no --records FILE and no identity: negotiation records are kept in "
                     "memory only and are lost at a restart")
    elif readable_by_others(records):
        found.append(f"the records file {records} is readable by other users (chmod 600 it)")
    return found


def _open_transport(config: AgentConfig, identity: Identity | None = None,
                    trust: TrustStore | None = None) -> ZenohTransport:
    return ZenohTransport.open(
        name=config.name,
        listen=list(config.listen),
        connect=list(config.connect),
        config=SessionConfig(turn_timeout=min(2.0, config.timeout),
                             overall_timeout=config.timeout,
                             retransmit=min(0.25, config.timeout / 8)),
        zenoh_options=zenoh_options_file(config.zenoh_config),
        identity=identity,
        trust=trust,
        insecure=config.insecure,
    )


def _server_class() -> type[uvicorn.Server]:
    class Server(uvicorn.Server):
        """uvicorn's server, except that a SIGINT/SIGTERM is a clean stop (exit 0).

        uvicorn re-raises the signal once it has shut down, which would kill the
        process before the transport is closed.
        """

        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:
            if threading.current_thread() is not threading.main_thread():
                yield
                return
            handled = (signal.SIGINT, signal.SIGTERM)
            original = {sig: signal.signal(sig, self.handle_exit) for sig in handled}
            try:
                yield
            finally:
                for sig, handler in original.items():
                    signal.signal(sig, handler)

    return Server


def _uvicorn_logging() -> dict[str, Any]:
    """uvicorn's logging, with its access log on stderr too, and without secrets.

    stdout carries only the readiness line (and ``--json`` output), which
    scripts read; uvicorn would print every request there. The access log
    redacts pairing codes and tokens in query strings (``RedactedAccessLog``).
    """
    settings = copy.deepcopy(uvicorn.config.LOGGING_CONFIG)
    for handler in settings.get("handlers", {}).values():
        if handler.get("stream") == "ext://sys.stdout":
            handler["stream"] = "ext://sys.stderr"
    settings.setdefault("filters", {})["secrets"] = {"()": RedactedAccessLog}
    settings.setdefault("loggers", {}).setdefault("uvicorn.access", {})["filters"] = ["secrets"]
    return settings


def run_agent(
    config: AgentConfig,
    *,
    out: Callable[[str], None] | None = None,
    mounts: Sequence[Mount] = (),
    announce: Announce | None = None,
    open_transport: OpenTransport | None = None,
) -> int:
    """Run one agent until SIGINT/SIGTERM; return the exit code.

    Logging is the caller's to configure (the CLI does, on stderr, at
    ``--log-level``); ``config.log_level`` sets uvicorn's own loggers only.
    ``out`` receives the readiness line (stdout by default).
    ``mounts`` add routes to the connector and ``announce`` writes the
    operator's text once the server listens (the CLI passes RobEthiApp's).
    ``open_transport`` replaces the authenticated Zenoh transport; it is
    required with ``config.ros_compat`` (the agent package does not import
    ``robethichor.ros``: the CLI, above both, injects its transport).
    """
    emit = out or _print_line
    strategy_from_name(config.strategy)  # a bad name fails before anything opens
    identity, trust = load_identity(config)
    with _bearer_token(config) as (token, token_file):
        for warning in startup_warnings(config, token_file):
            _log.warning("%s", warning)
        domain, translator = _domain_of(config)
        if config.ros_compat and open_transport is None:
            raise InputError("--ros-compat needs the RobEthiChor-ROS transport (run it through "
                             "`robethichor agent`)")
        injected: PendingTransport | None = None
        zenoh: ZenohTransport | None = None
        transport: ServedTransport
        if open_transport is not None:
            transport = injected = open_transport(config, domain)
        else:
            transport = zenoh = _open_transport(config, identity, trust)
        try:
            agent = _agent_of(config, domain, translator, transport, zenoh, identity, trust)
        except BaseException:
            transport.close()
            raise
        try:
            manager = agent.negotiation_manager
            if config.ros_compat and injected is not None:
                # A ROS robot's dice is answered only while a contention is pending (docs/ros.md).
                injected.serve(manager.provide, on_result=manager.answered,
                               pending=manager.pending, timeout=config.timeout)
            else:
                transport.serve(manager.provide, on_result=manager.answered)
            app = create_app(agent, token=token, max_body=config.max_body, mounts=mounts)
            return _serve_http(config, app, _Ready(config, agent, transport.protocol, token_file,
                                                   emit, announce))
        finally:
            agent.close()
            try:
                transport.close()
            except Exception:  # closing is best effort once we are leaving
                _log.exception("closing the transport failed")
            signal.signal(signal.SIGINT, signal.SIG_DFL)


def _print_line(line: str) -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


def _domain_of(config: AgentConfig) -> tuple[Domain, Translator | None]:
    """The robot's domain (``--domain``, ``--rules``, ``--shapes``) and its mapping sets.

    The domain's own check is kept on disk, as ``validate`` keeps its reports: the
    operator's domain files are the same bytes at every start, and a 400-condition
    domain's pyshacl run took seconds of each start (issue 19). What peers and users
    upload later is validated afresh, never kept.
    """
    with reports_kept_on_disk():
        domain = load_domain(list(config.domain) or None, shapes=config.shapes)
        if config.rules:
            domain = domain_with_rules(domain, config.rules).with_shapes(config.shapes)
    translator = None
    if config.mappings:  # read now: an unreadable mapping set stops the start (exit 2)
        translator = Translator(domain, load_mappings(config.mappings))
    return domain, translator


def _agent_of(config: AgentConfig, domain: Domain, translator: Translator | None,
              transport: ServedTransport, zenoh: ZenohTransport | None,
              identity: Identity | None, trust: TrustStore | None) -> Agent:
    """The ``Agent`` over ``transport``, with its records file and, on Zenoh with an
    identity, its statement link to resources (rounds need signed statements)."""
    link = None if identity is None or trust is None or zenoh is None \
        else ZenohStatementLink(zenoh, identity, trust)
    records = open_records(config, identity, trust, transport, domain)
    try:
        return Agent(
            name=config.name,
            domain=domain,
            transport=transport,
            strategy=config.strategy,
            timeout=config.timeout,
            experiments=config.experiments,
            require_active_profile=config.require_active_profile,
            link=link,
            margin=config.margin,
            records=records,
            translator=translator,
        )
    except BaseException:
        records.close()
        raise


class _Ready:
    """Once the server listens: the readiness line on ``emit``, the operator's text on stderr."""

    def __init__(self, config: AgentConfig, agent: Agent, protocol: str, token_file: Path,
                 emit: Callable[[str], None], announce: Announce | None) -> None:
        self.config, self.agent, self.protocol = config, agent, protocol
        self.token_file, self.emit, self.announce = token_file, emit, announce

    def __call__(self, server: uvicorn.Server) -> None:
        while not server.started and not server.should_exit:
            time.sleep(0.01)
        if not server.started:
            return
        sockets = [s for srv in server.servers for s in srv.sockets]
        host, port = sockets[0].getsockname()[:2]
        shown = f"[{host}]" if ":" in host else host
        config = self.config
        self.emit(json.dumps({
            "event": "ready",
            "name": config.name,
            "http": f"http://{shown}:{port}",
            "zenoh": {"listen": list(config.listen), "connect": list(config.connect)},
            "protocol": self.protocol,
            "token_file": str(self.token_file),
            "pid": os.getpid(),
        }))
        if self.announce is not None:
            # stderr: stdout carries the one readiness line scripts parse.
            sys.stderr.write(self.announce(self.agent, f"http://{shown}:{port}") + "\n")
            sys.stderr.flush()


def _serve_http(config: AgentConfig, app: ASGIApp, ready: _Ready) -> int:
    """Serve the connector until a signal: 0, or 3 when the HTTP port cannot be bound."""
    server = _server_class()(
        uvicorn.Config(
            app,
            host=config.http_host,
            port=config.http_port,
            log_level=config.log_level,
            access_log=True,
            log_config=_uvicorn_logging(),
            lifespan="off",
            timeout_graceful_shutdown=3,
            **server_limits(),
        )
    )
    threading.Thread(target=ready, args=(server,), name="announce", daemon=True).start()
    try:
        server.run()
    except SystemExit:  # uvicorn exits when it cannot bind the HTTP port
        return 3
    return 0 if server.started else 3
