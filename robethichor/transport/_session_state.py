"""What one session holds, and what can be read of it: fields, checks, deadlines.

Why apart from the transitions (``_session_turns`` and ``_session``, its
subclasses): the session's state is long to list and its queries are many,
while what changes it is one protocol; h11 keeps its connection state and
its event handling apart for the same reason. Nothing here changes a field
after ``__init__``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from robethichor.negotiation import Negotiator, Party, Strategy

from . import _auth
from ._channel import SecureChannel
from ._phases import Phase
from ._session_types import SessionConfig, SessionResult, SessionRole
from ._wire import DropReason, Envelope, valid_name

__all__ = ["SessionState"]

#: Every drop counter at zero (copied per session: iterating the enum costs more).
_NO_DROPS = {reason.value: 0 for reason in DropReason}


class SessionState:
    """The fields of one side of one session (see ``_session.Session``).

    ``auth`` (our identity and the trust store) turns authentication on;
    ``None`` is the ``--insecure`` mode, in which frames are bare JSON. A
    responder is created with the ``party`` the robot chose for the
    initiator's tasks, or with ``refusal`` (a reason) and no party.
    """

    def __init__(
        self,
        *,
        role: SessionRole,
        me: str,
        peer: str,
        session_id: str,
        party: Party | None,
        strategy: Strategy | None = None,
        arrival_time: float,
        nonce: bytes,
        config: SessionConfig | None = None,
        auth: _auth.SessionAuth | None = None,
        tasks: Sequence[str] = (),
        previous: str = "",
        peer_seen: float | None = None,
        wall_offset: float = 0.0,
        refusal: str | None = None,
        ephemeral: bytes | None = None,
        round: tuple[str, str] | None = None,
        vocabulary: Sequence[tuple[str, str]] = (),
    ) -> None:
        if not (valid_name(me) and valid_name(peer) and valid_name(session_id)):
            raise ValueError("agent names and session ids must match [A-Za-z0-9_.-]{1,64}")
        if me == peer:
            raise ValueError(f"an agent cannot negotiate with itself ({me!r})")
        if len(nonce) != 32:
            raise ValueError("the nonce must be 32 random bytes")
        arrival = float(arrival_time)
        if not math.isfinite(arrival):
            raise ValueError(f"arrival_time must be finite, got {arrival_time!r}")
        self._role = role
        self._me = me
        self._peer = peer
        self._sid = session_id
        self._party = party
        self._strategy = strategy
        self._arrival = arrival
        self._nonce = nonce.hex()
        self._cfg = config or SessionConfig()
        self._auth = auth
        self._tasks = tuple(sorted(tasks))
        self._previous = previous
        self._peer_seen = peer_seen
        self._wall = wall_offset
        self._refusal = refusal
        # The ontologies each side speaks, signed in its HELLO (docs/interop.md).
        self._vocabulary = tuple((str(i), str(v)) for i, v in vocabulary)
        self._peer_vocabulary: tuple[tuple[str, str], ...] = ()
        #: Whether the peer's signed HELLO said it takes ticket frames (``"tk": 1``).
        self._peer_tickets = False
        # (resource, round id): this session is one pair of a resource's round, and its
        # loser signs its concession (only with identities: a MAC proves nothing to a third)
        if round is not None and not all(valid_name(n) for n in round):
            raise ValueError(f"not a (resource, round) pair of names: {round!r}")
        self._round: tuple[str, str] | None = (
            (round[0], round[1]) if round is not None and auth is not None else None)
        self._concession: bytes | None = None
        self._channel = SecureChannel(role=role, me=me, peer=peer, sid=session_id, auth=auth,
                                      ephemeral=ephemeral,
                                      max_size=self._cfg.max_envelope_bytes)
        self._dropped: dict[str, int] = dict(_NO_DROPS)
        self._started_at: float | None = None
        self._last_progress = 0.0
        self._last_sent = 0.0
        self._hello_1: bytes | None = None  # body of the initiator's HELLO
        self._hello_2: bytes | None = None  # body of the responder's HELLO
        self._peer_commit: str | None = None
        self._peer_nonce: str | None = None
        self._bound_me: float | None = None
        self._bound_peer: float | None = None
        self._authenticated = False
        self._phase = Phase.IDLE
        self._reveal: bytes | None = None  # body of the initiator's REVEAL
        self._starter: str | None = None
        self._machine: Negotiator | None = None
        self._peer_seq = 0
        self._pending: list[Envelope] = []
        self._terminal: Envelope | None = None
        self._result: SessionResult | None = None

    # -- read-only state --------------------------------------------------------------

    @property
    def session_id(self) -> str:
        return self._sid

    @property
    def me(self) -> str:
        return self._me

    @property
    def peer(self) -> str:
        return self._peer

    @property
    def role(self) -> SessionRole:
        return self._role

    @property
    def tasks(self) -> tuple[str, ...]:
        return self._tasks

    @property
    def arrival(self) -> float:
        """The arrival time this side claims."""
        return self._arrival

    @property
    def phase(self) -> Phase:
        """Where this side is (``_phases``): what input it takes next."""
        return self._phase

    @property
    def result(self) -> SessionResult | None:
        """The end of the session for this side; ``None`` while it runs."""
        return self._result

    @property
    def finished(self) -> bool:
        return self._result is not None

    @property
    def dropped(self) -> dict[str, int]:
        """Dropped input so far, per :class:`DropReason` value (a copy)."""
        return dict(self._dropped)

    @property
    def authenticated(self) -> bool:
        """Whether the peer has proved itself in this session (see the module docstring)."""
        return self._authenticated

    @property
    def ticket(self) -> bytes | None:
        """The key of the ticket our next HELLO to this peer may carry (``_admission``).

        ``None`` unless the peer's signed HELLO said it takes ticket frames: a robot
        of an earlier release drops a ``T`` frame, and would never answer again.
        """
        return self._channel.ticket if self._peer_tickets else None

    @property
    def handshake_complete(self) -> bool:
        """Whether this side holds the agreed arrival pair (the FCFS fallback is possible)."""
        return self._bound_me is not None and self._bound_peer is not None

    def next_deadline(self) -> float | None:
        """When :meth:`tick` must be called next; ``None`` once ended."""
        if self._result is not None or self._started_at is None:
            return None
        deadline = min(
            self._started_at + self._cfg.overall_timeout,
            self._last_progress + self._cfg.turn_timeout,
        )
        if self._pending:
            deadline = min(deadline, self._last_sent + self._cfg.retransmit)
        return deadline
