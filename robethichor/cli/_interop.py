"""Robots that do not share an ontology, from the command line (docs/interop.md).

``negotiate --robot-domain N FILE`` and ``--robot-mapping N FILE`` give each
robot its own vocabulary and its own mapping sets; ``agent --mapping FILE``
gives an agent its mapping sets. Once any ``--robot-domain`` is given, each
robot loads the core ontology, the shared ``--domain`` files and its own files
(each with its imports), and no bundled domain is added implicitly: a robot's
vocabulary is exactly what it was given. The receiver reads what it is offered
through its own ``Translator``; the sender discloses its own terms.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from robethichor._errors import InputError

if TYPE_CHECKING:
    from robethichor._model import GradedSet
    from robethichor.ontology import (
        Context,
        Domain,
        Names,
        Observations,
        Profile,
        Situation,
        Status,
        Translator,
    )

__all__ = [
    "RobotDocuments", "check_mapping_files", "graded_for", "robot_files", "robot_names",
    "robot_setups",
]


def robot_files(numbers: Sequence[int], files: Sequence[Path], k: int,
                option: str) -> dict[int, list[Path]]:
    """``--OPTION N FILE`` pairs as robot number -> files, N naming one of the k robots."""
    out: dict[int, list[Path]] = {}
    for n, path in zip(numbers, files, strict=True):
        if not 1 <= n <= k:
            raise InputError(f"{option} N FILE: N must be 1..{k} (the --user options, in "
                             f"order), got {n}", term=str(n))
        if not path.exists():
            raise InputError("no such file", source=path)
        if path.is_dir():
            raise InputError("expected a file, got a directory", source=path)
        out.setdefault(n, []).append(path)
    return out


def _core_only() -> list[Path]:
    """The core ontology alone: a robot given no files speaks only the core."""
    from robethichor._resources import data_dir

    return [data_dir("ontologies") / "core.ttl"]


def robot_setups(shared: Sequence[Path], own: dict[int, list[Path]],
                 mappings: dict[int, list[Path]], k: int, *, rules: Sequence[Path],
                 configure: Callable[[Domain], Domain]
                 ) -> tuple[list[Domain], list[Translator | None]]:
    """One (domain, translator) per robot; robots given the same files share a domain.

    Without any ``--robot-domain`` every robot has the one domain of
    ``--domain`` (the bundled one by default), as before; mappings still
    apply per robot.
    """
    from robethichor.ontology import Translator, load_mappings

    from ._common import domain_for

    loaded: dict[tuple[str, ...], Domain] = {}
    domains: list[Domain] = []
    for n in range(1, k + 1):
        if own:
            files = [*shared, *own.get(n, [])] or _core_only()
        else:
            files = list(shared)
        key = tuple(str(p.resolve()) for p in files)
        if key not in loaded:
            loaded[key] = configure(domain_for(files, rules))
        domains.append(loaded[key])
    translators = [Translator(d, load_mappings(mappings.get(n, []))) if n in mappings or own
                   else None for n, d in enumerate(domains, start=1)]
    return domains, translators


class RobotDocuments:
    """Each robot's reading of the shared files and of its user's, with its own domain.

    The context and the shared observations are read once per vocabulary
    (robots given the same files share a domain); ``documents`` collects
    every loaded document, for the warnings.
    """

    def __init__(self, context: Path, observations: Sequence[Path],
                 own: Sequence[tuple[int, Path]]) -> None:
        self.context = context
        self.observations = list(observations)
        self.own = list(own)
        self.documents: list[Profile | Status | Context | Observations] = []
        self._shared: dict[int, tuple[Context, list[Observations]]] = {}

    def situation(self, index: int, domain: Domain, profile_path: Path,
                  status_path: Path) -> Situation:
        """Robot ``index``'s situation: its user's files and the shared ones, in its vocabulary."""
        from robethichor.ontology import (
            Situation,
            load_context,
            load_observations,
            load_profile,
            load_status,
        )

        from ._common import merged_observations

        if id(domain) not in self._shared:
            context = load_context(self.context, domain=domain)
            shared = [load_observations(p, domain=domain) for p in self.observations]
            self._shared[id(domain)] = (context, shared)
            self.documents += [context, *shared]
        context, shared = self._shared[id(domain)]
        mine = [load_observations(p, domain=domain) for n, p in self.own if n == index]
        profile = load_profile(profile_path, domain=domain)
        status = load_status(status_path, domain=domain)
        self.documents += [*mine, profile, status]
        return Situation(domain, profile=profile, status=status, context=context,
                         observations=merged_observations([*shared, *mine]))


def graded_for(translator: Translator | None, situation: Situation,
               tasks: frozenset[str] | None, default: frozenset[str]) -> GradedSet:
    """The robot's graded set; with a translator, the requester's tasks and terms read first."""
    if translator is None:
        return situation.graded_set(tasks)
    return translator.party_graded(situation, tasks if tasks is not None else default)


def robot_names(domains: Sequence[Domain]) -> Names:
    """The prefixes of every robot's files, robot 1's first: a transcript names both sides."""
    from robethichor.ontology import names_of

    names = names_of(domains[-1])
    for domain in reversed(domains[:-1]):
        if domain is not domains[-1]:
            names = names.extended(names_of(domain).prefixes.items())
    return names


def check_mapping_files(domain: Sequence[Path] | None, files: Sequence[Path], *,
                        as_json: bool, strict: bool) -> None:
    """``validate --mapping``: report each problem with its file and line; exit 1 on errors.

    Exit 0 when no error is found (warnings printed), 1 with errors (or with
    warnings and ``--strict``), 2 when a file cannot be read.
    """
    import json

    import typer

    from robethichor._errors import EXIT_INVALID
    from robethichor.ontology import check_mappings, load_mappings

    from ._common import console, domain_for

    for path in files:
        if not path.exists():
            raise InputError("no such file", source=path)
    loaded = domain_for(list(domain or []))
    mappings = load_mappings(files)
    problems = check_mappings(loaded, mappings)
    errors = [p for p in problems if p.severity == "error"]
    warnings = [p for p in problems if p.severity != "error"]
    if as_json:
        typer.echo(json.dumps({"mappings": [str(f) for f in files], "rows": len(mappings.rows),
                               "conforms": not errors,
                               "errors": [p.as_json() for p in errors],
                               "warnings": [p.as_json() for p in warnings]}, indent=2))
    else:
        out = console()
        for p in problems:
            out.print(f"{p.where}: {p.severity} ({p.kind}): {p.message}", markup=False,
                      highlight=False)
        verdict = "does not conform" if errors else "conforms"
        out.print(f"{', '.join(str(f) for f in files)}: {len(mappings.rows)} mapping(s), "
                  f"{len(errors)} error(s), {len(warnings)} warning(s): {verdict}",
                  markup=False, highlight=False)
    if errors or (strict and warnings):
        raise typer.Exit(EXIT_INVALID)
