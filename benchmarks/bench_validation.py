"""Benchmark: SHACL validation of statuses and profiles on load.

For n = 25, 100 and 300 conditions and dispositions (the replication's
scalability cases, the domain cut to n) this prints, median of 7 runs after
one warm-up load:

* status / profile load+validate: ``load_status`` / ``load_profile`` of one
  RobEthiChor-ROS JSON file (conversion plus SHACL);
* of which validate: the same file loaded with ``validate=False`` subtracted;
* batch of 10 at n = 300: ``load_statuses`` / ``load_profiles`` of ten files
  in one SHACL run (median of 3), and a batch of ten files when one of them
  names an unknown condition, and that file alone (the report path: pyshacl
  builds the report and each result is attributed to its file).

Targets at n = 300: status < 80 ms, profile < 120 ms, a batch of ten no more
than ten single loads.

Then the figure of issue 20 beside its baseline, in the same run: one n = 300
profile validated against the full shapes and the domain (``validate_graphs``,
the loaders' path: the oxigraph store, the reused background, the closed
vocabulary), in CPU milliseconds, against plain ``pyshacl.validate`` on
rdflib's memory store over the same document plus the domain (no marks, no
background; median of 3, it takes seconds). Target: <= 30 ms and >= 150x.

Run: ``python benchmarks/bench_validation.py`` (under a minute on 2 cores).
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from _scalability_data import SCALABILITY, trimmed_domain_files


def _median_ms(fn: Callable[[], object], runs: int) -> float:
    """Median wall time of ``fn``, each run validating afresh (the report cache emptied)."""
    from robethichor.ontology._validation import clear_report_cache

    times = []
    for _ in range(runs):
        clear_report_cache()
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


def _statuses(n: int) -> list[Path]:
    return sorted((SCALABILITY / str(n) / "statuses" / str(min(n, 100))).glob("*.json"))


def _profiles(n: int) -> list[Path]:
    return sorted((SCALABILITY / str(n) / "profiles").glob("*.json"))


def _single(n: int, runs: int = 7) -> str:
    from robethichor.ontology import load_domain, load_profile, load_status

    with tempfile.TemporaryDirectory() as tmp:
        domain = load_domain(trimmed_domain_files(n, Path(tmp)))
        status, profile = _statuses(n)[0], _profiles(n)[0]
        load_status(status, domain=domain)  # warm the shape, query and domain caches
        load_profile(profile, domain=domain)
        s_all = _median_ms(lambda: load_status(status, domain=domain), runs)
        s_read = _median_ms(lambda: load_status(status, domain=domain, validate=False), runs)
        p_all = _median_ms(lambda: load_profile(profile, domain=domain), runs)
        p_read = _median_ms(lambda: load_profile(profile, domain=domain, validate=False), runs)
    return (
        f"{n:>4} {s_all:>14.0f} ms {s_all - s_read:>11.0f} ms "
        f"{p_all:>15.0f} ms {p_all - p_read:>11.0f} ms"
    )


def _batch(n: int = 300, runs: int = 3) -> list[str]:
    from robethichor.ontology import load_domain, load_profiles, load_status, load_statuses

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        domain = load_domain(trimmed_domain_files(n, folder))
        statuses, profiles = _statuses(n)[:10], _profiles(n)[:10]
        load_statuses(statuses[:1], domain=domain)
        load_profiles(profiles[:1], domain=domain)
        for what, files, loader in (
            ("statuses", statuses, load_statuses),
            ("profiles", profiles, load_profiles),
        ):
            full = _median_ms(lambda f=files, ld=loader: ld(f, domain=domain), runs)
            read = _median_ms(
                lambda f=files, ld=loader: ld(f, domain=domain, validate=False), runs
            )
            rows.append(
                f"batch of {len(files)} {what} at n = {n}: {full:.0f} ms "
                f"(validate {full - read:.0f} ms)"
            )
        bad = folder / "bad_status.json"
        data = json.loads(statuses[0].read_text())
        data["no_such_condition"] = True
        bad.write_text(json.dumps(data))

        # (An unknown condition is a warning, as in RobEthiChor-ROS: the status loads,
        # and pyshacl's report names it -- the path where results are built and
        # attributed to their file.)
        def failing() -> None:
            loaded = load_statuses([*statuses[:9], bad], domain=domain)
            if not loaded[-1].warnings:
                raise AssertionError("the unknown condition was not reported")

        def failing_alone() -> None:
            if not load_status(bad, domain=domain).warnings:
                raise AssertionError("the unknown condition was not reported")

        rows.append(
            f"batch of 10 statuses, one with a warning, at n = {n}: "
            f"{_median_ms(failing, runs):.0f} ms"
        )
        rows.append(
            f"one status with a warning at n = {n}: {_median_ms(failing_alone, runs):.0f} ms")
    return rows


def _cpu_ms(fn: Callable[[], object], runs: int) -> float:
    """Median CPU time of ``fn`` in ms (this process), each run validating afresh."""
    from robethichor.ontology._validation import clear_report_cache

    times = []
    for _ in range(runs):
        clear_report_cache()
        start = time.process_time()
        fn()
        times.append((time.process_time() - start) * 1000)
    return statistics.median(times)


def _against_plain(n: int = 300) -> list[str]:
    """One n-profile validated: robethichor's CPU beside plain pyshacl's on rdflib's store."""
    import os

    import pyshacl
    from rdflib import Graph

    from robethichor.ontology import load_domain
    from robethichor.ontology._loading import _read, validate_graphs

    with tempfile.TemporaryDirectory() as tmp:
        domain = load_domain(trimmed_domain_files(n, Path(tmp)))
        profile = _profiles(n)[0]
        graph, _known = _read(profile, "profile", domain=domain, base=None)
        validate_graphs([(graph, profile.name)], domain=domain)  # warm: shapes read, domain kept
        ours = _cpu_ms(lambda: validate_graphs([(graph, profile.name)], domain=domain), 15)
        shapes = domain.shapes

        def plain() -> None:
            full = Graph()
            full += graph
            full += domain.graph
            pyshacl.validate(full, shacl_graph=shapes, inference="none", advanced=True,
                             allow_warnings=True)

        baseline = _cpu_ms(plain, 3)
    load = os.getloadavg()[0]
    return [
        f"one n = {n} profile ({len(graph)} triples, domain {len(domain.graph)}) validated, "
        f"CPU: {ours:.1f} ms; plain pyshacl on rdflib's store {baseline:.0f} ms; "
        f"{baseline / ours:.0f}x faster (target <= 30 ms, >= 150x; load {load:.1f})",
    ]


def main() -> int:
    for row in _against_plain():
        print(row, flush=True)
    print(f"{'n':>4} {'status load':>17} {'of which SHACL':>14} "
          f"{'profile load':>18} {'of which SHACL':>14}")
    for n in (25, 100, 300):
        print(_single(n), flush=True)
    for row in _batch():
        print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
