"""The ``robethichor`` command line.

Each group of commands lives in its own module with a ``register(app)``
function; this module assembles them and turns every ``RobEthiChorError`` into
its message on stderr and its documented exit code (see ``robethichor._errors``),
so a user's mistake never ends in a traceback.

The shell also owns what every command shares (``_common``): ``--version``,
shell completion as typer provides it (``--install-completion``,
``--show-completion``), help and metavars on every option, and output that
does not wrap in the middle of a value when piped.
"""

from __future__ import annotations

import importlib
import os
import sys
from functools import cache
from typing import Annotated, Any, Protocol, cast

import typer

from robethichor._errors import EXIT_UNREADABLE, RobEthiChorError
from robethichor._limits import ENVIRONMENT, Limits

from . import (
    _agent_cmds,
    _author_cmds,
    _identity_cmds,
    _negotiation_cmds,
    _ontology_cmds,
    _ros_cmds,
)

__all__ = ["app", "main", "run"]

app = typer.Typer(
    name="robethichor",
    help="Context-aware, ethics-based negotiation between autonomous robots.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        from robethichor import __version__

        typer.echo(f"robethichor {__version__}")
        raise typer.Exit(0)


def _cap_option(name: str, what: str) -> Any:  # Any: what typer.Option declares
    """A cap of ``robethichor._limits``; see docs/cli.md, "Limits"."""
    return typer.Option(
        f"--max-{name}", metavar="N", min=1, show_default=False,
        help=f"Refuse {what} N (default {getattr(Limits(), name)}; environment "
        f"{ENVIRONMENT[name]}).")


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True,
        help="Print the robethichor version and exit.")] = False,
    max_grades: Annotated[int | None, _cap_option(
        "grades", "a profile of more grades than")] = None,
    max_conditions: Annotated[int | None, _cap_option(
        "conditions", "a status of more conditions than")] = None,
    max_attributes: Annotated[int | None, _cap_option(
        "attributes", "a context or observations of more attribute values than")] = None,
    max_triples: Annotated[int | None, _cap_option(
        "triples", "any uploaded document of more triples than")] = None,
) -> None:
    """Context-aware, ethics-based negotiation between autonomous robots."""
    # The caps live in the environment, so agents and robots this command starts keep
    # them; ``main`` puts the environment back when the command ends.
    for name, value in (("grades", max_grades), ("conditions", max_conditions),
                        ("attributes", max_attributes), ("triples", max_triples)):
        if value is not None:
            os.environ[ENVIRONMENT[name]] = str(value)


for _module in (_ontology_cmds, _negotiation_cmds, _agent_cmds):
    _module.register(app)
_author_cmds.register(app)
_ros_cmds.register(app)
_identity_cmds.register(app)
importlib.import_module(f"{__name__}._fleet_cmds").register(app)  # router, fleet (issue 12)
importlib.import_module(f"{__name__}._resource_cmds").register(app)  # resource (issue 17)
importlib.import_module(f"{__name__}._audit_cmds").register(app)  # audit (issue 23)


def _click_exceptions() -> tuple[tuple[type[BaseException], ...], ...]:
    """The exception classes typer may raise: ``(exits, usage errors, aborts)``.

    Recent typer releases ship their own copy of click (``typer._click``) while older
    ones use click itself; a usage error must become exit 2 with either.
    """
    exits: list[type[BaseException]] = [typer.Exit]
    errors: list[type[BaseException]] = []
    aborts: list[type[BaseException]] = [typer.Abort]
    for name in ("typer._click.exceptions", "click.exceptions"):
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        errors.append(module.ClickException)
        exits.extend(getattr(module, cls) for cls in ("Exit",) if hasattr(module, cls))
        aborts.extend(getattr(module, cls) for cls in ("Abort",) if hasattr(module, cls))
    return tuple(exits), tuple(errors), tuple(aborts)


@cache
def _command() -> Any:  # Any: typer's own click copy or click itself (_click_exceptions)
    """The click command of ``app`` with the shared help and metavars filled in."""
    from ._common import polish

    return polish(typer.main.get_command(app))


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` and return its exit code (never raises for user errors)."""
    exit_types, click_errors, abort_types = _click_exceptions()
    caps = {variable: os.environ.get(variable) for variable in ENVIRONMENT.values()}
    try:
        return _main(argv, exit_types, click_errors, abort_types)
    finally:
        for variable, value in caps.items():  # --max-grades ... hold for one command only
            if value is None:
                os.environ.pop(variable, None)
            else:
                os.environ[variable] = value


class _ClickError(Protocol):
    """What the shell reads of click's ``Exit`` and ``ClickException`` (either click copy)."""

    exit_code: int

    def show(self) -> None: ...


_Types = tuple[type[BaseException], ...]


def _main(argv: list[str] | None, exit_types: _Types, click_errors: _Types,
          abort_types: _Types) -> int:
    interrupted: _Types = (*abort_types, KeyboardInterrupt)
    try:
        # Outside standalone mode typer *returns* the code of ``typer.Exit`` (and 130
        # for Ctrl-C) instead of raising it.
        code = _command().main(args=argv, standalone_mode=False, prog_name="robethichor")
    except RobEthiChorError as error:
        typer.echo(f"error: {error.message}", err=True)
        return error.exit_code
    except exit_types as done:
        return cast(_ClickError, done).exit_code
    except click_errors as error:
        shown = cast(_ClickError, error)
        shown.show()
        return EXIT_UNREADABLE if shown.exit_code == 2 else shown.exit_code
    except interrupted:
        typer.echo("aborted", err=True)
        return 130
    if isinstance(code, int) and not isinstance(code, bool):
        if code == 130:
            typer.echo("aborted", err=True)
        return code
    return 0


def run() -> None:
    """Console-script entry point: exit with ``main()``'s code."""
    sys.exit(main())
