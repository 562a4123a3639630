"""``init`` and ``paths``: what a domain author needs first.

``init DIR --name NAME`` writes a skeleton named for NAME: its own context
class, one disposition, one condition, one contended task, one rule, two
users, a context and observations, and no text of any other domain. The
skeleton is the template ``examples/skeleton`` (files ending ``.in``, with
``@NAME@``, ``@NS@`` and ``@BASE@`` to fill in); it is tested as ``init``
writes it (validated and negotiated through the command line).

``init DIR --example campus`` writes a bundled example instead (the campus
domain of docs/authoring.md), with its prefix, namespace and file name
changed when ``--name`` is given.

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

from ._options import JsonOption

__all__ = ["register"]

_SKELETON = "skeleton"
_EXAMPLE_BASES = {"campus": "https://example.org/campus"}
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,39}$")


def _reserved_prefixes() -> tuple[str, ...]:
    """The project's own prefixes (``re``, ``paper``, ``owl`` ...), which win over a file's.

    A domain named ``re`` would bind ``re:`` to its own namespace beside the
    core's, and the skeleton would not validate as written.
    """
    from rdflib import Graph

    from robethichor.ontology import bind_all

    return tuple(sorted(p for p, _ in bind_all(Graph(bind_namespaces="none")).namespaces()))


def _kinds() -> dict[str, Path]:
    from robethichor._resources import data_dir

    return {kind: data_dir(kind) for kind in ("ontologies", "shapes", "rules", "examples")}


def paths_command(
    as_json: JsonOption = False,
) -> None:
    """Print where the bundled ontologies, shapes, rules and examples are."""
    found = {kind: str(path) for kind, path in _kinds().items()}
    found["template"] = str(_kinds()["examples"] / _SKELETON)
    if as_json:
        typer.echo(json.dumps(found, indent=2))
        return
    for kind, path in found.items():
        typer.echo(f"{kind}: {path}")


def _files(root: Path, suffixes: tuple[str, ...]) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file() and p.name.endswith(suffixes))


def _write_all(directory: Path, texts: dict[Path, str]) -> list[Path]:
    written = []
    for relative, text in texts.items():
        target = directory / relative
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text, encoding="utf-8")
        except OSError as error:
            raise InputError(f"cannot write: {error}", source=target) from None
        written.append(target)
    return written


def _skeleton(name: str, namespace: str) -> dict[Path, str]:
    """The skeleton's files, relative path -> text, for ``name`` in ``namespace``."""
    root = _kinds()["examples"] / _SKELETON
    out = {}
    for source in _files(root, (".in",)):
        relative = Path(str(source.relative_to(root)).removesuffix(".in").replace("@NAME@", name))
        text = source.read_text(encoding="utf-8")
        out[relative] = (text.replace("@NS@", namespace).replace("@BASE@", namespace[:-1])
                         .replace("@NAME@", name))
    return out


def _example(example: str, name: str, namespace: str) -> dict[Path, str]:
    """A bundled example's files with its prefix, namespace and file name made ``name``'s."""
    root = _kinds()["examples"] / example
    base = _EXAMPLE_BASES[example]
    out = {}
    for source in _files(root, (".ttl", ".rq")):
        relative = source.relative_to(root)
        if relative.name == f"{example}.ttl":
            relative = relative.with_name(f"{name}.ttl")
        text = source.read_text(encoding="utf-8")
        text = text.replace(base + "#", namespace).replace(base, namespace[:-1])
        out[relative] = re.sub(rf"(?<![\w/#.-]){example}:", f"{name}:", text)
    return out


def init_command(
    directory: Annotated[Path, typer.Argument(
        metavar="DIR", show_default=False,
        help="Folder to write the new domain to (created; must be empty if it exists).")],
    name: Annotated[str | None, typer.Option(
        "--name", metavar="NAME",
        help="The domain's name: its prefix and file name (letters, digits, _; not one of "
        "robethichor's own prefixes, such as re or paper). Default: "
        "DIR's name (with --example: the example's).", show_default=False)] = None,
    namespace: Annotated[str | None, typer.Option(
        "--namespace", metavar="IRI",
        help="The domain's namespace IRI, ending in # or /. Default: "
        "https://example.org/NAME#.")] = None,
    example: Annotated[str | None, typer.Option(
        "--example", metavar="|".join(_EXAMPLE_BASES),
        help="Write a bundled example (campus: the domain of docs/authoring.md) instead of "
        "the skeleton.", show_default=False)] = None,
) -> None:
    """Write a new domain to DIR: a skeleton named for NAME, or a bundled example.

    The skeleton has its own context class, one disposition, one condition,
    one contended task, one rule and two users, and validates and negotiates
    as written; the command prints how.
    """
    if example is not None and example not in _EXAMPLE_BASES:
        raise InputError(f"unknown example {example!r} (known: {', '.join(_EXAMPLE_BASES)})",
                         term=example)
    if name is None:
        name = example or directory.name
        if not _NAME.match(name):
            raise InputError(f"say the domain's name with --name NAME ({name!r}, the folder's "
                             "name, is not a letter followed by letters, digits or _)",
                             term="--name")
    if not _NAME.match(name):
        raise InputError("--name must be a letter followed by letters, digits or _ "
                         f"(at most 40), got {name!r}", term=name)
    reserved = _reserved_prefixes()
    if name in reserved:
        raise InputError(
            f"--name {name!r} is one of robethichor's own prefixes ({', '.join(reserved)}), "
            "which a domain's files cannot rebind: its terms would not be its own; choose "
            "another name with --name NAME", term=name)
    if namespace is None:
        namespace = f"https://example.org/{name}#"
    if not re.match(r"^https?://[^\s<>\"{}|\\^`]+[#/]$", namespace):
        raise InputError(f"--namespace must be an http(s) IRI ending in # or /, got "
                         f"{namespace!r}", term=namespace)
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise InputError("exists and is not an empty folder; init never overwrites",
                         source=directory)
    texts = _skeleton(name, namespace) if example is None else _example(example, name, namespace)
    written = _write_all(directory, texts)
    typer.echo(f"wrote the {name} domain to {directory} ({len(written)} files):")
    for path in written:
        typer.echo(f"  {path}")
    domain, users = directory / f"{name}.ttl", directory / "users"
    first, second = ("user_a", "user_b") if example is None else ("dana", "eli")
    if example not in (None, "campus"):
        return
    typer.echo(
        "next:\n"
        f"  robethichor validate --domain {domain} --profile {users}/{first}_profile.ttl "
        f"--status {users}/{first}_status.ttl --context {directory}/context.ttl\n"
        f"  robethichor negotiate --domain {domain} --context {directory}/context.ttl "
        f"--user {users}/{first}_profile.ttl {users}/{first}_status.ttl "
        f"--user {users}/{second}_profile.ttl {users}/{second}_status.ttl"
    )


def register(app: typer.Typer) -> None:
    """Add ``init`` and ``paths`` to ``app``."""
    app.command("init")(init_command)
    app.command("paths")(paths_command)
