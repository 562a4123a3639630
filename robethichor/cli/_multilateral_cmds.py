"""``negotiate`` with three or more ``--user`` and ``experiment multilateral``.

``negotiate`` loads the users (in ``_negotiation_cmds``) and hands k >= 3
parties to :func:`show_multilateral`, so the loading path is the bilateral
one. The order, the reason for each place and each pair's outcome are printed;
``--json`` prints the ``MultilateralResult`` as one object.
"""

from __future__ import annotations

import json
import random
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from robethichor._errors import InputError

from ._options import JsonOption
from ._validation_cmds import print_warnings

if TYPE_CHECKING:
    from robethichor.negotiation import Party, Strategy

__all__ = ["FIRST_CHOICES", "multilateral_command", "register_multilateral",
           "show_multilateral"]

#: ``--first`` for k >= 3: the earlier arrival of each pair starts, the later, or a fair draw.
FIRST_CHOICES = ("first", "last", "random")


def show_multilateral(
    parties: Sequence[Party],
    users: Sequence[tuple[Path, Path]],
    *,
    first: str,
    strategy: Strategy,
    seed: int | None,
    as_json: bool,
    extra: dict[str, Any] | None = None,  # Any: JSON values
) -> None:
    """Order ``parties`` (arrival = the order of ``--user``) and print the order and why.

    ``extra`` joins the JSON object: the contended tasks and the warnings, as
    a bilateral ``negotiate --json`` has them.
    """
    from robethichor.negotiation import negotiate_multilateral

    if first not in FIRST_CHOICES:
        raise InputError(f"with three or more --user, --first must be one of "
                         f"{', '.join(FIRST_CHOICES)}, got {first!r}", term=first)
    result = negotiate_multilateral(parties, starters=first, strategy=strategy,
                                    rng=random.Random(seed))
    payload = result.as_json()
    payload["users"] = [{"name": name, "profile": str(p), "status": str(s)}
                        for name, (p, s) in zip(result.names, users, strict=True)]
    payload["strategy"] = strategy.name
    payload.update(extra or {})
    if as_json:
        typer.echo(json.dumps(payload, indent=2))
        return
    from rich.table import Table

    from ._common import console as _console

    console = _console()  # piped: no wrapping in the middle of a value
    table = Table(title=f"order of access for {len(parties)} robots ({strategy.name}, "
                  f"ranked pairs; arrival = --user order)")
    table.add_column("place", justify="right")
    table.add_column("robot")
    table.add_column("why", overflow="fold", ratio=1)
    for place in result.places:
        table.add_row(str(place.position), place.name, place.reason)
    console.print(table)
    pairs = Table(title="pairwise outcomes")
    for column in ("pair", "starter", "precedes", "basis", "rounds"):
        pairs.add_column(column)
    for ((i, j), _), outcome in zip(result.pairs, result.outcomes, strict=True):
        pairs.add_row(f"{result.names[i]} / {result.names[j]}", outcome.starter,
                      f"{outcome.first} > {outcome.second}", str(outcome.basis),
                      str(outcome.rounds))
    console.print(pairs)
    if result.cyclic:
        console.print("[yellow]the pairwise results are cyclic[/yellow]: ranked pairs "
                      "overruled " + ", ".join(f"{e.first} > {e.second}"
                                               for e, _ in result.overruled))
    disclosed = ", ".join(f"{n} {c}" for n, c in result.disclosures.items())
    console.print(f"conditions disclosed (summed over peers): {disclosed}")
    console.print(f"[bold]order:[/bold] {' > '.join(result.order)} after {result.rounds} "
                  "rounds in all")
    for (i, j), pair in result.pairs:
        console.print(f"{result.names[i]} vs {result.names[j]}: {pair.explanation}")


def multilateral_command(
    directory: Annotated[Path | None, typer.Argument(
        metavar="DIR", show_default=False,
        help="Persona directory laid out like the replication package's simulation/. "
        "Default: the bundled personas.")] = None,
    parties: Annotated[list[int], typer.Option(
        "--parties", metavar="K", help="Robots per negotiation (repeat). Default: 3.")] = [],  # noqa: B006
    context: Annotated[list[str], typer.Option(
        "--context", metavar="NAME", help="Context to run (repeat). Default: all.")] = [],  # noqa: B006
    sample: Annotated[int | None, typer.Option(
        "--sample", metavar="N",
        help="Run N seeded random k-subsets per K instead of every k-subset.")] = None,
    draws: Annotated[int, typer.Option(
        "--draws", metavar="N",
        help="Random starter draws per subset, besides 'first' and 'last'.")] = 2,
    seed: Annotated[int, typer.Option(
        "--seed", metavar="N", help="Seed of samples and draws.")] = 0,
    strategy: Annotated[str, typer.Option(
        "--strategy", metavar="NAME",
        help="declared | minimal | maximal | batch:K | deadline:R.")] = "declared",
    plot: Annotated[Path | None, typer.Option(
        "--plot", metavar="FILE.png",
        help="Write stability, cycles, disclosures and time over k to FILE.png.")] = None,
    as_json: JsonOption = False,
) -> None:
    """Order every k-subset of personas (or a seeded sample): stability, cycles, cost, time."""
    from robethichor.experiments import multilateral, plot_multilateral
    from robethichor.negotiation import strategy_from_name

    strategy_from_name(strategy)  # a bad name fails before any loading
    if plot is not None and (plot.suffix.lower() != ".png" or not plot.parent.is_dir()):
        raise InputError("--plot must name a .png file in an existing directory", source=plot)
    result = multilateral(directory, parties=parties or [3], contexts=context or None,
                          sample=sample, draws=draws, seed=seed, strategy=strategy)
    print_warnings(list(result.warnings))  # stderr; also "warnings" with --json
    if plot is not None:
        plot_multilateral(result, plot)
    if as_json:
        typer.echo(json.dumps(result.as_json(), indent=2))
        return
    from rich.table import Table

    from ._common import console as _console

    console = _console()  # piped: no wrapping in the middle of a value
    table = Table(title="k-party orders (starter assignments: "
                  + ", ".join(result.assignments) + ")")
    for column in ("context", "k", "subsets", "stable", "cyclic", "disclosed/robot",
                   "max", "rounds", "median ms", "p99 ms"):
        table.add_column(column, justify="right")
    for row in result.summary():
        table.add_row(row["context"], str(row["k"]), str(row["subsets"]),
                      f"{row['stable_rate']:.1%}", f"{row['cyclic_rate']:.1%}",
                      f"{row['mean_disclosures_per_party']:.1f}",
                      str(row["max_disclosures_per_party"]), f"{row['mean_rounds']:.1f}",
                      f"{row['median_seconds'] * 1e3:.2f}", f"{row['p99_seconds'] * 1e3:.2f}")
    console.print(table)
    console.print(f"total {result.timings['total']:.2f} s (negotiating "
                  f"{result.timings['negotiate']:.2f} s)")
    if plot is not None:
        console.print(f"plot written to {plot}")


def register_multilateral(experiment: typer.Typer) -> None:
    """Add ``multilateral`` to the ``experiment`` group."""
    experiment.command("multilateral")(multilateral_command)
