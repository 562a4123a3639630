"""The experiments: finding files, pluggable runners, summaries, plots and the commands."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import robethichor.cli._pair_runner
from robethichor._errors import EXIT_UNREADABLE, InputError
from robethichor._resources import data_dir
from robethichor.cli import main
from robethichor.experiments import (
    MemoryRunner,
    Runner,
    RunOutcome,
    find_scalability,
    find_simulation,
    plot_outcomes,
    plot_scalability,
    replicate,
    runner_for_transport,
    scalability,
)

DATA = Path(__file__).parent.parent / "data" / "replication"
SIMULATION = DATA / "simulation"
SCALABILITY = DATA / "scalability"
TURTLE = data_dir("examples") / "replication"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


class ScriptedRunner:
    """A runner with fixed outcomes: A–B won by whoever starts, C beats A, else no agreement."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, str, int]] = []

    def __call__(self, party_x, party_y, starter: int) -> RunOutcome:
        self.calls.append((party_x.name, party_y.name, starter))
        pair = {party_x.name, party_y.name}
        if pair == {"A", "B"}:
            return RunOutcome(starter, 3, 0.5)
        if pair == {"A", "C"}:
            return RunOutcome(1 if party_x.name == "C" else 2, 4, 0.25)
        return RunOutcome(None, 6, 0.125)


# --- finding files ---------------------------------------------------------------------


def test_simulation_layout_in_json_and_in_turtle() -> None:
    json_layout = find_simulation(SIMULATION)
    turtle_layout = find_simulation(TURTLE)
    personas = sorted(p.name for p in (SIMULATION / "personas").iterdir())
    assert list(json_layout.persona_names()) == personas
    assert list(turtle_layout.persona_names()) == personas
    assert set(json_layout.contexts) == set(turtle_layout.contexts) == {"airport", "hospital"}
    assert json_layout.domain is not None and len(json_layout.domain) == 2
    assert turtle_layout.domain is None  # bundled ontologies
    assert all(p.profile.suffix == ".ttl" for p in turtle_layout.personas)
    assert all(set(p.statuses) == {"airport", "hospital"} for p in json_layout.personas)


def test_simulation_layout_errors_name_the_directory_or_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such directory") as missing:
        find_simulation(tmp_path / "nowhere")
    assert missing.value.exit_code == EXIT_UNREADABLE
    assert str(tmp_path / "nowhere") in str(missing.value)
    with pytest.raises(InputError, match="no context"):
        find_simulation(tmp_path)
    shutil.copy(SIMULATION / "disposition_activation.json", tmp_path)
    (tmp_path / "airport").mkdir()
    shutil.copy(SIMULATION / "airport" / "context.json", tmp_path / "airport")
    with pytest.raises(InputError, match="ethical_implications.json"):
        find_simulation(tmp_path)


def test_scalability_layout_finds_every_configuration_by_file_name() -> None:
    layout = find_scalability(SCALABILITY)
    sizes = sorted(int(d.name) for d in SCALABILITY.iterdir() if d.is_dir())
    percents = sorted(int(d.name) for d in (SCALABILITY / str(sizes[0]) / "statuses").iterdir())
    assert [(c.dispositions, c.percent_active) for c in layout.configs] == [
        (n, p) for n in sizes for p in percents
    ]
    for config in layout.configs:
        assert len(config.users) == len(list((SCALABILITY / str(config.dispositions)
                                              / "profiles").iterdir()))
        assert set(config.profiles) == set(config.statuses)
    only = find_scalability(SCALABILITY, dispositions=[sizes[0]], percents=[percents[0]])
    assert [(c.dispositions, c.percent_active) for c in only.configs] == [(sizes[0], percents[0])]


def test_scalability_layout_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such directory"):
        find_scalability(tmp_path / "nowhere")
    shutil.copy(SCALABILITY / "context.json", tmp_path)
    with pytest.raises(InputError, match="no profiles found"):
        find_scalability(tmp_path)
    with pytest.raises(InputError, match="no profiles for 7 dispositions"):
        find_scalability(SCALABILITY, dispositions=[7])
    with pytest.raises(InputError, match="33% active"):
        find_scalability(SCALABILITY, percents=[33])
    shutil.copy(SCALABILITY / "25" / "statuses" / "10" / "user_status_25_10-1.json", tmp_path)
    shutil.copy(SCALABILITY / "25" / "profiles" / "ethic_profiles_25-2.json", tmp_path)
    with pytest.raises(InputError, match="no profile ethic_profiles_25-1") as orphan:
        find_scalability(tmp_path)
    assert "user_status_25_10-1.json" in str(orphan.value)


# --- runners -------------------------------------------------------------------------


def test_memory_runner_is_a_runner_and_rejects_bad_strategies() -> None:
    assert isinstance(MemoryRunner(), Runner)
    with pytest.raises(InputError, match="greedy"):
        MemoryRunner(strategy="greedy")
    with pytest.raises(InputError, match="unknown transport"):
        runner_for_transport("carrier-pigeon")


def test_zenoh_transport_without_agents_says_not_available() -> None:
    with pytest.raises(InputError, match="not available") as error:
        runner_for_transport("zenoh")
    assert error.value.exit_code == EXIT_UNREADABLE


def test_zenoh_transport_uses_the_agents_pair_runner() -> None:
    asked = {}
    scripted = ScriptedRunner()

    def pair_runner(**options):
        asked.update(options)
        return scripted

    assert runner_for_transport("zenoh", strategy="batch:2", pair_runner=pair_runner) is scripted
    assert asked["strategy"] == "batch:2"


# --- replicate -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def scripted_airport():
    runner = ScriptedRunner()
    (result,) = replicate(SIMULATION, contexts=["airport"], runner=runner)
    return runner, result


def test_replicate_runs_every_pair_once_per_starter(scripted_airport) -> None:
    runner, result = scripted_airport
    personas = result.personas
    expected = [(x, y, s) for i, x in enumerate(personas) for y in personas[i + 1:]
                for s in (1, 2)]
    assert runner.calls == expected
    assert [(r.users, r.starter) for r in result.runs] == [
        ((x, y), (x, y)[s - 1]) for x, y, s in expected
    ]


def test_replicate_summary_counts_pairs_and_finds_starter_dependence(scripted_airport) -> None:
    _, result = scripted_airport
    summary = result.summary()
    n = len(result.personas)
    assert summary["pairs"] == n * (n - 1) // 2
    assert summary["runs"] == 2 * summary["pairs"]
    assert summary["agreements"] == 2  # A–B and A–C always reach an agreement
    assert summary["agreement_rate"] == 2 / summary["pairs"]
    assert summary["agreement_runs"] == 4
    assert summary["starter_dependent_pairs"] == [["A", "B"]]
    assert set(result.winners("A", "C")) == {"C"}
    payload = result.as_json()
    assert payload["context"] == "airport"
    assert payload["runs"][0] == {"users": ["A", "B"], "starter": "A", "winner": "A",
                                  "rounds": 3, "seconds": 0.5}


def test_replicate_unknown_context_names_it() -> None:
    with pytest.raises(InputError, match="moon"):
        replicate(SIMULATION, contexts=["moon"], runner=ScriptedRunner())


@pytest.mark.slow  # seconds
def test_outcome_overview_is_a_png(scripted_airport, tmp_path: Path) -> None:
    _, result = scripted_airport
    path = plot_outcomes([result, result], tmp_path / "overview.png")
    assert path.read_bytes().startswith(PNG_MAGIC)
    with pytest.raises(InputError, match=".png"):
        plot_outcomes([result], tmp_path / "overview.pdf")


@pytest.mark.slow  # seconds
def test_replicate_command_on_bundled_turtle_matches_the_json_files(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, out, err = _run(capsys, ["experiment", "replicate", "--json",
                                   "--plot", str(tmp_path / "eq1.png")])
    assert code == 0, err
    turtle = {c["context"]: c for c in json.loads(out)["contexts"]}
    assert set(turtle) == {"airport", "hospital"}
    assert (tmp_path / "eq1.png").read_bytes().startswith(PNG_MAGIC)
    code, out, err = _run(capsys, ["experiment", "replicate", str(SIMULATION),
                                   "--context", "hospital", "--json"])
    assert code == 0, err
    from_json = json.loads(out)
    assert from_json["context"] == "hospital"
    strip = [{k: v for k, v in run.items() if k != "seconds"} for run in from_json["runs"]]
    assert strip == [{k: v for k, v in run.items() if k != "seconds"}
                     for run in turtle["hospital"]["runs"]]
    summary = from_json["summary"]
    for key in ("pairs", "agreements", "agreement_rate", "runs", "starter_dependent_pairs"):
        assert summary[key] == turtle["hospital"]["summary"][key]
    assert all(isinstance(run["seconds"], float) and run["seconds"] >= 0
               for run in from_json["runs"])


def test_replicate_command_human_output(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, ["experiment", "replicate", str(SIMULATION),
                                 "--context", "airport"])
    assert code == 0
    assert "airport: agreement in" in out and "pairs" in out


def test_replicate_command_bad_input(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = _run(capsys, ["experiment", "replicate", str(tmp_path / "nowhere")])
    assert code == 2 and str(tmp_path / "nowhere") in err
    code, _, err = _run(capsys, ["experiment", "replicate", str(SIMULATION),
                                 "--strategy", "greedy"])
    assert code == 2 and "greedy" in err
    code, _, err = _run(capsys, ["experiment", "replicate", str(SIMULATION),
                                 "--plot", str(tmp_path / "x.svg")])
    assert code == 2 and "x.svg" in err


def test_replicate_command_zenoh_runs_the_agents_pair_runner(capsys, monkeypatch) -> None:
    # The CLI injects its pair runner over agents (the experiments do not import agents).
    asked = {}

    def pair_runner(**options):
        asked.update(options)
        raise InputError("no agents in this test", term="zenoh")

    monkeypatch.setattr(robethichor.cli._pair_runner, "pair_runner", pair_runner)
    code, out, err = _run(capsys, ["experiment", "replicate", "--transport", "zenoh",
                                   "--strategy", "batch:2"])
    assert code == 2 and "no agents in this test" in err and out == ""
    assert asked["strategy"] == "batch:2"


# --- scalability ---------------------------------------------------------------------


def _small_grid(tmp_path: Path, users: int, configs=((25, 10),)) -> Path:
    """A flat directory (no n/profiles/ folders) with the first ``users`` users of ``configs``.

    The domain keeps only the conditions and dispositions those users can use
    (s1..sN, d1..dN for the largest n), so that loading it stays cheap.
    """
    shutil.copy(SCALABILITY / "context.json", tmp_path)
    size = max(n for n, _ in configs)
    keep = {f"d{k}" for k in range(1, size + 1)}
    activation = json.loads((SCALABILITY / "disposition_activation.json").read_text())
    (tmp_path / "disposition_activation.json").write_text(json.dumps(
        {c: ds for c, ds in activation.items() if set(ds) <= keep}))
    implications = json.loads((SCALABILITY / "ethical_implications.json").read_text())
    (tmp_path / "ethical_implications.json").write_text(json.dumps(
        {t: [d for d in ds if d in keep] for t, ds in implications.items()}))
    for n, p in configs:
        for i in range(1, users + 1):
            shutil.copy(SCALABILITY / str(n) / "profiles" / f"ethic_profiles_{n}-{i}.json",
                        tmp_path)
            shutil.copy(SCALABILITY / str(n) / "statuses" / str(p)
                        / f"user_status_{n}_{p}-{i}.json", tmp_path)
    return tmp_path


@pytest.mark.slow  # seconds
def test_scalability_any_number_of_users_every_ordered_pair(tmp_path: Path) -> None:
    result = scalability(_small_grid(tmp_path, 3))
    assert [r.users for r in result.runs] == [(i, j) for i in (1, 2, 3) for j in (1, 2, 3)]
    assert all(r.starter == r.users[0] for r in result.runs)
    for run in result.runs:
        expected = None if run.winner_party is None else run.users[run.winner_party - 1]
        assert run.winner == expected
    (cell,) = result.table()
    assert (cell.dispositions, cell.percent_active, cell.runs) == (25, 10, 9)
    assert cell.mean_seconds == pytest.approx(sum(r.seconds for r in result.runs) / 9)
    assert cell.mean_rounds == pytest.approx(sum(r.rounds for r in result.runs) / 9)
    assert set(result.timings) == {"load", "derive", "negotiate", "total"}
    assert result.timings["negotiate"] == pytest.approx(sum(r.seconds for r in result.runs))
    plot = plot_scalability(result, tmp_path / "t.png")
    assert plot.read_bytes().startswith(PNG_MAGIC)


def test_scalability_runs_through_a_pluggable_runner(tmp_path: Path) -> None:
    calls = []

    def runner(party_x, party_y, starter):
        calls.append((party_x.name, party_y.name, starter))
        return RunOutcome(2, 7, 0.001)

    result = scalability(_small_grid(tmp_path, 2), runner=runner)
    assert calls == [("1", "1", 1), ("1", "2", 1), ("2", "1", 1), ("2", "2", 1)]
    assert [r.winner for r in result.runs] == [1, 2, 1, 2]
    assert {r.rounds for r in result.runs} == {7}


def test_scalability_command_json_and_plot(capsys, tmp_path: Path) -> None:
    grid = _small_grid(tmp_path, 2, configs=((25, 10), (25, 25), (50, 10)))
    plot = tmp_path / "eq3.png"
    code, out, err = _run(capsys, ["experiment", "scalability", str(grid),
                                   "--dispositions", "25", "--percent", "10", "--percent", "25",
                                   "--json", "--plot", str(plot)])
    assert code == 0, err
    payload = json.loads(out)
    assert len(payload["runs"]) == 2 * 2 * 2
    assert {(r["dispositions"], r["percent_active"]) for r in payload["runs"]} == {(25, 10),
                                                                                  (25, 25)}
    run = payload["runs"][0]
    assert set(run) >= {"dispositions", "percent_active", "users", "starter", "winner", "rounds",
                        "seconds"}
    assert [c["runs"] for c in payload["table"]] == [4, 4]
    for cell in payload["table"]:
        mine = [r["seconds"] for r in payload["runs"]
                if (r["dispositions"], r["percent_active"]) == (cell["dispositions"],
                                                                cell["percent_active"])]
        assert cell["mean_seconds"] == pytest.approx(sum(mine) / len(mine))
    assert plot.read_bytes().startswith(PNG_MAGIC)


def test_scalability_command_human_output(capsys, tmp_path: Path) -> None:
    code, out, _ = _run(capsys, ["experiment", "scalability", str(_small_grid(tmp_path, 2))])
    assert code == 0
    assert "mean negotiation time" in out and "4 runs" in out


def test_scalability_command_bad_directory(capsys, tmp_path: Path) -> None:
    code, out, err = _run(capsys, ["experiment", "scalability", str(tmp_path / "nowhere")])
    assert code == 2 and str(tmp_path / "nowhere") in err and out == ""
    shutil.copy(SCALABILITY / "context.json", tmp_path)
    code, _, err = _run(capsys, ["experiment", "scalability", str(tmp_path)])
    assert code == 2 and "no profiles found" in err
    code, _, err = _run(capsys, ["experiment", "scalability", str(SCALABILITY),
                                 "--dispositions", "7"])
    assert code == 2 and "7" in err
