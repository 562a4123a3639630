"""k-party experiment: every k-subset of personas (or a seeded sample) ordered for one resource.

For each subset the k robots run ``negotiate_multilateral`` under several
starter assignments: every pair started by its earlier arrival ("first"), by
its later arrival ("last"), and ``draws`` fair random draws. That answers the
questions a fleet operator asks before trusting the order:

* **stability under who starts**: the share of subsets whose order is the same
  under every starter assignment tried (the bilateral replication found one
  starter-dependent pair; with k robots such a pair can move a robot's place);
* **cycles**: the share of subsets whose pairwise results are not transitive,
  so that ranked pairs had to overrule an edge;
* **disclosures per party**: conditions a robot disclosed over its k-1
  pairwise negotiations (the price of the pairwise design);
* **time**: wall time of one k-party negotiation, from graded sets to order.

Arrival order is the subset's order in the persona directory (the first
persona arrived first), so first-come edges are reproducible.
"""

from __future__ import annotations

import random
import statistics
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from math import comb
from pathlib import Path
from typing import Any

from robethichor._errors import InputError
from robethichor._json import JsonObject
from robethichor.negotiation import negotiate_multilateral
from robethichor.ontology import load_domain, load_profiles

from ._layout import find_simulation
from ._replicate import (
    Progress,
    _context_parties,
    default_replication_dir,
    domain_warnings,
)

__all__ = ["MultilateralResultSet", "MultilateralRun", "multilateral"]


@dataclass(frozen=True, slots=True)
class MultilateralRun:
    """One subset of personas in one context, under every starter assignment tried."""

    context: str
    members: tuple[str, ...]
    orders: tuple[tuple[str, ...], ...]
    cyclic: bool
    disclosures: dict[str, int]
    rounds: int
    seconds: float

    @property
    def stable(self) -> bool:
        return len(set(self.orders)) == 1

    def as_json(self) -> JsonObject:
        return {"context": self.context, "members": list(self.members),
                "orders": [list(o) for o in self.orders], "stable": self.stable,
                "cyclic": self.cyclic, "disclosures": self.disclosures,
                "rounds": self.rounds, "seconds": self.seconds}


@dataclass(frozen=True)
class MultilateralResultSet:
    """All runs, with a summary per (context, k)."""

    runs: tuple[MultilateralRun, ...]
    assignments: tuple[str, ...]
    sampled: bool
    timings: dict[str, float] = field(default_factory=dict)
    #: Loud notes, as the bilateral experiments have them: the domain's warnings (a
    #: task listing a disposition twice), a persona with no active profile, SHACL warnings.
    warnings: tuple[str, ...] = ()

    def summary(self) -> list[dict[str, Any]]:  # Any: rows the CLI's tables index by key
        cells: dict[tuple[str, int], list[MultilateralRun]] = {}
        for run in self.runs:
            cells.setdefault((run.context, len(run.members)), []).append(run)
        out = []
        for (context, k), runs in sorted(cells.items()):
            per_party = [v for r in runs for v in r.disclosures.values()]
            seconds = sorted(r.seconds for r in runs)
            out.append({
                "context": context,
                "k": k,
                "subsets": len(runs),
                "stable_rate": sum(r.stable for r in runs) / len(runs),
                "cyclic_rate": sum(r.cyclic for r in runs) / len(runs),
                "mean_disclosures_per_party": statistics.fmean(per_party),
                "max_disclosures_per_party": max(per_party),
                "mean_rounds": statistics.fmean(r.rounds for r in runs),
                "median_seconds": statistics.median(seconds),
                "p99_seconds": seconds[min(len(seconds) - 1, int(0.99 * len(seconds)))],
            })
        return out

    def as_json(self) -> JsonObject:
        return {"assignments": list(self.assignments), "sampled": self.sampled,
                "summary": self.summary(), "runs": [r.as_json() for r in self.runs],
                "timings": self.timings, "warnings": list(self.warnings)}


def _subsets(names: Sequence[str], k: int, sample: int | None,
             rng: random.Random) -> list[tuple[str, ...]]:
    """Every k-subset in directory order, or ``sample`` distinct ones drawn with ``rng``."""
    total = comb(len(names), k)
    if sample is None or sample >= total:
        return list(combinations(names, k))
    chosen: set[tuple[int, ...]] = set()
    while len(chosen) < sample:
        chosen.add(tuple(sorted(rng.sample(range(len(names)), k))))
    return [tuple(names[i] for i in idx) for idx in sorted(chosen)]


def multilateral(
    root: Path | str | None = None,
    *,
    parties: Iterable[int] = (3,),
    contexts: Iterable[str] | None = None,
    sample: int | None = None,
    draws: int = 2,
    seed: int = 0,
    strategy: str = "declared",
    progress: Progress | None = None,
) -> MultilateralResultSet:
    """Order every k-subset (or ``sample`` per k, seeded) of a persona directory's personas."""
    layout = find_simulation(root if root is not None else default_replication_dir())
    names = layout.persona_names()
    ks = list(dict.fromkeys(parties))
    for k in ks:
        if not 2 <= k <= len(names):
            raise InputError(f"--parties must be between 2 and {len(names)} (the personas of "
                             f"this directory), got {k}", source=layout.root, term=str(k))
    if sample is not None and sample < 1:
        raise InputError(f"--sample must be at least 1, got {sample}", term=str(sample))
    if draws < 0:
        raise InputError(f"--draws must be at least 0, got {draws}", term=str(draws))
    wanted = list(layout.contexts) if contexts is None else list(dict.fromkeys(contexts))
    for name in wanted:
        if name not in layout.contexts:
            raise InputError(f"no context {name!r} in this directory (have "
                             f"{', '.join(layout.contexts)})", source=layout.root, term=name)
    rng = random.Random(seed)
    plan = {k: _subsets(names, k, sample, rng) for k in ks}
    total = sum(len(v) for v in plan.values()) * len(wanted)
    assignments = ("first", "last", *(f"random:{i}" for i in range(draws)))
    started = time.perf_counter()
    if progress is not None:
        progress(0, total, "loading ontologies")
    domain = load_domain(list(layout.domain) if layout.domain is not None else None)
    profiles = dict(zip(names, load_profiles([p.profile for p in layout.personas],
                                             domain=domain), strict=True))
    notes: list[str] = domain_warnings(domain)
    runs: list[MultilateralRun] = []
    done = 0
    timings = {"load": time.perf_counter() - started, "negotiate": 0.0}
    for context in wanted:
        loaded, _ = _context_parties(layout, context, domain, profiles, notes)
        for k in ks:
            for members in plan[k]:
                group = [loaded[m] for m in members]
                orders = []
                first = None
                seconds = 0.0
                for assignment in assignments:
                    draw_rng = random.Random(f"{seed}:{assignment}:{','.join(members)}")
                    rule = "random" if assignment.startswith("random") else assignment
                    t0 = time.perf_counter()
                    result = negotiate_multilateral(group, starters=rule, strategy=strategy,
                                                    rng=draw_rng)
                    elapsed = time.perf_counter() - t0
                    if first is None:
                        first, seconds = result, elapsed
                    orders.append(result.order)
                    timings["negotiate"] += elapsed
                assert first is not None
                runs.append(MultilateralRun(context, tuple(members), tuple(orders),
                                            first.cyclic, first.disclosures, first.rounds,
                                            seconds))
                done += 1
                if progress is not None:
                    progress(done, total, f"{context}: k = {k}")
    timings["total"] = time.perf_counter() - started
    return MultilateralResultSet(tuple(runs), assignments, sample is not None, timings,
                                 tuple(dict.fromkeys(notes)))


def plot_multilateral(result: MultilateralResultSet, path: Path | str) -> Path:
    """Stability and cycle rates, disclosures per party and time, each over k."""
    from matplotlib.figure import Figure

    from ._plots import _check_path, _save

    path = _check_path(path)
    if not result.runs:
        raise ValueError("nothing to plot")
    summary = result.summary()
    figure = Figure(figsize=(14, 4.2), layout="constrained")
    rates, disclosed, timing = (figure.add_subplot(1, 3, i) for i in (1, 2, 3))
    for context in sorted({row["context"] for row in summary}):
        rows = [row for row in summary if row["context"] == context]
        ks = [row["k"] for row in rows]
        rates.plot(ks, [row["stable_rate"] for row in rows], marker="o",
                   label=f"{context}: order stable under starter")
        rates.plot(ks, [row["cyclic_rate"] for row in rows], marker="s", linestyle="--",
                   label=f"{context}: pairwise results cyclic")
        disclosed.plot(ks, [row["mean_disclosures_per_party"] for row in rows], marker="o",
                       label=f"{context}: mean")
        disclosed.plot(ks, [row["max_disclosures_per_party"] for row in rows], marker="^",
                       linestyle=":", label=f"{context}: max")
        runs = [r for r in result.runs if r.context == context]
        timing.scatter([len(r.members) for r in runs], [r.seconds * 1e3 for r in runs], s=8,
                       alpha=0.5, label=context)
    from matplotlib.ticker import MaxNLocator

    for axes in (rates, disclosed, timing):
        axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    rates.set_xlabel("robots k")
    rates.set_ylabel("share of subsets")
    rates.set_ylim(-0.05, 1.05)
    rates.set_title("stability and cycles")
    rates.legend(fontsize=7)
    disclosed.set_xlabel("robots k")
    disclosed.set_ylabel("conditions disclosed per robot")
    disclosed.set_title("disclosure cost (summed over k-1 peers)")
    disclosed.legend(fontsize=7)
    timing.set_xlabel("robots k")
    timing.set_ylabel("time (ms, log scale)")
    timing.set_yscale("log")  # a rare pause (GC, a loaded machine) would flatten the rest
    timing.set_title("one k-party negotiation")
    timing.legend(fontsize=7)
    return _save(figure, path)
