"""The ``robethichor`` command line.

Each group of commands lives in its own module with a ``register(app)``
function; this module assembles them and turns every ``RobEthiChorError`` into
its message on stderr and its documented exit code (see ``robethichor._errors``),
so a user's mistake never ends in a traceback.

A command's start builds only that command (issue 20): ``main`` reads which
command ``argv`` names and imports and registers just the module holding it
(``_COMMANDS``), so ``explain`` neither imports the agent's or the fleet's
command modules nor has typer resolve their options. Anything else (no
command, ``--help`` or ``--version`` at the top, an unknown name, shell
completion) gets the whole tree, so the top-level help and click's "No such
command" read as before. The typer app is therefore no module attribute any
more: ``_app()`` builds it, ``_command()`` gives its click command.

The shell also owns what every command shares (``_common``): ``--version``,
shell completion as typer provides it (``--install-completion``,
``--show-completion``), help and metavars on every option, and output that
does not wrap in the middle of a value when piped.
"""

from __future__ import annotations

import errno
import importlib
import os
import sys
from functools import cache
from typing import Annotated, Any, Protocol, cast

import typer

from robethichor._errors import EXIT_UNREADABLE, RobEthiChorError
from robethichor._limits import ENVIRONMENT, Limits

__all__ = ["main", "run"]

#: Each top-level command by the module that registers it, modules in the order they
#: register (``tests/cli/test_command_imports.py`` checks the table against the modules).
_COMMANDS: dict[str, str] = {
    "validate": "_ontology_cmds", "explain": "_ontology_cmds", "import": "_ontology_cmds",
    "export": "_ontology_cmds",
    "negotiate": "_negotiation_cmds", "experiment": "_negotiation_cmds",
    "agent": "_agent_cmds", "demo": "_agent_cmds",
    "init": "_author_cmds", "paths": "_author_cmds",
    "ros-bridge": "_ros_cmds",
    "identity": "_identity_cmds",
    "router": "_fleet_cmds", "fleet": "_fleet_cmds", "fleet-acl": "_fleet_cmds",  # issue 12
    "resource": "_resource_cmds",  # issue 17
    "audit": "_audit_cmds",  # issue 23
}
#: The exit code when stdout's reader went away (128 + SIGPIPE, as a shell reports it).
EXIT_BROKEN_PIPE = 141
#: The top-level options that take a value (the caps of ``_root``).
_VALUED = tuple(f"--max-{name}" for name in ENVIRONMENT)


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


@cache
def _app(only: str | None = None) -> typer.Typer:
    """The ``robethichor`` typer app: every command, or only those of module ``only``."""
    built = typer.Typer(
        name="robethichor",
        help="Context-aware, ethics-based negotiation between autonomous robots.",
        no_args_is_help=True,
        add_completion=True,
        pretty_exceptions_enable=False,
    )
    built.callback()(_root)
    for module in dict.fromkeys(_COMMANDS.values()):
        if only in (None, module):
            importlib.import_module(f"{__name__}.{module}").register(built)
    return built


def _selected(argv: list[str]) -> str | None:
    """The module of the command ``argv`` runs, or None when the whole tree must answer.

    The top-level caps (``--max-grades N`` ...) may come before the command; any other
    top-level option (``--help``, ``--version``, completion, a mistake) and an unknown
    command name are the whole tree's to answer.
    """
    if any(variable.startswith("_ROBETHICHOR_COMPLETE") for variable in os.environ):
        return None
    words = iter(argv)
    for word in words:
        if word.startswith(_VALUED):
            if "=" not in word:
                next(words, None)
            continue
        return None if word.startswith("-") else _COMMANDS.get(word)
    return None


def _click_exceptions() -> tuple[tuple[type[BaseException], ...], ...]:
    """The exception classes typer may raise: ``(exits, usage errors, aborts)``.

    Recent typer releases ship their own copy of click (``typer._click``) while older
    ones use click itself (and so have imported it); a usage error must become exit 2
    with either. Importing click only to name its errors would cost every start ~10 ms.
    """
    exits: list[type[BaseException]] = [typer.Exit]
    errors: list[type[BaseException]] = []
    aborts: list[type[BaseException]] = [typer.Abort]
    for name in ("typer._click.exceptions", "click.exceptions"):
        if name.startswith("click") and "click" not in sys.modules:
            continue  # typer runs on its own copy: click is not loaded, nothing raises its errors
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        errors.append(module.ClickException)
        exits.extend(getattr(module, cls) for cls in ("Exit",) if hasattr(module, cls))
        aborts.extend(getattr(module, cls) for cls in ("Abort",) if hasattr(module, cls))
    return tuple(exits), tuple(errors), tuple(aborts)


@cache
def _command(only: str | None = None) -> Any:  # Any: typer's click copy or click itself
    """The click command of ``_app(only)`` with the shared help and metavars filled in."""
    from ._common import polish

    return polish(typer.main.get_command(_app(only)))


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
        only = _selected(sys.argv[1:] if argv is None else argv)
        code = _command(only).main(args=argv, standalone_mode=False, prog_name="robethichor")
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
    except BrokenPipeError:
        return _reader_gone()
    except SystemExit as done:
        # click answers a write to a closed pipe with sys.exit(1), even outside
        # standalone mode: the reader went away, the input was not found wanting.
        if isinstance(done.__context__, OSError) and done.__context__.errno == errno.EPIPE:
            return _reader_gone()
        raise
    if isinstance(code, int) and not isinstance(code, bool):
        if code == 130:
            typer.echo("aborted", err=True)
        return code
    return 0


def _reader_gone() -> int:
    """Stdout's reader went away (``robethichor validate | head -1``): exit 141, quietly.

    141 is what a shell reports for a command ended by SIGPIPE (128 + 13), so a
    script tells it from 1, "does not conform", which rich's own handling gave.
    Stdout is pointed at /dev/null so the interpreter's last flush cannot fail again.
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # no file descriptor (a test's captured stdout)
        pass
    return EXIT_BROKEN_PIPE


def run() -> None:
    """Console-script entry point: exit with ``main()``'s code.

    A command that opened Zenoh sessions (agent, fleet, resource, router, ros-bridge)
    has closed them and everything it owns by the time ``main()`` returns, but a
    Zenoh thread may still be delivering a late sample into Python. If CPython 3.11
    is finalizing then, the thread that takes the GIL is ended with a forced unwind
    through Zenoh's Rust frames, which aborts the process ("FATAL: exception not
    rethrown", exit -6): seen once in CI from ``robethichor fleet`` after its work
    and output were done. Such a process leaves without finalizing: its output is
    flushed and its log handlers closed first, so nothing written is lost.
    """
    code = main()
    if "zenoh" in sys.modules:
        import logging

        logging.shutdown()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a reader that went away, a closed stream
                pass
        os._exit(code)
    sys.exit(code)
