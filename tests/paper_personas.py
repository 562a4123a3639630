"""The replication personas graded straight from the paper's JSON, for engine unit tests.

The negotiation and transport tests isolate the protocol from the ontology
layer, so they build each party's graded set directly as the published runs
define it: weight(c) = sum of the persona's grades of the dispositions c
activates that the only task, t1, implicates (every activation counts). The
ontology path to the same weights is tested in test_loading.py and
test_published_runs.py.
"""

from __future__ import annotations

import json
from pathlib import Path

from robethichor import GradedSet, StatusCondition
from robethichor.negotiation import Party

SIMULATION = Path(__file__).parent / "data" / "replication" / "simulation"
PAPER = "https://w3id.org/robethichor/paper#"


def persona(name: str, context: str) -> Party:
    """Persona ``name`` (A..J) in ``context`` ("airport" or "hospital")."""
    activation = json.loads((SIMULATION / "disposition_activation.json").read_text())
    implied = set(json.loads((SIMULATION / "ethical_implications.json").read_text())["t1"])
    folder = SIMULATION / "personas" / name
    grades = json.loads((folder / "ethic_profiles.json").read_text())[context]
    status = json.loads((folder / f"user_status_{context}.json").read_text())
    weights = {
        PAPER + key: sum(grades.get(d, 0) for d in dispositions if d in implied)
        for key, dispositions in activation.items()
    }
    true = [key for key, value in status.items() if value]
    conditions = tuple(StatusCondition(PAPER + key, i) for i, key in enumerate(true, 1))
    return Party(name, GradedSet(weights, context_class=PAPER + context), conditions)
