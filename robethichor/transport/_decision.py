"""What a robot does when its session ends: PROCEED or WAIT, and why at most one proceeds.

A pure function of how the session ended, kept apart so that the safety
argument below sits beside the only code it is about, and so that a test can
check the rule over every combination of its inputs without a session.

Safety: at most one party proceeds
----------------------------------
A party's :class:`Decision` is PROCEED in exactly two cases, and only once its
peer is authenticated:

(a) it is WINNER, which the engine only declares on *receiving* ACCEPT;
(b) it ended without agreement (QUIT, a timeout, the peer's liveliness lost),
    holds the agreed arrival pair, and first-come-first-served favours it:
    ``(bound_me, me) < (bound_peer, peer)``.

A party that *sends* ACCEPT is LOSER and ends: it never times out into (b).
Suppose both A and B proceed. Both by (a): each received an ACCEPT, which only
the peer can MAC, so each sent one and is LOSER — contradiction. A by (a), B by
(b): B sent ACCEPT and decided WAIT — contradiction. Both by (b): both hold the
same pair (the initiator fixes it on message 2, the responder adopts it on
message 3, and a message contradicting an earlier one is dropped), so the
strict order favours exactly one — contradiction. No timing assumption is
used; a forged, replayed or mutated message fails its MAC or signature and is
dropped like a lost one. With no fault, both follow the engine to its end.
"""

from __future__ import annotations

from robethichor.negotiation import Decision, Outcome

from ._handshake import first_come
from ._session_types import EndReason

__all__ = ["decide"]


def decide(*, me: str, peer: str, outcome: Outcome | None, reason: EndReason,
           authenticated: bool,
           bounds: tuple[float, float] | None) -> tuple[Decision, bool, str | None]:
    """``(decision, fallback, first come)`` for ``me`` at the end of a session.

    ``outcome`` is the engine's (``None``: it did not reach its end);
    ``bounds`` the agreed arrival pair ``(mine, the peer's)``, ``None`` when
    this side does not hold it (the handshake did not complete).
    """
    favoured = None
    if bounds is not None and reason is not EndReason.REFUSED:
        favoured = first_come(me, bounds[0], peer, bounds[1])
    if outcome is Outcome.WINNER and authenticated:
        return Decision.PROCEED, False, favoured
    if outcome is Outcome.LOSER or reason is EndReason.REFUSED:
        return Decision.WAIT, False, favoured
    return (Decision.PROCEED if favoured == me else Decision.WAIT), True, favoured
