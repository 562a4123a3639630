"""What every command shares: the console, help and metavar policy, domains with rules.

* ``console()``: rich output that never wraps in the middle of a value when
  piped. A terminal keeps its width; a pipe or file gets a width no table
  reaches, so an IRI or a file name stays whole and can be grepped.
* ``polish(command)``: the help every option shows. Options keep the help
  and metavar their command declares; where one declares none, the shell
  fills in the project's wording for the common options (``--domain``,
  ``--json``, ...) and a metavar from the option's kind (``FILE``, ``DIR``,
  ``N``) instead of typer's ``<list[Path]>`` or ``<bool>``. One home, so
  ``--domain`` reads the same in every command. Every number option refuses
  ``nan`` and ``inf`` (exit 2), which Python's ``float`` would accept.
* ``merged_observations(loaded)``: several observations files as the one
  observations a situation takes (``negotiate --observations``).
* ``domain_for(files, rules)``: the domain a command reasons with, with the
  rules of ``--rules DIR`` attached (they then reach every situation made
  from it), and ``contended(domain, tasks)``: the contended tasks with where
  each comes from, for ``explain`` and ``negotiate``.
"""

from __future__ import annotations

import copy
import errno
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, get_args

if TYPE_CHECKING:
    from rdflib import URIRef
    from rich.console import Console

    from robethichor.ontology import Domain, Names, Observations

#: A click object (parameter, command, context): typer's own click copy or click itself
#: (``cli._click_exceptions``), so no one type names both.
_Click = Any

__all__ = [
    "check_targets",
    "console",
    "contended",
    "domain_for",
    "merged_observations",
    "polish",
    "task_lines",
]

_WIDE = 100_000


def console(*, stderr: bool = False) -> Console:
    """A rich console: the terminal's width, or no wrapping at all when piped.

    No emoji codes: an IRI such as ``urn:x:c1`` must print as written, not
    with ``:x:`` turned into a cross.
    """
    from rich.console import Console

    class _Piped(Console):
        def on_broken_pipe(self) -> None:
            # rich's own answer is SystemExit(1), the code of "does not conform": raise
            # what a plain write raises, which the shell's main() turns into exit 141.
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    out = _Piped(soft_wrap=True, stderr=stderr, emoji=False)
    if not out.is_terminal:
        out.width = _WIDE
    return out


# -- help and metavars --------------------------------------------------------------

_COMMON_HELP = {
    "domain": "Domain ontology file (.ttl, .jsonld; repeat), or the paper's JSON pair "
              "disposition_activation.json + ethical_implications.json. owl:imports of the "
              "bundled modules are followed offline. Default: the bundled ontologies.",
    "profile": "Ethical profile file (.ttl, .jsonld or the paper's ethic_profiles.json).",
    "status": "User status file (.ttl, .jsonld or the paper's user_status*.json).",
    "context": "Context file (.ttl, .jsonld or the paper's context.json).",
    "observations": "Observations file (.ttl, .jsonld): observation time, context "
                    "attributes, the user's measurements; the location may be left to the "
                    "context.",
    "json": "Print one JSON object on stdout instead of tables.",
    "help": "Show this message and exit.",
}

_METAVARS = {
    "out": "DIR", "rules": "DIR", "directory": "DIR", "dir": "DIR",
    "http": "HOST:PORT", "listen": "ENDPOINT", "connect": "ENDPOINT",
    "tasks": "TASK", "as_task": "TASK", "base": "IRI", "name": "NAME", "namespace": "IRI",
    "strategy": "NAME", "log_level": "LEVEL", "timeout": "SECONDS",
    "max_body": "BYTES", "files": "FILE",
}


def _metavar(param: _Click) -> str | None:
    if getattr(param, "is_flag", False) or getattr(param, "count", False):
        return ""
    name = param.name or ""
    if name in _METAVARS:
        return _METAVARS[name]
    bare = getattr(param, "bare_type", None)
    kind = bare() if callable(bare) else getattr(getattr(param, "type", None), "name", "")
    kind = kind.removeprefix("list[").removesuffix("]").lower().removesuffix(" range")
    if kind in ("path", "file") or name.endswith("file"):
        return "FILE"
    if kind in ("int", "integer"):
        return "N"
    if kind == "float":
        return "NUMBER"
    if kind == "bool":
        return ""
    return "TEXT"


def polish(command: _Click) -> _Click:
    """Fill in missing help and metavars on ``command`` and its subcommands, in place."""
    for param in getattr(command, "params", ()):
        if getattr(param, "hidden", False):
            continue
        if param.param_type_name == "option" and not getattr(param, "help", None):
            text = _COMMON_HELP.get(param.name or "")
            if text:
                param.help = text
        if param.metavar is None:
            metavar = _metavar(param)
            if metavar is not None:
                param.metavar = metavar
        if param.param_type_name == "argument":
            _plain_argument(param)
        _finite_only(param)
    original = command.get_help_option

    def help_option(ctx: _Click) -> _Click:  # --help is a flag: no "<bool>" beside it
        option = original(ctx)
        if option is not None:
            option.metavar = ""
        return option

    command.get_help_option = help_option
    for sub in getattr(command, "commands", {}).values():
        polish(sub)
    return command


def is_float_option(param: _Click) -> bool:
    """Whether ``param`` is an option read as a float (or a list of them).

    typer 0.29 keeps the annotation on ``type_descriptor``; earlier releases
    hand the option a click ``FLOAT`` or ``FloatRange`` type ("float",
    "float range").
    """
    if param.param_type_name != "option":
        return False
    descriptor = getattr(param, "type_descriptor", None)
    if descriptor is not None:
        annotation = getattr(descriptor, "validation_annotation", None)
        return float in (annotation, *get_args(annotation))
    return getattr(getattr(param, "type", None), "name", "") in ("float", "float range")


def _finite_only(param: _Click) -> None:
    """A float option refuses ``nan``, ``inf`` and ``-inf`` (exit 2), before its range.

    ``float()`` reads them, and a range check then says "less than or equal
    to 600" of a NaN; an option without a range would pass them on.
    """
    if not is_float_option(param):
        return
    original = param.process_value

    def process_value(ctx: _Click, value: Any) -> Any:  # Any: any option's value
        for item in value if isinstance(value, list | tuple) else (value,):
            try:
                number = float(item)
            except (TypeError, ValueError):
                continue  # not a number at all: typer's own message says so
            if not math.isfinite(number):
                ctx.fail(f"Invalid value for '{param.opts[0]}': {item!r} is not a finite number")
        return original(ctx, value)

    param.process_value = process_value


def _plain_argument(param: _Click) -> None:
    """``FILE...`` for a repeated argument: not typer's ``{FILE}...`` and ``<list[Path]>``."""
    shown = (param.metavar or param.name or "").upper() + ("..." if param.nargs != 1 else "")
    shown = shown if param.required else f"[{shown}]"
    param.display_type_rich = lambda ctx: None  # typer 0.29
    if hasattr(param, "type"):  # typer <= 0.28 shows ``<path>`` beside it otherwise
        kind = copy.copy(param.type)
        kind.get_metavar = lambda param, ctx: ""
        param.type = kind
    if hasattr(param, "_usage_display_name"):  # typer 0.29
        param._usage_display_name = lambda: shown
    else:  # typer <= 0.28 writes ``{FILE}`` in the usage line, without the "..."
        named = param.metavar or (param.name or "").upper()
        param.make_metavar = lambda ctx, usage=False: shown if usage else named


# -- files a command writes ----------------------------------------------------------


def check_targets(targets: Iterable[Path], inputs: Iterable[Path], *, force: bool) -> None:
    """Refuse, before anything is written, a target that is an input, a folder, or exists.

    An existing file is overwritten only with ``--force``; an input never, so a
    command pointed at its own folder cannot replace what it read.
    """
    from robethichor._errors import InputError

    read = {p.resolve() for p in inputs}
    for target in dict.fromkeys(targets):
        if target.resolve() in read:
            raise InputError("refusing to write over an input file", source=target)
        if target.is_dir():
            raise InputError("is a folder, not a file", source=target)
        if target.exists() and not force:
            raise InputError("exists; pass --force to overwrite it", source=target)


# -- domains, rules and tasks -------------------------------------------------------


def domain_for(files: Sequence[Path] | None, rules: Sequence[Path] | None = None) -> Domain:
    """The domain of ``--domain`` files (None or empty: the bundled one) with ``--rules``."""
    from robethichor.ontology import domain_with_rules, load_domain

    domain = load_domain(list(files) if files else None)
    return domain_with_rules(domain, rules or ())


def merged_observations(loaded: Sequence[Observations]) -> Observations | None:
    """The loaded observations ``loaded`` as one (None for none): their triples together.

    Each file's context and user nodes are identified with the situation's
    when it is built, so files that name them differently still describe the
    same context and user; warnings stay with their file.
    """
    if len(loaded) <= 1:
        return loaded[0] if loaded else None
    from rdflib import Graph

    from robethichor.ontology import Observations

    graph = Graph()
    for observations in loaded:
        graph += observations.graph
    return Observations(graph=graph, source=", ".join(o.source for o in loaded),
                        warnings=tuple(w for o in loaded for w in o.warnings))


def contended(domain: Domain, tasks: Iterable[str] | None) -> tuple[frozenset[str] | None,
                                                                      list[dict[str, str]]]:
    """``(task IRIs or None for the defaults, one line per contended task)``.

    Each line says the task, its label, the file it comes from and why it is
    contended: named on the command line, or a default contended task of
    that file. Prefixed names use the prefixes of the loaded files.
    """
    from robethichor.ontology import english_text, task_origins

    names = list(tasks or ())
    iris = frozenset(domain.resolve_task(t) for t in names) if names else None
    origins = task_origins(domain)
    chosen = sorted(iris if iris is not None else domain.default_tasks)
    why = "named with --tasks" if iris is not None else "default contended task"
    lines = []
    for task in chosen:
        label = english_text(domain.graph.objects(_ref(task), _ref(_LABEL)))
        lines.append({"task": task, "label": label or "",
                      "from": _display_path(origins.get(task, "domain")), "why": why})
    return iris, lines


def task_lines(lines: list[dict[str, str]], names: Names) -> list[str]:
    """Human lines for ``contended``'s listing."""
    if not lines:
        return ["contended tasks: none (every condition weighs 0)"]
    out = ["contended tasks:"]
    for line in lines:
        out.append(f"  {names.short(line['task'])} ({line['why']}, from {line['from']})")
    return out


def _display_path(path: str) -> str:
    from robethichor._resources import data_dir

    try:
        relative = Path(path).resolve().relative_to(data_dir("ontologies").resolve())
    except (ValueError, OSError):
        return path
    return f"the bundled {relative}"


def _ref(iri: str) -> URIRef:
    from rdflib import URIRef

    return URIRef(iri)


_LABEL = "http://www.w3.org/2000/01/rdf-schema#label"
