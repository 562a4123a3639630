"""A thin Eclipse Zenoh adapter that runs an agent's sessions peer to peer.

Everything that decides anything lives in the pure session layer (the
:class:`~robethichor.transport._mux.Multiplexer` and its sessions); this
module only moves bytes and time. The multiplexer is touched under one lock: a
Zenoh callback (a message, a liveliness change) feeds its event right away,
with ``time.monotonic()`` as ``now``, and publishes what comes back, so a turn
costs no thread hand-over; a timer thread sleeps until the multiplexer's next
deadline and ticks. Results reach blocked
:meth:`ZenohTransport.negotiate` callers through events and
:meth:`ZenohTransport.serve` callbacks through a second thread, so a slow
callback never delays a negotiation.

Key expressions (``<name>`` and ``<session>`` are restricted to
``[A-Za-z0-9_.-]``, see ``valid_name``):

* ``robethichor/agents/<name>/hello`` — an initiator's HELLO to agent ``name``;
* ``robethichor/neg/<session>/<name>`` — every other message of one session to
  agent ``name``; each agent subscribes to ``robethichor/neg/*/<its name>``.
  zenoh-python runs each subscriber's callbacks on its own thread, so order
  holds within a key expression, not across the two: a session's messages all
  travel on the second, and the first is used only for the opening HELLO,
  which every later message of a genuine session follows causally (a REVEAL
  replayed in one burst with its HELLO can arrive first: ``unknown-session``);
* ``robethichor/alive/<name>`` — a liveliness token per agent. With a short
  link lease (1 s by default) a crashed, frozen or cut-off peer's token
  disappears within about a second and its sessions end with the fallback.

Which HELLO opens a session, crossed HELLOs, deferral, one session per peer,
the linger and memory of ended sessions, replay and flood control are the
pure :class:`~robethichor.transport._mux.Multiplexer`'s decisions; this class
feeds it events and publishes what it returns.

Security: with an identity and a trust store (the default for agents) every
session is authenticated end to end (see ``_session`` and
``docs/zenoh-security.md``); ``insecure=True`` turns that off explicitly. Zenoh
TLS and user/password authentication (``zenoh_options``) secure the links on
top. Nothing is logged but session ids, agent names, counts and outcomes.
"""

from __future__ import annotations

import functools
import logging
import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import zenoh

from robethichor._errors import RuntimeFailure
from robethichor.negotiation import Party, Strategy
from robethichor.transport._auth import Identity, SessionAuth, TrustStore
from robethichor.transport._mux import Multiplexer
from robethichor.transport._mux_types import Channel, Out, Provider, Request
from robethichor.transport._session_types import SessionConfig, SessionResult
from robethichor.transport._wire import valid_name
from robethichor.transport._zenoh_config import (
    ZenohEntity,
    ZenohOptions,
    alive_key,
    close_zenoh,
    hello_key,
    put_options,
    session_key,
    undeclare,
    zenoh_config,
    zenoh_options_file,
)

__all__ = ["Provider", "ZenohTransport", "zenoh_config", "zenoh_options_file"]  # the last two:
# re-exported from _zenoh_config, where the one configuration builder is

_log = logging.getLogger(__name__)


#: Declared session publishers kept (the oldest is undeclared beyond this).
_MAX_PUBLISHERS = 64
#: How every message is sent (``_zenoh_config.put_options``): no silent drop, no batching.
_PRIORITY, _CONGESTION = put_options()


@dataclass(eq=False)
class _Waiter:
    """A blocked ``negotiate`` call and its result."""

    done: threading.Event
    result: SessionResult | None = None


class ZenohTransport:
    """An agent's negotiation endpoint on a Zenoh network. Use :meth:`open`.

    Thread-safe: ``negotiate`` may be called from several threads; each call
    blocks until its session ends (bounded by its timeout).
    """

    #: The protocol its records and ``/health`` name (the ros-compat transport says its own).
    protocol = "robethichor"

    def __init__(self, *, name: str, session: zenoh.Session, config: SessionConfig,
                 auth: SessionAuth | None) -> None:
        self._name = name
        self._z = session
        self._config = config
        # Every section takes the lock itself; the condition (on the same lock)
        # only waits and notifies: ``with`` on a Condition is two more Python
        # calls, on every message.
        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self._mux = Multiplexer(name=name, auth=auth, config=config,
                                wall_offset=time.time() - time.monotonic())
        self._publishers: OrderedDict[str, zenoh.Publisher] = OrderedDict()
        self._sid_from, self._sid_to = len(session_key("", "")) - 1, -len(name) - 1
        self._timer_at: float | None = None
        self._alive: set[str] = set()
        self._alive_cond = threading.Condition()
        self._on_result: Callable[[SessionResult], None] | None = None
        self._results: queue.Queue[SessionResult | None] = queue.Queue()
        self._stopping = False
        self._waiters: set[_Waiter] = set()
        self._subscribers: list[zenoh.Subscriber[None]] = []
        self._token: zenoh.LivelinessToken | None = None
        self._driver = threading.Thread(target=self._run, name=f"robethichor-timer-{name}",
                                        daemon=True)
        self._notifier = threading.Thread(target=self._notify_results,
                                          name=f"robethichor-results-{name}", daemon=True)

    @classmethod
    def open(
        cls,
        *,
        name: str,
        listen: Iterable[str] = (),
        connect: Iterable[str] = (),
        config: SessionConfig | None = None,
        lease: float = 1.0,
        multicast_scouting: bool = False,
        zenoh_options: ZenohOptions | None = None,
        identity: Identity | None = None,
        trust: TrustStore | None = None,
        insecure: bool = False,
    ) -> ZenohTransport:
        """Open a peer-mode Zenoh session for agent ``name`` and start the driver.

        ``listen``/``connect`` are Zenoh endpoints (``tcp/127.0.0.1:7447``,
        ``tls/host:port``); ``config`` is the default session timing; ``lease``
        (seconds) how fast a silent peer is declared gone. ``identity`` and
        ``trust`` authenticate every session; without them ``insecure=True``
        must be said explicitly.
        """
        if not valid_name(name):
            raise ValueError(f"agent name must match [A-Za-z0-9_.-]{{1,64}}, got {name!r}")
        if identity is None or trust is None:
            if not insecure:
                raise ValueError("an identity and a trust store are required "
                                 "(or insecure=True, explicitly)")
            auth = None
        else:
            if identity.name != name:
                raise ValueError(f"the identity is {identity.name!r}, not {name!r}")
            auth = SessionAuth(identity, trust)
        zconfig = zenoh_config(
            listen=listen, connect=connect, multicast_scouting=multicast_scouting,
            lease_ms=max(1, round(lease * 1000)), zenoh_options=zenoh_options,
        )
        try:
            zsession = zenoh.open(zconfig)
        except zenoh.ZError as error:
            raise RuntimeFailure(f"cannot open the Zenoh session for {name!r}: {error}") from error
        transport = cls(name=name, session=zsession, config=config or SessionConfig(), auth=auth)
        transport._start()
        return transport

    def _start(self) -> None:
        z = self._z
        me = self._name
        # Subscribers before the liveliness token: a peer that sees our token can
        # rely on our subscriptions being declared (they travel in that order).
        # ``partial`` rather than a lambda: one Python frame less per message.
        # zenoh-python runs each Python callback on a thread of its own (one
        # hand-over per message); ``zenoh.handlers.Callback(..., indirect=False)``
        # would run it on Zenoh's network thread instead, but it is marked
        # unstable and measured no faster here: a put from the network thread
        # costs more than the hand-over saves.
        self._subscribers.append(z.declare_subscriber(
            hello_key(me), functools.partial(self._on_sample, Channel.HELLO, "")
        ))
        self._subscribers.append(z.declare_subscriber(
            session_key("*", me), functools.partial(self._on_sample, Channel.SESSION, None)
        ))
        self._subscribers.append(z.liveliness().declare_subscriber(
            alive_key("*"), self._on_liveliness, history=True
        ))
        self._token = z.liveliness().declare_token(alive_key(me))
        self._driver.start()
        self._notifier.start()

    # -- public API -------------------------------------------------------------------

    @property
    def name(self) -> str:
        return self._name

    @property
    def authenticated(self) -> bool:
        """Whether sessions are authenticated (False only with ``insecure=True``)."""
        return self._mux.authenticated

    def set_vocabulary(self, vocabulary: tuple[tuple[str, str], ...]) -> None:
        """The (ontology, version) pairs every HELLO names from now on (docs/interop.md)."""
        with self._lock:
            self._mux.vocabulary = tuple(vocabulary)

    @property
    def dropped(self) -> dict[str, int]:
        """Messages dropped before reaching a session (unknown session, bad HELLO, ...)."""
        with self._lock:
            return self._mux.dropped

    def alive_peers(self) -> set[str]:
        """Agents whose liveliness token this transport currently sees."""
        with self._alive_cond:
            return set(self._alive)

    def wait_for_peer(self, peer: str, *, timeout: float) -> bool:
        """Block until ``peer``'s liveliness token is seen, at most ``timeout`` seconds."""
        with self._alive_cond:
            return self._alive_cond.wait_for(lambda: peer in self._alive, timeout=timeout)

    def saw(self, peer: str, when: float) -> None:
        """The robot's perception first saw ``peer`` at ``when`` (epoch seconds).

        ``peer`` then cannot claim to have reached the resource earlier. Without
        it, the moment its liveliness token was first seen is the bound.
        """
        with self._lock:
            self._mux.saw(peer, float(when))

    def negotiate(
        self,
        peer: str,
        *,
        party: Party,
        strategy: Strategy | None = None,
        arrival_time: float,
        timeout: float = 10.0,
        turn_timeout: float | None = None,
        tasks: Sequence[str] = (),
        round: tuple[str, str] | None = None,
    ) -> SessionResult:
        """Negotiate with ``peer`` as initiator about ``tasks``; blocks until the session ends.

        Ends within ``timeout`` seconds (plus scheduling slack) with the
        agreement, a refusal or the first-come-first-served fallback; never
        raises on a network fault. ``arrival_time`` is when this robot reached
        the contended resource (wall-clock seconds). If a session with
        ``peer`` is already running, this call joins it. ``round``
        ``(resource, round id)`` makes it one pair of a resource's round: the
        loser's ACCEPT then carries its signed concession, which both ends get
        in ``SessionResult.concession`` (docs/fleet.md).
        """
        if not valid_name(peer) or peer == self._name:
            raise ValueError(f"not a valid peer name: {peer!r}")
        if self._stopping:
            raise RuntimeFailure("the transport is closed")
        cfg = self._config
        turn = turn_timeout if turn_timeout is not None else min(cfg.turn_timeout, timeout)
        config = SessionConfig(
            turn_timeout=turn, overall_timeout=timeout,
            retransmit=min(cfg.retransmit, turn / 4), max_envelope_bytes=cfg.max_envelope_bytes,
        )
        waiter = _Waiter(threading.Event())
        request = Request(peer=peer, party=party, strategy=strategy, arrival=float(arrival_time),
                          tasks=tuple(sorted(tasks)), config=config, token=waiter,
                          round=round)
        with self._lock:
            if self._stopping:
                raise RuntimeFailure("the transport is closed")
            self._waiters.add(waiter)
            self._apply(self._mux.negotiate(request, time.monotonic()))
            self._wake()
        if not waiter.done.wait(timeout + turn + 5.0):
            raise RuntimeFailure(f"the negotiation with {peer!r} did not end in time")
        if waiter.result is None:
            raise RuntimeFailure(f"the transport closed during the negotiation with {peer!r}")
        return waiter.result

    def serve(
        self,
        provider: Provider,
        *,
        on_result: Callable[[SessionResult], None] | None = None,
        config: SessionConfig | None = None,
    ) -> None:
        """Answer HELLOs from now on: ``provider(peer, tasks)`` supplies our side or refuses.

        The provider runs on a Zenoh thread and must return quickly (the agent
        keeps its graded set ready). ``on_result`` receives every authenticated
        result of a session this robot answered without a caller of its own
        waiting on it, on another thread; ``config`` is the responder sessions'
        timing (default: the transport's).
        """
        with self._lock:
            self._on_result = on_result
            self._mux.serve(provider, config=config)

    def close(self) -> None:
        """Stop the threads and close the Zenoh session (running sessions are abandoned)."""
        if self._stopping:
            return
        with self._lock:
            self._stopping = True
            self._cond.notify_all()
            for waiter in self._waiters:
                waiter.done.set()  # no result: negotiate() raises RuntimeFailure
            self._waiters.clear()
        self._driver.join(timeout=5.0)
        self._results.put(None)
        self._notifier.join(timeout=5.0)
        token: list[ZenohEntity] = [self._token] if self._token is not None else []
        close_zenoh(self._z, [*token, *self._subscribers, *self._publishers.values()])
        self._publishers.clear()

    def __enter__(self) -> ZenohTransport:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def put(self, key: str, data: bytes) -> None:
        """Put ``data`` (a sealed statement, say) on ``key`` through this agent's session."""
        self._z.put(key, data)

    def subscribe(self, key: str, callback: Callable[[bytes], None]) -> None:
        """Call ``callback`` with the payload of every sample on ``key`` until ``close``.

        The callback runs on a Zenoh thread; an exception in it is logged, never raised.
        """
        def deliver(sample: zenoh.Sample) -> None:
            if self._stopping:
                return
            try:
                callback(sample.payload.to_bytes())
            except Exception:
                _log.exception("robethichor transport %s: a subscriber failed", self._name)

        with self._lock:
            self._subscribers.append(self._z.declare_subscriber(key, deliver))

    # -- Zenoh callbacks (Zenoh threads) -----------------------------------------------

    def _on_sample(self, channel: Channel, sid: str | None, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        if sid is None:
            # The subscription is ``robethichor/neg/*/<me>``: the session id is the
            # one chunk between the fixed prefix and our name.
            sid = str(sample.key_expr)[self._sid_from:self._sid_to]
        with self._lock:
            if self._stopping:
                return
            try:
                self._apply(self._mux.receive(channel, sid, data, time.monotonic()))
            except Exception:  # never let one bad message stop every negotiation
                _log.exception("robethichor transport %s: a message failed", self._name)
            self._wake()

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        agent = str(sample.key_expr).rsplit("/", 1)[-1]
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            if not (valid_name(agent) and self._mux.knows(agent)):
                return  # made-up names: not a peer, not worth a byte of memory
        with self._alive_cond:
            if alive:
                self._alive.add(agent)
            else:
                self._alive.discard(agent)
            self._alive_cond.notify_all()
        with self._lock:
            if self._stopping or not valid_name(agent):
                return
            if alive:
                self._mux.peer_seen(agent, time.time())
            else:
                self._apply(self._mux.peer_lost(agent, time.monotonic()))
                self._wake()

    # -- driver thread ----------------------------------------------------------------

    def _wake(self) -> None:
        """Wake the timer if the multiplexer now needs a tick earlier than it planned.

        Most turns push deadlines later, and a needless wake-up costs a context
        switch and the GIL on every message. Only the sessions the event touched
        can have moved (``Multiplexer.touched_deadline``); the timer itself looks
        at all of them when it wakes.
        """
        deadline = self._mux.touched_deadline()
        if deadline is not None and (self._timer_at is None or deadline < self._timer_at):
            self._cond.notify()

    def _run(self) -> None:
        """The timer thread: sleep until the earliest deadline, tick, repeat."""
        with self._lock:
            while not self._stopping:
                self._timer_at = self._mux.next_deadline()
                wait = None if self._timer_at is None else max(
                    0.0, self._timer_at - time.monotonic())
                self._cond.wait(wait)
                if self._stopping:
                    return
                try:
                    self._apply(self._mux.tick(time.monotonic()))
                except Exception:
                    _log.exception("robethichor transport %s: tick failed", self._name)

    def _apply(self, out: Out) -> None:
        """Publish the multiplexer's frames and hand its ended sessions over."""
        for send in out.sends:
            try:
                if send.channel is Channel.HELLO:
                    self._z.put(hello_key(send.peer), send.data, priority=_PRIORITY,
                               congestion_control=_CONGESTION, express=True)
                    continue
                key = session_key(send.sid, send.peer)
                publisher = self._publishers.get(key)
                if publisher is not None:
                    self._publishers.move_to_end(key)
                else:
                    # One declared publisher per session: a put through it costs
                    # about half of a put by key, on every turn.
                    publisher = self._publishers[key] = self._z.declare_publisher(
                        key, priority=_PRIORITY, congestion_control=_CONGESTION,
                        express=True)
                    while len(self._publishers) > _MAX_PUBLISHERS:
                        undeclare(self._publishers.popitem(last=False)[1])
                publisher.put(send.data)
            except zenoh.ZError:
                pass  # the session re-sends; a closed network ends in the fallback
        for ended in out.ended:
            result = ended.result
            for waiter in ended.tokens:
                if isinstance(waiter, _Waiter):  # the multiplexer's tokens are opaque to it
                    waiter.result = result
                    waiter.done.set()
                    self._waiters.discard(waiter)
            if ended.answered and self._on_result is not None:
                # Nobody to tell: no wake-up of the result thread, at the moment
                # the next negotiation's HELLO tends to arrive.
                self._results.put(result)
            _log.debug("robethichor session %s with %s ended: %s/%s", result.session_id,
                       result.peer, result.reason, result.decision)

    def _notify_results(self) -> None:
        while True:
            result = self._results.get()
            if result is None:
                return
            callback = self._on_result
            if callback is not None:
                try:
                    callback(result)
                except Exception:
                    _log.exception("robethichor transport %s: result callback failed",
                                   self._name)
