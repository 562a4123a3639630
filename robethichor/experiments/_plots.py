"""The experiments' figures: the outcome overview (EQ1) and the time plots (EQ3).

Figures are drawn on a ``matplotlib.figure.Figure`` with the Agg canvas
directly, never through ``pyplot``: the library must not pick a backend or
keep global figure state for the program that imports it. matplotlib is
imported on the first plot, so running experiments without plots never pays
for it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from robethichor._errors import InputError

from ._replicate import ReplicationResult
from ._scalability import ScalabilityResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["plot_outcomes", "plot_scalability"]

# Cell categories of the outcome matrix and their colours.
_SELF, _ROW, _COLUMN, _NONE, _DEPENDS = range(5)
_COLOURS = ["#ffffff", "#4c9a2a", "#3d6fb6", "#c9c9c9", "#e0a030"]
_LEGEND = {
    _ROW: "row persona wins",
    _COLUMN: "column persona wins",
    _NONE: "no agreement",
    _DEPENDS: "depends on who starts",
}


def _check_path(path: Path | str) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError("the plot must be a .png file", source=path)
    if not path.parent.is_dir():
        raise InputError("no such directory for the plot", source=path.parent)
    return path


def _save(figure: Figure, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(figure)
    figure.savefig(path, format="png", dpi=120, bbox_inches="tight")
    return path


def plot_outcomes(results: Sequence[ReplicationResult], path: Path | str) -> Path:
    """The paper's outcome overview: one persona-by-persona matrix of winners per context.

    Cell (row X, column Y) names the winner of X against Y over both starters:
    the winner's name, ``-`` for no agreement, both outcomes when the starter
    decided (e.g. ``A/I``).
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    path = _check_path(path)
    if not results:
        raise ValueError("nothing to plot")
    figure = Figure(figsize=(5.2 * len(results), 5.4), layout="constrained")
    cmap = ListedColormap(_COLOURS)
    for index, result in enumerate(results):
        axes = figure.add_subplot(1, len(results), index + 1)
        names = result.personas
        matrix = [[_SELF] * len(names) for _ in names]
        for r, x in enumerate(names):
            for c, y in enumerate(names):
                if x == y:
                    continue
                winners = set(result.winners(x, y))
                if len(winners) > 1:
                    category, text = _DEPENDS, "/".join(sorted(w or "-" for w in winners))
                else:
                    (winner,) = winners
                    category = _NONE if winner is None else (_ROW if winner == x else _COLUMN)
                    text = winner or "-"
                matrix[r][c] = category
                axes.text(c, r, text, ha="center", va="center", fontsize=8)
        axes.imshow(matrix, cmap=cmap, vmin=-0.5, vmax=len(_COLOURS) - 0.5)
        axes.set_xticks(range(len(names)), names)
        axes.set_yticks(range(len(names)), names)
        axes.set_xticks([i - 0.5 for i in range(1, len(names))], minor=True)
        axes.set_yticks([i - 0.5 for i in range(1, len(names))], minor=True)
        axes.grid(which="minor", color="white", linewidth=1.5)
        axes.tick_params(which="minor", length=0)
        summary = result.summary()
        axes.set_title(f"{result.context}: agreement in {summary['agreements']}/"
                       f"{summary['pairs']} pairs")
        axes.set_xlabel("opponent")
        axes.set_ylabel("persona")
    figure.legend(
        handles=[Patch(facecolor=_COLOURS[k], edgecolor="#888888", label=v)
                 for k, v in _LEGEND.items()],
        loc="outside lower center", ncols=len(_LEGEND), fontsize=8,
    )
    return _save(figure, path)


def plot_scalability(result: ScalabilityResult, path: Path | str) -> Path:
    """Negotiation time against rounds (one colour per n), and mean time per configuration."""
    from matplotlib.figure import Figure

    path = _check_path(path)
    if not result.runs:
        raise ValueError("nothing to plot")
    figure = Figure(figsize=(11, 4.5), layout="constrained")
    by_rounds = figure.add_subplot(1, 2, 1)
    per_config = figure.add_subplot(1, 2, 2)
    sizes = sorted({run.dispositions for run in result.runs})
    for n in sizes:
        runs = [run for run in result.runs if run.dispositions == n]
        by_rounds.scatter([r.rounds for r in runs], [r.seconds * 1e3 for r in runs],
                          s=6, alpha=0.5, label=f"n = {n}")
        cells = [cell for cell in result.table() if cell.dispositions == n]
        per_config.plot([c.percent_active for c in cells], [c.mean_seconds * 1e3 for c in cells],
                        marker="o", label=f"n = {n}")
    by_rounds.set_xlabel("rounds")
    by_rounds.set_ylabel("time (ms)")
    by_rounds.set_title("negotiation time over rounds")
    by_rounds.legend(fontsize=8)
    per_config.set_xlabel("active conditions (% of n)")
    per_config.set_ylabel("mean time (ms)")
    per_config.set_title("mean negotiation time per configuration")
    per_config.legend(fontsize=8)
    return _save(figure, path)
