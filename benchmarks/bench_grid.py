"""Wall time of the whole published EQ3 grid, end to end from the paper's JSON files.

    python benchmarks/bench_grid.py [--data DIR] [--max-dispositions N] [--repeat K]

Runs ``robethichor.experiments.scalability`` on the replication package's
``scalability/`` directory (by default the copy in ``tests/data``) for every
configuration with n <= 300 dispositions: 25 configurations x 100 ordered pairs
= 2,500 negotiations. The figures cover the whole path a user's command takes:

* ``load+validate``: read the JSON, convert it to RDF, one SHACL run for the 50
  profiles and one for the 250 statuses;
* ``derive``: active profile and graded set (SPARQL) of every user in every
  configuration, before any negotiation, as a robot does at the context change;
* ``negotiate``: the sum of the runs' timed negotiations (the paper's "seconds");
* ``total``: wall time of the ``scalability()`` call.

The target is a total of at most 6 s on the project's 2-core machine (issue 20). The
per-configuration table mirrors the paper's table of average times (there in
seconds per negotiation over a network; here milliseconds in memory).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from robethichor.experiments import find_scalability, scalability

DEFAULT_DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "replication" / \
    "scalability"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--max-dispositions", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=1, help="run the grid K times")
    args = parser.parse_args()

    sizes = sorted({c.dispositions for c in find_scalability(args.data).configs
                    if c.dispositions <= args.max_dispositions})
    for attempt in range(1, args.repeat + 1):
        begin = time.perf_counter()
        result = scalability(args.data, dispositions=sizes)
        wall = time.perf_counter() - begin
        t = result.timings
        print(f"run {attempt}: {len(result.runs)} negotiations in {len(result.table())} "
              f"configurations (n in {sizes})")
        print(f"  load+validate {t['load']:8.2f} s")
        print(f"  derive        {t['derive']:8.2f} s")
        print(f"  negotiate     {t['negotiate']:8.3f} s  "
              f"(mean {t['negotiate'] / len(result.runs) * 1e3:.3f} ms per negotiation)")
        print(f"  total         {wall:8.2f} s  (target <= 6 s, issue 20; < 30 s before)")
    cells = {(c.dispositions, c.percent_active): c for c in result.table()}
    percents = sorted({p for _, p in cells})
    print("\nmean negotiation time per configuration (ms), rows n, columns p%:")
    print("n".rjust(5) + "".join(f"{p:>10}%" for p in percents))
    for n in sizes:
        print(f"{n:>5}" + "".join(
            f"{cells[n, p].mean_seconds * 1e3:>11.3f}" if (n, p) in cells else " " * 11
            for p in percents))


if __name__ == "__main__":
    main()
