"""``explain`` and ``validate`` import only what they use, and parse no SPARQL in Python.

Run again on the same bytes, they take pyshacl's verdict kept from the first run
(``_kept_reports``) and do not start pyshacl at all.

Each runs as the console script runs it, in a fresh interpreter, and then
reports which packages it imported and how many texts pyparsing (rdflib's
SPARQL parser) was asked to parse: the plotting, web, OWL-reasoner and Zenoh
stacks must stay out (they cost a command its start, issue 20), and every
query, rule and SHACL-SPARQL text goes to oxigraph, which parses in Rust.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PERSONA = ROOT / "examples" / "replication" / "personas" / "A"
#: What neither command needs, by top-level package name. pydantic: typer 0.29
#: coerces every option through a pydantic adapter (pyproject pins typer below it).
UNUSED = {"matplotlib", "fastapi", "starlette", "uvicorn", "owlready2", "zenoh", "numpy",
          "pydantic"}

_PROBE = """
import json, sys
import pyparsing
parsed = []
original = pyparsing.ParserElement.parse_string
def counted(self, text, *args, **kwargs):
    parsed.append(str(text)[:80])
    return original(self, text, *args, **kwargs)
pyparsing.ParserElement.parse_string = pyparsing.ParserElement.parseString = counted
from robethichor.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "parsed": parsed,
                  "modules": sorted({m.split(".")[0] for m in sys.modules}),
                  "cli": sorted(m for m in sys.modules if m.startswith("robethichor.cli."))}),
      file=sys.stderr)
"""


def cli_commands() -> dict[str, str]:
    """``cli._COMMANDS``: each command by the module that registers it."""
    from robethichor import cli

    return cli._COMMANDS


def _run(*args: str, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "ROBETHICHOR_CACHE_DIR": str(cache)}
    env.pop("ROBETHICHOR_NO_CACHE", None)
    done = subprocess.run([sys.executable, "-c", _PROBE, *args], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=300, check=False)
    return {**json.loads(done.stderr.strip().splitlines()[-1]), "stdout": done.stdout}


@pytest.mark.parametrize("args", [
    ("explain", "--profile", str(PERSONA / "ethic_profiles.ttl"),
     "--status", str(PERSONA / "user_status_airport.ttl"),
     "--context", str(ROOT / "examples" / "replication" / "airport" / "context.ttl")),
    ("validate",),
], ids=["explain", "validate"])
def test_the_command_imports_no_unused_stack_and_parses_no_sparql_in_python(args, tmp_path):
    found = _run(*args, cache=tmp_path)
    assert found["code"] == 0
    assert not UNUSED & set(found["modules"]), UNUSED & set(found["modules"])
    assert {"pyoxigraph", "pyshacl"} <= set(found["modules"])  # the engines it does use
    assert found["parsed"] == []
    # Only the module holding the command is built (``cli._COMMANDS``), not the agent's,
    # the fleet's or the others' command modules.
    others = {f"robethichor.cli.{m}" for m in cli_commands().values()} - {
        "robethichor.cli._ontology_cmds"}
    assert not others & set(found["cli"]), others & set(found["cli"])
    assert "click" not in found["modules"]  # typer (0.26 on) runs on its own copy of click
    # The same bytes again, in a new process: pyshacl's kept verdict, no pyshacl start.
    again = _run(*args, cache=tmp_path)
    assert (again["code"], again["stdout"]) == (found["code"], found["stdout"])
    assert "pyshacl" not in again["modules"]
    assert again["parsed"] == []


def test_the_command_table_names_every_command_where_its_module_registers_it():
    """``cli._COMMANDS`` (what a start builds for a command) is what each module registers.

    A command missing from the table, or filed under the wrong module, would make its
    start build the whole tree, or fail with "No such command".
    """
    import importlib

    import typer

    from robethichor import cli

    registered = {}
    for module in dict.fromkeys(cli._COMMANDS.values()):
        alone = typer.Typer()
        alone.callback()(lambda: None)
        importlib.import_module(f"robethichor.cli.{module}").register(alone)
        registered.update(dict.fromkeys(typer.main.get_command(alone).commands, module))
    assert registered == cli._COMMANDS
    assert set(cli._command().commands) == set(cli._COMMANDS)


@pytest.mark.parametrize(("argv", "built"), [
    (["explain", "--help"], "_ontology_cmds"),
    (["--max-grades", "3", "agent", "x"], "_agent_cmds"),
    (["--max-triples=9", "fleet-acl"], "_fleet_cmds"),
    (["--help", "explain"], None),
    (["--version"], None),
    (["no-such-command"], None),
    ([], None),
])
def test_a_start_builds_only_the_module_of_the_command_it_names(argv, built):
    from robethichor import cli

    assert cli._selected(argv) == built


def test_the_agent_and_app_modules_load_no_solver_and_no_shacl_engine():
    """What every agent start imports leaves the questionnaire's solver and pyshacl out.

    ``robethichor agent`` mounts the companion app and loads the ontology package at
    every start, but solves a questionnaire only when one is opened and validates only
    when a document is uploaded: numpy/scipy (~1.2 s) and pyshacl (~0.35 s) wait until then.
    """
    probe = ("import json, sys\n"
             "import robethichor.agent, robethichor.app, robethichor.ontology\n"
             "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=300, check=True)
    loaded = set(json.loads(done.stdout.strip().splitlines()[-1]))
    assert not {"numpy", "scipy", "pyshacl"} & loaded, {"numpy", "scipy", "pyshacl"} & loaded
    assert "rdflib" in loaded  # the probe did load the ontology package
