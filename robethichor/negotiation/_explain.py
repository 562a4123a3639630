"""Plain-language explanations of how a negotiation ended.

``explain`` sees both parties (a local ``negotiate``); ``explain_one_side``
is what one robot over the network can say, from its own transcript only.

An explanation names the offer that settled it and adds up the receiver's
weights in its own words: "B accepted A's third offer: in B's profile for
Airport, injured (3) + pregnant (3) + elderly (3) = 9 exceeds B's own 7". The
numbers are the receiver's, because the receiver decided. Without agreement it
says that no offer beat its receiver's own status, and that the hard-ethics
fallback (first come, first served) decides. It never lists a party's private
conditions: it only says how many counted in that party's own status.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

from robethichor._model import GradedSet, local_name

from ._messages import Decision, Kind, Outcome, Reply
from ._party import Party
from ._protocol import TranscriptEntry
from ._understood import understood, understood_text

__all__ = ["Explained", "explain", "explain_one_side", "ordinal"]


class Explained(Protocol):
    """What ``explain`` reads of a two-party result (``NegotiationResult`` has it all).

    A protocol rather than the result class itself, so that this module does not
    import ``_negotiate`` (which imports this one to build its explanation).
    """

    @property
    def names(self) -> tuple[str, str]: ...
    @property
    def starter(self) -> int: ...
    @property
    def winner(self) -> int | None: ...
    @property
    def rounds(self) -> int: ...
    @property
    def strategies(self) -> tuple[str, str]: ...
    @property
    def transcript(self) -> tuple[TranscriptEntry, ...]: ...


_ORDINALS = ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth",
             "ninth", "tenth")
_MAX_TERMS = 8  # longer offers are summarised, or n = 300 would print 300 terms
FALLBACK = "the hard-ethics fallback (first come, first served) decides who uses the resource"


def ordinal(n: int) -> str:
    """1 -> "first" ... 10 -> "tenth", then "11th", "22nd", ..."""
    if 1 <= n <= len(_ORDINALS):
        return _ORDINALS[n - 1]
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def _count(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _context(graded: GradedSet) -> str:
    if graded.context_class is None:
        return "its active context"
    return graded.label(graded.context_class)


def _in_profile(name: str, graded: GradedSet) -> str:
    """Where ``name``'s weights come from; with no active profile, say so (never invent one)."""
    if graded.profile is None and graded.context_class is None:
        return f"with no active context profile for {name} (every condition weighs 0)"
    return f"in {name}'s profile for {_context(graded)}"


def _sum_text(terms: Sequence[str], graded: GradedSet) -> tuple[str, int]:
    """ "a (3) + b (2)" in the receiver's labels and weights, and the total."""
    weights = [(graded.label(t) if graded.knows(t) else local_name(t), graded.weight(t))
               for t in terms]
    total = sum(w for _, w in weights)
    if len(weights) <= _MAX_TERMS:
        parts = [f"{label} ({w})" for label, w in weights]
    else:
        shown = weights[: _MAX_TERMS - 1]
        rest = weights[_MAX_TERMS - 1 :]
        parts = [f"{label} ({w})" for label, w in shown]
        parts.append(f"{len(rest)} more ({sum(w for _, w in rest)})")
    return " + ".join(parts) if parts else "nothing", total


def _sources(terms: Sequence[str], graded: GradedSet) -> str:
    """Where the receiver's weights come from, when the graded set records it."""
    if not graded.contributions:
        return ""
    parts = []
    for term in terms[:_MAX_TERMS]:
        contributions = graded.contributions.get(term, ())
        if not contributions:
            continue
        bits = []
        for c in contributions:
            disposition = graded.label(c.disposition)
            if c.grade is None:
                bits.append(f"{disposition} (not graded: 0)")
            elif c.sign < 0:
                bits.append(f"{disposition} (grade {c.grade}, negative impact: {c.value})")
            else:
                bits.append(f"{disposition} (grade {c.grade})")
        parts.append(f"{graded.label(term)} activates {', '.join(bits)}")
    return (" Where the weights come from: " + "; ".join(parts) + ".") if parts else ""


def _private_note(party: Party, name: str) -> str:
    private = sum(1 for c in party.conditions if not c.disclosable)
    if not private:
        return ""
    s = "" if private == 1 else "s"
    return f" ({name}'s own status counts {private} private condition{s} it never discloses)"


def explain(result: Explained, party1: Party, party2: Party) -> str:
    """Why ``result`` ended as it did, in the receivers' own weights."""
    parties = (party1, party2)
    names = result.names
    transcript = result.transcript
    index = {names[0]: 0, names[1]: 1}
    start = f"{names[result.starter - 1]} started."
    if result.winner is not None:
        text = start + " " + _explain_agreement(transcript, parties, names, index)
    else:
        text = start + " " + _explain_no_agreement(result, transcript, parties, names, index)
    read = understood_text(understood(transcript, parties, names), parties, names)
    return text + (" What each understood: " + read if read else "")


def _offer_terms(transcript: Sequence[TranscriptEntry], sender: str, upto: int) -> list[str]:
    terms: list[str] = []
    for entry in transcript:
        if entry.turn > upto:
            break
        if entry.sender == sender and entry.kind is Kind.OFFER:
            terms.extend(entry.disclosed)
    return terms


def _explain_agreement(
    transcript: Sequence[TranscriptEntry],
    parties: tuple[Party, Party],
    names: tuple[str, str],
    index: dict[str, int],
) -> str:
    accepted = next(e for e in transcript if e.decision == Reply.ACCEPT)
    s = index[accepted.sender]
    r = 1 - s
    sender, receiver = names[s], names[r]
    graded = parties[r].graded
    offers = sum(1 for e in transcript if e.sender == sender and e.kind is Kind.OFFER
                 and e.turn <= accepted.turn)
    terms = _offer_terms(transcript, sender, accepted.turn)
    text, total = _sum_text(terms, graded)
    own = parties[r].own_impact
    unknown = [local_name(t) for t in terms if not graded.knows(t)]
    out = (
        f"{receiver} accepted {sender}'s {ordinal(offers)} offer (turn {accepted.turn}): "
        f"{_in_profile(receiver, graded)}, {text} = {total} exceeds "
        f"{receiver}'s own {own}{_private_note(parties[r], receiver)}, so U = {total - own} > 0."
    )
    if unknown:
        out += f" {receiver}'s ontologies do not know {', '.join(unknown)}: they weigh 0."
    out += _sources(terms, graded)
    out += (f" {sender} wins and uses the resource first; {receiver} waits or replans"
            f" ({_count(accepted.turn, 'round')}).")
    return out


def _explain_no_agreement(
    result: Explained,
    transcript: Sequence[TranscriptEntry],
    parties: tuple[Party, Party],
    names: tuple[str, str],
    index: dict[str, int],
) -> str:
    parts = [f"No agreement after {_count(result.rounds, 'round')}: no offer beat its "
             "receiver's own status."]
    for s in (0, 1):
        r = 1 - s
        sender, receiver = names[s], names[r]
        offers = [e for e in transcript if e.sender == sender and e.kind is Kind.OFFER]
        if not offers:
            parts.append(f"{sender} had nothing it may disclose.")
            continue
        last = offers[-1]
        own = parties[r].own_impact
        parts.append(
            f"{sender}'s fullest offer ({_count(last.offer_size, 'condition')}, its "
            f"{ordinal(len(offers))}) was worth "
            f"{last.utility + own if last.utility is not None else '?'} "
            f"{_in_profile(receiver, parties[r].graded)}, not more than {receiver}'s own "
            f"{own}{_private_note(parties[r], receiver)}."
        )
    if transcript:
        final = transcript[-1]
        if final.kind is Kind.QUIT and len(transcript) >= 2 and \
                transcript[-2].kind is Kind.OFFER:
            s = index[final.sender]
            parts.append(
                f"{final.sender} quit at turn {final.turn}: its deadline "
                f"({result.strategies[s]}) had passed."
            )
        else:
            parts.append("Both ran out of offers.")
    parts.append(FALLBACK[0].upper() + FALLBACK[1:] + ".")
    return " ".join(parts)


def explain_one_side(
    *,
    me: str,
    peer: str,
    outcome: Outcome | str | None,
    decision: Decision,
    reason: str,
    rounds: int,
    first_come: str | None,
    transcript: Sequence[TranscriptEntry],
    labels: Callable[[str], str],
    refusal: str | None = None,
) -> str:
    """Why a negotiation ended as it did, from one robot's own transcript only.

    A robot over the network never sees the peer's profile nor, once the
    session ended, the peer's disclosures: it says what it disclosed itself
    (in its own ``labels``), the sizes and its own utilities of the peer's
    offers, and the fallback's reason when there was no agreement.
    """
    received = [e for e in transcript if e.sender != me and e.kind is Kind.OFFER]
    mine = [e for e in transcript if e.sender == me and e.kind is Kind.OFFER]
    if outcome == Outcome.WINNER:
        disclosed = [labels(t) for e in mine for t in e.disclosed]
        where = f" at turn {mine[-1].turn}" if mine else ""
        what = ", ".join(disclosed) if disclosed else "nothing"
        return (
            f"{peer} accepted our offer{where} (we disclosed: {what}): our user's conditions "
            f"outweighed {peer}'s full status under {peer}'s profile. We go first."
        )
    if outcome == Outcome.LOSER:
        accepted = next((e for e in reversed(received) if e.decision == Reply.ACCEPT),
                        received[-1] if received else None)
        if accepted is None:
            return f"We accepted {peer}'s offer: {peer} goes first."
        return (
            f"At turn {accepted.turn} {peer}'s offer of {accepted.offer_size} condition(s) "
            f"had utility {accepted.utility} > 0 under our active profile (it outweighs our "
            f"user's full status), so we accepted: {peer} goes first."
        )
    if reason == "refused":
        return f"The negotiation was refused ({refusal or 'no reason given'}): we wait."
    return _one_side_without_agreement(me, peer, outcome, decision, reason, rounds,
                                       first_come, received)


def _one_side_without_agreement(me: str, peer: str, outcome: Outcome | str | None,
                                decision: Decision, reason: str, rounds: int,
                                first_come: str | None,
                                received: Sequence[TranscriptEntry]) -> str:
    best = max((e.utility for e in received if e.utility is not None), default=None)
    if outcome == Outcome.NO_AGREEMENT:
        head = (
            f"No agreement after {rounds} rounds: no offer outweighed the receiver's full status"
            + (f" (the best of {peer}'s offers had utility {best} for us)" if best is not None
               else "")
            + "."
        )
    else:
        head = f"The negotiation did not finish ({reason} after {rounds} rounds)."
    if first_come is None:
        return head + (f" {peer}'s arrival time is unknown, so the fallback lets us wait "
                       "(never both robots proceed).")
    who = "we" if first_come == me else peer
    return head + (f" Hard-ethics fallback, first come first served: {who} arrived first, "
                   f"so we {'proceed' if decision is Decision.PROCEED else 'wait'}.")
