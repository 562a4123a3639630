"""``robethichor identity new``: a robot's long-term key pair for authenticated negotiation.

``identity new --name NAME --out DIR`` writes ``DIR/NAME.key`` (the Ed25519
private key, PKCS#8 PEM, mode 0600: give it to that robot only, as
``agent --identity``) and ``DIR/NAME.pub`` (one line binding the public key to
the name: copy it into every other robot's ``--trust`` folder). It never
overwrites an existing key. Exit codes: 0 on success, 2 for a bad name or an
existing file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robethichor._errors import InputError

__all__ = ["register"]

identity_app = typer.Typer(
    name="identity", help="Robot identities (Ed25519 keys) for authenticated negotiation.",
    no_args_is_help=True,
)


def register(app: typer.Typer) -> None:
    """Add ``identity`` to ``app``."""
    app.add_typer(identity_app, name="identity")


@identity_app.command("new")
def new_command(
    name: Annotated[str, typer.Option("--name", help="the robot's agent name "
                                      "([A-Za-z0-9_.-], at most 64 characters)")],
    out: Annotated[Path, typer.Option("--out", metavar="DIR",
                                      help="folder to write NAME.key and NAME.pub into")],
) -> None:
    """Make a key pair for robot NAME: NAME.key (private, 0600) and NAME.pub (to hand out)."""
    from robethichor.transport import new_identity, valid_name

    if not valid_name(name):
        raise InputError(f"--name must match [A-Za-z0-9_.-]{{1,64}}, got {name!r}", term=name)
    try:
        key, public = new_identity(name, out)
    except OSError as error:
        raise InputError(f"cannot write the identity: {error.strerror}", source=out) from None
    typer.echo(f"private key: {key} (mode 0600; give it to {name} only, as --identity)")
    typer.echo(f"public key:  {public} (copy it into the other robots' --trust folders)")
