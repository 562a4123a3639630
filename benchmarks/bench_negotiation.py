"""Time one negotiation from derived graded sets (EQ3's worst case: everyone holds everything).

    python benchmarks/bench_negotiation.py [--runs N] [--data DIR]

For n = 25, 100, 300 dispositions at p = 100 % active conditions, users 1 and
2 of the scalability data hold all n conditions, so no offer beats the
receiver's full status and the negotiation ends with no agreement after
2n + 2 turns (602 at n = 300). Graded sets are derived before timing, as on a
robot they are derived at the context change (weight of s_i = user's grade of
d_i: the only task implicates every disposition positively).

Figures (min, median and p95 over ``--runs`` runs, in milliseconds; the
machine is shared, so the min shows the cost without interference):

* ``warm``: ``negotiate()`` on the same two parties, offer plans cached on them
  (an experiment that negotiates the same users repeatedly);
* ``cold``: fresh ``Party`` objects each run, so the plans are derived inside
  the timed call (a robot whose status just changed);
* ``machines``: two ``Negotiator``s driven by ``run_pair`` only (the protocol);
* ``+transcript``: ``negotiate()`` plus building the full transcript and the
  explanation, which are otherwise computed on first access.

The target is under 1 ms for n = 300 on the project's 2-core machine.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from robethichor import GradedSet, StatusCondition
from robethichor.negotiation import Negotiator, Party, negotiate, run_pair

DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "replication" / "scalability"
IRI = "https://w3id.org/robethichor/scalability#"


def _load(data: Path, n: int, user: int, percent: int) -> tuple[GradedSet, list[StatusCondition]]:
    activation = json.loads((data / "disposition_activation.json").read_text())
    grades = json.loads((data / str(n) / "profiles" / f"ethic_profiles_{n}-{user}.json")
                        .read_text())["sim"]
    status = json.loads((data / str(n) / "statuses" / str(percent)
                         / f"user_status_{n}_{percent}-{user}.json").read_text())
    weights = {IRI + c: sum(grades.get(d, 0) for d in ds) for c, ds in activation.items()}
    conditions = [StatusCondition(IRI + c, i) for i, (c, v) in enumerate(status.items(), 1) if v]
    return GradedSet(weights, context_class=IRI + "sim"), conditions


def _time(fn: Callable[[], object], runs: int) -> tuple[float, float, float]:
    for _ in range(min(50, runs)):
        fn()
    gc.collect()
    samples = []
    clock = time.perf_counter_ns
    for _ in range(runs):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    samples.sort()
    return (samples[0] / 1e6, statistics.median(samples) / 1e6,
            samples[int(0.95 * (len(samples) - 1))] / 1e6)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--data", type=Path, default=DATA)
    args = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"python {platform.python_version()}, {os.cpu_count()} cpus, load {load:.2f}, "
          f"{args.runs} runs per case")
    print(f"{'n':>4} {'turns':>6}  {'case':<12} {'min ms':>8} {'median ms':>10} {'p95 ms':>8}"
          f" {'us/turn':>8}")
    for n in (25, 100, 300):
        g1, c1 = _load(args.data, n, 1, 100)
        g2, c2 = _load(args.data, n, 2, 100)
        p1, p2 = Party("1", g1, c1), Party("2", g2, c2)
        result = negotiate(p1, p2, starter=1)
        assert not result.agreement, "p = 100 % should end without agreement"
        turns = result.rounds

        def machines(p1: Party = p1, p2: Party = p2) -> None:
            run_pair(Negotiator(p1, starts=True), Negotiator(p2, starts=False), starter=1)

        def full(p1: Party = p1, p2: Party = p2) -> None:
            r = negotiate(p1, p2, starter=1)
            r.transcript  # noqa: B018 - build it
            r.explanation  # noqa: B018

        cases: list[tuple[str, Callable[[], object]]] = [
            ("warm", lambda p1=p1, p2=p2: negotiate(p1, p2, starter=1)),
            ("cold", lambda g1=g1, c1=c1, g2=g2, c2=c2: negotiate(
                Party("1", g1, c1), Party("2", g2, c2), starter=1)),
            ("machines", machines),
            ("+transcript", full),
        ]
        for name, fn in cases:
            low, median, p95 = _time(fn, args.runs)
            print(f"{n:>4} {turns:>6}  {name:<12} {low:>8.3f} {median:>10.3f} {p95:>8.3f}"
                  f" {median * 1000 / turns:>8.2f}")


if __name__ == "__main__":
    main()
