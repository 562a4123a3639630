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
#: What neither command needs, by top-level package name.
UNUSED = {"matplotlib", "fastapi", "starlette", "uvicorn", "owlready2", "zenoh", "numpy"}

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
                  "modules": sorted({m.split(".")[0] for m in sys.modules})}), file=sys.stderr)
"""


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
    # The same bytes again, in a new process: pyshacl's kept verdict, no pyshacl start.
    again = _run(*args, cache=tmp_path)
    assert (again["code"], again["stdout"]) == (found["code"], found["stdout"])
    assert "pyshacl" not in again["modules"]
    assert again["parsed"] == []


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
