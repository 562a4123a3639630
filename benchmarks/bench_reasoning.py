"""Benchmark: loading + validating profiles, and re-deriving after a context change.

For n = 25, 100 and 300 dispositions and conditions (the replication's
scalability cases: a domain of n conditions each activating one of n
dispositions, one task implicating all of them, profiles grading the n
dispositions, statuses over the n conditions) this prints:

* load+validate: reading one ``ethic_profiles.json`` or its Turtle form and
  validating it with SHACL (median of 5 runs);
* batch of 10: the ten profiles of that n validated in one SHACL run;
* first graded set: active profile + weights for another profile (its cache
  cold, the domain's activation paths already computed);
* re-derive: a new context (``Situation.with_context``), then the active
  profile, the conditions and the graded set — the path a robot takes when
  it moves (median and p95 of 200 runs; target < 10 ms at n = 300).

Then whole processes, each beside ``python -c pass`` in the same run (the two
in turn, the ratio pair by pair, median of 5 after a warm-up that also writes
the bytecode an installed package has): ``robethichor explain`` on the README
example (target <= 0.45 s, <= 35x ``python -c pass``) and ``robethichor
validate`` with no argument (target <= 0.6 s), wall and CPU seconds, each
also as a ratio (on a loaded machine the wall clock counts the time other
processes held the cores; the CPU ratio does not); each on a first run (no
report kept) and on the same bytes again (pyshacl's verdicts kept on disk).

Run: ``python benchmarks/bench_reasoning.py`` (about a minute on 2 cores).
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from _scalability_data import SCALABILITY, trimmed_domain_files


def _timed(fn: Callable[[], object], runs: int) -> list[float]:
    """Wall times of ``fn`` in ms, each run validating afresh (the report cache emptied)."""
    from robethichor.ontology._validation import clear_report_cache

    times = []
    for _ in range(runs):
        clear_report_cache()
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000)
    return times


def _p95(times: list[float]) -> float:
    return sorted(times)[max(0, int(len(times) * 0.95) - 1)]


def _bench(n: int) -> str | None:
    """Measure one n; returns the table row (None when the import step fails)."""
    from robethichor.cli import main as cli
    from robethichor.ontology import (
        Situation,
        load_context,
        load_domain,
        load_profile,
        load_profiles,
        load_status,
    )

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = trimmed_domain_files(n, folder)
        domain = load_domain(files)
        profiles = sorted((SCALABILITY / str(n) / "profiles").glob("*.json"))
        statuses = sorted((SCALABILITY / str(n) / "statuses" / str(min(n, 100))).glob("*.json"))
        turtle = folder / "profile.ttl"
        if cli(["import", str(profiles[0]), "-o", str(turtle),
                "--domain", str(files[0]), "--domain", str(files[1])]) != 0:
            return None
        load_profile(profiles[0], domain=domain)  # warm the query and shape caches
        json_times = _timed(lambda: load_profile(profiles[0], domain=domain), 5)
        ttl_times = _timed(lambda: load_profile(turtle, domain=domain), 5)
        batch = _timed(lambda: load_profiles(profiles, domain=domain), 1)
        loaded = load_profiles(profiles, domain=domain, validate=False)
        status = load_status(statuses[0], domain=domain)
        contexts = [
            load_context(SCALABILITY / "context.json", domain=domain, base=f"urn:bench:c{k}#")
            for k in range(2)
        ]
        situation = Situation(domain, profile=loaded[1], status=status, context=contexts[0])
        situation.conditions  # noqa: B018 - rules and queries prepared
        situation.graded_set()  # the domain's activation paths, once per domain
        first = _timed(lambda: Situation(
            domain, profile=loaded[2], status=status, context=contexts[0]).graded_set(), 1)
        state = {"s": situation, "k": 0}

        def rederive() -> None:
            state["k"] ^= 1
            moved = state["s"].with_context(contexts[state["k"]])
            moved.active_profile  # noqa: B018
            moved.conditions  # noqa: B018
            moved.graded_set()
            state["s"] = moved

        times = _timed(rederive, 200)
        return (
            f"{n:>4} {len(domain.graph) + len(loaded[0].graph):>8} "
            f"{statistics.median(json_times):>16.0f} ms "
            f"{statistics.median(ttl_times):>15.0f} ms "
            f"{batch[0]:>9.0f} ms {first[0]:>10.0f} ms {statistics.median(times):>14.2f} ms "
            f"{_p95(times):>5.2f} ms"
        )


ROOT = Path(__file__).resolve().parent.parent
PERSONA = ROOT / "examples" / "replication" / "personas" / "A"
EXPLAIN = ["explain", "--profile", str(PERSONA / "ethic_profiles.ttl"),
           "--status", str(PERSONA / "user_status_airport.ttl"),
           "--context", str(ROOT / "examples" / "replication" / "airport" / "context.ttl")]


def _once(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds (user + system, the child's own) of one whole process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, env=env, cwd=ROOT, capture_output=True, check=True, timeout=120)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _processes(runs: int = 5) -> list[str]:
    """The commands' whole-process times beside ``python -c pass``, pair by pair.

    Each command twice: "first run", with an empty report folder (every file validated
    by pyshacl, as on a first use), and "same bytes again", with the folder an earlier
    run of the same command filled (pyshacl's kept verdicts, ``_kept_reports``).
    """
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONDONTWRITEBYTECODE", "ROBETHICHOR_NO_CACHE")}
    script = shutil.which("robethichor")
    command = [script] if script else [sys.executable, "-c",
                                       "from robethichor.cli import run; run()"]
    baseline = [sys.executable, "-c", "pass"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, args, target in (("explain (README example)", EXPLAIN, "<= 0.45 s, <= 35x"),
                                   ("validate (no argument)", ["validate"], "<= 0.6 s")):
            kept = {**env, "ROBETHICHOR_CACHE_DIR": str(Path(tmp) / name.split()[0])}
            _once(command + args, kept)  # warm-up: bytecode written, reports kept, page cache
            _once(baseline, env)
            for when, fresh in (("first run", True), ("same bytes again", False)):
                pairs = []
                for k in range(runs):
                    run_env = {**env, "ROBETHICHOR_CACHE_DIR": str(Path(tmp) / f"{when}{k}")} \
                        if fresh else kept
                    pairs.append((_once(command + args, run_env), _once(baseline, env)))
                rows.append(_row(f"{name}, {when}", pairs, target))
    rows.append(f"(load average {os.getloadavg()[0]:.1f} at the end)")
    return rows


def _row(name: str, pairs: list[tuple[tuple[float, float], tuple[float, float]]],
         target: str) -> str:
    wall = statistics.median(a[0] for a, _ in pairs)
    cpu = statistics.median(a[1] for a, _ in pairs)
    base = statistics.median(b[0] for _, b in pairs)
    base_cpu = statistics.median(b[1] for _, b in pairs)
    ratio = statistics.median(a[0] / b[0] for a, b in pairs)
    cpu_ratio = statistics.median(a[1] / max(b[1], 1e-3) for a, b in pairs)
    return (f"{name:<44} wall {wall:5.2f} s  CPU {cpu:5.2f} s  "
            f"python -c pass {base * 1000:4.0f} ms (CPU {base_cpu * 1000:3.0f} ms)  "
            f"ratio {ratio:5.1f}x wall, {cpu_ratio:5.1f}x CPU  (target {target})")


def main() -> int:
    for row in _processes():
        print(row, flush=True)
    print(f"{'n':>4} {'triples':>8} {'load+validate json':>19} {'load+validate ttl':>18} "
          f"{'batch of 10':>12} {'first graded':>13} {'re-derive median':>17} {'p95':>8}")
    for n in (25, 100, 300):
        row = _bench(n)
        if row is None:
            print(f"n = {n}: importing a profile failed", file=sys.stderr)
            return 1
        print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
