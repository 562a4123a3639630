"""The resource's process: the pure ``ResourceController`` on Zenoh, with its state file.

A thin adapter, as the bilateral Zenoh transport is for sessions: it opens
every frame that reaches ``robethichor/resource/<name>/in/*`` with the trust
folder (``open_frame``: a frame whose signers are unknown or whose signatures
fail never reaches the controller), feeds the controller the statement and
the monotonic time, ticks it when it asks (``next_event``), and carries out
its effects in order: a ``Persist`` is committed to SQLite before the grant
that follows it is signed and put on the robot's ``to`` key.

A Zenoh liveliness token decides nothing here: the resource declares its own
(``.../alive/<name>``) so robots and operators can see it, and never reads
any. A robot joins a round only by a signed request, leaves a grant only by a
signed release or by its lease ending.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh

from robethichor._errors import RuntimeFailure
from robethichor.negotiation import (
    Grant,
    GrantConfig,
    Persist,
    ResourceController,
    Send,
)
from robethichor.transport import (
    DropReason,
    Identity,
    TrustStore,
    ZenohEntity,
    ZenohOptions,
    close_zenoh,
    open_frame,
    put_options,
    resource_alive_key,
    resource_inbox,
    resource_outbox,
    seal,
)

from ._routers import client_config
from ._state import GrantStore

__all__ = ["ResourceNode"]

_log = logging.getLogger(__name__)
#: Statements travel as the agents' messages do (``transport.put_options``).
_PRIORITY, _CONGESTION = put_options()


class ResourceNode:
    """One resource's controller on a Zenoh network (``robethichor resource``).

    ``connect`` are the routers' endpoints; ``state`` the SQLite file of the
    grant state (``None``: none kept, so it waits one full lease after it
    starts). Use as a context manager, or ``start`` and ``close``.
    """

    def __init__(self, name: str, identity: Identity, trust: TrustStore,
                 connect: Sequence[str], *, config: GrantConfig | None = None,
                 state: Path | None = None, zenoh_options: ZenohOptions | None = None,
                 lease_ms: int = 1000) -> None:
        if identity.name != name:
            raise ValueError(f"the identity is {identity.name!r}, not {name!r}")
        self.name = name
        self._identity = identity
        self._trust = trust
        self._connect = list(connect)
        self._zenoh_options = dict(zenoh_options or {})
        self._lease_ms = lease_ms
        self.config = config or GrantConfig()
        self._store = GrantStore(state)
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._stopping = False
        self._session: zenoh.Session | None = None
        self._entities: list[ZenohEntity] = []
        self._thread = threading.Thread(target=self._run, name=f"robethichor-resource-{name}",
                                        daemon=True)
        self.controller: ResourceController | None = None
        #: every grant issued by this run, as (fencing, holder, monotonic time)
        self.grants: list[tuple[int, str, float]] = []
        self.dropped: dict[str, int] = {}

    # -- life --------------------------------------------------------------------------

    def start(self) -> ResourceNode:
        restored = self._store.start(self.config.lease)
        now = time.monotonic()
        self.controller = ResourceController(
            self.name, self.config, epoch=restored.epoch, fencing=restored.fencing,
            quiet_until=now + restored.quiet if restored.quiet > 0 else None,
            salt=lambda: secrets.token_hex(4))
        try:
            self._session = zenoh.open(client_config(
                self._connect, lease_ms=self._lease_ms, zenoh_options=self._zenoh_options))
        except zenoh.ZError as error:
            self._store.close()
            raise RuntimeFailure(f"cannot reach the routers for {self.name!r}: {error}") from None
        z = self._session
        self._entities.append(z.declare_subscriber(resource_inbox(self.name, "*"),
                                                   self._on_sample))
        self._entities.append(z.liveliness().declare_token(
            resource_alive_key(self.name, self.name)))
        self._thread.start()
        return self

    def close(self) -> None:
        with self._lock:
            if self._stopping:
                return
            self._stopping = True
            self._wake.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        if self._session is not None:
            close_zenoh(self._session, self._entities)
        self._store.close()

    def __enter__(self) -> ResourceNode:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.close()

    # -- inputs ------------------------------------------------------------------------

    def _on_sample(self, sample: zenoh.Sample) -> None:
        statement = open_frame(sample.payload.to_bytes(), self._trust)
        with self._lock:
            if self._stopping or self.controller is None:
                return
            if isinstance(statement, DropReason):
                self.dropped[str(statement)] = self.dropped.get(str(statement), 0) + 1
                return
            try:
                self._apply(self.controller.receive(statement, time.monotonic()))
            except Exception:  # one bad statement must not stop the resource
                _log.exception("resource %s: a statement failed", self.name)
            self._wake.notify_all()

    def _run(self) -> None:
        with self._lock:
            while not self._stopping:
                assert self.controller is not None
                now = time.monotonic()
                try:
                    self._apply(self.controller.tick(now))
                except Exception:
                    _log.exception("resource %s: a tick failed", self.name)
                at = self.controller.next_event()
                self._wake.wait(timeout=0.5 if at is None else min(0.5, max(0.0, at - now)))

    def _apply(self, effects: Sequence[Send | Persist]) -> None:
        for effect in effects:
            if isinstance(effect, Persist):
                self._store.write(effect.fencing, effect.holder, effect.remaining)
            elif isinstance(effect, Send):
                st = effect.statement
                if isinstance(st, Grant) and (not self.grants or self.grants[-1][0] != st.fencing):
                    self.grants.append((st.fencing, st.holder, time.monotonic()))
                key = resource_outbox(self.name, effect.to)
                assert self._session is not None  # statements only arrive once it is open
                self._session.put(key, seal(st, self._identity), priority=_PRIORITY,
                                  congestion_control=_CONGESTION, express=True)
