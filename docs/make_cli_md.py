"""Regenerate the generated parts of docs/cli.md from the commands' own ``--help``.

Run ``python3 docs/make_cli_md.py`` from the checkout after adding or changing a
command or an option; ``tests/cli/test_cli_docs.py`` fails until docs/cli.md matches.

The page has one section per command. In each, the block between
``<!-- BEGIN generated: robethichor CMD -->`` and ``<!-- END generated: robethichor
CMD -->`` is written here from the same click objects ``--help`` renders (usage,
description, every visible option with its value, default, range and
"required"); everything outside those blocks is hand-written and kept as it is.
A command with no block yet gets a new section at the end of the page; a block
whose command no longer exists is removed. ``--check`` writes nothing and exits
1 when the page is out of date.

The script puts its own checkout first on ``sys.path``, so it documents the
code beside it, not another installed copy.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "cli.md"
BEGIN = "<!-- BEGIN generated: {} -->"
END = "<!-- END generated: {} -->"
BLOCK = re.compile(r"<!-- BEGIN generated: (?P<name>[^>]+?) -->\n(?P<body>.*?)"
                   r"<!-- END generated: (?P=name) -->\n", re.S)


def _root_command() -> tuple[Any, Any]:
    """The ``robethichor`` click command as ``--help`` sees it, and its click module."""
    if str(ROOT) not in sys.path[:1]:
        sys.path.insert(0, str(ROOT))
    from robethichor.cli import _command

    root = _command()
    click = sys.modules[type(root).__mro__[1].__module__.rsplit(".", 1)[0]]
    return root, click


def commands() -> Iterator[tuple[str, Any, Any]]:
    """``(full name, command, click context)`` for the root and every (sub)command."""
    root, click = _root_command()

    def walk(command: Any, ctx: Any, name: str) -> Iterator[tuple[str, Any, Any]]:
        yield name, command, ctx
        for sub in command.list_commands(ctx) if hasattr(command, "list_commands") else ():
            child = command.get_command(ctx, sub)
            if child is None or getattr(child, "hidden", False):
                continue
            yield from walk(child, click.Context(child, info_name=sub, parent=ctx),
                            f"{name} {sub}")

    yield from walk(root, click.Context(root, info_name="robethichor"), "robethichor")


def _cell(text: str) -> str:
    """One markdown table cell: one line, no column breaks, no stray HTML."""
    text = " ".join(text.split())
    return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


def _argument_row(param: Any) -> tuple[str, str]:
    shown = (param.metavar or param.name or "").upper() + ("..." if param.nargs != 1 else "")
    extra = "required" if param.required else "optional"
    return f"`{shown}`", _cell(f"{getattr(param, 'help', None) or ''}  [{extra}]".strip())


def block(name: str, command: Any, ctx: Any) -> str:
    """The generated markdown of one command: what its ``--help`` says."""
    lines = ["```text", ctx.get_usage(), "```", ""]
    text = (command.help or "").split("\f")[0].strip()
    if text:
        lines += [text, ""]
    rows = []
    for param in command.get_params(ctx):
        if getattr(param, "hidden", False):
            continue
        if param.param_type_name == "argument":
            rows.append(_argument_row(param))
            continue
        record = param.get_help_record(ctx)
        if record is None or record[0].startswith("--help"):
            continue  # every command has --help
        flag = record[0].replace("`", "").replace("|", "\\|")
        rows.append((f"`{flag}`", _cell(record[1])))
    if rows:
        lines += ["| argument or option | what it does |", "|---|---|"]
        lines += [f"| {flag} | {what} |" for flag, what in rows]
        lines.append("")
    subs = [(sub, command.get_command(ctx, sub)) for sub in
            (command.list_commands(ctx) if hasattr(command, "list_commands") else ())]
    subs = [(sub, child) for sub, child in subs if child is not None and not child.hidden]
    if subs:
        lines += ["| command | what it does |", "|---|---|"]
        lines += [f"| `{name} {sub}` | {_cell(child.get_short_help_str(limit=300))} |"
                  for sub, child in subs]
        lines.append("")
    return "\n".join(lines)


def generated() -> dict[str, str]:
    """Every command's generated block, in the order of the command tree."""
    return {name: block(name, command, ctx) for name, command, ctx in commands()}


def documented(page: str) -> dict[str, str]:
    """The generated blocks found on ``page``, by command name."""
    return {m.group("name"): m.group("body") for m in BLOCK.finditer(page)}


def render(page: str, blocks: dict[str, str]) -> str:
    """``page`` with each block replaced, new commands appended, gone ones removed."""
    def replace(match: re.Match[str]) -> str:
        name = match.group("name")
        if name not in blocks:
            return ""
        return f"{BEGIN.format(name)}\n{blocks[name]}{END.format(name)}\n"

    page = BLOCK.sub(replace, page)
    present = documented(page)
    for name, body in blocks.items():
        if name not in present:
            page = page.rstrip("\n") + (f"\n\n## `{name}`\n\n{BEGIN.format(name)}\n{body}"
                                        f"{END.format(name)}\n")
    return page


def main(argv: list[str]) -> int:
    page = PAGE.read_text(encoding="utf-8")
    new = render(page, generated())
    if "--check" in argv:
        if new != page:
            print("docs/cli.md is out of date: run python3 docs/make_cli_md.py", file=sys.stderr)
            return 1
        return 0
    if new != page:
        PAGE.write_text(new, encoding="utf-8")
        print("wrote docs/cli.md")
    else:
        print("docs/cli.md is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
