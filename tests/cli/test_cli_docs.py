"""docs/cli.md and the README agree with the commands' live ``--help``.

Three checks, each per command so that a change to one command names that one:

* every command's generated block on docs/cli.md is what ``docs/make_cli_md.py``
  writes now from the command's own help (an option added, removed or reworded
  without regenerating fails, naming the command and the generator);
* every option the live ``--help`` prints, rendered by typer as a user sees it,
  appears in that command's block (so the generator itself cannot drop one);
* every ``robethichor …`` command line in a ``sh`` block or an inline code span of
  the README and of docs/*.md names a real command and only options that command
  has.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
from pathlib import Path

import pytest

from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "cli.md"
REGENERATE = "run `python3 docs/make_cli_md.py` and commit docs/cli.md"


def _generator():
    spec = importlib.util.spec_from_file_location("make_cli_md", ROOT / "docs" / "make_cli_md.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GENERATOR = _generator()
COMMANDS = {name: command for name, command, _ in GENERATOR.commands()}
DOCUMENTED = GENERATOR.documented(PAGE.read_text(encoding="utf-8"))
OPTION = re.compile(r"(?<![\w-])(--?[A-Za-z][\w-]*)")


@pytest.mark.parametrize("name", list(COMMANDS))
def test_the_page_documents_the_command_as_its_help_does(name):
    expected = GENERATOR.generated()[name]
    assert name in DOCUMENTED, f"docs/cli.md has no section for `{name}`: {REGENERATE}"
    assert DOCUMENTED[name] == expected, f"docs/cli.md is out of date for `{name}`: {REGENERATE}"


def test_the_page_documents_no_command_that_is_gone():
    gone = sorted(set(DOCUMENTED) - set(COMMANDS))
    assert gone == [], f"docs/cli.md documents commands that no longer exist: {REGENERATE}"


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_option_of_the_live_help_is_on_the_page(name, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")  # no option name cut or wrapped by the terminal
    argv = name.split()[1:] + ["--help"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "Usage:" in out
    shown = set(OPTION.findall(out)) - {"--help"}
    block = DOCUMENTED.get(name, "")
    missing = sorted(flag for flag in shown if not re.search(rf"(?<![\w-]){flag}(?![\w-])", block))
    assert missing == [], f"`{name} --help` shows {missing}, docs/cli.md does not: {REGENERATE}"


# -- command lines on the pages -----------------------------------------------------

PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
FENCE = re.compile(r"(?ms)^```(\w*)\n(.*?)^```\s*$")
SPAN = re.compile(r"`([^`\n]+)`")
SEPARATORS = {"&&", "||", "|", ";", ")", "&", ">", ">>", "2>", "2>&1", "<"}


def _command_lines(page: Path) -> list[str]:
    """The ``robethichor …`` command lines of ``sh`` blocks and inline code spans."""
    text = page.read_text(encoding="utf-8")
    pieces = [body.replace("\\\n", " ") for language, body in FENCE.findall(text)
              if language in ("sh", "bash", "console", "shell")]
    prose = FENCE.sub("", text)
    pieces += SPAN.findall(prose)
    lines = []
    for piece in pieces:
        for line in piece.splitlines():
            for match in re.finditer(r"(?:^|(?<=[;&|(]))\s*robethichor(?= |$)", line):
                lines.append(line[match.start():].split(" #", 1)[0].strip())
    return lines


def _words(line: str) -> list[str]:
    try:
        words = shlex.split(line, comments=False)
    except ValueError:  # an unclosed quote in a span that shows part of a line
        words = line.split()
    out = []
    for word in words[1:]:
        if word in SEPARATORS or word.startswith((">", "2>", "|")):
            break
        out.append(word)
    return out


def _check(line: str) -> str | None:
    """What is wrong with one ``robethichor …`` line, or None."""
    words = _words(line)
    name, command = "robethichor", COMMANDS["robethichor"]
    while words and name + " " + words[0] in COMMANDS:
        name = f"{name} {words.pop(0)}"
        command = COMMANDS[name]
    if words and re.fullmatch(r"[a-z][a-z-]+", words[0]) and getattr(command, "commands", None):
        return f"`{line}`: `{name}` has no command {words[0]!r}"
    known = {"--help"} | {opt for param in command.params
                          for opt in (*param.opts, *param.secondary_opts)}
    unknown = [word.split("=", 1)[0] for word in words
               if re.fullmatch(r"--?[A-Za-z][\w-]*(=.*)?", word)
               and word.split("=", 1)[0] not in known]
    if unknown:
        return f"`{line}`: `{name}` has no option {', '.join(unknown)}"
    return None


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_command_line_on_the_page_exists(page):
    lines = _command_lines(page)
    wrong = [problem for problem in map(_check, lines) if problem]
    assert wrong == [], f"{page.relative_to(ROOT)} shows commands --help does not know"


def test_the_readme_shows_commands_that_are_checked():
    lines = _command_lines(ROOT / "README.md")
    assert any(line.startswith("robethichor validate") for line in lines)
    assert _check("robethichor validate --no-such-option") is not None
    assert _check("robethichor no-such-command") is not None
    assert _check("robethichor experiment replicate --json") is None
