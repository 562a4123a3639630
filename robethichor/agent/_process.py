"""The agent process: one robot's RobEthiChor, wired and served.

``Agent`` wires the paper's components for one robot: the Ethical Context
Manager (status, context, observations; monitor and analyze), the Ethics
Manager (profile; plan and execute), the Negotiation Manager (over the Zenoh
transport) and a Mission Controller, and offers the operations the REST
connector exposes. ``run_agent`` opens the Zenoh transport, starts uvicorn,
prints one readiness line on stdout and serves until SIGINT or SIGTERM.

The readiness line is one JSON object, so scripts and tests can wait for it::

    {"event": "ready", "name": "alice", "http": "http://127.0.0.1:8000",
     "zenoh": {"listen": ["tcp/127.0.0.1:7447"], "connect": []},
     "token_file": "/tmp/robethichor-xyz/alice.token", "pid": 1234}

Documents uploaded over HTTP are loaded from memory (``ontology.Document``):
a user's profile or status is never written to disk. Each kind of document
is loaded with a fixed base per agent, which keeps the IRIs minted for the
paper's JSON stable from one upload to the next.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import os
import secrets
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robethichor._errors import InputError, RobEthiChorError

from ._connector import DEFAULT_MAX_BODY, DocumentKind, MediaType, create_app, server_limits
from ._context_manager import EthicalContextManager
from ._ethics_manager import ActiveState, EthicsManager, infer_context
from ._mission_controller import (
    Contention,
    Goal,
    MissionController,
    ScenarioController,
    resolve_contention,
)
from ._negotiation_manager import NegotiationManager

__all__ = ["Agent", "AgentConfig", "parse_http", "read_token", "run_agent"]

_log = logging.getLogger(__name__)

_FORMAT = {MediaType.TURTLE: "turtle", MediaType.JSON_LD: "json-ld", MediaType.JSON: "json"}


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
    require_active_profile: bool = False  # refuse (422) a change leaving no active profile
    timeout: float = 10.0
    strategy: str = "declared"
    max_body: int = DEFAULT_MAX_BODY
    experiments: bool = False
    turn_delay: float = 0.0
    zenoh_config: Path | None = None
    log_level: str = "info"
    identity: Path | None = None
    trust: Path | None = None
    insecure: bool = False
    extra: dict[str, Any] = field(default_factory=dict)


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


class Agent:
    """One robot's RobEthiChor components and the operations the connector exposes."""

    version = "0.1.0"

    def __init__(
        self,
        *,
        name: str,
        domain: Any,
        transport: Any,
        strategy: str = "declared",
        timeout: float = 10.0,
        mission: MissionController | None = None,
        experiments: bool = False,
        turn_delay: float = 0.0,
        require_active_profile: bool = False,
    ) -> None:
        self.name = name
        self.domain = domain
        self.transport = transport
        self.experiments = experiments
        self.mission: MissionController = mission or ScenarioController()
        self.negotiation_manager = NegotiationManager(
            name=name, transport=transport, strategy=strategy, timeout=timeout,
            turn_delay=turn_delay,
        )
        self.ethics_manager = EthicsManager(
            domain, name=name, execute=self.negotiation_manager.update,
            task_sets=self._mission_task_sets, require_active_profile=require_active_profile,
        )
        self.context_manager = EthicalContextManager(
            infer=infer_context(domain, name=name, profile=lambda: self.ethics_manager.profile)
        )
        self.context_manager.subscribe(self.ethics_manager)
        self.negotiation_manager.responder_hook(self.mission.contention_with)
        self.negotiation_manager.on_record(self._on_answered)
        self._upload_lock = threading.Lock()
        self.started_at = time.time()

    def _mission_task_sets(self) -> list[tuple[str, ...]]:
        tasks = getattr(self.mission, "tasks", ())
        return [t.ethical_tasks for t in tasks if getattr(t, "ethical_tasks", ())]

    def close(self) -> None:
        self.context_manager.stop()

    # -- uploads ----------------------------------------------------------------------

    def _load(self, kind: DocumentKind, body: bytes, media: MediaType) -> Any:
        from robethichor import ontology

        # In memory: the body never reaches the disk. Errors name "request body".
        upload = ontology.Document(body, format=_FORMAT[media], source="request body")
        # One base per agent and kind: the same IRIs for the paper's JSON on every upload.
        base = f"urn:robethichor:agent:{self.name}:{kind}"
        if kind is DocumentKind.PROFILE:
            document = ontology.load_profile(upload, domain=self.domain, base=base)
        elif kind is DocumentKind.STATUS:
            document = ontology.load_status(upload, domain=self.domain, base=base)
        elif kind is DocumentKind.CONTEXT:
            document = ontology.load_context(upload, domain=self.domain, base=base)
        else:
            document = ontology.load_observations(upload, domain=self.domain, base=base)
        # Later messages (an ambiguous active profile, say) name the upload.
        return dataclasses.replace(document, source=f"the uploaded {kind}")

    def upload(self, kind: DocumentKind, body: bytes, media: MediaType) -> dict[str, Any]:
        """Load, validate and apply one document; on any error nothing changes.

        Loading and validating happen before the lock is taken (they read
        only the body: no network, no file), so a slow upload never blocks
        another; the lock only orders the changes applied.
        """
        document = self._load(kind, body, media)
        with self._upload_lock:
            if kind is DocumentKind.PROFILE:
                self.ethics_manager.set_profile(document)
            elif kind is DocumentKind.STATUS:
                self.context_manager.set_status(document)
            elif kind is DocumentKind.CONTEXT:
                self.context_manager.set_context(document)
            else:
                self.context_manager.observe(document)
        _log.info("%s accepted (%d bytes, %s)", kind, len(body), media)
        return {"accepted": str(kind), "context": self.context_json(),
                "active": self.active_json()}

    def set_party_json(self, body: bytes) -> dict[str, Any]:
        """Experiments: install a precomputed party (see ``party_to_json``)."""
        party = party_from_json(body, name=self.name)
        self.negotiation_manager.install_party(party)
        return {"installed": True, "conditions": len(party.conditions)}

    # -- views ------------------------------------------------------------------------

    def context_json(self) -> dict[str, Any]:
        data = self.context_manager.inferred.to_json()
        data["version"] = self.context_manager.version
        data["has"] = self.context_manager.has()
        data["unchanged_observations"] = self.context_manager.unchanged
        return data

    def active_json(self) -> dict[str, Any]:
        active: ActiveState | None = self.ethics_manager.active
        if active is None:
            has = self.context_manager.has()
            missing = [] if has["status"] else ["status"]
            if not (has["context"] or has["observations"]):
                missing.append("context")
            if self.ethics_manager.profile is None:
                missing.insert(0, "profile")
            return {"active": None, "missing": missing}
        return {"active": active.to_json(), "missing": []}

    def health(self) -> dict[str, Any]:
        """The authenticated view of ``GET /health`` (the public one says only "ok")."""
        stats = _transport_stats(self.transport)
        return {
            "status": "ok",
            "name": self.name,
            "authenticated": bool(getattr(self.transport, "authenticated", False)),
            "ready": self.negotiation_manager.ready,
            "uptime": round(time.time() - self.started_at, 3),
            "negotiations": dict(self.negotiation_manager.counts),
            "dropped": self._dropped(stats),
            "peers": stats["peers"],
        }

    def _dropped(self, stats: dict[str, Any]) -> dict[str, int]:
        """Every dropped message: before any session (transport) and inside sessions."""
        total: dict[str, int] = {}
        for source in (stats["dropped"], self.negotiation_manager.session_dropped):
            for reason, count in source.items():
                total[reason] = total.get(reason, 0) + int(count)
        total["total"] = sum(total.values())
        return total

    # -- mission and negotiation ------------------------------------------------------

    def set_goal(self, goal: str, parameters: dict[str, str]) -> dict[str, Any]:
        tasks = self.mission.plan(Goal(goal, dict(parameters)))
        self.ethics_manager.prepare()
        return {
            "goal": goal,
            "tasks": [
                {"name": t.name, "resource": t.resource, "ethical_tasks": list(t.ethical_tasks),
                 "alternative": t.alternative}
                for t in tasks
            ],
        }

    def negotiate(self, request: Any) -> dict[str, Any]:
        """``POST /negotiations``: the Mission Controller resolves the contention."""
        service = _BoundService(
            self.negotiation_manager, strategy=request.strategy, timeout=request.timeout
        )
        contention = Contention(
            peer=request.peer,
            resource=request.resource,
            tasks=tuple(request.tasks) if request.tasks else None,
            arrival=request.arrival,
        )
        action, record = resolve_contention(self.mission, service, contention)
        record = self.negotiation_manager.annotate(record.id, action)
        return record.to_json()

    def _on_answered(self, record: Any) -> Any:
        if record.role != "responder":
            return None
        from ._mission_controller import Decision

        return self.mission.on_outcome(Decision(str(record.decision)), resource=record.resource)

    def negotiation(self, negotiation_id: str) -> dict[str, Any] | None:
        found = self.negotiation_manager.record(negotiation_id)
        return None if found is None else found.to_json()

    def negotiations(self) -> dict[str, Any]:
        return {
            "negotiations": [r.to_json(full=False) for r in self.negotiation_manager.records()],
            "counts": dict(self.negotiation_manager.counts),
            "dropped": self._dropped(_transport_stats(self.transport)),
        }


class _BoundService:
    """The Negotiation Manager with the request's strategy and timeout bound."""

    def __init__(self, manager: NegotiationManager, *, strategy: str | None,
                 timeout: float | None) -> None:
        self._manager = manager
        self._strategy = strategy
        self._timeout = timeout

    def negotiate(self, peer: str, *, tasks: Sequence[str] | None = None,
                  arrival: float | None = None, resource: str | None = None) -> Any:
        return self._manager.negotiate(peer, tasks=tasks, arrival=arrival, resource=resource,
                                       strategy=self._strategy, timeout=self._timeout)


def _transport_stats(transport: Any) -> dict[str, Any]:
    """Transport-level drop counters and the peers whose liveliness is seen."""
    dropped = getattr(transport, "dropped", None)
    peers = getattr(transport, "alive_peers", None)
    return {
        "dropped": dict(dropped) if isinstance(dropped, dict) else {},
        "peers": sorted(peers()) if callable(peers) else [],
    }


# -- experiments: parties as JSON -------------------------------------------------------


def party_to_json(party: Any) -> bytes:
    """A party (graded weights and conditions) as JSON for ``PUT /party``."""
    graded = party.graded
    return json.dumps(
        {
            "weights": dict(graded.weights),
            "tasks": sorted(graded.tasks),
            "profile": graded.profile,
            "context_class": graded.context_class,
            "conditions": [
                {"term": c.term, "order": c.order, "disclosable": c.disclosable,
                 "inferred_by": c.inferred_by}
                for c in party.conditions
            ],
        }
    ).encode()


def party_from_json(body: bytes, *, name: str) -> Any:
    from robethichor._model import GradedSet, StatusCondition
    from robethichor.negotiation import Party

    try:
        data = json.loads(body)
        weights = {str(k): int(v) for k, v in data["weights"].items()}
        conditions = [
            StatusCondition(term=str(c["term"]), order=int(c["order"]),
                            disclosable=bool(c.get("disclosable", True)),
                            inferred_by=c.get("inferred_by"))
            for c in data["conditions"]
        ]
        graded = GradedSet(weights=weights, tasks=frozenset(data.get("tasks", ())),
                           profile=data.get("profile"), context_class=data.get("context_class"))
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise InputError(f"not a party document: {error}", source="request body") from None
    return Party(name=name, graded=graded, conditions=conditions)


# -- the process ------------------------------------------------------------------------


def _zenoh_options(path: Path | None) -> dict[str, Any] | None:
    """``--zenoh-config``: a JSON object of Zenoh configuration paths to values."""
    if path is None:
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise InputError(f"cannot read the Zenoh options: {error.strerror}", source=path) from None
    except ValueError as error:
        raise InputError(f"not JSON: {error}", source=path) from None
    if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
        raise InputError("expected a JSON object of Zenoh configuration paths to values",
                         source=path)
    return data


def load_identity(config: AgentConfig) -> tuple[Any, Any]:
    """``(identity, trust store)`` from ``--identity``/``--trust``; ``(None, None)`` insecure.

    Without both, only ``--insecure`` lets the agent start. The identity must
    match the key the trust folder binds to this robot's name, if it has one,
    so a robot started with another robot's key fails at once, not at its
    first negotiation.
    """
    from robethichor.transport import Identity, TrustStore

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


def startup_warnings(config: AgentConfig, token_file: Path) -> list[str]:
    """What the operator must hear at start: insecure mode, exposed secrets."""
    from robethichor.transport import readable_by_others

    found = []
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
    return found


def _open_transport(config: AgentConfig, identity: Any = None, trust: Any = None) -> Any:
    from robethichor.transport import SessionConfig, ZenohTransport

    return ZenohTransport.open(
        name=config.name,
        listen=list(config.listen),
        connect=list(config.connect),
        config=SessionConfig(turn_timeout=min(2.0, config.timeout),
                             overall_timeout=config.timeout,
                             retransmit=min(0.25, config.timeout / 8)),
        zenoh_options=_zenoh_options(config.zenoh_config),
        identity=identity,
        trust=trust,
        insecure=config.insecure,
    )


def _server_class() -> type:
    import uvicorn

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
    """uvicorn's logging, with its access log on stderr too.

    stdout carries only the readiness line (and ``--json`` output), which
    scripts read; uvicorn would print every request there.
    """
    import copy

    import uvicorn.config

    settings = copy.deepcopy(uvicorn.config.LOGGING_CONFIG)
    for handler in settings.get("handlers", {}).values():
        if handler.get("stream") == "ext://sys.stdout":
            handler["stream"] = "ext://sys.stderr"
    return settings


def run_agent(
    config: AgentConfig,
    *,
    out: Callable[[str], None] | None = None,
) -> int:
    """Run one agent until SIGINT/SIGTERM; return the exit code.

    Configures logging for this process only (it is the entry point), on
    stderr; ``out`` receives the readiness line (stdout by default).
    """
    import uvicorn

    from robethichor.ontology import load_domain

    _Server = _server_class()

    logging.basicConfig(
        level=getattr(logging, config.log_level.upper(), logging.INFO),
        stream=sys.stderr,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    emit = out or (lambda line: (sys.stdout.write(line + "\n"), sys.stdout.flush()))
    from robethichor.negotiation import strategy_from_name

    strategy_from_name(config.strategy)  # a bad name fails before anything opens
    identity, trust = load_identity(config)
    token, token_file = read_token(config.token_file, name=config.name)
    for warning in startup_warnings(config, token_file):
        _log.warning("%s", warning)
    domain = load_domain(list(config.domain) or None, shapes=config.shapes)
    if config.rules:
        from robethichor.ontology import domain_with_rules

        domain = domain_with_rules(domain, config.rules).with_shapes(config.shapes)
    transport = _open_transport(config, identity, trust)
    try:
        agent = Agent(
            name=config.name,
            domain=domain,
            transport=transport,
            strategy=config.strategy,
            timeout=config.timeout,
            experiments=config.experiments,
            turn_delay=config.turn_delay,
            require_active_profile=config.require_active_profile,
        )
    except BaseException:
        transport.close()
        raise
    try:
        manager = agent.negotiation_manager
        transport.serve(manager.provide, on_result=manager.answered)
        app = create_app(agent, token=token, max_body=config.max_body)
        server = _Server(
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

        def announce() -> None:
            while not server.started and not server.should_exit:
                time.sleep(0.01)
            if not server.started:
                return
            sockets = [s for srv in server.servers for s in srv.sockets]
            host, port = sockets[0].getsockname()[:2]
            shown = f"[{host}]" if ":" in host else host
            emit(json.dumps({
                "event": "ready",
                "name": config.name,
                "http": f"http://{shown}:{port}",
                "zenoh": {"listen": list(config.listen), "connect": list(config.connect)},
                "token_file": str(token_file),
                "pid": os.getpid(),
            }))
            # RobEthiApp: a single-use pairing URL and its QR code, for the user's phone
            # (stderr: stdout carries the one readiness line scripts parse).
            from robethichor.app import announce_pairing

            sys.stderr.write(announce_pairing(agent, f"http://{shown}:{port}") + "\n")
            sys.stderr.flush()

        threading.Thread(target=announce, name="announce", daemon=True).start()
        try:
            server.run()
        except SystemExit:  # uvicorn exits when it cannot bind the HTTP port
            return 3
        return 0 if server.started else 3
    except RobEthiChorError:
        raise
    finally:
        agent.close()
        try:
            transport.close()
        except Exception:  # closing is best effort once we are leaving
            _log.exception("closing the transport failed")
        signal.signal(signal.SIGINT, signal.SIG_DFL)
