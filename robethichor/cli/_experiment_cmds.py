"""``experiment replicate | scalability | multilateral``: the paper's evaluation re-run.

The heavy modules (rdflib, pyshacl, matplotlib) are imported inside the
commands, so ``robethichor --help`` and the other command groups stay quick.
JSON goes to stdout as one object; progress bars go to stderr, so
``--json`` output can be piped while a long experiment shows its progress.
``--transport zenoh`` runs each negotiation between two agents started as
subprocesses (``_pair_runner``, over ``robethichor.agent``), which the experiments
themselves never import.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from robethichor._errors import EXIT_INVALID, InputError

from ._options import (
    JsonOption,
    RequireActiveOption,
    ShapesOption,
    StrategyOption,
    TransportOption,
)
from ._validation_cmds import print_warnings

if TYPE_CHECKING:
    from robethichor.experiments import ConfigSummary, ReplicationResult, Runner, ScalabilityResult

    #: What a progress bar is told: runs done, runs in all, what runs now.
    _Update = Callable[[int, int, str], None]

__all__ = ["register_experiment"]


def register_experiment(app: typer.Typer) -> None:
    """Add the ``experiment`` group (replicate, scalability, multilateral) to ``app``."""
    from ._multilateral_cmds import register_multilateral

    experiment = typer.Typer(
        name="experiment",
        help="Re-run the paper's evaluation (EQ1/EQ2 scenarios, EQ3 scalability) and k-party "
        "orders (multilateral).",
        no_args_is_help=True,
    )
    experiment.command("replicate")(replicate_command)
    experiment.command("scalability")(scalability_command)
    register_multilateral(experiment)
    app.add_typer(experiment, name="experiment")


@contextlib.contextmanager
def _progress(enabled: bool) -> Iterator[_Update | None]:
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
def _runner(transport: str, strategy: str,
            domain: Sequence[Path] | None = None) -> Iterator[Runner]:
    """The runner for ``--transport``, entered when it is a context manager (agents)."""
    from robethichor.experiments import runner_for_transport

    factory: Callable[..., Runner] | None = None
    if transport == "zenoh":  # agents as subprocesses; the experiments do not import them
        from ._pair_runner import pair_runner

        factory = pair_runner
    runner = runner_for_transport(transport, strategy=strategy, pair_runner=factory,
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
    strategy: StrategyOption = "declared",
    transport: TransportOption = "memory",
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
            _echo(results[0].as_json())
        else:
            _echo({"contexts": [result.as_json() for result in results]})
    else:
        _show_replication(results, plot)
    if require_active_profile and any("no active profile" in w for w in notes):
        raise typer.Exit(EXIT_INVALID)


def _show_replication(results: Sequence[ReplicationResult], plot: Path | None) -> None:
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
    as_json: JsonOption = False,
    plot: Annotated[Path | None, typer.Option(
        "--plot", metavar="FILE.png",
        help="Write time over rounds and time per configuration to FILE.png.")] = None,
    strategy: StrategyOption = "declared",
    transport: TransportOption = "memory",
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
        _echo(result.as_json())
    else:
        _show_scalability(result, plot)
    if require_active_profile and any("no active profile" in w for w in result.warnings):
        raise typer.Exit(EXIT_INVALID)


def _show_scalability(result: ScalabilityResult, plot: Path | None) -> None:
    from rich.table import Table

    from ._common import console as _console

    console = _console()  # piped: no wrapping in the middle of a value
    cells = {(c.dispositions, c.percent_active): c for c in result.table()}
    sizes = sorted({n for n, _ in cells})
    percents = sorted({p for _, p in cells})
    columns: tuple[tuple[str, Callable[[ConfigSummary], str]], ...] = (
        ("mean negotiation time (ms)", lambda c: f"{c.mean_seconds * 1e3:.3f}"),
        ("mean rounds", lambda c: f"{c.mean_rounds:.1f}"))
    for title, value in columns:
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


def _echo(payload: dict[str, Any]) -> None:
    typer.echo(json.dumps(payload, indent=2))
