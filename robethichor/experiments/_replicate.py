"""EQ1/EQ2: every pair of personas negotiates in a context, each one starting once.

The published system drew the starter at random and the paper reports that
outcomes never depend on it; on the published personas one hospital pair does
(see SEMANTICS.md), so the experiment runs both starters of every unordered
pair and the summary names the pairs whose outcome changes with the starter.

Everything goes through the ontology path: the files (the paper's JSON or
Turtle) are loaded, converted and validated by ``robethichor.ontology``, and
each persona's graded set is derived once per context, before the runs, as a
robot derives it at the context change.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path
from typing import Any

from robethichor._errors import InputError
from robethichor._json import JsonObject
from robethichor._resources import data_dir
from robethichor.negotiation import Party
from robethichor.ontology import (
    Domain,
    Profile,
    Situation,
    load_context,
    load_domain,
    load_profiles,
    load_statuses,
)

from ._layout import SimulationLayout, find_simulation
from ._runner import MemoryRunner, Runner

__all__ = [
    "Progress",
    "ReplicationResult",
    "ReplicationRun",
    "default_replication_dir",
    "replicate",
]

#: ``progress(done, total, description)``: how the command line draws its bar.
Progress = Callable[[int, int, str], None]


def default_replication_dir() -> Path:
    """The bundled personas in Turtle (the paper's ten personas, airport and hospital)."""
    return data_dir("examples") / "replication"


def domain_warnings(domain: Domain) -> list[str]:
    """The domain files' warnings (a condition activating nothing, a task listing a
    disposition twice), which every experiment reports as ``validate`` does."""
    return [f"{domain.named_files}: {v.message}" for v in getattr(domain, "warnings", ())]


def situation_warnings(who: str, where: str, situation: Situation) -> list[str]:
    """What an experiment reports loudly about one user: no active profile, SHACL warnings."""
    found = []
    if situation.active_profile is None:
        found.append(f"{who}: no active profile in {where} ({situation.active_profile_reason}); "
                     "every condition weighs 0")
    for document in (situation.profile, situation.status, situation.context):
        for v in getattr(document, "warnings", ()):
            found.append(f"{document.source}: {v.message}")
    return found


@dataclass(frozen=True, slots=True)
class ReplicationRun:
    """One negotiation of persona ``users[0]`` (party 1) against ``users[1]`` (party 2)."""

    users: tuple[str, str]
    starter: str
    winner: str | None
    rounds: int
    seconds: float

    def as_json(self) -> JsonObject:
        return {
            "users": list(self.users),
            "starter": self.starter,
            "winner": self.winner,
            "rounds": self.rounds,
            "seconds": self.seconds,
        }


@dataclass(frozen=True)
class ReplicationResult:
    """All runs of one context, with the paper's summary (pairs reaching agreement)."""

    context: str
    personas: tuple[str, ...]
    runs: tuple[ReplicationRun, ...]
    timings: dict[str, float] = field(default_factory=dict)
    #: Loud notes: a persona with no active profile here (every weight 0), SHACL warnings.
    warnings: tuple[str, ...] = ()

    def winners(self, x: str, y: str) -> tuple[str | None, ...]:
        """The winner of every run between ``x`` and ``y`` (either order), one per run."""
        pair = {x, y}
        return tuple(run.winner for run in self.runs if set(run.users) == pair)

    def pairs(self) -> tuple[tuple[str, str], ...]:
        seen: dict[tuple[str, str], None] = {}
        for run in self.runs:
            seen.setdefault(run.users, None)
        return tuple(seen)

    def agreement_pairs(self) -> tuple[tuple[str, str], ...]:
        """Pairs that reached an agreement in every run (whoever started)."""
        return tuple(p for p in self.pairs() if all(w is not None for w in self.winners(*p)))

    def starter_dependent_pairs(self) -> tuple[tuple[str, str], ...]:
        """Pairs whose runs did not all end the same way: the starter decided."""
        return tuple(p for p in self.pairs() if len(set(self.winners(*p))) > 1)

    def summary(self) -> dict[str, Any]:  # Any: read by key by the CLI and the app
        pairs = self.pairs()
        agreements = self.agreement_pairs()
        return {
            "pairs": len(pairs),
            "agreements": len(agreements),
            "agreement_rate": len(agreements) / len(pairs) if pairs else 0.0,
            "runs": len(self.runs),
            "agreement_runs": sum(run.winner is not None for run in self.runs),
            "mean_seconds": (sum(r.seconds for r in self.runs) / len(self.runs)
                             if self.runs else 0.0),
            "starter_dependent_pairs": [list(p) for p in self.starter_dependent_pairs()],
        }

    def as_json(self) -> JsonObject:
        return {
            "context": self.context,
            "personas": list(self.personas),
            "runs": [run.as_json() for run in self.runs],
            "summary": self.summary(),
            "warnings": list(self.warnings),
        }


def replicate(
    root: Path | str | None = None,
    *,
    contexts: Iterable[str] | None = None,
    strategy: str = "declared",
    runner: Runner | None = None,
    progress: Progress | None = None,
    shapes: Iterable[Path | str] = (),
) -> tuple[ReplicationResult, ...]:
    """Run every unordered pair of personas, each starter once, in each context.

    ``root`` defaults to the bundled Turtle personas, ``contexts`` to every
    context the directory has (sorted by name). ``runner`` defaults to an
    in-memory runner with ``strategy``. ``shapes`` are added to the bundled
    shapes for every file. A persona with no active profile in a context is
    run (every weight 0) and named in that result's ``warnings``.
    """
    layout = find_simulation(root if root is not None else default_replication_dir())
    names = list(layout.contexts) if contexts is None else list(dict.fromkeys(contexts))
    for name in names:
        if name not in layout.contexts:
            raise InputError(
                f"no context {name!r} in this directory (have {', '.join(layout.contexts)})",
                source=layout.root, term=name,
            )
    runner = runner if runner is not None else MemoryRunner(strategy=strategy)
    pairs = list(combinations(layout.persona_names(), 2))
    total = 2 * len(pairs) * len(names)
    done = 0
    if progress is not None:
        progress(done, total, "loading ontologies")
    started = time.perf_counter()
    domain = load_domain(list(layout.domain) if layout.domain is not None else None,
                         shapes=tuple(shapes))
    profiles = dict(zip(
        layout.persona_names(),
        load_profiles([p.profile for p in layout.personas], domain=domain),
        strict=True,
    ))
    load_seconds = time.perf_counter() - started
    results: list[ReplicationResult] = []
    for name in names:
        if progress is not None:
            progress(done, total, f"{name}: loading")
        started = time.perf_counter()
        notes: list[str] = domain_warnings(domain)
        parties, timings = _context_parties(layout, name, domain, profiles, notes)
        timings["load"] += load_seconds
        runs: list[ReplicationRun] = []
        negotiate_seconds = 0.0
        for x, y in pairs:
            for starter in (1, 2):
                winner, rounds, seconds = runner(parties[x], parties[y], starter)
                negotiate_seconds += seconds
                users = (x, y)
                runs.append(ReplicationRun(
                    users=users,
                    starter=users[starter - 1],
                    winner=None if winner is None else users[winner - 1],
                    rounds=rounds,
                    seconds=seconds,
                ))
                done += 1
                if progress is not None:
                    progress(done, total, f"{name}: {x} vs {y}")
        timings["negotiate"] = negotiate_seconds
        timings["total"] = time.perf_counter() - started + load_seconds
        load_seconds = 0.0
        results.append(ReplicationResult(name, layout.persona_names(), tuple(runs), timings,
                                         tuple(notes)))
    return tuple(results)


def _context_parties(
    layout: SimulationLayout, context_name: str, domain: Domain, profiles: dict[str, Profile],
    notes: list[str] | None = None,
) -> tuple[dict[str, Party], dict[str, float]]:
    """Load one context and every persona's status in it, and derive their parties."""
    started = time.perf_counter()
    missing = [p for p in layout.personas if context_name not in p.statuses]
    if missing:
        persona = missing[0]
        raise InputError(
            f"persona {persona.name} has no status for the {context_name} context "
            f"(expected user_status_{context_name}.json or .ttl)",
            source=persona.profile.parent,
        )
    context = load_context(layout.contexts[context_name], domain=domain)
    statuses = load_statuses([p.statuses[context_name] for p in layout.personas], domain=domain)
    loaded = time.perf_counter()
    parties: dict[str, Party] = {}
    for persona, status in zip(layout.personas, statuses, strict=True):
        situation = Situation(domain, profile=profiles[persona.name], status=status,
                              context=context)
        parties[persona.name] = Party(
            name=persona.name, graded=situation.graded_set(), conditions=situation.conditions
        )
        if notes is not None:
            notes += situation_warnings(persona.name, context_name, situation)
    derived = time.perf_counter()
    return parties, {"load": loaded - started, "derive": derived - loaded}
