"""Benchmark: what one upload costs at the caps of ``robethichor._limits``.

Issue 18 asks that no single upload cost more than about a second of CPU on
the 2-core test machine, and that an input over a cap be refused at once. This
prints, per cap, the CPU seconds (``time.process_time``, median of 3 after
one warm-up) of loading and validating one document of the paper's JSON
(the form the issue measured: a 119 KB profile of 10,000 grades cost 11.7 s):

* at the default cap (500 grades, conditions, attributes): the most a default
  upload can cost;
* at twice the cap, with the cap raised by its environment variable (and the
  triples cap with it): what raising it costs;
* the issue's oversized input (10,000 terms), refused by the cap: the cost of
  the refusal.

Terms the bundled domain does not know (``d18`` onwards, ``condition_1`` …)
are the paper's legacy leniency (a warning each), so every term goes through
conversion, SHACL and the warning path, as in the issue's measurement. The
domain is loaded once, outside the figures (an agent loads it at start).

Run: ``python benchmarks/bench_bounds.py`` (about a minute on 2 cores).
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: cap name -> (loader name, a document of n terms)
DOCUMENTS: dict[str, tuple[str, Callable[[int], object]]] = {
    "grades": ("load_profile",
               lambda n: {"airport": {f"d{i}": i % 6 for i in range(1, n + 1)}}),
    "conditions": ("load_status",
                   lambda n: {f"condition_{i}": i % 2 == 0 for i in range(1, n + 1)}),
    "attributes": ("load_context",
                   lambda n: {"location": "airport",
                              **{f"attribute_{i}": i for i in range(1, n + 1)}}),
}
ISSUE_SIZE = 10_000


def _cpu(fn: Callable[[], object], runs: int = 3) -> tuple[float, str]:
    """Median CPU seconds of ``fn`` and how it ended (``loaded`` or the refusal)."""
    from robethichor._errors import RobEthiChorError
    from robethichor.ontology._validation import clear_report_cache

    times, outcome = [], ""
    for k in range(runs + 1):
        clear_report_cache()
        start = time.process_time()
        try:
            fn()
            outcome = "loaded"
        except RobEthiChorError as error:
            outcome = "refused: " + str(error).split(": ", 1)[-1][:70]
        if k:  # the first run warms up
            times.append(time.process_time() - start)
    return statistics.median(times), outcome


def main() -> int:
    import robethichor.ontology as ontology
    from robethichor._limits import ENVIRONMENT, Limits

    domain = ontology.load_domain()
    defaults = Limits()
    print(f"{'cap':<11} {'terms':>6} {'cap in force':>12} {'CPU s':>7}  outcome")
    with tempfile.TemporaryDirectory() as tmp:
        for cap, (loader, document) in DOCUMENTS.items():
            default = getattr(defaults, cap)
            for n, raised in ((default, None), (2 * default, 2 * default),
                              (ISSUE_SIZE, None)):
                name = {"grades": "ethic_profiles", "conditions": "user_status",
                        "attributes": "context"}[cap]
                path = Path(tmp, f"{name}_{n}.json")
                path.write_text(json.dumps(document(n)), encoding="utf-8")
                # A raised cap raises the triples cap with it (1,000 attributes are
                # more than 5,000 triples), as an operator would.
                variables = [ENVIRONMENT[cap], ENVIRONMENT["triples"]]
                if raised is not None:
                    os.environ[variables[0]] = str(raised)
                    os.environ[variables[1]] = str(10 * raised)
                load = getattr(ontology, loader)
                seconds, outcome = _cpu(lambda load=load, path=path: load(path, domain=domain))
                for variable in variables:
                    os.environ.pop(variable, None)
                print(f"{cap:<11} {n:>6} {raised or default:>12} {seconds:>7.2f}  {outcome}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
