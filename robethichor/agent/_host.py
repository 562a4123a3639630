"""Several agents in one process: the runtime ``robethichor fleet`` and the demo host.

Each hosted robot is an ordinary ``Agent`` (the one ``robethichor agent``
serves over REST), with its own identity, its own authenticated
``ZenohTransport`` (a Zenoh client of the site's routers) and its own
statement link to resources: there is no second robot stack. What the host
adds is what a person or a mission would do to each robot: upload its user's
documents (the same ``Agent.upload`` as ``PUT /profile`` etc.) and, at given
moments, join a resource's round and use the resource for a while
(``Visit``). A fleet test or a simulation runs dozens of robots on one machine
this way; a robot on its own machine runs ``robethichor agent``.

With a state folder (``state``; ``robethichor fleet`` passes its spec's) each
hosted robot keeps its records as a standalone agent does: an SQLite records
file, ``NAME.records.sqlite`` in that folder, its negotiations chained,
signed with the robot's key and co-signed with its peers, and each hold with
the resource's grant (``GET /negotiations/{id}/proof`` of a standalone agent
reads the same file).

Every hold is reported as it starts and as it ends (``on_hold``), on the
machine's monotonic clock, so whoever watches several host processes sees
every robot's holding intervals on one clock; every order as a robot learns it
(``on_order``).
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from robethichor._errors import InputError
from robethichor.ontology import Domain
from robethichor.transport import (
    Identity,
    SessionConfig,
    TrustStore,
    ZenohOptions,
    ZenohTransport,
    readable_by_others,
    valid_name,
)

from ._agent import Agent, DocumentKind, MediaType
from ._grant_link import ZenohStatementLink
from ._json import JsonView
from ._records import AgentRecords, records_at
from ._round_records import Hold, RoundRecord, RoundState

__all__ = ["AgentHost", "FleetSpec", "HostedRobot", "Visit", "load_fleet_spec"]

_log = logging.getLogger(__name__)

_MEDIA = {".ttl": MediaType.TURTLE, ".jsonld": MediaType.JSON_LD, ".json": MediaType.JSON}


@dataclass(frozen=True)
class Visit:
    """Join ``resource``'s round ``at`` seconds after the start; hold it ``use_for`` seconds."""

    resource: str
    at: float = 0.0
    use_for: float = 0.05


@dataclass(frozen=True)
class HostedRobot:
    """One robot of a host: its name, key, user's documents and visits.

    ``documents`` are uploaded in order (profile, status, context or
    observations), exactly as the companion app would.
    """

    name: str
    identity: Identity
    documents: tuple[tuple[DocumentKind, Path], ...]
    visits: tuple[Visit, ...] = ()
    zenoh: ZenohOptions = field(default_factory=dict)


HoldObserver = Callable[[str, RoundRecord, Hold], None]
OrderObserver = Callable[[str, RoundRecord], None]


class AgentHost:
    """Hosted robots, each a full ``Agent`` on its own authenticated Zenoh session.

    ``state`` is the host's state folder (made 0700 if missing): each robot keeps its
    records there (``records_path``); ``None`` keeps none (a benchmark's hosts).
    """

    def __init__(
        self,
        robots: Sequence[HostedRobot],
        *,
        domain: Domain,
        trust: TrustStore,
        connect: Sequence[str],
        timeout: float = 10.0,
        margin: float = 0.2,
        on_hold: HoldObserver | None = None,
        on_order: OrderObserver | None = None,
        zenoh_options: ZenohOptions | None = None,
        state: Path | None = None,
    ) -> None:
        self.robots = list(robots)
        self.state = state
        if state is not None:
            state.mkdir(mode=0o700, parents=True, exist_ok=True)
        self.agents: dict[str, Agent] = {}
        self._transports: list[ZenohTransport] = []
        try:
            for robot in self.robots:
                options = {"mode": "client", **(zenoh_options or {}), **robot.zenoh}
                transport = ZenohTransport.open(
                    name=robot.name, connect=list(connect), identity=robot.identity,
                    trust=trust, zenoh_options=options,
                    # dozens of robots share a few cores: a turn may wait seconds for
                    # a CPU, and a pair that times out is only first come
                    config=SessionConfig(turn_timeout=min(10.0, timeout / 2),
                                         overall_timeout=timeout,
                                         retransmit=min(0.25, timeout / 8)))
                self._transports.append(transport)
                records = self._records(robot, domain, trust, transport)
                try:
                    agent = Agent(name=robot.name, domain=domain, transport=transport,
                                  timeout=timeout, margin=margin, on_hold=on_hold,
                                  link=ZenohStatementLink(transport, robot.identity, trust),
                                  records=records)
                except BaseException:
                    if records is not None:
                        records.close()
                    raise
                self.agents[robot.name] = agent
                if agent.rounds is not None:
                    agent.rounds.on_order = on_order
                manager = agent.negotiation_manager
                transport.serve(manager.provide, on_result=manager.answered)
        except BaseException:
            self.close()
            raise

    def records_path(self, name: str) -> Path | None:
        """Where robot ``name`` keeps its records (``None``: the host has no state folder)."""
        return None if self.state is None else self.state / f"{name}.records.sqlite"

    def _records(self, robot: HostedRobot, domain: Domain, trust: TrustStore,
                 transport: ZenohTransport) -> AgentRecords | None:
        path = self.records_path(robot.name)
        if path is None:
            return None
        records = records_at(path, name=robot.name, ontologies=domain.ontology_versions,
                             identity=robot.identity, trust=trust, transport=transport)
        if readable_by_others(path):
            _log.warning("the records file %s is readable by other users (chmod 600 it)", path)
        return records

    def configure(self) -> None:
        """Upload every robot's documents (validated as ``PUT /profile`` etc. would)."""
        for robot in self.robots:
            agent = self.agents[robot.name]
            for kind, path in robot.documents:
                agent.upload(kind, path.read_bytes(), _MEDIA.get(path.suffix, MediaType.TURTLE))

    def run(self, *, timeout: float) -> dict[str, list[JsonView]]:
        """Play every robot's visits; return each robot's rounds once all are over.

        A visit joins the round (``Agent.join``) at its moment and then uses the
        resource for ``use_for`` seconds from its grant. Bounded by ``timeout``:
        a visit still unserved then is left (and says so).
        """
        began = time.monotonic()
        deadline = began + timeout
        rounds: dict[str, list[JsonView]] = {r.name: [] for r in self.robots}
        lock = threading.Lock()

        def visit(robot: HostedRobot, plan: Visit) -> None:
            wait = began + plan.at - time.monotonic()
            if wait > 0:
                time.sleep(wait)  # the visit's moment: its arrival, not a synchronisation
            agent = self.agents[robot.name]
            left = max(0.1, deadline - time.monotonic())
            try:
                answer = agent.join(plan.resource, timeout=left, use_for=plan.use_for)
                record = agent.rounds.record(answer["id"]) if agent.rounds else None
                if record is not None:
                    _wait_over(agent, record, deadline)
                    answer = record.to_json(robot.name)
            except Exception as error:  # one robot's failure is its own result
                _log.exception("%s: visit to %s failed", robot.name, plan.resource)
                answer = {"resource": plan.resource, "state": "left", "error": str(error)}
            with lock:
                rounds[robot.name].append(answer)

        threads = [threading.Thread(target=visit, args=(robot, plan), daemon=True,
                                    name=f"visit-{robot.name}-{plan.resource}")
                   for robot in self.robots for plan in robot.visits]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(max(0.0, deadline - time.monotonic()) + 5.0)
        return rounds

    def close(self) -> None:
        for agent in self.agents.values():
            agent.close()
        for transport in self._transports:
            try:
                transport.close()
            except Exception:  # closing is best effort once we are leaving
                _log.exception("closing a transport failed")
        self._transports = []


def _wait_over(agent: Agent, record: RoundRecord, deadline: float) -> None:
    """Until the robot has held and stopped, or left, or ``deadline``."""
    rounds = agent.rounds
    assert rounds is not None
    rounds.wait(record, lambda r: r.state in (RoundState.DONE, RoundState.LEFT),
                timeout=max(0.0, deadline - time.monotonic()))
    if record.state not in (RoundState.DONE, RoundState.LEFT):
        rounds.release(record.resource)  # out of time: leave (or stop and release)


# -- the spec file of ``robethichor fleet`` -------------------------------------------------


@dataclass(frozen=True)
class FleetSpec:
    """What ``robethichor fleet SPEC.json`` hosts: the robots and the trust folder."""

    robots: tuple[HostedRobot, ...]
    trust: TrustStore
    domain: tuple[Path, ...] = ()
    #: where each robot keeps its records (``AgentHost``'s ``state``)
    state: Path | None = None


_KINDS = (("profile", DocumentKind.PROFILE), ("status", DocumentKind.STATUS),
          ("context", DocumentKind.CONTEXT), ("observations", DocumentKind.OBSERVATIONS))


def _seconds(value: object, what: str, source: Path, *, low: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or not low <= value <= 3600:
        raise InputError(f"{what} must be seconds in [{low:g}, 3600], got {value!r}",
                         source=source)
    return float(value)


def _file(base: Path, value: object, what: str, source: Path) -> Path:
    if not isinstance(value, str) or not value:
        raise InputError(f"{what} must be a file name", source=source)
    path = base / value
    if not path.is_file():
        raise InputError(f"{what}: no such file {value!r}", source=source)
    return path


def _robot(entry: object, base: Path, source: Path) -> HostedRobot:
    if not isinstance(entry, dict):
        raise InputError("every robot must be a JSON object", source=source)
    name = entry.get("name")
    if not isinstance(name, str) or not valid_name(name):
        raise InputError(f"a robot's name must match [A-Za-z0-9_.-]{{1,64}}, got {name!r}",
                         source=source)
    identity = Identity.load(_file(base, entry.get("identity"), f"robot {name}: 'identity'",
                                   source), name=name)
    documents = tuple((kind, _file(base, entry[key], f"robot {name}: {key!r}", source))
                      for key, kind in _KINDS if key in entry)
    visits = []
    for visit in entry.get("visits", []):
        if not isinstance(visit, dict) or not isinstance(visit.get("resource"), str) \
                or not valid_name(visit["resource"]):
            raise InputError(f"robot {name}: a visit is {{\"resource\": NAME, \"at\": S, "
                             "\"use_for\": S}", source=source)
        visits.append(Visit(visit["resource"],
                            at=_seconds(visit.get("at", 0.0), f"robot {name}: 'at'", source),
                            use_for=_seconds(visit.get("use_for", 0.05),
                                             f"robot {name}: 'use_for'", source, low=0.001)))
    zenoh = entry.get("zenoh", {})
    if not isinstance(zenoh, dict):
        raise InputError(f"robot {name}: 'zenoh' maps Zenoh configuration paths to values",
                         source=source)
    return HostedRobot(name=name, identity=identity, documents=documents,
                       visits=tuple(visits), zenoh=dict(zenoh))


def load_fleet_spec(path: Path | str) -> FleetSpec:
    """Read a fleet spec; bad input names the file and the robot (``InputError``).

    One JSON object, paths relative to the file::

        {"trust": "trust/", "domain": ["my-domain.ttl"], "state": "state/",
         "robots": [{"name": "robot-a", "identity": "keys/robot-a.key",
                     "profile": "a/profile.ttl", "status": "a/status.ttl",
                     "context": "site/context.ttl",
                     "visits": [{"resource": "lift-1", "at": 0.0, "use_for": 0.05}],
                     "zenoh": {"transport/auth/usrpwd/user": "robot-a", ...}}]}

    Each robot is an ordinary agent: its documents are uploaded as the
    companion app would (profile, status, context, observations), validated
    the same way; a visit joins the resource's round ``at`` seconds after the
    start and uses it ``use_for`` seconds from its grant. Each robot keeps its
    records in ``state`` (default: the spec's own folder), ``NAME.records.sqlite``,
    as a standalone agent keeps them beside its key. The file is local input,
    like a profile: it is never sent anywhere.
    """
    source = Path(path)
    if not source.is_file():
        raise InputError("no such fleet spec file", source=source)
    try:
        data = json.loads(source.read_text(encoding="utf-8"))
        robots = data["robots"]
        if not isinstance(robots, list) or not robots:
            raise TypeError
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError):
        raise InputError("a fleet spec is a JSON object with a non-empty 'robots' list",
                         source=source) from None
    base = source.parent
    trust_dir = data.get("trust")
    if not isinstance(trust_dir, str) or not (base / trust_dir).is_dir():
        raise InputError("'trust' must name the trust folder (robethichor identity new)",
                         source=source)
    domain = data.get("domain", [])
    if not isinstance(domain, list):
        raise InputError("'domain' must list ontology files", source=source)
    state = data.get("state", ".")
    if not isinstance(state, str) or not state or (base / state).is_file():
        raise InputError("'state' must name the folder where the robots keep their records",
                         source=source)
    hosted = tuple(_robot(entry, base, source) for entry in robots)
    names = [r.name for r in hosted]
    if len(set(names)) != len(names):
        raise InputError("two robots of the spec have one name", source=source)
    return FleetSpec(robots=hosted, trust=TrustStore.load(base / trust_dir),
                     domain=tuple(_file(base, d, "'domain'", source) for d in domain),
                     state=base / state)
