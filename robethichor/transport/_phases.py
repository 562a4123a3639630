"""The phases of one session and the one table that says which input each phase takes.

Why a table: a session's safety rests on refusing input that does not belong
to its phase (a REVEAL before the HELLO it opens, a turn before the peer is
authenticated, anything after the end). Written as ``if`` chains spread over
the handlers, those refusals could only be checked by reading every handler;
as one table they are data a test enumerates (tests/transport/test_phases.py), and the
session's dispatch is one look-up (``step``) before any handler runs.

Phases (``Phase``), per role (``SessionRole``)::

    initiator:  IDLE --start--> HELLO_SENT --ANSWER--> NEGOTIATING --turns--> ENDED
    responder:  IDLE --start--> AWAITING_HELLO --HELLO--> ANSWERED --REVEAL--> NEGOTIATING ...

Events (``Event``) are the inputs from the peer, after the frame's signature
or MAC has been checked: the initiator's ``HELLO`` (it carries a
commitment), the responder's ``ANSWER`` (its HELLO, with a nonce), the
``REVEAL`` and a ``TURN`` (offer, empty, quit or accept). ``start`` is an
API call, not input (a second one is a ``RuntimeError``); time (``tick``)
and a lost peer end a started session in any phase and are not input either.

``step(role, phase, event)`` is the phase the event moves to, or the
``DropReason`` it is refused with. Every accepted event may instead end the
session (``ENDED``): the engine's last turn, a refusal confirmed, a deadline.
An accepted event can still be dropped by its handler for what it *says*
(``bad-handshake`` for a HELLO on other tasks, ``duplicate`` for a turn
already taken): the table is about *when*, the handlers about *what*.
Two refusals are refined by the session, not the table: ``duplicate`` (a
handshake message already taken) counts as ``bad-handshake`` when its bytes
differ from the one taken, and ``late`` (input after the end) is answered
with the session's last word when it repeats what that word answered.

Extension points: a new handshake message (an ontology statement in the
HELLO, a co-signed outcome after the last turn) is a new ``Event`` and a few
rows here; the test then demands a refusal for it in every other phase.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from types import MappingProxyType

from ._session_types import SessionRole
from ._wire import DropReason

__all__ = ["ALLOWED", "Event", "Phase", "REFUSED", "step"]


class Phase(StrEnum):
    """Where one side of a session is in its life."""

    IDLE = "idle"
    HELLO_SENT = "hello-sent"
    AWAITING_HELLO = "awaiting-hello"
    ANSWERED = "answered"
    NEGOTIATING = "negotiating"
    ENDED = "ended"


class Event(StrEnum):
    """An authenticated input from the peer."""

    HELLO = "hello"
    ANSWER = "answer"
    REVEAL = "reveal"
    TURN = "turn"


_I, _R = SessionRole.INITIATOR, SessionRole.RESPONDER

#: (role, phase, event) -> the phase the event moves to.
ALLOWED: Mapping[tuple[SessionRole, Phase, Event], Phase] = MappingProxyType({
    (_I, Phase.HELLO_SENT, Event.ANSWER): Phase.NEGOTIATING,
    (_I, Phase.NEGOTIATING, Event.TURN): Phase.NEGOTIATING,
    (_R, Phase.AWAITING_HELLO, Event.HELLO): Phase.ANSWERED,
    (_R, Phase.ANSWERED, Event.REVEAL): Phase.NEGOTIATING,
    (_R, Phase.NEGOTIATING, Event.TURN): Phase.NEGOTIATING,
})


def _refusal(role: SessionRole, phase: Phase, event: Event) -> DropReason:
    """Why ``event`` is refused in ``phase``: the rule behind every row of ``REFUSED``."""
    if phase is Phase.IDLE:
        return DropReason.OUT_OF_TURN  # not started: nothing is expected yet
    if phase is Phase.ENDED:
        return DropReason.LATE
    # A handshake message of the other role never comes from the peer.
    if (role is _I and event in (Event.HELLO, Event.REVEAL)) or (
            role is _R and event is Event.ANSWER):
        return DropReason.BAD_HANDSHAKE
    # The peer repeats a handshake message this side already took.
    taken = {(_I, Event.ANSWER): (Phase.NEGOTIATING,),
             (_R, Event.HELLO): (Phase.ANSWERED, Phase.NEGOTIATING),
             (_R, Event.REVEAL): (Phase.NEGOTIATING,)}
    if phase in taken.get((role, event), ()):
        return DropReason.DUPLICATE
    return DropReason.OUT_OF_TURN  # too early: a turn before the handshake, a REVEAL first


_PHASES = {_I: (Phase.IDLE, Phase.HELLO_SENT, Phase.NEGOTIATING, Phase.ENDED),
           _R: (Phase.IDLE, Phase.AWAITING_HELLO, Phase.ANSWERED, Phase.NEGOTIATING,
                Phase.ENDED)}

#: (role, phase, event) -> the reason it is refused, for every row ``ALLOWED`` lacks.
REFUSED: Mapping[tuple[SessionRole, Phase, Event], DropReason] = MappingProxyType({
    (role, phase, event): _refusal(role, phase, event)
    for role, phases in _PHASES.items() for phase in phases for event in Event
    if (role, phase, event) not in ALLOWED
})

_TABLE: dict[tuple[SessionRole, Phase, Event], Phase | DropReason] = {**REFUSED, **ALLOWED}


def step(role: SessionRole, phase: Phase, event: Event) -> Phase | DropReason:
    """The phase ``event`` moves ``role`` to from ``phase``, or why it is refused.

    A phase the role never has (a responder's ``HELLO_SENT``) refuses every
    event as ``out-of-turn``; the session never gets there.
    """
    return _TABLE.get((role, phase, event), DropReason.OUT_OF_TURN)
