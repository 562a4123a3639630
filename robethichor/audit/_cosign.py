"""The post-session exchange in which two robots co-sign one outcome statement.

It runs after the bilateral session has ended, over the same authenticated
Zenoh session of each agent (its ``put`` and ``subscribe``), so the session
protocol itself is unchanged. Each robot puts two frames on the peer's
audit key ``robethichor/audit/<peer>/<me>``:

* ``H`` + Ed25519 signature + its ``Half`` (JSON), as soon as its session ends;
* ``C`` + its signature on the built statement + ``{"session", "robot"}``, once
  it holds both halves and they agree (``_outcome.build``).

A robot keeps the proof when the peer's ``C`` signature verifies on the
statement it built itself, so neither robot ever stores something the other
did not sign. Halves that arrive before the robot's own session ended wait
(bounded, like everything kept per session); unanswered frames are sent again
every ``resend`` seconds until ``give_up`` seconds have passed, when the
session is reported unconfirmed. A frame that does not verify (an untrusted
name, a bad signature, a malformed body) is dropped and counted.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from robethichor._json import JsonObject
from robethichor.transport import Identity, TrustStore

from ._outcome import Half, Mismatch, Proof, build, parts

__all__ = ["Cosigner", "audit_key"]

_log = logging.getLogger(__name__)

_SIG = 64
_MAX_FRAME = 64 * 1024
_MAX_PENDING = 1024


def audit_key(to: str, sender: str) -> str:
    """Where ``sender`` puts its frames for ``to`` (the ACL may grant each its own)."""
    return f"robethichor/audit/{to}/{sender}"


class PutSubscribe(Protocol):
    """What the exchange needs of the agent's transport (``ZenohTransport``)."""

    def put(self, key: str, data: bytes) -> None: ...

    def subscribe(self, key: str, callback: Callable[[bytes], None]) -> None: ...


@dataclass
class _Pending:
    began: float
    mine: Half | None = None
    my_frame: bytes = b""
    theirs: Half | None = None
    # halves that came before ours, by sender: only our peer's is used (another trusted
    # robot that saw the session id cannot pre-empt it)
    early: dict[str, Half] = field(default_factory=dict)
    statement: dict[str, Any] | None = None
    my_signature: bytes = b""
    sig_frame: bytes = b""
    their_signature: bytes | None = None
    sent: float = field(default=0.0)


class Cosigner:
    """One robot's side of the exchange (see the module docstring).

    ``on_proof(session, proof, parts)`` receives each co-signed statement and
    what its transcript digest is made of (``_outcome.parts``),
    ``on_failure(session, reason)`` each session that ends unconfirmed (the
    halves disagree, or the peer never answered).
    """

    def __init__(self, transport: PutSubscribe, identity: Identity, trust: TrustStore, *,
                 on_proof: Callable[[str, Proof, JsonObject], None],
                 on_failure: Callable[[str, str], None],
                 resend: float = 1.0, give_up: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._transport = transport
        self._identity = identity
        self._trust = trust
        self._on_proof = on_proof
        self._on_failure = on_failure
        self._resend = resend
        self._give_up = give_up
        self._clock = clock
        self._lock = threading.Lock()
        self._pending: OrderedDict[str, _Pending] = OrderedDict()
        self._done: OrderedDict[str, bytes] = OrderedDict()  # session -> our C frame
        self.dropped: dict[str, int] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def name(self) -> str:
        return self._identity.name

    def start(self) -> None:
        self._transport.subscribe(f"robethichor/audit/{self.name}/*", self.receive)
        self._thread = threading.Thread(target=self._sweep, name="cosign", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)

    # -- our half ----------------------------------------------------------------------

    def offer(self, half: Half) -> None:
        """Our session ``half.session`` has ended: send our half, finish if we can."""
        frame = b"H" + half.sign(self._identity) + half.body()
        with self._lock:
            entry = self._entry(half.session)
            entry.mine, entry.my_frame = half, frame
            entry.theirs = entry.early.pop(half.peer, entry.theirs)
            entry.early.clear()
            entry.sent = self._clock()
            sends, events = self._advance(half.session, entry)
        self._put(half.peer, frame)
        self._flush(half.peer, sends, events)

    # -- frames from peers -------------------------------------------------------------

    def receive(self, frame: bytes) -> None:
        """A frame from a peer (a Zenoh thread); dropped and counted unless it verifies."""
        if len(frame) > _MAX_FRAME or len(frame) < 1 + _SIG + 2 or frame[:1] not in b"HC":
            self._drop("malformed")
            return
        signature, body = bytes(frame[1:1 + _SIG]), bytes(frame[1 + _SIG:])
        try:
            data = json.loads(body)
        except ValueError:
            self._drop("malformed")
            return
        if frame[:1] == b"H":
            self._half(data, signature)
        else:
            self._cosignature(data, signature)

    def _half(self, data: Any, signature: bytes) -> None:
        try:
            half = Half.from_json(data)
        except ValueError:
            self._drop("malformed")
            return
        if half.peer != self.name or half.robot not in self._trust:
            self._drop("untrusted")
            return
        if not half.verify(self._trust, signature):
            self._drop("unauthenticated")
            return
        with self._lock:
            again = self._done.get(half.session)
            if again is None:
                if half.session not in self._pending and len(self._pending) >= _MAX_PENDING:
                    self._drop_locked("overflow")
                    return
                entry = self._entry(half.session)
                if entry.mine is None:
                    if half.robot not in entry.early and len(entry.early) >= 4:
                        self._drop_locked("overflow")
                        return
                    entry.early[half.robot] = half
                    return
                if half.robot != entry.mine.peer:
                    self._drop_locked("not-the-peer")
                    return
                if entry.theirs is not None and entry.theirs != half:
                    self._drop_locked("conflicting")
                    return
                entry.theirs = half
                sends, events = self._advance(half.session, entry)
        if again is not None:
            self._put(half.robot, again)  # the peer missed our signature: once more
            return
        self._flush(half.robot, sends, events)

    def _cosignature(self, data: Any, signature: bytes) -> None:
        if not isinstance(data, dict) or set(data) != {"session", "robot"} \
                or not isinstance(data["session"], str) or not isinstance(data["robot"], str):
            self._drop("malformed")
            return
        with self._lock:
            entry = self._pending.get(data["session"])
            if entry is None or entry.theirs is None or entry.theirs.robot != data["robot"]:
                self._drop_locked("unexpected")
                return
            entry.their_signature = signature
            sends, events = self._advance(data["session"], entry)
        self._flush(data["robot"], sends, events)

    # -- the state of one session (under the lock) ---------------------------------------

    def _entry(self, session: str) -> _Pending:
        entry = self._pending.get(session)
        if entry is None:
            entry = self._pending[session] = _Pending(began=self._clock())
        return entry

    def _advance(self, session: str, entry: _Pending) -> tuple[list[bytes], list[Any]]:
        """What to send and what to report now; removes a finished session."""
        sends: list[bytes] = []
        events: list[Any] = []
        if entry.mine is None or entry.theirs is None:
            return sends, events
        if entry.statement is None:
            try:
                entry.statement = build(entry.mine, entry.theirs)
            except Mismatch as error:
                del self._pending[session]
                events.append(("failure", session, str(error)))
                return sends, events
            entry.my_signature = Proof.signature(entry.statement, self._identity)
            body = json.dumps({"session": session, "robot": self.name}).encode()
            entry.sig_frame = b"C" + entry.my_signature + body
            sends.append(entry.sig_frame)
        if entry.their_signature is not None:
            peer = entry.theirs.robot
            proof = Proof(entry.statement, {self.name: entry.my_signature.hex(),
                                            peer: entry.their_signature.hex()})
            if self._trust.verify(peer, entry.their_signature, Proof.signed_bytes(proof.statement)):
                del self._pending[session]
                self._done[session] = entry.sig_frame
                while len(self._done) > _MAX_PENDING:
                    self._done.popitem(last=False)
                ordered = dict(sorted(proof.signatures.items()))
                events.append(("proof", session, (Proof(proof.statement, ordered),
                                                  parts(entry.mine, entry.theirs))))
            else:
                entry.their_signature = None
                self._drop_locked("unauthenticated")
        return sends, events

    def _flush(self, peer: str, sends: list[bytes], events: list[Any]) -> None:
        for frame in sends:
            self._put(peer, frame)
        for kind, session, value in events:
            try:
                if kind == "proof":
                    self._on_proof(session, *value)
                else:
                    self._on_failure(session, value)
            except Exception:  # a store's failure must not stop the exchange
                _log.exception("keeping the outcome of %s failed", session)

    def _put(self, peer: str, frame: bytes) -> None:
        try:
            self._transport.put(audit_key(peer, self.name), frame)
        except Exception:  # the transport is closing: the sweep or the peer will retry
            _log.debug("could not send an audit frame to %s", peer)

    def _drop(self, reason: str) -> None:
        with self._lock:
            self._drop_locked(reason)

    def _drop_locked(self, reason: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    # -- resending and giving up ----------------------------------------------------------

    def _sweep(self) -> None:
        while not self._stop.wait(self._resend / 2):
            self.tick()

    def tick(self) -> None:
        """Resend what is unanswered; report the sessions that waited too long."""
        now = self._clock()
        resend: list[tuple[str, bytes]] = []
        failed: list[Any] = []
        with self._lock:
            for session, entry in list(self._pending.items()):
                if now - entry.began > self._give_up:
                    del self._pending[session]
                    if entry.mine is not None:
                        failed.append(("failure", session, "the peer did not co-sign in time"))
                elif entry.mine is not None and now - entry.sent >= self._resend:
                    entry.sent = now
                    resend.append((entry.mine.peer, entry.my_frame))
                    if entry.sig_frame:
                        resend.append((entry.mine.peer, entry.sig_frame))
        for peer, frame in resend:
            self._put(peer, frame)
        self._flush("", [], failed)
