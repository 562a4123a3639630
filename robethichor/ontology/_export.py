"""RDF to the RobEthiChor-ROS JSON files, so the reasoner can serve an unmodified ROS robot.

The ROS negotiation manager receives the active profile on its
``active_profile`` topic as ``{"d1": 2, ...}`` and reads its domain from
``disposition_activation.json`` and ``ethical_implications.json``. Its
conditions are flat and its implications all positive, so a condition's
activations are exported with those of its broader conditions, and a negative
implication, which the format cannot say, is an error rather than a silent
change of sign.
"""

from __future__ import annotations

from collections.abc import Iterable

from rdflib import URIRef

from robethichor._errors import InvalidInputError
from robethichor._model import local_name

from ._domain import Domain
from ._legacy import legacy_sort_key
from ._situation import Situation
from ._sparql import prepared

__all__ = ["legacy_active_profile", "legacy_domain_files"]


def _name(domain: Domain, term: str) -> str:
    return domain.legacy_name(term) or local_name(term)


def legacy_active_profile(situation: Situation) -> dict[str, int]:
    """The active context profile as ``{disposition name: grade}`` (ungraded ones omitted).

    Raises ``InvalidInputError`` with the reason when no profile is active:
    the ROS robot has no way to receive "no profile".
    """
    active = situation.active_profile
    if active is None:
        raise InvalidInputError(f"no active profile: {situation.active_profile_reason}")
    domain = situation.domain
    rows = situation.profile.graph.query(
        prepared("context_profile_grades"), initBindings={"cp": URIRef(active.context_profile)}
    )
    grades = {_name(domain, str(r.d)): int(r.value) for r in rows}
    return {k: grades[k] for k in sorted(grades, key=legacy_sort_key)}


def legacy_domain_files(
    domain: Domain, *, tasks: Iterable[str] | None = None
) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """``(disposition_activation, ethical_implications)`` for ``tasks`` (default: contended)."""
    activations: dict[str, set[str]] = {}
    for row in domain.graph.query(prepared("condition_activations")):
        activations.setdefault(_name(domain, str(row.cond)), set()).add(
            _name(domain, str(row.d))
        )
    task_set = domain.default_tasks if tasks is None else frozenset(tasks)
    implications: dict[str, list[str]] = {}
    for task in sorted(task_set, key=lambda t: legacy_sort_key(_name(domain, t))):
        names = []
        for disposition, sign in domain.implications(task):
            if sign < 0:
                raise InvalidInputError(
                    f"task {task} implicates {disposition} with a negative impact, which the "
                    "RobEthiChor-ROS ethical_implications.json cannot express"
                )
            names.append(_name(domain, str(disposition)))
        implications[_name(domain, task)] = sorted(set(names), key=legacy_sort_key)
    activation_json = {
        k: sorted(v, key=legacy_sort_key)
        for k, v in sorted(activations.items(), key=lambda kv: legacy_sort_key(kv[0]))
    }
    return activation_json, implications
