"""Test data shared by the benchmarks: the replication package's scalability cases.

The benchmarks run as scripts (``python benchmarks/bench_x.py``), so this
module is imported from the script's own folder.
"""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCALABILITY = ROOT / "tests" / "data" / "replication" / "scalability"


def trimmed_domain_files(n: int, folder: Path) -> list[Path]:
    """The scalability domain cut to n conditions and dispositions, written to ``folder``.

    The published domain declares 500 of each; a benchmark at n = 25 should not
    pay for validating and querying the other 475.
    """
    activations = json.loads((SCALABILITY / "disposition_activation.json").read_text())
    implications = json.loads((SCALABILITY / "ethical_implications.json").read_text())
    keep = {f"d{i}" for i in range(1, n + 1)}
    cut_a = {k: v for k, v in activations.items() if set(v) <= keep}
    cut_i = {t: [d for d in ds if d in keep] for t, ds in implications.items()}
    a, i = folder / "disposition_activation.json", folder / "ethical_implications.json"
    a.write_text(json.dumps(cut_a))
    i.write_text(json.dumps(cut_i))
    return [a, i]


PAPER = "https://w3id.org/robethichor/paper#"  # the JSON domain's keys map to paper:


def scalability_party(n: int, user: int, percent: int):  # noqa: ANN201 - a negotiation Party
    """User ``user`` of the published grid at n conditions with ``percent`` % of them true,
    as the engine's ``Party``: each condition weighs the sum of the grades of the
    dispositions it activates, disclosed in the status file's order."""
    from robethichor import GradedSet, StatusCondition
    from robethichor.negotiation import Party

    activation = json.loads((SCALABILITY / "disposition_activation.json").read_text())
    grades = json.loads((SCALABILITY / str(n) / "profiles" / f"ethic_profiles_{n}-{user}.json")
                        .read_text())["sim"]
    status = json.loads((SCALABILITY / str(n) / "statuses" / str(percent)
                         / f"user_status_{n}_{percent}-{user}.json").read_text())
    weights = {PAPER + c: sum(grades.get(d, 0) for d in ds) for c, ds in activation.items()}
    conditions = [StatusCondition(PAPER + c, i)
                  for i, (c, v) in enumerate(status.items(), 1) if v]
    return Party(f"u{user}", GradedSet(weights), conditions)
