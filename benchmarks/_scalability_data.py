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
