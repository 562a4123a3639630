"""What each receiver understood of the other's terms, for explanations and JSON.

A receiver weighs an offered term by its own graded set: an own term by its
weight, a term of another vocabulary by what its mappings read it as (the
graded set's ``translations``, docs/interop.md), anything else not at all.
This module lists, per receiver, every term of the other side it did not read
as the same IRI: the contended tasks it read, and each disclosed condition,
with what it was understood as and why. Both parties are local (the CLI, the
experiments), or the list is the robot's own half (an agent's record).
"""

from __future__ import annotations

from collections.abc import Sequence

from robethichor._model import NOT_UNDERSTOOD, GradedSet, Understanding, local_name

from ._messages import Kind
from ._party import Party
from ._protocol import TranscriptEntry

__all__ = ["understood", "understood_text"]


def _received(graded: GradedSet, term: str) -> Understanding | None:
    found = graded.translations.get(term)
    if found is not None:
        return found
    if graded.knows(term):
        return None  # the same IRI: an own term
    return Understanding(term, None, NOT_UNDERSTOOD)


def understood(transcript: Sequence[TranscriptEntry], parties: Sequence[Party | None],
               names: Sequence[str]) -> list[tuple[int, Understanding]]:
    """(receiver index, understanding) for each foreign term, tasks first, once each."""
    out: list[tuple[int, Understanding]] = []
    seen: set[tuple[int, str]] = set()
    for r, party in enumerate(parties):
        if party is None:
            continue
        for u in party.graded.translations.values():
            if u.kind == "task" and (r, u.offered) not in seen:
                seen.add((r, u.offered))
                out.append((r, u))
    index = {name: i for i, name in enumerate(names)}
    for entry in transcript:
        if entry.kind is not Kind.OFFER or entry.sender not in index or len(parties) != 2:
            continue
        r = 1 - index[entry.sender]
        party = parties[r]
        if party is None:
            continue
        for term in entry.disclosed:
            found = _received(party.graded, term)
            if found is not None and (r, term) not in seen:
                seen.add((r, term))
                out.append((r, found))
    return out


def understood_text(found: Sequence[tuple[int, Understanding]], parties: Sequence[Party | None],
                    names: Sequence[str]) -> str:
    """One sentence per understood or not-understood term: offered, read as, and why."""
    parts = []
    for r, u in found:
        receiver, sender = names[r], names[1 - r] if len(names) == 2 else "the peer"
        party = parties[r]
        label = (party.graded.label(u.understood_as) if party is not None and
                 u.understood_as is not None else local_name(u.understood_as or ""))
        what = (f"the contended task {local_name(u.offered)}" if u.kind == "task"
                else f"{sender}'s {local_name(u.offered)}")
        if u.understood_as is None:
            weighs = "it contends nothing for it" if u.kind == "task" else "it weighs 0"
            note = f" ({u.note})" if u.note else ""
            parts.append(f"{receiver} did not understand {what} ({u.offered}){note}: {weighs}.")
        else:
            where = f", {u.source}" if u.source else ""
            extra = f"; {u.note}" if u.note else ""
            parts.append(f"{receiver} read {what} as {label} ({u.via}{where}{extra}).")
    return " ".join(parts)
