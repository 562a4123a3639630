"""``init`` and ``paths``: what a domain author needs first.

``init DIR --name NAME`` writes a small working domain to start from: the
bundled campus example (``examples/campus``), with its prefix, namespace
and file name changed to the author's. The example is tested as it ships
(validation, rules, a negotiation between two agents, the tutorial in
``docs/authoring.md``), so what ``init`` writes works at once; keeping one
copy means the template cannot drift from the tested example.

``paths`` prints where the bundled ontologies, shapes, rules and examples
are, since an installed package hides them in ``site-packages``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Annotated

import typer

from robethichor._errors import InputError

__all__ = ["register"]

_TEMPLATE = "campus"
_TEMPLATE_BASE = "https://example.org/campus"
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,39}$")


def _kinds() -> dict[str, Path]:
    from robethichor._resources import data_dir

    return {kind: data_dir(kind) for kind in ("ontologies", "shapes", "rules", "examples")}


def paths_command(
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")] = False,
) -> None:
    """Print where the bundled ontologies, shapes, rules and examples are."""
    found = {kind: str(path) for kind, path in _kinds().items()}
    found["template"] = str(_kinds()["examples"] / _TEMPLATE)
    if as_json:
        typer.echo(json.dumps(found, indent=2))
        return
    for kind, path in found.items():
        typer.echo(f"{kind}: {path}")


def _template_files() -> list[Path]:
    root = _kinds()["examples"] / _TEMPLATE
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in (".ttl", ".rq"))


def init_command(
    directory: Annotated[Path, typer.Argument(
        metavar="DIR", show_default=False,
        help="Folder to write the new domain to (created; must be empty if it exists).")],
    name: Annotated[str, typer.Option(
        "--name", metavar="NAME",
        help="The domain's name: its prefix and file name (letters, digits, _).")] = "campus",
    namespace: Annotated[str | None, typer.Option(
        "--namespace", metavar="IRI",
        help="The domain's namespace IRI, ending in # or /. Default: "
        "https://example.org/NAME#.")] = None,
) -> None:
    """Write a small working domain to DIR: ontology, rule, two users, a context, observations."""
    if not _NAME.match(name):
        raise InputError("--name must be a letter followed by letters, digits or _ "
                         f"(at most 40), got {name!r}", term=name)
    if namespace is None:
        namespace = f"https://example.org/{name}#"
    if not re.match(r"^https?://[^\s<>\"{}|\\^`]+[#/]$", namespace):
        raise InputError(f"--namespace must be an http(s) IRI ending in # or /, got "
                         f"{namespace!r}", term=namespace)
    base = namespace[:-1]
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise InputError("exists and is not an empty folder; init never overwrites",
                         source=directory)
    root = _kinds()["examples"] / _TEMPLATE
    written = []
    for source in _template_files():
        relative = source.relative_to(root)
        if relative.name == f"{_TEMPLATE}.ttl":
            relative = relative.with_name(f"{name}.ttl")
        text = source.read_text(encoding="utf-8")
        text = text.replace(_TEMPLATE_BASE + "#", namespace).replace(_TEMPLATE_BASE, base)
        text = re.sub(rf"(?<![\w/#.-]){_TEMPLATE}:", f"{name}:", text)
        target = directory / relative
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text, encoding="utf-8")
        except OSError as error:
            raise InputError(f"cannot write: {error}", source=target) from None
        written.append(target)
    typer.echo(f"wrote the {name} domain to {directory} ({len(written)} files):")
    for path in written:
        typer.echo(f"  {path}")
    domain = directory / f"{name}.ttl"
    users = directory / "users"
    typer.echo(
        "next:\n"
        f"  robethichor validate --domain {domain} --profile {users}/dana_profile.ttl "
        f"--status {users}/dana_status.ttl --context {directory}/context.ttl\n"
        f"  robethichor negotiate --domain {domain} --context {directory}/context.ttl "
        f"--user {users}/dana_profile.ttl {users}/dana_status.ttl "
        f"--user {users}/eli_profile.ttl {users}/eli_status.ttl"
    )


def register(app: typer.Typer) -> None:
    """Add ``init`` and ``paths`` to ``app``."""
    app.command("init")(init_command)
    app.command("paths")(paths_command)
