"""RDF to the RobEthiChor-ROS JSON files, so the reasoner can serve an unmodified ROS robot.

The ROS negotiation manager receives the active profile on its
``active_profile`` topic as ``{"d1": 2, ...}`` and reads its domain from
``disposition_activation.json`` and ``ethical_implications.json``. Its
conditions are flat and its implications all positive, so a condition's
activations are exported with those of its broader conditions, and a negative
implication, which the format cannot say, is an error rather than a silent
change of sign.

Serving an unmodified ROS robot needs more than the format:

* its mission controller always asks for the task ``t1``, so a scenario task
  exported under its own name (``navigateToGate``) would never be asked for
  and every offer would be worth 0: ``as_task="t1"`` exports the contended
  tasks under that one name, and ``legacy_export`` warns about any exported
  task no ROS robot asks for;
* its connector takes a profile as ``{context label: {disposition: grade}}``
  (``POST /profile``) and a user status as ``{condition: true|false}`` in
  disclosure order (``POST /status``): ``legacy_profiles`` and
  ``legacy_user_status`` write those. The ROS robot matches the context's
  ``location`` against the profile labels exactly and knows no class
  hierarchy, so the context profile in force is also exported under the
  label of the context's own class; and it has no private conditions, so a
  private condition is left out of the exported status (with a warning)
  rather than handed to a robot that would disclose it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from rdflib import URIRef
from rdflib.namespace import RDFS
from rdflib.term import Node

from robethichor._errors import InvalidInputError
from robethichor._model import local_name

from ._domain import Domain
from ._legacy import legacy_sort_key
from ._loading import Profile
from ._namespaces import RE
from ._situation import Situation
from ._sparql import select

__all__ = [
    "ROS_ASKED_TASKS",
    "LegacyExport",
    "legacy_active_profile",
    "legacy_domain_files",
    "legacy_export",
    "legacy_profiles",
    "legacy_user_status",
]

#: The tasks an unmodified RobEthiChor-ROS mission controller asks for
#: (``negotiation_request.tasks = ["t1"]`` in its mission_controller_node).
ROS_ASKED_TASKS = ("t1",)


@dataclass(frozen=True)
class LegacyExport:
    """The two domain files and what a ROS robot would make of them (``warnings``)."""

    activations: dict[str, list[str]]
    implications: dict[str, list[str]]
    warnings: tuple[str, ...] = ()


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
    rows = select("context_profile_grades", situation.profile.graph,
                  {"cp": URIRef(active.context_profile)})
    grades = {_name(domain, str(r.d)): int(r.value) for r in rows}
    return {k: grades[k] for k in sorted(grades, key=legacy_sort_key)}


def legacy_domain_files(
    domain: Domain, *, tasks: Iterable[str] | None = None
) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """``(disposition_activation, ethical_implications)`` for ``tasks`` (default: contended)."""
    exported = legacy_export(domain, tasks=tasks)
    return exported.activations, exported.implications


def legacy_export(
    domain: Domain, *, tasks: Iterable[str] | None = None, as_task: str | None = None,
    asked: Iterable[str] = ROS_ASKED_TASKS,
) -> LegacyExport:
    """The domain files for ``tasks`` (default: contended), optionally all under ``as_task``.

    With ``as_task``, the implications of every exported task are merged
    under that one name; a disposition two tasks implicate then counts once
    in the ROS robot's utility where it counts twice here, which is a
    warning. A task exported under a name not in ``asked`` is a warning: no
    unmodified ROS robot would ever ask for it.
    """
    activations: dict[str, set[str]] = {}
    for row in select("condition_activations", domain.graph):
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
        # Repeated as often as it is implicated: the ROS utility sums over the
        # list as the weights here sum over implications (docs/semantics.md).
        implications[_name(domain, task)] = sorted(names, key=legacy_sort_key)
    warnings: list[str] = []
    if as_task is not None:
        tasks_of: dict[str, int] = {}
        times: dict[str, int] = {}
        for names in implications.values():
            for name in set(names):
                tasks_of[name] = tasks_of.get(name, 0) + 1
                times[name] = max(times.get(name, 0), names.count(name))
        twice = sorted((n for n, k in tasks_of.items() if k > 1), key=legacy_sort_key)
        if twice:
            warnings.append(
                f"{', '.join(twice)} implicated by several exported tasks count once under "
                f"{as_task!r} in the ROS utility (here once per task)")
        implications = {as_task: sorted((n for n, k in times.items() for _ in range(k)),
                                        key=legacy_sort_key)}
    asked = tuple(asked)
    for name in implications:
        if name not in asked:
            warnings.append(
                f"task {name!r} would never be asked for: an unmodified RobEthiChor-ROS robot "
                f"asks only for {', '.join(asked)}, so every offer about it would be worth 0 "
                f"(export with --as-task {asked[0]})")
    activation_json = {
        k: sorted(v, key=legacy_sort_key)
        for k, v in sorted(activations.items(), key=lambda kv: legacy_sort_key(kv[0]))
    }
    return LegacyExport(activation_json, implications, tuple(warnings))


def _grades(domain: Domain, profile: Profile, context_profile: Node) -> dict[str, int]:
    rows = select("context_profile_grades", profile.graph, {"cp": context_profile})
    grades = {_name(domain, str(r.d)): int(r.value) for r in rows}
    return {k: grades[k] for k in sorted(grades, key=legacy_sort_key)}


def _most_specific(domain: Domain, classes: Iterable[str]) -> str | None:
    hierarchy = domain.context_hierarchy
    ranked = sorted(
        classes,
        key=lambda c: (-len(set(hierarchy.transitive_objects(URIRef(c), RDFS.subClassOf))), c),
    )
    return ranked[0] if ranked else None


def legacy_profiles(
    profile: Profile, domain: Domain, *, situation: Situation | None = None
) -> dict[str, dict[str, int]]:
    """The profile as the ROS connector's ``POST /profile`` takes it: ``{label: grades}``.

    One entry per context profile, labelled with its context class's
    RobEthiChor-ROS name. With a ``situation``, the context profile in force
    there is also given under the label of the context's most specific class,
    since the ROS robot looks the context's ``location`` up by exact label.
    """
    out: dict[str, dict[str, int]] = {}
    node = URIRef(profile.iri)
    for cp in sorted(profile.graph.objects(node, RE.hasContextProfile), key=str):
        cls = profile.graph.value(cp, RE.forContextClass)
        if cls is not None:
            out.setdefault(_name(domain, str(cls)), _grades(domain, profile, cp))
    if situation is not None and situation.active_profile is not None:
        here = _most_specific(domain, situation.context_classes)
        if here is not None:
            out[_name(domain, here)] = _grades(
                domain, profile, URIRef(situation.active_profile.context_profile))
    return out


def legacy_user_status(situation: Situation) -> tuple[dict[str, bool], tuple[str, ...]]:
    """The status as the ROS connector's ``POST /status`` takes it, and warnings.

    The true conditions (asserted and inferred) in disclosure order, then
    the conditions the user denied (false). Private conditions are left
    out: a ROS robot would disclose them.
    """
    domain = situation.domain
    out: dict[str, bool] = {}
    private = []
    for condition in situation.conditions:
        if not condition.disclosable:
            private.append(_name(domain, condition.term))
            continue
        out[_name(domain, condition.term)] = True
    for assertion in situation.status.assertions:
        name = _name(domain, assertion.condition)
        if not assertion.holds and name not in out:
            out[name] = False
    warnings: tuple[str, ...] = ()
    if private:
        warnings = (f"private condition(s) {', '.join(private)} left out of user_status.json: "
                    "a RobEthiChor-ROS robot has no private conditions and would disclose them "
                    "(its full status, and so its decisions, then count them as absent)",)
    return out, warnings
