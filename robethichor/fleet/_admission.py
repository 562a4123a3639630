"""Admission: when a robot may open its round at a resource, from a liveliness snapshot.

Why this exists: a round's roster is *given* to its members, not agreed
(docs/fleet.md, "Admission"). Two groups handed rosters that do not know each
other, or a group handed a round id that sorts before one already running,
would each run the k-party queue among themselves, and each could hold the
resource. Watching a liveliness *subscription* before opening does not stop
that: two groups that open within the subscription's propagation time of each
other open before either sees the other. What does is a *query*: a robot
declares its token, then asks its router for every token at the resource
(``session.liveliness().get``), and decides on the answer. With every robot of
a resource behind one router, and each session's messages handled in the order
it sent them, of two robots the later one to query sees the earlier one's
token (the router answers from one table, and a robot's token reached that
table before its own query did). So two groups never both decide "nobody
else is here".

Seeing each other is not enough, since both would then wait for ever, so a
group key orders the groups: ``(round id in natural order, roster digest)``.
Every robot has up to three tokens at the resource, each a liveliness token
of its own session (they vanish with it):

* ``alive``: the robot is here (declared first, kept until it leaves);
* ``yield``: it saw a smaller group and will not open while any smaller group
  is here (declared only before it opens);
* ``open``: it has opened (kept until it leaves).

``decide`` is the rule, a pure function of the robot's own tokens and one
snapshot taken *after* its last change of them reached the router:

1. a member of its own group is ``open``: join it (drop ``yield`` first and
   look again);
2. a smaller group is here: declare ``yield`` and wait until it has gone;
3. still yielding: drop ``yield`` and look again;
4. a roster member is missing: wait;
5. a larger group's robot is here without ``yield`` (or ``open``), or a
   stranger claims this group: wait;
6. otherwise declare ``open`` and open.

Why no two groups are ever open at once (docs/fleet.md gives the argument;
the schedule model in tests/test_fleet_admission.py checks it over seeded
interleavings): let X of a smaller group and Y of a larger one both open. Y
opened on rule 6 on a snapshot without X, taken while Y had no ``yield``; so
X's token reached the router after that snapshot, X's own later snapshot
showed Y here without ``yield``, and X waits until Y has gone (rule 5). A
robot that joins (rule 1) does so without ``yield``, on an ``open`` marker, and
every chain of joins starts at a robot that opened on rule 6, so the same
argument covers it. Joining is what keeps a group from splitting when a
smaller group's robot arrives between two of its members' snapshots: the
member that already opened cannot be served without the one that yielded, so
the one that yielded must follow it in (without rule 1 the model stalls in
about 1 % of its schedules).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache

__all__ = ["ALIVE", "KINDS", "OPEN", "YIELD", "Admission", "Token", "decide",
           "group_key", "parse_token", "round_order"]

ALIVE, YIELD, OPEN = "alive", "yield", "open"
KINDS = (ALIVE, YIELD, OPEN)


def round_order(round_id: str) -> tuple[object, ...]:
    """Rounds of a resource run in natural order: ``r2`` before ``r10``."""
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", round_id))


@lru_cache(maxsize=4096)
def group_key(round_id: str, digest: str) -> tuple[object, ...]:
    """The order of groups at one resource: round id (natural order), then roster digest."""
    return (round_order(round_id), digest)


@dataclass(frozen=True)
class Token:
    """One liveliness token at a resource: whose, of which group, and which kind."""

    round_id: str
    digest: str
    name: str
    kind: str = ALIVE

    @property
    def group(self) -> tuple[object, ...]:
        return group_key(self.round_id, self.digest)


def parse_token(tail: str) -> Token | None:
    """``<round>/<digest>/<name>[/<kind>]`` (the key after ``.../alive/``), or ``None``."""
    parts = tail.split("/")
    if len(parts) == 3:
        parts.append(ALIVE)
    if len(parts) != 4 or parts[3] not in KINDS or not all(parts):
        return None
    return Token(*parts)


@dataclass(frozen=True)
class Admission:
    """What to do after one snapshot: tokens to drop, then to declare, then maybe open.

    ``blocking`` names whoever keeps the robot waiting (for its record); a
    robot that does not open looks again on its next tick.
    """

    undeclare: tuple[str, ...] = ()
    declare: tuple[str, ...] = ()
    open: bool = False
    reason: str = ""
    blocking: tuple[str, ...] = ()


def decide(me: str, round_id: str, digest: str, roster: Mapping[str, float] | Iterable[str],
           held: Iterable[str], snapshot: Iterable[Token]) -> Admission:
    """The admission rule (module docstring) for robot ``me`` holding the token kinds ``held``.

    ``snapshot`` is the router's answer to a liveliness query issued after the
    robot's last declaration or undeclaration; it may contain the robot's own
    tokens, which are ignored.
    """
    mine = group_key(round_id, digest)
    members = set(roster) - {me}
    have = set(held)
    kinds: dict[tuple[tuple[object, ...], str], set[str]] = {}
    for token in snapshot:
        if token.name == me and token.group == mine:
            continue
        kinds.setdefault((token.group, token.name), set()).add(token.kind)
    # 1. our group has opened: follow it in
    if any(OPEN in k for (g, n), k in kinds.items() if g == mine and n in members):
        if YIELD in have:
            return Admission(undeclare=(YIELD,), reason="joining the group (yield dropped)")
        return Admission(declare=(OPEN,), open=True, reason="joined the group")
    # 2. a smaller group is here: yield to it
    smaller = sorted({n for (g, n), k in kinds.items() if g < mine and ALIVE in k})
    if smaller:
        return Admission(declare=() if YIELD in have else (YIELD,),
                        reason="a smaller group is here", blocking=tuple(smaller))
    if YIELD in have:
        return Admission(undeclare=(YIELD,), reason="the smaller groups have gone")
    # 4. our roster must be here
    absent = sorted(n for n in members if ALIVE not in kinds.get((mine, n), set()))
    if absent:
        return Admission(reason="roster members missing",
                        blocking=tuple(absent))
    # 5. larger groups must have yielded (or gone); strangers in our group block
    blocking = sorted({n for (g, n), k in kinds.items()
                       if (g > mine and (OPEN in k or (ALIVE in k and YIELD not in k)))
                       or (g == mine and n not in members)})
    if blocking:
        return Admission(reason="another group is in the way",
                        blocking=tuple(blocking))
    # 6. nobody in the way
    return Admission(declare=(OPEN,), open=True, reason="nobody in the way")
