"""``negotiate``: the protocol between k users' robots from the command line.

The heavy modules (rdflib, pyshacl, matplotlib) are imported inside the
commands, so ``robethichor --help`` and the other command groups stay quick.
JSON goes to stdout as one object; progress bars go to stderr, so
``--json`` output can be piped while a long experiment shows its progress.
"""

from __future__ import annotations

import json
import random
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from typer.core import TyperCommand

from robethichor._errors import EXIT_INVALID, InputError, InvalidInputError

from ._common import contended
from ._interop import RobotDocuments, graded_for, robot_files, robot_names, robot_setups
from ._options import (
    FreeContextsOption,
    JsonOption,
    RequireActiveOption,
    RulesOption,
    ShapesOption,
    StrategyOption,
)
from ._validation_cmds import configured, no_contended_task, print_warnings, warning_lines

if TYPE_CHECKING:
    from robethichor.negotiation import Party, Strategy
    from robethichor.ontology import Domain, Names, Situation, Translator

__all__ = ["register"]

_GENERIC_STEMS = {"ethic_profiles", "ethic_profile", "profile"}


class _PairOptionCommand(TyperCommand):
    """A command whose two-value options (``--user PROFILE STATUS``, ...) may be repeated.

    Typer cannot declare a repeated two-value option, so ``--user P S`` is
    rewritten to ``--user P --user-status S`` before parsing (and
    ``--user-observations N FILE`` to ``--user-observations N
    --user-observations-file FILE``); the command zips the two lists back
    into pairs. A malformed one raises ``InputError`` (exit 2) like every
    other bad input.
    """

    _PAIRS = {"--user": ("--user-status", "PROFILE STATUS"),
              "--user-observations": ("--user-observations-file", "N FILE"),
              "--robot-domain": ("--robot-domain-file", "N FILE"),
              "--robot-mapping": ("--robot-mapping-file", "N FILE")}

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:  # Any: a click Context
        rewritten: list[str] = []
        k = 0
        while k < len(args):
            arg = args[k]
            if arg == "--":
                rewritten.extend(args[k:])
                break
            name = arg.split("=", 1)[0]
            if name in self._PAIRS:
                second, shown = self._PAIRS[name]
                values = args[k + 1 : k + 3]
                if "=" in arg or len(values) < 2 or any(v.startswith("--") for v in values):
                    raise InputError(f"{name} takes two values: {name} {shown}", term=arg)
                rewritten += [name, values[0], second, values[1]]
                k += 3
                continue
            rewritten.append(arg)
            k += 1
        return super().parse_args(ctx, rewritten)


def _existing(path: Path, what: str) -> Path:
    # One wording for every command: "no such file" (as the loaders say).
    if not path.exists():
        raise InputError("no such file", source=path)
    if path.is_dir():
        raise InputError("expected a file, got a directory", source=path)
    return path


_Context = Annotated[Path, typer.Option(
    "--context", metavar="FILE",
    help="The context file (Turtle, JSON-LD or the paper's context.json).")]
_User = Annotated[list[Path], typer.Option(
    "--user", metavar="PROFILE STATUS",
    help="A user's ethical profile and status files; give it once per user, two or "
    "more (k users: a k-party order, arrival = the order given).")]
_Observations = Annotated[list[Path], typer.Option(
    "--observations", metavar="FILE",
    help="Observations every user's robot makes (.ttl, .jsonld; repeat): the time, the "
    "place's attributes, facts about the user node. The rules read them.")]
_UserObservations = Annotated[list[int], typer.Option(
    "--user-observations", metavar="N FILE",
    help="Observations of user N only (1 = the first --user; repeat), e.g. a heart "
    "rate; added to the shared --observations.")]
_Domain = Annotated[list[Path], typer.Option(
    "--domain", metavar="FILE",
    help="Domain ontology file (repeat); the paper's JSON pair disposition_activation.json "
    "+ ethical_implications.json works too. Default: the bundled ontologies.")]
_RobotDomain = Annotated[list[int], typer.Option(
    "--robot-domain", metavar="N FILE",
    help="A domain file only robot N loads (1 = the first --user; repeat). Once given, "
    "each robot loads the core, the shared --domain files and its own, and no bundled "
    "domain implicitly (docs/interop.md).")]
_RobotMapping = Annotated[list[int], typer.Option(
    "--robot-mapping", metavar="N FILE",
    help="A mapping set robot N reads other vocabularies with (repeat): SSSOM TSV, or "
    "Turtle with OWL/SKOS mapping axioms.")]
_Tasks = Annotated[list[str], typer.Option(
    "--tasks", metavar="TASK",
    help="Contended task, a name or an IRI (repeat). Default: the domain's default "
    "contended tasks.")]
_First = Annotated[str, typer.Option(
    "--first", metavar="1|2|random",
    help="Who sends the first offer; with three or more users first|last|random "
    "(per pair: the earlier arrival, the later, a draw).")]
_Seed = Annotated[int | None, typer.Option("--seed", metavar="N", help="Seed for --first random.")]


def _party_name(profile: Path, index: int, taken: Sequence[str], label: str | None = None) -> str:
    """A readable name: the user's rdfs:label, else the file (its folder for a generic name)."""
    name = label or (profile.parent.name if profile.stem in _GENERIC_STEMS else profile.stem)
    name = name or f"user {index}"
    return f"{name} ({index})" if name in taken else name


def negotiate_command(
    context: _Context,
    user: _User,
    user_status: Annotated[list[Path], typer.Option("--user-status", hidden=True)] = [],  # noqa: B006
    observations: _Observations = [],  # noqa: B006
    user_observations: _UserObservations = [],  # noqa: B006
    user_observations_file: Annotated[list[Path], typer.Option(
        "--user-observations-file", hidden=True)] = [],  # noqa: B006
    domain: _Domain = [],  # noqa: B006
    robot_domain: _RobotDomain = [],  # noqa: B006
    robot_domain_file: Annotated[list[Path], typer.Option(
        "--robot-domain-file", hidden=True)] = [],  # noqa: B006
    robot_mapping: _RobotMapping = [],  # noqa: B006
    robot_mapping_file: Annotated[list[Path], typer.Option(
        "--robot-mapping-file", hidden=True)] = [],  # noqa: B006
    tasks: _Tasks = [],  # noqa: B006
    first: _First = "random",
    strategy: StrategyOption = "declared",
    seed: _Seed = None,
    as_json: JsonOption = False,
    rules: RulesOption = [],  # noqa: B006
    shapes: ShapesOption = [],  # noqa: B006
    free_contexts: FreeContextsOption = False,
    require_active_profile: RequireActiveOption = False,
) -> None:
    """Negotiate between k users (two or more) in a context; show why it ended so.

    Two users: the transcript of their bilateral negotiation. Three or more:
    the k-party order (docs/multilateral.md). A user with no active context
    profile (every condition weighs 0) and every warning of the loaded files
    (the domain's included: a condition that activates nothing, a
    disposition a task lists twice) are reported as warnings (stderr, and
    "warnings" with --json). Exits 0 whatever the outcome (no agreement is
    an outcome); 1 when no task is contended or a file does not conform, 2
    for unreadable input; 1 with --require-active-profile when a user has
    no active profile.
    """
    from robethichor.negotiation import strategy_from_name

    users = list(zip(user, user_status, strict=False))
    if len(users) < 2 or len(user) != len(user_status):
        raise InputError(f"--user must be given at least twice (PROFILE STATUS each), "
                         f"got {len(users)}", term="--user")
    if len(users) == 2 and first not in ("1", "2", "random"):
        raise InputError(f"--first must be 1, 2 or random, got {first!r}", term=first)
    chosen = strategy_from_name(strategy)
    own = _own_observations(user_observations, user_observations_file, len(users))
    for path in (context, *domain, *(p for pair in users for p in pair), *observations,
                 *(p for _, p in own)):
        _existing(path, "input")
    own_domains = robot_files(robot_domain, robot_domain_file, len(users), "--robot-domain")
    own_mappings = robot_files(robot_mapping, robot_mapping_file, len(users),
                               "--robot-mapping")
    domains, translators = robot_setups(
        domain, own_domains, own_mappings, len(users), rules=rules,
        configure=lambda d: configured(d, shapes, free_contexts))
    table = _Parties.load(RobotDocuments(context, observations, own), users, domains,
                          translators, tasks)
    if not as_json or len(users) > 2:
        print_warnings(table.warnings)
    if len(users) > 2:
        _show_k_party(table, users, first=first, strategy=chosen, seed=seed, as_json=as_json)
    else:
        _show_bilateral(table, users, first=first, strategy=chosen, seed=seed,
                        as_json=as_json)
    if require_active_profile and table.missing:
        raise typer.Exit(EXIT_INVALID)


@dataclass(frozen=True)
class _Parties:
    """The users of ``negotiate`` as the engine's parties, with what is said about them."""

    parties: list[Party]
    names: list[str]
    domains: list[Domain]
    task_listing: list[dict[str, str]]
    warnings: list[str]
    #: Some user has no active context profile (``--require-active-profile`` exits 1).
    missing: bool

    @classmethod
    def load(cls, reader: RobotDocuments, users: Sequence[tuple[Path, Path]],
             domains: list[Domain], translators: Sequence[Translator | None],
             tasks: Sequence[str]) -> _Parties:
        """Each user's situation read by their own robot; exit 1 when nothing is contended."""
        from robethichor.negotiation import Party
        from robethichor.ontology import party_label

        requester = domains[0]  # the requester's domain names the contended tasks
        task_iris, task_listing = contended(requester, tasks)
        if not task_listing:
            raise InvalidInputError(no_contended_task(requester))
        parties: list[Party] = []
        names: list[str] = []
        situations: list[tuple[str, Situation]] = []
        for index, (profile_path, status_path) in enumerate(users, start=1):
            situation = reader.situation(index, domains[index - 1], profile_path, status_path)
            names.append(_party_name(profile_path, index, names, label=party_label(
                situation.user, [situation.status.graph, situation.profile.graph])))
            graded = graded_for(translators[index - 1], situation, task_iris,
                                requester.default_tasks)
            parties.append(Party(name=names[-1], graded=graded, conditions=situation.conditions))
            situations.append((names[-1], situation))
        warnings = warning_lines(reader.documents, situations, domain=requester)
        return cls(parties, names, domains, task_listing, warnings,
                   missing=any(s.active_profile is None for _, s in situations))


def _show_k_party(table: _Parties, users: Sequence[tuple[Path, Path]], *, first: str,
                  strategy: Strategy, seed: int | None, as_json: bool) -> None:
    """Three or more users: the k-party order, what it is about and why."""
    from robethichor.ontology import names_of

    from ._common import console, task_lines
    from ._multilateral_cmds import show_multilateral

    names = names_of(table.domains[0])
    if not as_json:  # every negotiation says what it is about and where that comes from
        for line in task_lines(table.task_listing, names):
            console().print(line, markup=False, highlight=False)
    show_multilateral(table.parties, users, first=first, strategy=strategy, seed=seed,
                      as_json=as_json, extra={
                          "contended_tasks": [{**t, "task_short": names.short(t["task"])}
                                              for t in table.task_listing],
                          "warnings": table.warnings})


def _show_bilateral(table: _Parties, users: Sequence[tuple[Path, Path]], *, first: str,
                    strategy: Strategy, seed: int | None, as_json: bool) -> None:
    """Two users: their negotiation's transcript, with every term also as its short name."""
    from robethichor.negotiation import negotiate

    result = negotiate(table.parties[0], table.parties[1],
                       starter=None if first == "random" else int(first),
                       strategy=strategy, rng=random.Random(seed))
    payload = result.as_json()
    payload["users"] = [
        {"name": name, "profile": str(p), "status": str(s)}
        for name, (p, s) in zip(table.names, users, strict=True)
    ]
    payload["strategy"] = strategy.name
    every = robot_names(table.domains)  # every robot's files' prefixes, ``:`` included
    short = every.short
    for entry in payload["transcript"]:
        for key in ("disclosed", "unknown"):
            if entry.get(key) is not None:
                entry[f"{key}_short"] = [short(t) for t in entry[key]]
    payload["contended_tasks"] = [{**t, "task_short": short(t["task"])}
                                  for t in table.task_listing]
    for item in payload.get("translations", ()):
        item["offered_short"] = short(item["offered"])
        item["understood_as_short"] = None if item["understood_as"] is None \
            else short(item["understood_as"])
    payload["warnings"] = table.warnings
    if as_json:
        typer.echo(json.dumps(payload, indent=2))
    else:
        _show_negotiation(payload, every)


def _own_observations(numbers: list[int], files: list[Path], k: int) -> list[tuple[int, Path]]:
    """``--user-observations N FILE`` as (N, FILE) pairs, N naming one of the k users."""
    for n in numbers:
        if not 1 <= n <= k:
            raise InputError(f"--user-observations N FILE: N must be 1..{k} (the --user "
                             f"options, in order), got {n}", term=str(n))
    return list(zip(numbers, files, strict=True))


def _show_negotiation(payload: dict[str, Any], names: Names | None = None) -> None:
    from rich.table import Table

    from robethichor._model import local_name

    from ._common import console as _console
    from ._common import task_lines

    console = _console()
    short = local_name if names is None else names.short  # the prefixes of the loaded files
    if names is not None:
        for line in task_lines(payload.get("contended_tasks", []), names):
            console.print(line, markup=False, highlight=False)
    users = [u["name"] for u in payload["users"]]
    table = Table(title=f"{users[0]} vs {users[1]} ({payload['strategy']}), "
                  f"{users[payload['starter'] - 1]} starts")
    table.add_column("turn", justify="right")
    table.add_column("sender")
    table.add_column("kind")
    table.add_column("discloses", overflow="fold", ratio=1)
    table.add_column("size", justify="right")
    table.add_column("U", justify="right")
    table.add_column("receiver's decision", overflow="fold")
    for entry in payload["transcript"]:
        disclosed = ", ".join(short(t) for t in entry.get("disclosed", []))
        unknown = entry.get("unknown") or []
        if unknown:
            disclosed += " (unknown to receiver: " + ", ".join(short(t) for t in unknown) + ")"
        utility = entry.get("utility")
        table.add_row(str(entry.get("turn", "")), str(entry.get("sender", "")),
                      str(entry.get("kind", "")), disclosed, str(entry.get("offer_size", "")),
                      "" if utility is None else str(utility), str(entry.get("decision", "")))
    console.print(table)
    if payload["agreement"]:
        outcome = f"{users[payload['winner'] - 1]} wins"
    else:
        outcome = "no agreement"
    rounds = payload["rounds"]
    console.print(f"[bold]{outcome}[/bold] after {rounds} round{'' if rounds == 1 else 's'}")
    console.print(payload["explanation"])


def register(app: typer.Typer) -> None:
    """Add ``negotiate`` and the ``experiment`` group to ``app``."""
    from ._experiment_cmds import register_experiment

    app.command("negotiate", cls=_PairOptionCommand)(negotiate_command)
    register_experiment(app)
