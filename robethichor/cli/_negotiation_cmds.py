"""``negotiate`` and ``experiment replicate | scalability``: the protocol from the command line.

The heavy modules (rdflib, pyshacl, matplotlib) are imported inside the
commands, so ``robethichor --help`` and the other command groups stay quick.
JSON goes to stdout as one object; progress bars go to stderr, so
``--json`` output can be piped while a long experiment shows its progress.
"""

from __future__ import annotations

import contextlib
import json
import random
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperCommand

from robethichor._errors import EXIT_INVALID, InputError, InvalidInputError

from ._common import RulesOption, contended
from ._interop import RobotDocuments, graded_for, robot_files, robot_names, robot_setups
from ._validation_cmds import (
    FreeContextsOption,
    RequireActiveOption,
    ShapesOption,
    configured,
    no_contended_task,
    print_warnings,
    warning_lines,
)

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

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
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


def _print_json(payload: dict[str, Any]) -> None:
    typer.echo(json.dumps(payload, indent=2))


def _existing(path: Path, what: str) -> Path:
    # One wording for every command: "no such file" (as the loaders say).
    if not path.exists():
        raise InputError("no such file", source=path)
    if path.is_dir():
        raise InputError("expected a file, got a directory", source=path)
    return path


_Strategy = Annotated[str, typer.Option(
    "--strategy", metavar="NAME", help="declared | minimal | maximal | batch:K | deadline:R.")]
_Transport = Annotated[str, typer.Option(
    "--transport", metavar="memory|zenoh",
    help="Run each negotiation in this process (memory) or between two agents over Zenoh.")]
_Json = Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")]



def _party_name(profile: Path, index: int, taken: Sequence[str], label: str | None = None) -> str:
    """A readable name: the user's rdfs:label, else the file (its folder for a generic name)."""
    name = label or (profile.parent.name if profile.stem in _GENERIC_STEMS else profile.stem)
    name = name or f"user {index}"
    return f"{name} ({index})" if name in taken else name


def negotiate_command(
    context: Annotated[Path, typer.Option(
        "--context", metavar="FILE",
        help="The context file (Turtle, JSON-LD or the paper's context.json).")],
    user: Annotated[list[Path], typer.Option(
        "--user", metavar="PROFILE STATUS",
        help="A user's ethical profile and status files; give it once per user, two or "
        "more (k users: a k-party order, arrival = the order given).")],
    user_status: Annotated[list[Path], typer.Option("--user-status", hidden=True)] = [],  # noqa: B006
    observations: Annotated[list[Path], typer.Option(
        "--observations", metavar="FILE",
        help="Observations every user's robot makes (.ttl, .jsonld; repeat): the time, the "
        "place's attributes, facts about the user node. The rules read them.")] = [],  # noqa: B006
    user_observations: Annotated[list[int], typer.Option(
        "--user-observations", metavar="N FILE",
        help="Observations of user N only (1 = the first --user; repeat), e.g. a heart "
        "rate; added to the shared --observations.")] = [],  # noqa: B006
    user_observations_file: Annotated[list[Path], typer.Option(
        "--user-observations-file", hidden=True)] = [],  # noqa: B006
    domain: Annotated[list[Path], typer.Option(
        "--domain", metavar="FILE",
        help="Domain ontology file (repeat); the paper's JSON pair disposition_activation.json "
        "+ ethical_implications.json works too. Default: the bundled ontologies.")] = [],  # noqa: B006
    robot_domain: Annotated[list[int], typer.Option(
        "--robot-domain", metavar="N FILE",
        help="A domain file only robot N loads (1 = the first --user; repeat). Once given, "
        "each robot loads the core, the shared --domain files and its own, and no bundled "
        "domain implicitly (docs/interop.md).")] = [],  # noqa: B006
    robot_domain_file: Annotated[list[Path], typer.Option(
        "--robot-domain-file", hidden=True)] = [],  # noqa: B006
    robot_mapping: Annotated[list[int], typer.Option(
        "--robot-mapping", metavar="N FILE",
        help="A mapping set robot N reads other vocabularies with (repeat): SSSOM TSV, or "
        "Turtle with OWL/SKOS mapping axioms.")] = [],  # noqa: B006
    robot_mapping_file: Annotated[list[Path], typer.Option(
        "--robot-mapping-file", hidden=True)] = [],  # noqa: B006
    tasks: Annotated[list[str], typer.Option(
        "--tasks", metavar="TASK",
        help="Contended task, a name or an IRI (repeat). Default: the domain's default "
        "contended tasks.")] = [],  # noqa: B006
    first: Annotated[str, typer.Option(
        "--first", metavar="1|2|random",
        help="Who sends the first offer; with three or more users first|last|random "
        "(per pair: the earlier arrival, the later, a draw).")] = "random",
    strategy: _Strategy = "declared",
    seed: Annotated[int | None, typer.Option(
        "--seed", metavar="N", help="Seed for --first random.")] = None,
    as_json: _Json = False,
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
    from robethichor.negotiation import Party, negotiate, strategy_from_name
    from robethichor.ontology import (
        names_of,
        party_label,
    )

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
    loaded_domain = domains[0]  # the requester's: it names the contended tasks
    task_iris, task_listing = contended(loaded_domain, tasks)
    if not task_listing:
        raise InvalidInputError(no_contended_task(loaded_domain))
    parties: list[Party] = []
    names: list[str] = []
    situations: list[tuple[str, Any]] = []
    reader = RobotDocuments(context, observations, own)
    for index, (profile_path, status_path) in enumerate(users, start=1):
        situation = reader.situation(index, domains[index - 1], profile_path, status_path)
        names.append(_party_name(profile_path, index, names, label=party_label(
            situation.user, [situation.status.graph, situation.profile.graph])))
        graded = graded_for(translators[index - 1], situation, task_iris,
                            loaded_domain.default_tasks)
        parties.append(Party(name=names[-1], graded=graded, conditions=situation.conditions))
        situations.append((names[-1], situation))
    documents = reader.documents
    warnings = warning_lines(documents, situations, domain=loaded_domain)
    missing = any(s.active_profile is None for _, s in situations)
    if not as_json or len(parties) > 2:
        print_warnings(warnings)
    if len(parties) > 2:
        from ._common import console, task_lines
        from ._multilateral_cmds import show_multilateral

        if not as_json:  # every negotiation says what it is about and where that comes from
            for line in task_lines(task_listing, names_of(loaded_domain)):
                console().print(line, markup=False, highlight=False)
        short = names_of(loaded_domain).short
        show_multilateral(parties, users, first=first, strategy=chosen, seed=seed,
                          as_json=as_json, extra={
                              "contended_tasks": [{**t, "task_short": short(t["task"])}
                                                  for t in task_listing],
                              "warnings": warnings})
        if require_active_profile and missing:
            raise typer.Exit(EXIT_INVALID)
        return
    result = negotiate(
        parties[0], parties[1],
        starter=None if first == "random" else int(first),
        strategy=chosen,
        rng=random.Random(seed),
    )
    payload = result.as_json()
    payload["users"] = [
        {"name": name, "profile": str(p), "status": str(s)}
        for name, (p, s) in zip(names, users, strict=True)
    ]
    payload["strategy"] = chosen.name
    every = robot_names(domains)  # every robot's files' prefixes, ``:`` included
    short = every.short
    for entry in payload["transcript"]:
        for key in ("disclosed", "unknown"):
            if entry.get(key) is not None:
                entry[f"{key}_short"] = [short(t) for t in entry[key]]
    payload["contended_tasks"] = [{**t, "task_short": short(t["task"])} for t in task_listing]
    for item in payload.get("translations", ()):
        item["offered_short"] = short(item["offered"])
        item["understood_as_short"] = None if item["understood_as"] is None \
            else short(item["understood_as"])
    payload["warnings"] = warnings
    if as_json:
        _print_json(payload)
    else:
        _show_negotiation(payload, every)
    if require_active_profile and missing:
        raise typer.Exit(EXIT_INVALID)


def _own_observations(numbers: list[int], files: list[Path], k: int) -> list[tuple[int, Path]]:
    """``--user-observations N FILE`` as (N, FILE) pairs, N naming one of the k users."""
    for n in numbers:
        if not 1 <= n <= k:
            raise InputError(f"--user-observations N FILE: N must be 1..{k} (the --user "
                             f"options, in order), got {n}", term=str(n))
    return list(zip(numbers, files, strict=True))


def _show_negotiation(payload: dict[str, Any], names: Any = None) -> None:
    from rich.table import Table

    from robethichor._model import local_name

    from ._common import console as _console
    from ._common import task_lines

    console = _console()
    if names is not None:
        local_name = names.short  # noqa: F811 - the prefixes of the loaded files
        for line in task_lines(payload.get("contended_tasks", []), names):
            console.print(line, markup=False, highlight=False)
    names = [u["name"] for u in payload["users"]]
    table = Table(title=f"{names[0]} vs {names[1]} ({payload['strategy']}), "
                  f"{names[payload['starter'] - 1]} starts")
    table.add_column("turn", justify="right")
    table.add_column("sender")
    table.add_column("kind")
    table.add_column("discloses", overflow="fold", ratio=1)
    table.add_column("size", justify="right")
    table.add_column("U", justify="right")
    table.add_column("receiver's decision", overflow="fold")
    for entry in payload["transcript"]:
        disclosed = ", ".join(local_name(t) for t in entry.get("disclosed", []))
        unknown = entry.get("unknown") or []
        if unknown:
            disclosed += " (unknown to receiver: " + ", ".join(local_name(t) for t in unknown) + ")"
        utility = entry.get("utility")
        table.add_row(str(entry.get("turn", "")), str(entry.get("sender", "")),
                      str(entry.get("kind", "")), disclosed, str(entry.get("offer_size", "")),
                      "" if utility is None else str(utility), str(entry.get("decision", "")))
    console.print(table)
    if payload["agreement"]:
        outcome = f"{names[payload['winner'] - 1]} wins"
    else:
        outcome = "no agreement"
    rounds = payload["rounds"]
    console.print(f"[bold]{outcome}[/bold] after {rounds} round{'' if rounds == 1 else 's'}")
    console.print(payload["explanation"])


@contextlib.contextmanager
def _progress(enabled: bool) -> Iterator[Any]:
    """A rich progress bar on stderr, or a no-op when stderr is not a terminal."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    console = Console(stderr=True)
    if not enabled or not console.is_terminal:
        yield None
        return
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console, transient=True) as bar:
        task = bar.add_task("starting", total=None)

        def update(done: int, total: int, description: str) -> None:
            bar.update(task, completed=done, total=total, description=description)

        yield update


@contextlib.contextmanager
def _runner(transport: str, strategy: str, domain: Any = None) -> Iterator[Any]:
    """The runner for ``--transport``, entered when it is a context manager (agents)."""
    from robethichor.experiments import runner_for_transport

    pair_runner = None
    if transport == "zenoh":  # agents as subprocesses; the experiments do not import them
        from robethichor.agent import pair_runner
    runner = runner_for_transport(transport, strategy=strategy, pair_runner=pair_runner,
                                  domain=domain)
    if hasattr(runner, "__enter__") and hasattr(runner, "__exit__"):
        with runner as entered:
            yield entered if entered is not None else runner
    else:
        try:
            yield runner
        finally:
            close = getattr(runner, "close", None)
            if callable(close):
                close()


def _check_plot(plot: Path | None) -> None:
    if plot is None:
        return
    if plot.suffix.lower() != ".png":
        raise InputError("--plot must name a .png file", source=plot)
    if not plot.parent.is_dir():
        raise InputError("no such directory for --plot", source=plot.parent)


def replicate_command(
    directory: Annotated[Path | None, typer.Argument(
        metavar="DIR", show_default=False,
        help="Scenario directory laid out like the replication package's simulation/ (JSON "
        "or Turtle). Default: the bundled personas.")] = None,
    context: Annotated[list[str], typer.Option(
        "--context", metavar="NAME",
        help="Context to run (repeat). Default: every context of the directory (airport and "
        "hospital for the bundled personas).")] = [],  # noqa: B006
    as_json: Annotated[bool, typer.Option(
        "--json", help="One JSON object on stdout: that context's runs and summary with one "
        "--context, else {\"contexts\": [...]}, one such object per context.")] = False,
    plot: Annotated[Path | None, typer.Option(
        "--plot", metavar="FILE.png",
        help="Write the outcome overview (persona-by-persona winners) to FILE.png.")] = None,
    strategy: _Strategy = "declared",
    transport: _Transport = "memory",
    shapes: ShapesOption = [],  # noqa: B006
    require_active_profile: RequireActiveOption = False,
) -> None:
    """EQ1/EQ2: every pair of personas negotiates in each context, each one starting once.

    A persona with no active profile in a context is warned about (stderr,
    and "warnings" in each context's JSON); --require-active-profile exits 1.
    """
    from robethichor.experiments import find_simulation, plot_outcomes, replicate

    _check_plot(plot)
    # Over Zenoh the agents load the experiment's domain, against which they check parties.
    domain = find_simulation(directory).domain if transport == "zenoh" and directory else None
    with _runner(transport, strategy, domain) as runner, _progress(True) as progress:
        results = replicate(directory, contexts=context or None, strategy=strategy,
                            runner=runner, progress=progress, shapes=shapes)
    notes = [w for result in results for w in result.warnings]
    print_warnings(notes)
    if plot is not None:
        plot_outcomes(results, plot)
    if as_json:
        if len(context) == 1:
            _print_json(results[0].as_json())
        else:
            _print_json({"contexts": [result.as_json() for result in results]})
    else:
        _show_replication(results, plot)
    if require_active_profile and any("no active profile" in w for w in notes):
        raise typer.Exit(EXIT_INVALID)


def _show_replication(results: Sequence[Any], plot: Path | None) -> None:
    from rich.table import Table

    from ._common import console as _console

    console = _console()  # piped: no wrapping in the middle of a value
    for result in results:
        names = result.personas
        matrix = Table(title=f"{result.context}: winner, row vs column")
        matrix.add_column("")
        for name in names:
            matrix.add_column(name, justify="center")
        for x in names:
            cells = []
            for y in names:
                if x == y:
                    cells.append("")
                    continue
                winners = set(result.winners(x, y))
                if len(winners) > 1:
                    cells.append("[yellow]" + "/".join(sorted(w or "-" for w in winners))
                                 + "[/yellow]")
                else:
                    (winner,) = winners
                    cells.append("[dim]-[/dim]" if winner is None else winner)
            matrix.add_row(x, *cells)
        console.print(matrix)
        summary = result.summary()
        dependent = ", ".join("-".join(p) for p in summary["starter_dependent_pairs"]) or "none"
        console.print(
            f"{result.context}: agreement in {summary['agreements']}/{summary['pairs']} pairs "
            f"({summary['agreement_rate']:.1%}), {summary['agreement_runs']}/{summary['runs']} "
            f"runs; starter-dependent pairs: {dependent}; mean negotiation time "
            f"{summary['mean_seconds'] * 1e3:.3f} ms\n"
        )
    if plot is not None:
        console.print(f"outcome overview written to {plot}")


def scalability_command(
    directory: Annotated[Path, typer.Argument(
        metavar="DIR", show_default=False,
        help="Grid directory laid out like the replication package's scalability/.")],
    dispositions: Annotated[list[int], typer.Option(
        "--dispositions", metavar="N",
        help="Profile size n to run (repeat). Default: all.")] = [],  # noqa: B006
    percent: Annotated[list[int], typer.Option(
        "--percent", metavar="P",
        help="Percentage p of active conditions to run (repeat). Default: all.")] = [],  # noqa: B006
    as_json: _Json = False,
    plot: Annotated[Path | None, typer.Option(
        "--plot", metavar="FILE.png",
        help="Write time over rounds and time per configuration to FILE.png.")] = None,
    strategy: _Strategy = "declared",
    transport: _Transport = "memory",
    shapes: ShapesOption = [],  # noqa: B006
    require_active_profile: RequireActiveOption = False,
) -> None:
    """EQ3: every ordered pair of users (i = j too, i starting) per configuration (n, p).

    A user with no active profile is warned about (stderr, and "warnings" in
    the JSON); --require-active-profile exits 1.
    """
    from robethichor.experiments import find_scalability, plot_scalability, scalability

    _check_plot(plot)
    # Over Zenoh the agents load the experiment's domain, against which they check parties.
    domain = find_scalability(directory).domain if transport == "zenoh" else None
    with _runner(transport, strategy, domain) as runner, _progress(True) as progress:
        result = scalability(directory, dispositions=dispositions or None,
                             percents=percent or None, strategy=strategy, runner=runner,
                             progress=progress, shapes=shapes)
    print_warnings(list(result.warnings))
    if plot is not None:
        plot_scalability(result, plot)
    if as_json:
        _print_json(result.as_json())
    else:
        _show_scalability(result, plot)
    if require_active_profile and any("no active profile" in w for w in result.warnings):
        raise typer.Exit(EXIT_INVALID)


def _show_scalability(result: Any, plot: Path | None) -> None:
    from rich.table import Table

    from ._common import console as _console

    console = _console()  # piped: no wrapping in the middle of a value
    cells = {(c.dispositions, c.percent_active): c for c in result.table()}
    sizes = sorted({n for n, _ in cells})
    percents = sorted({p for _, p in cells})
    for title, value in (("mean negotiation time (ms)", lambda c: f"{c.mean_seconds * 1e3:.3f}"),
                         ("mean rounds", lambda c: f"{c.mean_rounds:.1f}")):
        table = Table(title=title, min_width=len(title) + 4)
        table.add_column("n \\ p")
        for p in percents:
            table.add_column(f"{p}%", justify="right")
        for n in sizes:
            table.add_row(str(n), *(value(cells[n, p]) if (n, p) in cells else ""
                                    for p in percents))
        console.print(table)
    t = result.timings
    console.print(
        f"{len(result.runs)} runs in {len(cells)} configuration(s); load+validate "
        f"{t['load']:.2f} s, derive {t['derive']:.2f} s, negotiate {t['negotiate']:.3f} s, "
        f"total {t['total']:.2f} s"
    )
    if plot is not None:
        console.print(f"plots written to {plot}")


def register(app: typer.Typer) -> None:
    """Add ``negotiate`` and the ``experiment`` group to ``app``."""
    app.command("negotiate", cls=_PairOptionCommand)(negotiate_command)
    experiment = typer.Typer(
        name="experiment",
        help="Re-run the paper's evaluation (EQ1/EQ2 scenarios, EQ3 scalability) and k-party "
        "orders (multilateral).",
        no_args_is_help=True,
    )
    experiment.command("replicate")(replicate_command)
    experiment.command("scalability")(scalability_command)
    from ._multilateral_cmds import register_experiment

    register_experiment(experiment)
    app.add_typer(experiment, name="experiment")
