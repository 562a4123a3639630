"""The RobEthiChor-ROS negotiation protocol on a ROS 2 graph (optional mixed-fleet mode).

``RosCompatNode`` is one ROS node (default ``<namespace>/robethichor_negotiation``)
with a publisher and a subscription on the absolute topic ``/negotiation_msgs``,
announced with rmw_zenoh liveliness tokens, in a Zenoh session of its own
(peer mode, explicit endpoints, multicast scouting off). ``negotiate`` runs
one ``RosCompatNegotiator`` on it: Zenoh callbacks feed the state machine
under a lock and publish what it returns; the calling thread ticks its
deadlines. One negotiation at a time, as the ROS node (a second caller is
told the node is busy).

As the ROS engine does, a dice seen while no negotiation runs is kept, and
the next negotiation takes it as the opponent's: a ROS robot that started
first is met at once. Unlike the ROS engine, a kept dice expires after the
ROS dice wait (50 s), by which time its sender has left as "winner".

``RosCompatTransport`` is the node behind the agent's transport interface
(``negotiate``, ``serve``, ``authenticated``, ``dropped``, ``alive_peers``),
which ``robethichor agent --ros-compat`` injects into the agent (the agent
package does not import this one): results become ``SessionResult``s with
``authenticated`` false. A winner proceeds, which the authenticated transport
never allows without an authenticated peer: choosing this mode is the
operator's waiver. The protocol is unauthenticated (see ``_compat``), so
opening the node logs a warning saying so.
"""

from __future__ import annotations

import collections
import json
import logging
import secrets
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from typing import Any

from robethichor._errors import RuntimeFailure
from robethichor._model import local_name
from robethichor.negotiation import Decision, Kind, Outcome, Party, Strategy, TranscriptEntry
from robethichor.ontology import Domain
from robethichor.transport import Answer, EndReason, Provider, SessionResult, SessionRole

from ._bridge import BridgeConfig
from ._compat import (
    DICE_TIMEOUT,
    NEGOTIATION_TOPIC,
    CompatOutcome,
    CompatResult,
    RosCompatNegotiator,
    compat_negotiator,
)
from ._graph import Attachment, EntityKind, data_key, endpoint_token, gid_of, node_token
from ._types import STRING, TypeSupport, dds_type_name

__all__ = ["PROTOCOL", "NodeBusy", "RosCompatNode", "RosCompatTransport"]

_log = logging.getLogger(__name__)

#: What ``/health`` and every record say of this mode.
PROTOCOL = "ros-compat"


class NodeBusy(RuntimeFailure):
    """A negotiation is already running on this node (the ROS node answers empty then)."""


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
        self._busy = threading.Lock()
        self._kept: tuple[str, str, float] | None = None  # (engine id, text, when) of an idle dice
        # Our recent engines' ids: Zenoh delivers our own samples back, and they are no peer's dice.
        self._own: collections.deque[str] = collections.deque(maxlen=64)
        self.on_dice: Callable[[str], None] | None = None
        self.dropped = {"malformed": 0}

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
            self.dropped["malformed"] += 1
            return  # not a String: not this protocol's
        with self._cond:
            negotiator = self._active
            if negotiator is not None:
                self._send(negotiator.receive(text, now=time.monotonic()))
                if negotiator.result is not None:
                    self._cond.notify_all()
                return
            sender = self._keep(text)
        if sender is not None and self.on_dice is not None:
            self.on_dice(sender)

    def _keep(self, text: str) -> str | None:
        """Keep an idle dice (the first one, as the ROS engine); its sender, when newly kept."""
        try:
            message = json.loads(text)
            sender, key, content = str(message["id"]), message["key"], message["content"]
        except (ValueError, KeyError, TypeError):
            self.dropped["malformed"] += 1
            return None
        now = time.monotonic()
        if self._kept is not None and now - self._kept[2] > DICE_TIMEOUT:
            self._kept = None  # its sender stopped waiting long ago
        if key != "dice" or sender in self._own or self._kept is not None:
            return None
        if not isinstance(content, int) or isinstance(content, bool) or content <= 0:
            return None
        self._kept = (sender, text, now)
        return sender

    @property
    def kept_dice(self) -> str | None:
        """The engine id of the dice kept for the next negotiation, if any."""
        with self._cond:
            return None if self._kept is None else self._kept[0]

    def negotiate(self, negotiator: RosCompatNegotiator, *, dice: int | None = None,
                  timeout: float = 60.0, expect: str | None = None) -> CompatResult:
        """Run ``negotiator`` to its end (bounded by ``timeout`` seconds, then ``timeout``).

        A dice kept from before is fed first (the opponent started first), and
        only its engine's when ``expect`` names one (a responder answers that
        dice, not a later one). ``NodeBusy`` when a negotiation is running.
        """
        if not self._busy.acquire(blocking=False):
            raise NodeBusy("a ros-compat negotiation is already running on this robot")
        try:
            return self._run(negotiator, dice=dice, timeout=timeout, expect=expect)
        finally:
            self._busy.release()

    def _run(self, negotiator: RosCompatNegotiator, *, dice: int | None, timeout: float,
             expect: str | None) -> CompatResult:
        roll = dice if dice is not None else secrets.randbelow(100_000) + 1
        end = time.monotonic() + timeout
        with self._cond:
            self._own.append(negotiator.engine_id)
            kept, self._kept = self._kept, None
            if kept is not None and time.monotonic() - kept[2] > DICE_TIMEOUT:
                kept = None
            if expect is not None and (kept is None or kept[0] != expect):
                self._kept = kept
                raise NodeBusy("the dice to answer was taken by another negotiation")
            if kept is not None:
                negotiator.receive(kept[1], now=time.monotonic())
            self._active = negotiator
            try:
                self._send(negotiator.start(roll, now=time.monotonic()))
                while negotiator.result is None:
                    now = time.monotonic()
                    negotiator.tick(now)
                    if negotiator.result is not None:
                        break
                    if now >= end:
                        negotiator.stop()
                        break
                    wake = min(end, negotiator.deadline or end)
                    self._cond.wait(max(0.0, min(wake - now, 0.5)))
                assert negotiator.result is not None
                return negotiator.result
            finally:
                self._active = None


class RosCompatTransport:
    """The agent's transport in ``--ros-compat`` mode: negotiations on ``/negotiation_msgs``.

    ``domain`` names the party's terms as RobEthiChor-ROS does (``re:legacyName``,
    else local names). ``dice`` draws this side's dice (default: uniform in
    1..100000, as the ROS engine; tests pass a fixed one to pick the
    starter). Strategies are ignored: the ROS protocol has one, offering the
    first *i* true conditions, which is ``declared``. The peer name a caller
    gives is a label for the record: the protocol takes the first dice seen
    as the opponent, whoever sent it.
    """

    protocol = PROTOCOL
    authenticated = False

    def __init__(self, config: BridgeConfig, *, name: str, domain: Domain,
                 dice: Callable[[], int] | None = None,
                 turn_timeout: float | None = None) -> None:
        self.name = name
        self.domain = domain
        self.node = RosCompatNode(config)
        self._dice = dice
        self._turn_timeout = turn_timeout
        self._provider: Provider | None = None
        self._on_result: Callable[[SessionResult], None] | None = None
        self._pending: Callable[[str], bool] | None = None
        self._closed = False

    # -- lifecycle ----------------------------------------------------------------

    def open(self) -> RosCompatTransport:
        self.node.open()
        return self

    def __enter__(self) -> RosCompatTransport:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._closed = True
        self.node.on_dice = None
        self.node.close()

    # -- what the agent reads -----------------------------------------------------

    @property
    def dropped(self) -> dict[str, int]:
        return dict(self.node.dropped)

    def alive_peers(self) -> set[str]:
        """Empty: ROS engines have no stable name (a new id per negotiation)."""
        return set()

    # -- negotiating --------------------------------------------------------------

    def _negotiator(self, party: Party, tasks: Sequence[str]) -> RosCompatNegotiator:
        names = [self.domain.legacy_name(t) or local_name(t) for t in sorted(tasks)]
        negotiator = compat_negotiator(party, self.domain, engine_id=str(uuid.uuid4()),
                                       tasks=names or ("t1",))
        if self._turn_timeout is not None:
            negotiator.turn_timeout = self._turn_timeout
        return negotiator

    def negotiate(self, peer: str, *, party: Party, strategy: Strategy | str | None = None,
                  arrival_time: float = 0.0, timeout: float = 60.0,
                  tasks: Sequence[str] = ()) -> SessionResult:
        """One negotiation as initiator (``POST /negotiations``), bounded by ``timeout``."""
        return self._run(peer, party, tasks, timeout=timeout, role=SessionRole.INITIATOR)

    def _run(self, peer: str, party: Party, tasks: Sequence[str], *, timeout: float,
             role: SessionRole, expect: str | None = None) -> SessionResult:
        tasks = tuple(sorted(tasks or party.graded.tasks))
        negotiator = self._negotiator(party, tasks)
        began, wall = time.monotonic(), time.time()
        try:
            result = self.node.negotiate(negotiator, dice=self._dice() if self._dice else None,
                                         timeout=timeout, expect=expect)
        except NodeBusy as busy:
            return self._session(peer, None, role, tasks, party, wall, wall, refusal=str(busy))
        ended = wall + (time.monotonic() - began)
        return self._session(peer, result, role, tasks, party, wall, ended)

    def _session(self, peer: str, result: CompatResult | None, role: SessionRole,
                 tasks: tuple[str, ...], party: Party, started: float, ended: float,
                 refusal: str | None = None) -> SessionResult:
        """A ``SessionResult`` as the agent records it: unauthenticated, protocol ros-compat.

        A winner proceeds (the operator's waiver); a loser waits; no agreement
        and a timeout wait too: the first-come fallback needs both arrival
        times, which this protocol never exchanges.
        """
        if result is None:
            outcome, reason, decision, fallback = None, EndReason.REFUSED, Decision.WAIT, False
        elif result.outcome is CompatOutcome.TIMEOUT:
            outcome, reason, decision, fallback = None, EndReason.TIMEOUT, Decision.WAIT, True
        elif result.outcome is CompatOutcome.NO_AGREEMENT:
            outcome, reason = Outcome.NO_AGREEMENT, EndReason.NO_AGREEMENT
            decision, fallback = Decision.WAIT, True
        else:
            outcome, reason = Outcome(result.outcome.value), EndReason.AGREEMENT
            decision = Decision.PROCEED if outcome is Outcome.WINNER else Decision.WAIT
            fallback = False
        return SessionResult(
            session_id=uuid.uuid4().hex, me=self.name, peer=peer, outcome=outcome,
            decision=decision, fallback=fallback, reason=reason,
            rounds=0 if result is None else result.rounds,
            starter_is_me=None if result is None else result.starter_is_me,
            transcript=() if result is None else self._transcript(result, party, peer),
            dropped={}, first_come=None, started_at=started, ended_at=ended, role=role,
            authenticated=False, tasks=tasks, refusal=refusal,
        )

    def _transcript(self, result: CompatResult, party: Party,
                    peer: str) -> tuple[TranscriptEntry, ...]:
        """Our offers in full (terms back to IRIs), the peer's by size and our utility only."""
        terms = {self.domain.legacy_name(c.term) or local_name(c.term): c.term
                 for c in party.conditions}
        entries: list[TranscriptEntry] = []
        shown: set[str] = set()
        for turn in result.transcript:
            disclosed: tuple[str, ...] = ()
            if turn.mine:
                offered = [terms.get(name, name) for name in turn.conditions]
                disclosed = tuple(t for t in offered if t not in shown)
                shown.update(disclosed)
            entries.append(TranscriptEntry(
                turn=turn.turn, sender=self.name if turn.mine else peer,
                kind=Kind.OFFER if turn.kind == "offer" else Kind.QUIT,
                disclosed=disclosed, offer_size=turn.size, utility=turn.utility,
                decision=turn.decision))
        return tuple(entries)

    # -- answering ----------------------------------------------------------------

    def serve(self, provider: Provider, *,
              on_result: Callable[[SessionResult], None] | None = None,
              pending: Callable[[str], bool] | None = None, timeout: float = 60.0) -> None:
        """Take part when a ROS robot's dice appears while idle and ``pending(peer)`` is true.

        ``provider(peer, tasks)`` supplies our side (an ``Answer``) or a ``Refusal``
        (then the dice stays kept for the next ``negotiate``, as the ROS
        engine keeps it); ``pending`` is the Mission Controller's "a
        contention is pending" (without it, any time the provider agrees).
        The answer runs on a thread of its own; ``on_result`` gets its result.
        The peer is named ``ros-<engine id>``.
        """
        self._provider, self._on_result, self._pending = provider, on_result, pending
        self._serve_timeout = timeout
        self.node.on_dice = self._dice_seen

    def _dice_seen(self, engine: str) -> None:
        peer = f"ros-{engine}"[:64]
        if self._closed or (self._pending is not None and not self._pending(peer)):
            return
        threading.Thread(target=self._answer, args=(engine, peer), name="ros-compat-answer",
                         daemon=True).start()

    def _answer(self, engine: str, peer: str) -> None:
        provider = self._provider
        if provider is None or self.node.kept_dice != engine:
            return
        provided = provider(peer, ())
        if not isinstance(provided, Answer):
            _log.info("ros-compat: not answering %s: %s", peer, provided.reason)
            return
        party = provided.party
        result = self._run(peer, party, tuple(sorted(party.graded.tasks)),
                           timeout=self._serve_timeout, role=SessionRole.RESPONDER,
                           expect=engine)
        if result.reason is EndReason.REFUSED:
            return  # an initiator's negotiation took the kept dice first
        if self._on_result is not None and not self._closed:
            self._on_result(result)
