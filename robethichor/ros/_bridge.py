"""The reasoner on a robot's ROS 2 graph, over Zenoh as rmw_zenoh speaks it.

The bridge is one ROS node (``<namespace>/<node name>``, default
``/robassistant/robethichor_reasoner``) in a Zenoh session of its own, peer
mode, that connects to the robot's Zenoh router (``rmw_zenohd`` or any Zenoh
router) at explicit endpoints, with multicast scouting off
(``robethichor.transport.zenoh_config``, as the agents' sessions). It

* subscribes to ``ethic_profile``, ``user_status`` and ``monitored_properties``;
* publishes ``current_context``, ``active_profile`` and ``robethichor/report``;
* serves ``user_status_service`` (a queryable, declared complete);

all ``std_msgs/msg/String`` JSON except the service
(``robethichor_interfaces/srv/UserStatusService``), named in the robot's
namespace, and announces each with an rmw_zenoh liveliness token, so
``ros2 node info`` and ``ros2 topic list`` show it as any other node.

Zenoh delivers samples on its own threads; the bridge only keeps the newest
payload of each topic (``_Latest``, as a ROS subscription of depth 1 would),
and one worker thread decodes, reasons and publishes them, the topic waiting
longest first. A message superseded before the worker reached it is counted
(``stats.superseded``) and skipped: a heavy status cannot build a backlog
that delays the next context, and at most three payloads wait. Each upload
is bounded by the caps of ``robethichor._limits`` (a 10,000-key status is
refused in milliseconds, where it held the worker for 42 s), and a report is
cut to fit the bridge's own ``MAX_PAYLOAD`` (``REPORT_LIMIT``). A service
request is answered in Zenoh's callback from the last committed state, which
costs a dictionary copy. Nothing is logged but topic names, kinds of error
and counts: never a profile, a status or a report's message.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from robethichor._errors import RuntimeFailure
from robethichor.transport import ZenohOptions

from ._graph import (
    Attachment,
    EntityKind,
    data_key,
    endpoint_token,
    gid_of,
    node_token,
    qualified_name,
    valid_namespace,
    valid_node_name,
)
from ._reasoner import (
    ACTIVE_PROFILE,
    CURRENT_CONTEXT,
    ETHIC_PROFILE,
    MONITORED_PROPERTIES,
    USER_STATUS,
    Report,
    RosReasoner,
)
from ._types import (
    MAX_PAYLOAD,
    STRING,
    USER_STATUS_SERVICE,
    MalformedMessage,
    RosDistro,
    TypeSupport,
)

__all__ = ["REPORT", "REPORT_LIMIT", "SUBSCRIBED", "USER_STATUS_SERVICE_NAME", "BridgeConfig",
           "RosBridge"]

_log = logging.getLogger(__name__)

REPORT = "robethichor/report"
USER_STATUS_SERVICE_NAME = "user_status_service"
SUBSCRIBED = (ETHIC_PROFILE, USER_STATUS, MONITORED_PROPERTIES)
PUBLISHED = (CURRENT_CONTEXT, ACTIVE_PROFILE, REPORT)
#: Most bytes of a report's JSON: its CDR encoding (8 bytes of header and length, a NUL)
#: stays within the ``MAX_PAYLOAD`` a reader of this bridge accepts.
REPORT_LIMIT = MAX_PAYLOAD - 64


class _Latest:
    """The newest payload of each topic, the topic waiting longest first.

    ``put`` replaces a payload the worker has not taken yet (and says so);
    the topic then goes to the back, so a topic that floods never starves
    the others. ``take`` blocks until a payload or ``close``.
    """

    def __init__(self) -> None:
        self._items: dict[str, bytes] = {}
        self._ready = threading.Condition()
        self._closed = False

    def put(self, topic: str, payload: bytes) -> bool:
        """Keep ``payload`` as ``topic``'s newest; True when it replaced an untaken one."""
        with self._ready:
            replaced = self._items.pop(topic, None) is not None
            self._items[topic] = payload
            self._ready.notify()
        return replaced

    def take(self) -> tuple[str, bytes] | None:
        """The next topic and payload to handle, or None once closed."""
        with self._ready:
            while not self._items and not self._closed:
                self._ready.wait()
            if self._closed:
                return None
            topic = next(iter(self._items))
            return topic, self._items.pop(topic)

    def close(self) -> None:
        with self._ready:
            self._closed = True
            self._ready.notify_all()


@dataclass(frozen=True)
class BridgeConfig:
    """Where and as what the bridge joins the graph."""

    router: tuple[str, ...]
    namespace: str = "/robassistant"
    node_name: str = "robethichor_reasoner"
    domain_id: int = 0
    distro: RosDistro = RosDistro.HUMBLE
    listen: tuple[str, ...] = ()
    zenoh_options: ZenohOptions | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "namespace", valid_namespace(self.namespace))
        valid_node_name(self.node_name)
        object.__setattr__(self, "distro", RosDistro(self.distro))
        if not 0 <= self.domain_id <= 232:
            from robethichor._errors import InputError

            raise InputError(f"ROS domain id {self.domain_id} is outside 0..232",
                             term=str(self.domain_id))


@dataclass
class _Stats:
    received: dict[str, int] = field(default_factory=lambda: dict.fromkeys(SUBSCRIBED, 0))
    published: dict[str, int] = field(default_factory=lambda: dict.fromkeys(PUBLISHED, 0))
    reports: int = 0
    #: Per topic, like ``received``: a probe on one topic must not look like a
    #: superseded message of another.
    superseded: dict[str, int] = field(default_factory=lambda: dict.fromkeys(SUBSCRIBED, 0))
    requests: int = 0


class RosBridge:
    """``reasoner`` on the ROS graph described by ``config``. Use as a context manager."""

    def __init__(
        self,
        reasoner: RosReasoner,
        config: BridgeConfig,
        *,
        clock: Callable[[], datetime] = lambda: datetime.now(UTC),
    ) -> None:
        self.reasoner = reasoner
        self.config = config
        self.types = TypeSupport(config.distro)
        self.stats = _Stats()
        self._clock = clock
        self._lock = threading.Lock()
        self._pending = _Latest()
        self._session: Any = None
        self._declared: list[Any] = []
        self._publishers: dict[str, tuple[Any, bytes]] = {}
        self._sequence = 0
        self._worker = threading.Thread(target=self._work, name="robethichor-ros-bridge",
                                        daemon=True)

    # -- names --------------------------------------------------------------------

    def fqn(self, name: str) -> str:
        return qualified_name(self.config.namespace, name)

    def key(self, name: str, ros_type: str = STRING) -> str:
        from ._types import dds_type_name

        return data_key(self.config.domain_id, self.fqn(name), dds_type_name(ros_type),
                        self.types.type_hash(ros_type))

    # -- lifecycle ----------------------------------------------------------------

    def __enter__(self) -> RosBridge:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        import zenoh

        from robethichor.transport import zenoh_config

        config = zenoh_config(listen=self.config.listen, connect=self.config.router,
                              zenoh_options=self.config.zenoh_options)
        try:
            self._session = zenoh.open(config)
        except Exception as error:  # zenoh reports bad endpoints as a generic error
            raise RuntimeFailure(f"cannot open the Zenoh session: {error}") from None
        self._worker.start()
        self._declare(zenoh)
        _log.info("ros-bridge: node %s/%s on ROS domain %d (%s type hashes), router %s",
                  "" if self.config.namespace == "/" else self.config.namespace,
                  self.config.node_name, self.config.domain_id, self.config.distro,
                  ", ".join(self.config.router))

    def _declare(self, zenoh: Any) -> None:
        from ._types import dds_type_name

        session = self._session
        cfg = self.config
        zid = str(session.info.zid())
        liveliness = session.liveliness()
        self._declared.append(liveliness.declare_token(
            node_token(cfg.domain_id, zid, 0, cfg.namespace, cfg.node_name)))
        entity = 0

        def token(kind: EntityKind, name: str, ros_type: str) -> str:
            nonlocal entity
            entity += 1
            return endpoint_token(
                cfg.domain_id, zid, 0, entity, kind, cfg.namespace, cfg.node_name,
                self.fqn(name), dds_type_name(ros_type), self.types.type_hash(ros_type),
            )

        for name in PUBLISHED:
            text = token(EntityKind.PUBLISHER, name, STRING)
            publisher = session.declare_publisher(
                self.key(name), congestion_control=zenoh.CongestionControl.BLOCK, express=True)
            self._publishers[name] = (publisher, gid_of(text))
            self._declared += [publisher, liveliness.declare_token(text)]
        for name in SUBSCRIBED:
            text = token(EntityKind.SUBSCRIPTION, name, STRING)
            subscriber = session.declare_subscriber(self.key(name), self._receiver(name))
            self._declared += [subscriber, liveliness.declare_token(text)]
        text = token(EntityKind.SERVICE, USER_STATUS_SERVICE_NAME, USER_STATUS_SERVICE)
        queryable = session.declare_queryable(
            self.key(USER_STATUS_SERVICE_NAME, USER_STATUS_SERVICE), self._serve, complete=True)
        self._declared += [queryable, liveliness.declare_token(text)]

    def close(self) -> None:
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception:  # already gone with a closed session
                pass
        self._declared.clear()
        if self._worker.is_alive():
            self._pending.close()
            self._worker.join(5.0)
        if self._session is not None:
            self._session.close()
            self._session = None

    # -- inputs ---------------------------------------------------------------------

    def _receiver(self, topic: str) -> Callable[[Any], None]:
        def receive(sample: Any) -> None:
            if self._pending.put(topic, sample.payload.to_bytes()):
                self.stats.superseded[topic] += 1

        return receive

    def _work(self) -> None:
        while True:
            item = self._pending.take()
            if item is None:
                return
            topic, payload = item
            try:
                self._handle(topic, payload)
            except Exception as error:  # a bug must not stop the robot's reasoner
                _log.error("ros-bridge: %s message failed (%s)", topic, type(error).__name__)
                self._report(Report(topic, "internal", type(error).__name__))

    def _handle(self, topic: str, payload: bytes) -> None:
        self.stats.received[topic] += 1
        try:
            text = self.types.decode_string(payload)
        except MalformedMessage as error:
            self._report(Report(topic, "unreadable", str(error)))
            return
        with self._lock:
            if topic == ETHIC_PROFILE:
                outcome = self.reasoner.on_ethic_profile(text)
            elif topic == USER_STATUS:
                outcome = self.reasoner.on_user_status(text)
            else:
                outcome = self.reasoner.on_monitored_properties(text, now=self._clock())
        for name, body in outcome.published:
            self.publish(name, body)
        if outcome.report is not None:
            self._report(outcome.report)

    def _report(self, report: Report) -> None:
        self.stats.reports += 1
        if report.accepted:
            _log.info("ros-bridge: %s accepted with warnings", report.topic)
        else:
            _log.warning("ros-bridge: %s rejected (%s); the previous state stays in force",
                         report.topic, report.error)
        self.publish(REPORT, report.to_json(limit=REPORT_LIMIT))

    # -- outputs --------------------------------------------------------------------

    def _attachment(self, gid: bytes) -> bytes:
        self._sequence += 1
        return Attachment(self._sequence, time.time_ns(), gid).encode()

    def publish(self, name: str, text: str) -> None:
        publisher, gid = self._publishers[name]
        publisher.put(self.types.encode_string(text), attachment=self._attachment(gid))
        self.stats.published[name] += 1

    def _serve(self, query: Any) -> None:
        self.stats.requests += 1
        try:
            raw = query.attachment
            request = Attachment.decode(raw.to_bytes() if raw is not None else b"")
            if query.payload is not None:
                self.types.decode(f"{USER_STATUS_SERVICE}_Request", query.payload.to_bytes())
        except (ValueError, MalformedMessage) as error:
            query.reply_err(f"malformed user_status_service request: {error}")
            return
        with self._lock:
            data = self.reasoner.user_status_reply()
        body = self.types.encode(f"{USER_STATUS_SERVICE}_Response", data=data)
        reply = Attachment(request.sequence, time.time_ns(), request.gid).encode()
        query.reply(self.key(USER_STATUS_SERVICE_NAME, USER_STATUS_SERVICE), body,
                    attachment=reply)
