"""EQ3: negotiation time over profile size (n dispositions) and active conditions (p%).

For every configuration (n, p), every ordered pair (i, j) of users negotiates,
``i = j`` included and user ``i`` starting, as in the paper's grid (100 runs per
configuration for ten users). The per-configuration table is the paper's table
of average times. All files are loaded with one SHACL run for the profiles and
one for the statuses, and every graded set is derived before the first run:
the clock of a run covers the negotiation only.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from statistics import fmean

from robethichor._json import JsonObject
from robethichor.negotiation import Party
from robethichor.ontology import (
    Situation,
    load_context,
    load_domain,
    load_profiles,
    load_statuses,
)

from ._layout import find_scalability
from ._replicate import Progress, domain_warnings, situation_warnings
from ._runner import MemoryRunner, Runner

__all__ = ["ConfigSummary", "ScalabilityResult", "ScalabilityRun", "scalability"]


@dataclass(frozen=True, slots=True)
class ScalabilityRun:
    """One run of user ``users[0]`` (party 1, the starter) against ``users[1]``.

    ``winner`` is a user index; when a user negotiates against itself the index
    cannot say which side won, so ``winner_party`` (1, 2 or ``None``) says it.
    """

    dispositions: int
    percent_active: int
    users: tuple[int, int]
    starter: int
    winner: int | None
    winner_party: int | None
    rounds: int
    seconds: float

    def as_json(self) -> JsonObject:
        return {
            "dispositions": self.dispositions,
            "percent_active": self.percent_active,
            "users": list(self.users),
            "starter": self.starter,
            "winner": self.winner,
            "winner_party": self.winner_party,
            "rounds": self.rounds,
            "seconds": self.seconds,
        }


@dataclass(frozen=True, slots=True)
class ConfigSummary:
    """One cell of the table of average times."""

    dispositions: int
    percent_active: int
    runs: int
    agreements: int
    mean_rounds: float
    mean_seconds: float
    max_seconds: float

    def as_json(self) -> JsonObject:
        return {
            "dispositions": self.dispositions,
            "percent_active": self.percent_active,
            "runs": self.runs,
            "agreements": self.agreements,
            "mean_rounds": self.mean_rounds,
            "mean_seconds": self.mean_seconds,
            "max_seconds": self.max_seconds,
        }


@dataclass(frozen=True)
class ScalabilityResult:
    """Every run of the grid, in (n, p, i, j) order, and where the time went.

    ``timings`` holds ``load`` (read, convert, validate), ``derive`` (active
    profiles, graded sets) and ``negotiate`` (sum of the runs' seconds) and
    ``total`` (wall time of the whole experiment).
    """

    runs: tuple[ScalabilityRun, ...]
    timings: dict[str, float] = field(default_factory=dict)
    #: Loud notes: users with no active profile (every weight 0), SHACL warnings.
    warnings: tuple[str, ...] = ()

    def table(self) -> tuple[ConfigSummary, ...]:
        cells: dict[tuple[int, int], list[ScalabilityRun]] = {}
        for run in self.runs:
            cells.setdefault((run.dispositions, run.percent_active), []).append(run)
        return tuple(
            ConfigSummary(
                dispositions=n,
                percent_active=p,
                runs=len(runs),
                agreements=sum(r.winner_party is not None for r in runs),
                mean_rounds=fmean(r.rounds for r in runs),
                mean_seconds=fmean(r.seconds for r in runs),
                max_seconds=max(r.seconds for r in runs),
            )
            for (n, p), runs in sorted(cells.items())
        )

    def as_json(self) -> JsonObject:
        return {
            "runs": [run.as_json() for run in self.runs],
            "table": [cell.as_json() for cell in self.table()],
            "summary": {
                "configurations": len(self.table()),
                "runs": len(self.runs),
                "agreement_runs": sum(r.winner_party is not None for r in self.runs),
                "mean_seconds": fmean(r.seconds for r in self.runs) if self.runs else 0.0,
                "timings": dict(self.timings),
            },
            "warnings": list(self.warnings),
        }


def scalability(
    root: Path | str,
    *,
    dispositions: Iterable[int] | None = None,
    percents: Iterable[int] | None = None,
    strategy: str = "declared",
    runner: Runner | None = None,
    progress: Progress | None = None,
    shapes: Iterable[Path | str] = (),
) -> ScalabilityResult:
    """Run the EQ3 grid found in ``root``, restricted to ``dispositions`` × ``percents``.

    ``shapes`` are added to the bundled shapes; a user with no active
    profile is run (every weight 0) and named in ``warnings``.
    """
    layout = find_scalability(root, dispositions=dispositions, percents=percents)
    runner = runner if runner is not None else MemoryRunner(strategy=strategy)
    total = sum(len(config.users) ** 2 for config in layout.configs)
    if progress is not None:
        progress(0, total, "loading and validating")
    started = time.perf_counter()
    domain = load_domain(list(layout.domain) if layout.domain is not None else None,
                         shapes=tuple(shapes))
    context = load_context(layout.context, domain=domain)
    notes: list[str] = domain_warnings(domain)
    profile_paths = sorted({path for config in layout.configs for path in config.profiles.values()})
    profiles = dict(zip(profile_paths, load_profiles(profile_paths, domain=domain),
                        strict=True))
    status_paths = [path for config in layout.configs for path in config.statuses.values()]
    statuses = dict(zip(status_paths, load_statuses(status_paths, domain=domain),
                        strict=True))
    loaded = time.perf_counter()
    if progress is not None:
        progress(0, total, "deriving graded sets")
    grid: list[tuple[int, int, dict[int, Party]]] = []
    for config in layout.configs:
        parties: dict[int, Party] = {}
        for i in config.users:
            situation = Situation(domain, profile=profiles[config.profiles[i]],
                                  status=statuses[config.statuses[i]], context=context)
            parties[i] = Party(name=str(i), graded=situation.graded_set(),
                               conditions=situation.conditions)
            notes += situation_warnings(f"user {i} (n={config.dispositions}, "
                                        f"p={config.percent_active}%)", "the grid's context",
                                        situation)
        grid.append((config.dispositions, config.percent_active, parties))
    derived = time.perf_counter()
    runs: list[ScalabilityRun] = []
    negotiate_seconds = 0.0
    for n, p, parties in grid:
        label = f"n={n}, p={p}%"
        for i, party_i in parties.items():
            for j, party_j in parties.items():
                winner, rounds, seconds = runner(party_i, party_j, 1)
                negotiate_seconds += seconds
                runs.append(ScalabilityRun(
                    dispositions=n,
                    percent_active=p,
                    users=(i, j),
                    starter=i,
                    winner=None if winner is None else (i, j)[winner - 1],
                    winner_party=winner,
                    rounds=rounds,
                    seconds=seconds,
                ))
                if progress is not None:
                    progress(len(runs), total, label)
    timings = {
        "load": loaded - started,
        "derive": derived - loaded,
        "negotiate": negotiate_seconds,
        "total": time.perf_counter() - started,
    }
    return ScalabilityResult(tuple(runs), timings, tuple(dict.fromkeys(notes)))
