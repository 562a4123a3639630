"""Signed statements between a robot and resources, on the robot's own Zenoh session.

The rounds (``_rounds``) speak in statements (``robethichor.negotiation``:
``Request``, ``Accept``, ``Release`` from the robot; ``Roster``, ``Order``,
``Grant`` from the resource). This link signs what the robot says with its
identity (``robethichor.transport.seal``), puts it in the resource's inbox,
and opens what the resource says with the trust folder
(``open_frame``): a statement whose signatures do not check, or that the
resource did not sign, is dropped and counted, never handed on. So nothing a
robot with router credentials, or a key-less peer, forges can make this robot
hold: it would need the resource's key.

It uses the agent's ``ZenohTransport`` (one Zenoh session per robot, the one
its bilateral sessions run on), through its public ``put`` and
``subscribe``.
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Protocol

from robethichor.negotiation import Grant, Statement, signers
from robethichor.transport import (
    DropReason,
    Identity,
    TrustStore,
    open_frame,
    resource_inbox,
    resource_outbox,
    seal,
)

__all__ = ["StatementTransport", "ZenohStatementLink"]

_log = logging.getLogger(__name__)


class StatementTransport(Protocol):
    """What the link needs of the agent's transport (``ZenohTransport``)."""

    def put(self, key: str, data: bytes) -> None: ...

    def subscribe(self, key: str, callback: Callable[[bytes], None]) -> None: ...


class ZenohStatementLink:
    """``StatementLink`` over the agent's transport, signed with ``identity``."""

    def __init__(self, transport: StatementTransport, identity: Identity,
                 trust: TrustStore) -> None:
        self._transport = transport
        self._identity = identity
        self._trust = trust
        self._lock = threading.Lock()
        self.dropped: dict[str, int] = {}
        # the last grants' signed frames, so the records file keeps the resource's own word
        self._grants: OrderedDict[tuple[str, int], bytes] = OrderedDict()

    def grant_frame(self, resource: str, fencing: int) -> bytes | None:
        """The frame of ``resource``'s grant with ``fencing``, as it arrived (signed)."""
        with self._lock:
            return self._grants.get((resource, fencing))

    def send(self, resource: str, statement: Statement) -> None:
        frame = seal(statement, self._identity)
        self._transport.put(resource_inbox(resource, self._identity.name), frame)

    def listen(self, resource: str, callback: Callable[[Statement], None]) -> None:
        def opened(frame: bytes) -> None:
            statement = open_frame(frame, self._trust)
            if isinstance(statement, DropReason):
                reason = str(statement)
            elif statement.resource != resource or signers(statement) != (resource,):
                reason = "not-the-resource"  # a robot's statement is never the resource's word
            else:
                if isinstance(statement, Grant) and statement.holder == self._identity.name:
                    with self._lock:
                        self._grants[(resource, statement.fencing)] = bytes(frame)
                        while len(self._grants) > 64:
                            self._grants.popitem(last=False)
                callback(statement)
                return
            with self._lock:
                self.dropped[reason] = self.dropped.get(reason, 0) + 1

        self._transport.subscribe(resource_outbox(resource), opened)
        self._transport.subscribe(resource_outbox(resource, self._identity.name), opened)
