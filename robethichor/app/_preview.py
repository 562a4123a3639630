""""What would my robot do?": the draft profile against a handful of encounters, in memory.

Before saving, the card screen can show how the draft would decide against
the people the robot might meet: the personas bundled with the domain (the
paper's ten, for the bundled ontologies) or the users a domain's author
ships in a ``users/`` folder beside the domain's files (``<name>_profile.ttl``
with ``<name>_status.ttl``, or ``<name>/profile.ttl`` with a
``<name>/status*.ttl``). Each encounter is negotiated on the robot itself
with ``robethichor.negotiation.negotiate``, the user's robot speaking first,
exactly as ``robethichor negotiate --first 1`` would on the same files: who
goes first, after how many rounds, and the engine's own explanation.
Nothing leaves the robot and nothing is saved; the draft is validated by the
same loader and SHACL shapes as a saved profile.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from robethichor._resources import data_dir
from robethichor.agent import Agent
from robethichor.negotiation import Party, negotiate
from robethichor.ontology import (
    Document,
    Situation,
    load_profile,
    load_status,
    party_label,
)

if TYPE_CHECKING:
    from robethichor.ontology import Context, Observations, Profile, Status

__all__ = ["Encounter", "Encounters", "Outcome", "place_names"]

#: At most this many encounters are shown (a phone screen, and a bounded amount of work).
LIMIT = 10


@dataclass(frozen=True)
class Encounter:
    """A user the robot may meet: a name and their profile and status files."""

    name: str
    profile: Path
    status: Path


@dataclass(frozen=True)
class Outcome:
    """How the draft decides one encounter."""

    name: str
    key: str  # the encounter's folder or file name, stable across languages
    winner: str  # "me", "them" or "none" (no agreement: first come, first served)
    rounds: int
    explanation: str


def place_names(context_classes: Iterable[str]) -> set[str]:
    """The robot's context classes by lowercased local name ("airport"), as personas name files."""
    return {re.split(r"[#/]", str(iri))[-1].lower() for iri in context_classes}


def _pairs(folder: Path) -> list[tuple[str, Path, Path]]:
    """``users/``: ``<name>_profile.ttl`` + ``<name>_status.ttl``, or ``<name>/`` folders."""
    out = []
    for profile in sorted(folder.glob("*_profile.ttl")):
        name = profile.name.removesuffix("_profile.ttl")
        status = folder / f"{name}_status.ttl"
        if status.is_file():
            out.append((name, profile, status))
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        statuses = sorted(sub.glob("status*.ttl"))
        if (sub / "profile.ttl").is_file() and statuses:
            out.append((sub.name, sub / "profile.ttl", statuses[0]))
    return out


class Encounters:
    """The users the preview negotiates against, for one agent's domain, loaded once."""

    def __init__(self, agent: Agent) -> None:
        self.agent = agent
        self._loaded: dict[tuple[Path, Path], tuple[Profile, Status] | None] = {}
        self._lock = threading.Lock()

    def candidates(self, context_names: set[str]) -> list[Encounter]:
        """The encounters that fit the robot's place (its context classes' legacy names)."""
        found: list[Encounter] = []
        personas = data_dir("examples") / "replication" / "personas"
        bundled = data_dir("ontologies").resolve()
        sources = {Path(s).resolve().parent for s in self.agent.domain.sources
                   if isinstance(s, str | Path)}
        if bundled in sources and personas.is_dir():
            for folder in sorted(p for p in personas.iterdir() if p.is_dir()):
                for name in sorted(context_names):
                    status = folder / f"user_status_{name}.ttl"
                    if status.is_file():
                        found.append(Encounter(folder.name, folder / "ethic_profiles.ttl", status))
                        break
        for source in sorted(sources - {bundled}):
            users = source / "users"
            if users.is_dir():
                found += [Encounter(n, p, s) for n, p, s in _pairs(users)]
        return found[:LIMIT]

    def _load(self, encounter: Encounter) -> tuple[Profile, Status] | None:
        key = (encounter.profile, encounter.status)
        with self._lock:
            if key not in self._loaded:
                domain = self.agent.domain
                try:
                    profile = load_profile(encounter.profile, domain=domain)
                    status = load_status(encounter.status, domain=domain)
                except Exception:  # noqa: BLE001 - a shipped user that does not load is skipped
                    self._loaded[key] = None
                else:
                    self._loaded[key] = (profile, status)
            return self._loaded[key]

    def parties(self, context: Context, context_names: set[str]) -> list[tuple[str, Party]]:
        """Each encounter (key, party) in the robot's context (the engine's default tasks)."""
        out = []
        for encounter in self.candidates(context_names):
            loaded = self._load(encounter)
            if loaded is None:
                continue
            profile, status = loaded
            situation = Situation(self.agent.domain, profile=profile, status=status,
                                  context=context)
            label = party_label(situation.user, [status.graph, profile.graph]) or encounter.name
            out.append((encounter.name,
                        Party(label, situation.graded_set(), situation.conditions)))
        return out

    def preview(self, draft: bytes, status: Status | None, context: Context,
                observations: Observations | None,
                context_names: set[str]) -> list[Outcome]:
        """The draft profile (Turtle) against every encounter; raises if the draft is invalid."""
        domain = self.agent.domain
        profile = load_profile(Document(draft, format="turtle", source="the draft profile"),
                               domain=domain, base=f"urn:robethichor:agent:{self.agent.name}:draft")
        mine = Situation(domain, profile=profile, status=status, context=context,
                         observations=observations)
        me = Party(self.agent.name, mine.graded_set(), mine.conditions)
        outcomes = []
        for key, other in self.parties(context, context_names):
            result = negotiate(me, other, starter=1)
            winner = "none" if result.winner is None else "me" if result.winner == 1 else "them"
            outcomes.append(Outcome(other.name, key, winner, result.rounds, result.explanation))
        return outcomes
