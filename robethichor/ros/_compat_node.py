"""The RobEthiChor-ROS negotiation protocol on a ROS 2 graph (optional mixed-fleet mode).

One ROS node (default ``<namespace>/robethichor_negotiation``) with a
publisher and a subscription on the absolute topic ``/negotiation_msgs``,
announced with rmw_zenoh liveliness tokens, in a Zenoh session of its own
(peer mode, explicit endpoints, multicast scouting off). ``negotiate`` runs
one ``RosCompatNegotiator`` on it: Zenoh callbacks feed the state machine
under a lock and publish what it returns; the calling thread ticks its
deadlines. The protocol is unauthenticated (see ``_compat``), so opening the
node logs a warning saying so.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from typing import Any

from robethichor._errors import RuntimeFailure

from ._bridge import BridgeConfig
from ._compat import NEGOTIATION_TOPIC, CompatOutcome, CompatResult, RosCompatNegotiator
from ._graph import Attachment, EntityKind, data_key, endpoint_token, gid_of, node_token
from ._types import STRING, TypeSupport, dds_type_name

__all__ = ["RosCompatNode"]

_log = logging.getLogger(__name__)


class RosCompatNode:
    """``/negotiation_msgs`` for one robot. Use as a context manager."""

    def __init__(self, config: BridgeConfig) -> None:
        self.config = config
        self.types = TypeSupport(config.distro)
        self._session: Any = None
        self._declared: list[Any] = []
        self._publisher: Any = None
        self._gid = b""
        self._sequence = 0
        self._cond = threading.Condition()
        self._active: RosCompatNegotiator | None = None

    @property
    def key(self) -> str:
        return data_key(self.config.domain_id, NEGOTIATION_TOPIC, dds_type_name(STRING),
                        self.types.type_hash(STRING))

    def __enter__(self) -> RosCompatNode:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        import zenoh

        from robethichor.transport import zenoh_config

        cfg = self.config
        try:
            self._session = zenoh.open(zenoh_config(listen=cfg.listen, connect=cfg.router,
                                                    zenoh_options=cfg.zenoh_options))
        except Exception as error:
            raise RuntimeFailure(f"cannot open the Zenoh session: {error}") from None
        _log.warning("ros-compat: negotiating in the RobEthiChor-ROS protocol on %s, which is "
                     "unauthenticated: any node on ROS domain %d can speak for a peer",
                     NEGOTIATION_TOPIC, cfg.domain_id)
        zid = str(self._session.info.zid())
        liveliness = self._session.liveliness()
        hash_ = self.types.type_hash(STRING)
        tokens = [node_token(cfg.domain_id, zid, 0, cfg.namespace, cfg.node_name)]
        for entity, kind in ((1, EntityKind.PUBLISHER), (2, EntityKind.SUBSCRIPTION)):
            tokens.append(endpoint_token(cfg.domain_id, zid, 0, entity, kind, cfg.namespace,
                                         cfg.node_name, NEGOTIATION_TOPIC, dds_type_name(STRING),
                                         hash_))
        self._gid = gid_of(tokens[1])
        self._publisher = self._session.declare_publisher(
            self.key, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        subscriber = self._session.declare_subscriber(self.key, self._receive)
        self._declared = [self._publisher, subscriber,
                          *(liveliness.declare_token(t) for t in tokens)]

    def close(self) -> None:
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception:  # already gone with a closed session
                pass
        self._declared.clear()
        if self._session is not None:
            self._session.close()
            self._session = None

    def _send(self, texts: list[str]) -> None:
        for text in texts:
            self._sequence += 1
            attachment = Attachment(self._sequence, time.time_ns(), self._gid).encode()
            self._publisher.put(self.types.encode_string(text), attachment=attachment)

    def _receive(self, sample: Any) -> None:
        try:
            text = self.types.decode_string(sample.payload.to_bytes())
        except ValueError:
            return  # not a String: not this protocol's
        with self._cond:
            negotiator = self._active
            if negotiator is None:
                return
            self._send(negotiator.receive(text, now=time.monotonic()))
            if negotiator.result is not None:
                self._cond.notify_all()

    def negotiate(self, negotiator: RosCompatNegotiator, *, dice: int | None = None,
                  timeout: float = 60.0) -> CompatResult:
        """Run ``negotiator`` to its end (bounded by ``timeout`` seconds, then ``timeout``)."""
        roll = dice if dice is not None else secrets.randbelow(100_000) + 1
        end = time.monotonic() + timeout
        with self._cond:
            self._active = negotiator
            try:
                self._send(negotiator.start(roll, now=time.monotonic()))
                while negotiator.result is None:
                    now = time.monotonic()
                    negotiator.tick(now)
                    if negotiator.result is not None:
                        break
                    if now >= end:
                        return CompatResult(CompatOutcome.TIMEOUT, 0, None)
                    wake = min(end, negotiator.deadline or end)
                    self._cond.wait(max(0.0, min(wake - now, 0.5)))
                return negotiator.result
            finally:
                self._active = None
