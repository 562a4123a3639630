"""The README's two commands and its tour, run as a new user runs them.

The commands are read from README.md itself, never copied here: the two ``sh``
blocks of "Two commands" (install and run the main job; install and run the
tests) and the ``sh`` blocks of the tour. ``.ci/run`` must run exactly the second.

The slow test copies the checkout (without its hidden folders but ``.ci``, and
without build output) to a temporary folder, makes a fresh virtual environment
there (``python3 -m venv``, its own pip, no system site-packages, nothing of
this checkout on ``PYTHONPATH``) and, with that environment activated (its
``bin`` first on ``PATH``, ``VIRTUAL_ENV`` set), runs each command exactly as
the README writes it, installing from the package registries (pip's own cache
makes repeated runs cheaper):

* the main job: ``pip install .``, validate, explain and replicate, whose
  output must show the published results;
* the test command, character for character, with ``PYTEST_ADDOPTS`` set so
  that its final pytest runs, in one process, ``test_authoring_tutorial.py``
  (the test that used to fail inside a venv) and this module with this test
  deselected, instead of the whole suite: the suite never runs inside itself
  (docs/decisions.md, "The README's commands in a fresh venv");
* every command of the tour.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PYTEST = "python3 -m pytest -q"
THIS_TEST = ("tests/docs/test_readme_commands.py"
             "::test_the_readme_commands_run_as_written_in_a_fresh_venv")
# What the inner pytest runs: the modules that check the README and the docs in an
# installed tree, in one process (the outer run already holds both cores), never
# this test itself.
INNER_PYTEST = ("-n 0 -p no:cacheprovider tests/docs/test_authoring_tutorial.py "
                f"tests/docs/test_readme_commands.py --deselect {THIS_TEST}")


def _section(title: str) -> str:
    text = README.read_text(encoding="utf-8")
    match = re.search(rf"(?ms)^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text)
    assert match, f"README.md has no section {title!r}"
    return match.group(1)


def _sh_blocks(section: str) -> list[str]:
    return [body.strip() for body in re.findall(r"(?ms)^```sh\n(.*?)^```\s*$", section)]


def two_commands() -> tuple[str, str]:
    """``(install and main job, install and tests)`` as the README writes them."""
    blocks = _sh_blocks(_section("Two commands"))
    assert len(blocks) == 2, "the README's 'Two commands' has two sh blocks"
    assert all("\n" not in block for block in blocks), "each command is one line"
    return blocks[0], blocks[1]


def tour() -> list[str]:
    return _sh_blocks(_section("A tour in three steps"))


def test_the_readme_is_a_front_door():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 200
    main_job, tests = two_commands()
    assert main_job.startswith("python3 -m pip install . && robethichor validate")
    assert "python3 -m pip install -e '.[test]'" in tests and tests.endswith(PYTEST)
    steps = tour()
    assert [step.split()[1] for step in steps] == ["validate", "explain", "negotiate"]


def test_ci_runs_exactly_the_readme_test_command():
    script = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    commands = [line for line in script.splitlines()
                if line.strip() and not line.lstrip().startswith("#")]
    assert commands[-1] == two_commands()[1]
    # Any failing step fails the script, pytest's exit 5 ("no tests collected") included.
    assert "set -euo pipefail" in commands


def _copy_checkout(target: Path) -> Path:
    """The checkout as a clean clone has it: no ``.git``, ``.venv``, caches or builds."""
    def ignore(folder: str, names: list[str]) -> set[str]:
        junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build", "dist")
        hidden = {name for name in names if name.startswith(".") and name != ".ci"}
        return hidden | set(junk(folder, names))

    shutil.copytree(ROOT, target, ignore=ignore)
    return target


def _run(command: str, cwd: Path, env: dict[str, str], timeout: float) -> str:
    done = subprocess.run(["bash", "-c", "set -o pipefail\n" + command], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, (f"{command}\nexit {done.returncode}\n--- stdout\n"
                                  f"{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}")
    return done.stdout


@pytest.mark.slow
@pytest.mark.network  # reaches the package registries through pip
def test_the_readme_commands_run_as_written_in_a_fresh_venv(tmp_path):
    main_job, tests = two_commands()
    checkout = _copy_checkout(tmp_path / "robethichor")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    env = {key: value for key, value in os.environ.items()
           if key not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "PYTEST_ADDOPTS",
                          "PYTEST_XDIST_WORKER", "PYTEST_XDIST_WORKER_COUNT")}
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
               VIRTUAL_ENV=str(venv), COLUMNS="200")

    out = _run(main_job, checkout, env, timeout=900)
    where = _run("python3 -c 'import robethichor; print(robethichor.__file__)'", tmp_path, env, 60)
    assert Path(where.strip()).is_relative_to(venv)  # the venv's copy, not this checkout
    assert "conforms:" in out
    assert "airport: agreement in 35/45 pairs" in out
    assert "hospital: agreement in 33/45 pairs" in out and "starter-dependent pairs: A-I" in out

    inner = _run(tests, checkout, dict(env, PYTEST_ADDOPTS=INNER_PYTEST), timeout=1200)
    where = _run("python3 -c 'import robethichor; print(robethichor.__file__)'", tmp_path, env, 60)
    assert Path(where.strip()).is_relative_to(checkout)  # now the editable install of the copy
    assert re.search(r"^\d+ passed", inner.splitlines()[-1]), inner[-2000:]
    assert "skipped" not in inner.splitlines()[-1] and "failed" not in inner.splitlines()[-1]

    validate, explain, negotiate = (_run(step, checkout, env, timeout=300) for step in tour())
    assert "conform" in validate
    assert "inferred by rules:boarding_emergency" in explain
    assert "re:age = 67 (used by rules:elderly)" in explain
    assert "wins after 9 rounds" in negotiate
